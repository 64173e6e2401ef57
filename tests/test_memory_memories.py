"""Working memory, OLM, PUM and PPUM: the anomaly test, the per-cell evidence rules, bad input."""

import numpy as np
import pytest

from memory import (
    PPUM,
    PUM,
    CrowdMemory,
    FreMEn,
    Grid,
    MultiTargetTracker,
    OfflineMemory,
    OfflineOnly,
    StaticCounts,
    Tracks,
    WorkingMemory,
    combine,
    occupancy_bpa,
    source_weight,
)

GRID = Grid((0.0, 0.0), 0.5, (40, 40))


def histogram(grid, pts):
    idx = grid.world_to_index(pts)
    c = np.zeros(grid.shape)
    np.add.at(c, (idx[:, 0], idx[:, 1]), 1.0)
    return c


def regular_olm(rng):
    """FreMEn (order 0) fitted on 40 frames of a regular crowd around (5, 10)."""
    frames = [histogram(GRID, rng.normal([5.0, 10.0], 1.5, (30, 2)).clip(0.1, 19.9)) for _ in range(40)]
    model = FreMEn(order=0).fit(np.arange(40.0), np.stack(frames))
    return OfflineMemory(GRID, model)


def rmse(a, b):
    return float(np.sqrt(np.mean((a - b) ** 2)))


def run_anomaly(memory, rng, regular, anomaly, fov, steps=20):
    for k in range(steps):
        people = np.vstack([regular, anomaly])
        seen = people[fov[tuple(GRID.world_to_index(people).T)]]
        memory.observe(seen + rng.normal(0, 0.05, seen.shape), fov, 100.0 + 0.1 * k)
    return 100.0 + 0.1 * (steps - 1)


@pytest.mark.parametrize("mode", ["normalized", "occupancy"])
def test_ppum_beats_olm_on_a_seen_anomaly(mode):
    rng = np.random.default_rng(5)
    olm = regular_olm(rng)
    regular = rng.normal([5.0, 10.0], 1.5, (30, 2)).clip(0.1, 19.9)
    anomaly = rng.normal([15.0, 10.0], 1.0, (15, 2)).clip(0.1, 19.9)  # the OLM has nobody there
    fov = GRID.disc_mask([15.0, 10.0], 5.0)
    truth = histogram(GRID, np.vstack([regular, anomaly]))
    truth /= truth.sum()
    mems = {
        "olm": OfflineOnly(olm, mode=mode),
        "pum": PUM(olm, mode=mode),
        "ppum": PPUM(olm, mode=mode),
    }
    errs = {}
    for key, mem in mems.items():
        assert isinstance(mem, CrowdMemory)
        t = run_anomaly(mem, np.random.default_rng(9), regular, anomaly, fov)
        d = mem.distribution(t)
        assert d.values.sum() == pytest.approx(1.0)
        e = mem.estimate(t).values
        assert e.min() >= 0.0 and e.max() <= 1.0
        errs[key] = rmse(d.values, truth)
    assert errs["ppum"] < errs["olm"]
    assert errs["pum"] < errs["olm"]
    assert mems["ppum"].name == ("ppum" if mode == "normalized" else "ppum-occupancy")


def test_unseen_cells_return_olm_and_evidence_is_replaced():
    rng = np.random.default_rng(2)
    olm = regular_olm(rng)
    ppum = PPUM(olm, mode="occupancy", working_memory=WorkingMemory(GRID, MultiTargetTracker(birth_hits=1)))
    fov = GRID.disc_mask([15.0, 15.0], 3.0)
    ppum.observe([[15.0, 15.0]], fov, 1.0)
    est = ppum.estimate(1.0).values
    base = OfflineOnly(olm, mode="occupancy").estimate(1.0).values
    np.testing.assert_array_equal(est[~fov], base[~fov])
    cell = tuple(GRID.world_to_index([15.0, 15.0])[0])
    assert est[cell] > base[cell]
    # seen again, empty: the old evidence is replaced (the person has gone)
    for k in range(5):
        ppum.observe([], fov, 1.1 + 0.1 * k)
    assert ppum.estimate(2.0).values[cell] < 1e-6


