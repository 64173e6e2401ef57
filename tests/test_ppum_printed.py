"""PPUM as printed (``normaliser="own"``, the default): eq. 14 per source, eq. 25–30, nothing after."""

from __future__ import annotations

import numpy as np
import pytest

from memory import (
    PPUM,
    Grid,
    MultiTargetTracker,
    OfflineMemory,
    StaticCounts,
    WorkingMemory,
    combine,
    rasterize_gmm,
    source_weight,
)

GRID = Grid((0.0, 0.0), 0.5, (16, 20))  # 10 m wide, 8 m high
SIGMA = 0.4  # m, each person's extent in the WM (as Case 1 spreads people by the truth's kernel)


def olm() -> OfflineMemory:
    counts = np.random.default_rng(1).uniform(0.0, 0.3, GRID.shape)
    return OfflineMemory(GRID, StaticCounts(counts))


def ppum(memory_olm: OfflineMemory, **kw) -> PPUM:
    wm = WorkingMemory(GRID, MultiTargetTracker(birth_hits=1), person_sigma=SIGMA)
    return PPUM(memory_olm, working_memory=wm, **kw)


def test_printed_is_eq14_per_source_then_eq26_and_eq30_with_nothing_after():
    base = olm()
    mem = ppum(base)
    assert mem.name == "ppum" and mem.normaliser == "own"
    fov = GRID.disc_mask([5.0, 4.0], 2.0)
    people = [[5.0, 4.0], [5.3, 4.4], [6.6, 4.0]]  # the last near the edge of the view
    mem.observe(people, fov, 2.0)
    tracks = mem.wm.tracks
    # WM (eq. 12 + eq. 14): the equal-weight mixture normalised over the whole grid M
    cov = tracks.covariances + SIGMA**2 * np.eye(2)
    full = rasterize_gmm(GRID, tracks.positions, cov, np.ones(len(tracks)))
    assert mem.wm.grid_total == pytest.approx(full.sum(), rel=1e-12)
    m_s = np.where(fov, full / full.sum(), 0.0)
    np.testing.assert_allclose(mem.ev_mass, m_s, rtol=1e-12, atol=1e-300)
    assert 0.9 < m_s.sum() < 1.0 - 1e-3  # part of the mixture lies outside the view: still in Σ_M
    # OLM (Remark 1): normalised on its own
    c_f = base.counts(2.0)
    m_f = c_f / c_f.sum()
    w = source_weight(mem.wm.mean_variance, mem.gamma)
    expected = np.where(fov, combine(m_s, m_f, w), m_f)
    est = mem.estimate(2.0).values
    np.testing.assert_allclose(est, expected, rtol=1e-12, atol=1e-300)
    # nothing after eq. 30: the observed cells keep eq. 30's small masses, far below eq. 25's
    eq25 = (w * m_s + (1.0 - w) * m_f)[fov].sum()
    assert est[fov].sum() == pytest.approx(expected[fov].sum(), rel=1e-12)
    assert est[fov].sum() < 0.5 * eq25


def test_each_scan_keeps_the_normaliser_of_its_own_wm():
    base = olm()
    mem = ppum(base)
    a = GRID.disc_mask([2.0, 4.0], 1.5)
    b = GRID.disc_mask([8.0, 4.0], 1.5)
    assert not (a & b).any()
    mem.observe([[2.0, 4.0]], a, 0.0)
    first = mem.wm.probability()
    mem.observe([[8.0, 4.0], [8.2, 3.7], [7.8, 4.3]], b, 0.5)  # a left the view, b entered it
    second = mem.wm.probability()
    np.testing.assert_array_equal(mem.ev_mass[a], first[a])  # a keeps the one person of scan 1
    np.testing.assert_array_equal(mem.ev_mass[b], second[b])  # b: scan 2's own normaliser
    assert mem.ev_mass[a].sum() == pytest.approx(1.0, abs=1e-3)
    # scan 2's mixture holds four tracks, the person of a still coasting out of view: Σ_M counts
    # it (our rule: the whole grid), so the three people in view hold 3/4 of p̂_s
    assert len(mem.wm.tracks) == 4
    assert mem.ev_mass[b].sum() == pytest.approx(0.75, abs=1e-3)
    c_f = base.counts(1.0)
    m_f = c_f / c_f.sum()
    w = mem.ev_w
    seen = a | b
    expected = np.where(seen, combine(mem.ev_mass, m_f, w), m_f)
    np.testing.assert_allclose(mem.estimate(1.0).values, expected, rtol=1e-12, atol=1e-300)


def test_an_empty_view_is_zero_mass_and_ageing_relaxes_to_the_olm():
    base = olm()
    mem, aged = ppum(base), ppum(base, ageing_tau=2.0)
    assert aged.name == "ppum-ageing"
    fov = GRID.disc_mask([5.0, 4.0], 2.0)
    for m in (mem, aged):
        m.observe([], fov, 0.0)  # nobody tracked: eq. 14 reads 0/0, our rule gives p̂_s = 0
    assert mem.wm.grid_total == 0.0 and not mem.ev_mass.any()
    c_f = base.counts(0.0)
    m_f = c_f / c_f.sum()
    est = mem.estimate(0.0).values
    assert not est[fov].any()
    np.testing.assert_array_equal(est[~fov], m_f[~fov])
    np.testing.assert_allclose(aged.estimate(0.0).values, est, rtol=0, atol=0)
    np.testing.assert_allclose(aged.estimate(60.0).values, m_f, rtol=0, atol=1e-15)  # e^{-30}: the OLM


def test_observe_tracks_takes_the_same_path():
    base = olm()
    mem, ref = ppum(base), ppum(base)
    fov = GRID.disc_mask([5.0, 4.0], 2.0)
    ref.observe([[5.0, 4.0], [4.4, 3.6]], fov, 1.0)
    mem.observe_tracks(ref.wm.tracks, fov, 1.0)
    np.testing.assert_array_equal(mem.ev_mass, ref.ev_mass)
    np.testing.assert_array_equal(mem.estimate(1.0).values, ref.estimate(1.0).values)


def test_bad_normaliser_is_named():
    with pytest.raises(ValueError, match="normaliser: must be one of"):
        PPUM(olm(), normaliser="global")
    with pytest.raises(ValueError, match="normaliser: 'shared' applies to mode 'normalized' only"):
        PPUM(olm(), mode="occupancy", normaliser="shared")