def test_shared_normaliser_keeps_the_weighted_average_mass_in_seen_cells():
    # ours, not the paper's: one normaliser for both sources, fused cells rescaled to eq. 25's mass
    rng = np.random.default_rng(4)
    olm = regular_olm(rng)
    wm = WorkingMemory(GRID, MultiTargetTracker(birth_hits=1))
    ppum = PPUM(olm, mode="normalized", normaliser="shared", working_memory=wm)
    assert ppum.name == "ppum-shared"
    fov = GRID.disc_mask([6.0, 10.0], 4.0)
    pts = rng.normal([6.0, 10.0], 1.0, (10, 2))
    pts = pts[fov[tuple(GRID.world_to_index(pts).T)]]
    ppum.observe(pts, fov, 3.0)
    est = ppum.estimate(3.0).values
    c_f = olm.counts(3.0)
    n_ref = max(c_f.sum(), ppum.ev_counts.sum())
    w = source_weight(ppum.wm.mean_variance, ppum.gamma)
    m_s, m_f = ppum.ev_counts / n_ref, c_f / n_ref
    assert est[fov].sum() == pytest.approx((w * m_s[fov] + (1 - w) * m_f[fov]).sum(), rel=1e-9)
    np.testing.assert_allclose(est[~fov], m_f[~fov])
    # the shape inside the view is eq. 30's: proportional to combine(m_s, m_f, w)
    raw = combine(m_s[fov], m_f[fov], w)
    np.testing.assert_allclose(est[fov] / est[fov].sum(), raw / raw.sum(), rtol=1e-9)


def test_ageing_relaxes_to_olm_and_plain_ppum_does_not():
    rng = np.random.default_rng(6)
    olm = regular_olm(rng)
    fov = GRID.disc_mask([15.0, 10.0], 3.0)
    tr = dict(birth_hits=1)
    plain = PPUM(olm, mode="occupancy", working_memory=WorkingMemory(GRID, MultiTargetTracker(**tr)))
    aged = PPUM(
        olm, mode="occupancy", ageing_tau=5.0, working_memory=WorkingMemory(GRID, MultiTargetTracker(**tr))
    )
    assert aged.name == "ppum-occupancy-ageing"
    for mem in (plain, aged):
        mem.observe([[15.0, 10.0], [15.5, 10.2]], fov, 0.0)
    base = OfflineOnly(olm, mode="occupancy").estimate(100.0).values
    np.testing.assert_allclose(aged.estimate(100.0).values, base, atol=1e-6)
    assert np.abs(plain.estimate(100.0).values - base).max() > 0.1
    assert np.abs(aged.estimate(0.0).values - plain.estimate(0.0).values).max() < 1e-12


def test_pum_decays_to_olm():
    rng = np.random.default_rng(8)
    olm = regular_olm(rng)
    pum = PUM(olm, tau=2.0, working_memory=WorkingMemory(GRID, MultiTargetTracker(birth_hits=1)))
    fov = GRID.disc_mask([15.0, 10.0], 3.0)
    pum.observe([[15.0, 10.0]], fov, 0.0)
    assert pum.counts(0.0)[fov].sum() == pytest.approx(1.0 + olm.counts(0.0)[fov].sum(), abs=1e-3)
    np.testing.assert_allclose(pum.counts(60.0), olm.counts(60.0), atol=1e-9)


def test_working_memory_counts_and_variance():
    wm = WorkingMemory(GRID, MultiTargetTracker(birth_hits=1, r=0.1))
    fov = np.ones(GRID.shape, bool)
    wm.update([[5.0, 5.0], [10.0, 12.0]], fov, 0.0)
    assert wm.counts.sum() == pytest.approx(2.0, abs=1e-3)
    assert wm.mean_variance == pytest.approx(0.01)
    assert wm.probability().sum() == pytest.approx(1.0)
    half = fov.copy()
    half[:, 20:] = False
    wm.update([[5.0, 5.0], [10.0, 12.0]], half, 0.1)
    assert wm.counts[:, 20:].sum() == 0.0
    assert wm.density.sum() * GRID.cell_area == pytest.approx(wm.counts.sum())


def test_bad_input_is_named():
    olm = OfflineMemory(GRID, StaticCounts(np.ones(GRID.shape)))
    ppum = PPUM(olm)
    fov = np.ones(GRID.shape, bool)
    with pytest.raises(ValueError, match="gamma"):
        PPUM(olm, gamma=0.0)
    with pytest.raises(ValueError, match="gamma"):
        PPUM(olm, gamma=0.5)
    with pytest.raises(ValueError, match="mode"):
        PPUM(olm, mode="bayes")
    with pytest.raises(ValueError, match="rho_c"):
        PPUM(olm, rho_c=-1.0)
    with pytest.raises(ValueError, match="tau"):
        PUM(olm, tau=0.0)
    with pytest.raises(ValueError, match="ageing_tau"):
        PPUM(olm, ageing_tau=-3.0)
    with pytest.raises(ValueError, match="olm"):
        PPUM(StaticCounts(np.ones(GRID.shape)))
    with pytest.raises(ValueError, match="counts"):
        StaticCounts(np.full(GRID.shape, np.nan))
    with pytest.raises(ValueError, match="counts"):
        StaticCounts(-np.ones(GRID.shape))
    with pytest.raises(ValueError, match="model"):
        OfflineMemory(GRID, StaticCounts(np.ones((3, 3)))).counts(0.0)

    class Negative:
        def predict(self, t):
            return np.full(GRID.shape, -0.5)

    with pytest.raises(ValueError, match="negative"):
        OfflineMemory(GRID, Negative()).counts(0.0)
    with pytest.raises(ValueError, match="outside the map"):
        ppum.observe([[25.0, 5.0]], fov, 0.0)
    with pytest.raises(ValueError, match="fov"):
        ppum.observe([[5.0, 5.0]], np.ones((3, 3), bool), 0.0)
    with pytest.raises(ValueError, match="detections"):
        ppum.observe([[5.0, 5.0, 1.0]], fov, 0.0)
    ppum.observe(np.zeros((0, 2)), fov, 1.0)  # empty is fine
    with pytest.raises(ValueError, match="backwards"):
        ppum.observe([], fov, 0.5)
    olm_only = OfflineOnly(olm)
    olm_only.observe([], fov, 2.0)
    with pytest.raises(ValueError, match="backwards"):
        olm_only.observe([], fov, 1.0)
    with pytest.raises(ValueError, match="outside the map"):
        olm_only.observe([[-1.0, 5.0]], fov, 3.0)


@pytest.mark.parametrize("fov_all", [True, False])
def test_occupancy_fusion_equals_public_combine(fov_all):
    rng = np.random.default_rng(12)
    olm = regular_olm(rng)
    ppum = PPUM(olm, mode="occupancy", working_memory=WorkingMemory(GRID, MultiTargetTracker(birth_hits=1)))
    fov = np.ones(GRID.shape, bool) if fov_all else GRID.disc_mask([5.0, 10.0], 4.0)
    pts = rng.uniform(1.0, 19.0, (25, 2))
    pts = pts[fov[tuple(GRID.world_to_index(pts).T)]]
    ppum.observe(pts, fov, 7.0)
    area = GRID.cell_area
    m_s = occupancy_bpa(ppum.ev_counts / area, ppum.rho_c)
    m_f = occupancy_bpa(olm.density(7.5), ppum.rho_c)
    w = source_weight(ppum.wm.mean_variance, ppum.gamma)
    expect = np.where(fov, combine(m_s, m_f, w), m_f)
    np.testing.assert_allclose(ppum.estimate(7.5).values, expect, rtol=1e-12, atol=1e-15)


def test_tracker_warm_up_is_not_evidence_of_an_empty_cell():
    # default tracker: a person is confirmed after 3 hits. A cell in view for fewer consecutive
    # scans cannot show anybody yet, so it must keep what it held (here: the OLM), not turn empty.
    rng = np.random.default_rng(3)
    olm = regular_olm(rng)
    base = OfflineOnly(olm, mode="occupancy")
    for cls in (PPUM, PUM):
        mem = cls(olm, mode="occupancy")
        fov = GRID.disc_mask([5.0, 10.0], 2.0)  # where the OLM expects people
        cell = tuple(GRID.world_to_index([5.25, 10.25])[0])
        assert base.estimate(0.0).values[cell] > 0.1
        for k in range(2):
            mem.observe([[5.25, 10.25]], fov, 0.5 * k)
        assert not mem.seen.any()
        np.testing.assert_allclose(mem.estimate(0.5).values, base.estimate(0.5).values)
        mem.observe([[5.25, 10.25]], fov, 1.0)  # third scan: the person is confirmed, the view is evidence
        assert mem.seen[cell] and mem.ev_counts[cell] > 0.5
        # the view moves away after two scans elsewhere: those cells keep the OLM
        other = GRID.disc_mask([15.0, 15.0], 2.0)
        for k in range(2):
            mem.observe([], other, 1.5 + 0.5 * k)
        assert not mem.seen[other].any()
        # external tracks are taken as given: stored at once
        mem.observe_tracks(Tracks.empty(3.0), other, 3.0)
        assert mem.seen[other].all()


def test_person_sigma_spreads_each_track_but_not_the_weight():
    from memory.gmm import rasterize_gmm

    g = Grid((0.0, 0.0), 1.0, (10, 10))
    fov = np.ones(g.shape, bool)
    pts = [[4.5, 4.5], [7.2, 2.6]]
    plain = WorkingMemory(g, MultiTargetTracker(birth_hits=1, r=0.1))
    wide = WorkingMemory(g, MultiTargetTracker(birth_hits=1, r=0.1), person_sigma=0.5)
    for wm in (plain, wide):
        wm.update(pts, fov, 0.0)
    P = plain.tracks.covariances
    np.testing.assert_allclose(
        wide.counts, rasterize_gmm(g, plain.tracks.positions, P + 0.25 * np.eye(2), np.ones(2))
    )
    assert wide.counts.sum() == pytest.approx(2.0, abs=1e-3)
    assert plain.counts[4, 4] > 0.99  # a spike: the Kalman covariance is (0.1 m)²
    # centre cell: erf(0.5 / (√(P + 0.25) √2))² ≈ 0.45 of the person, as the truth kernel gives it
    assert wide.counts[4, 4] == pytest.approx(0.45, abs=0.01)
    assert wide.mean_variance == plain.mean_variance  # eq. 29 still sees the Kalman covariance
    with pytest.raises(ValueError, match="person_sigma"):
        WorkingMemory(g, person_sigma=-0.1)


@pytest.mark.parametrize("mode", ["normalized", "occupancy"])
def test_ppum_mean_balance_rule_matches_public_combine(mode):
    rng = np.random.default_rng(21)
    olm = regular_olm(rng)
    tr = dict(birth_hits=1)
    ppum = PPUM(
        olm, mode=mode, balance_rule="mean", working_memory=WorkingMemory(GRID, MultiTargetTracker(**tr))
    )
    assert ppum.name == "ppum" + ("-occupancy" if mode == "occupancy" else "") + "-mean-balance"
    paper = PPUM(olm, mode=mode, working_memory=WorkingMemory(GRID, MultiTargetTracker(**tr)))
    fov = GRID.disc_mask([6.0, 10.0], 4.0)
    pts = rng.normal([6.0, 10.0], 1.0, (10, 2))
    pts = pts[fov[tuple(GRID.world_to_index(pts).T)]]
    for mem in (ppum, paper):
        mem.observe(pts, fov, 3.0)
    w = source_weight(ppum.wm.mean_variance, ppum.gamma)
    est = ppum.estimate(3.0).values
    if mode == "occupancy":
        m_s = occupancy_bpa(ppum.ev_counts / GRID.cell_area, ppum.rho_c)
        m_f = occupancy_bpa(olm.density(3.0), ppum.rho_c)
        np.testing.assert_allclose(est, np.where(fov, combine(m_s, m_f, w, rule="mean"), m_f), rtol=1e-12)
    else:  # the printed normalisation (eq. 14 per source), eq. 26 read as "mean", eq. 30, nothing after
        m_s = ppum.wm.counts / ppum.wm.grid_total
        m_f = olm.counts(3.0) / olm.counts(3.0).sum()
        np.testing.assert_allclose(est, np.where(fov, combine(m_s, m_f, w, rule="mean"), m_f), rtol=1e-12)
    assert np.abs(est - paper.estimate(3.0).values).max() > 0  # a different rule, a different map
    with pytest.raises(ValueError, match="rule"):
        PPUM(olm, balance_rule="murphy")


def test_olm_time_step_predicts_at_the_bin_start():
    """The opt-in ``time_step`` evaluates the model at floor(t / step) · step (and is off otherwise)."""
    from memory import FreMEn

    t = np.arange(48) * 1800.0
    daily = 1.0 + np.cos(2 * np.pi * t / 86400.0)
    series = np.random.default_rng(3).random((6, 5))[None] * daily[:, None, None]
    model = FreMEn(order=2, n_periods=8).fit(t, series)
    grid = Grid((0.0, 0.0), 1.0, (6, 5))
    binned = OfflineMemory(grid, model, time_step=60.0)
    assert np.array_equal(binned.counts(3659.0), model.predict(3600.0))
    assert np.array_equal(binned.counts_at(3659.0, np.array([0, 7])), model.predict(3600.0).ravel()[[0, 7]])
    plain = OfflineMemory(grid, model)
    assert np.array_equal(plain.counts_at(3659.0, np.array([0, 7])), model.predict(3659.0).ravel()[[0, 7]])
    assert not np.array_equal(plain.counts(3659.0), binned.counts(3659.0))
    with pytest.raises(ValueError, match="time_step"):
        OfflineMemory(grid, model, time_step=0.0)
