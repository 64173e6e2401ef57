"""The memory's C loops (:mod:`memory._ckernels`, the default where a C compiler works) against their
numpy twin (``RHO_BENCH_MEMORY_KERNELS=numpy``), and the OLM read only where PPUM's fusion reads it
(:meth:`memory.OfflineMemory.total`, the cells path of the printed ``normalized`` estimate)."""

from __future__ import annotations

import numpy as np
import pytest
from test_memory_pinned import _close, fingerprints

from memory import PPUM, FreMEn, Grid, OfflineMemory, StaticCounts, _ckernels, _kernels, kalman
from memory.offline import TOTAL_RTOL

needs_c = pytest.mark.skipif(_ckernels.load_library()[0] is None, reason="no C compiler")


def _numpy(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(_ckernels.ENV_KERNELS, "numpy")


@needs_c
def test_the_default_is_the_c_form_and_the_pin_is_numpy(monkeypatch):
    monkeypatch.delenv(_ckernels.ENV_KERNELS, raising=False)
    monkeypatch.delenv("RHO_BENCH_NUMBA", raising=False)
    if _kernels.available():  # numba opted in earlier in this process: it wins
        pytest.skip("numba loops in use")
    k = _kernels.kernels()
    assert k is not None and k.form.startswith("C (")
    _numpy(monkeypatch)
    assert _kernels.kernels() is None


@needs_c
def test_pinned_maps_c_and_numpy_twins_agree(monkeypatch):
    """The whole pinned scenario (PUM and PPUM in every mode, tracker and all) on both forms: the
    same maps to 1e-12 relative (the C loops sum sequentially; numpy pairwise)."""
    monkeypatch.delenv(_ckernels.ENV_KERNELS, raising=False)
    c_form = fingerprints()
    _numpy(monkeypatch)
    numpy_form = fingerprints()
    for name in c_form:
        assert any(step["tracks"] > 30 for step in c_form[name])
        _close(numpy_form[name], c_form[name], name)  # 1e-9: the pinned rule
        for a, b in zip(numpy_form[name], c_form[name], strict=True):
            for key in ("sum", "sum_sq"):
                if key in a:
                    assert b[key] == pytest.approx(a[key], rel=1e-12, abs=1e-300), (name, key)


@needs_c
def test_each_loop_matches_numpy():
    rng = np.random.default_rng(5)
    k = _ckernels.loops()
    n, warm_up = 1000, 2
    fov = rng.random(n) < 0.6
    in_view = rng.integers(0, 3, n).astype(np.int64)
    seen = rng.random(n) < 0.3
    ev_counts = np.where(rng.random(n) < 0.5, rng.random(n), 0.0)
    counts = np.where(rng.random(n) < 0.5, rng.random(n), 0.0)
    ev_t, ev_w = rng.random(n), rng.uniform(0.5, 1.0, n)
    wf_seen, unseen_f, nz = np.empty(n), np.empty(n), np.empty(n, np.int64)
    # numpy, as memory.ppum's _store_numpy + _refresh
    iv = np.where(fov, in_view + 1, 0)
    f = fov & (iv >= warm_up)
    s2 = seen | f
    ec = np.where(f, counts, ev_counts)
    ew = np.where(f, 0.9, ev_w)
    got = k.store(fov, in_view, warm_up, seen, ev_counts, counts, ev_t, 3.0, ev_w, 0.9, wf_seen, unseen_f, nz)
    np.testing.assert_array_equal(in_view, iv)
    np.testing.assert_array_equal(seen, s2)
    np.testing.assert_array_equal(ev_counts, ec)
    np.testing.assert_array_equal(ev_w, ew)
    np.testing.assert_array_equal(ev_t[f], 3.0)
    np.testing.assert_array_equal(wf_seen, (1.0 - ew) * s2)
    np.testing.assert_array_equal(unseen_f, (~s2).astype(float))
    np.testing.assert_array_equal(nz[:got], np.flatnonzero(ec > 0.0))
    # the OLM's mass pass
    c_f = rng.random(n)
    out = np.empty(n)
    acc = k.olm_mass(c_f, 0.25, 0.0, False, wf_seen, unseen_f, out)
    np.testing.assert_array_equal(out, (c_f * 0.25) * unseen_f)
    assert acc == pytest.approx(float(np.dot(wf_seen, c_f * 0.25)), rel=1e-13)
    k.olm_mass(c_f, 1.0, 0.3, True, wf_seen, unseen_f, out)
    np.testing.assert_array_equal(out, c_f / (c_f + 0.3) * unseen_f)
    # the Kalman filter's prediction and update (numpy: memory.kalman with the loops pinned off)
    x = rng.normal(size=(50, 4))
    a = rng.normal(size=(50, 4, 4))
    p = a @ a.transpose(0, 2, 1) + np.eye(4)
    f_m, q_m = kalman.cv_model(0.1, 0.5)
    x2, p2 = np.empty_like(x), np.empty_like(p)
    k.kalman_predict(x, p, f_m, q_m, x2, p2)
    np.testing.assert_allclose(x2, x @ f_m.T, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(p2, f_m @ p @ f_m.T + q_m, rtol=1e-13, atol=1e-15)


@needs_c
def test_kalman_update_and_fremen_match_numpy(monkeypatch):
    rng = np.random.default_rng(6)
    x = rng.normal(size=(40, 4))
    a = rng.normal(size=(40, 4, 4))
    p = a @ a.transpose(0, 2, 1) + np.eye(4)
    z = rng.normal(size=(40, 2))
    monkeypatch.delenv(_ckernels.ENV_KERNELS, raising=False)
    xc, pc = kalman._update(x, p, z, 0.05)
    model = FreMEn(order=2, n_periods=6).fit(np.arange(48) * 1800.0, rng.random((48, 30, 40)))
    pred_c = model.predict(12345.6)
    _numpy(monkeypatch)
    xn, pn = kalman._update(x, p, z, 0.05)
    np.testing.assert_allclose(xc, xn, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(pc, pn, rtol=1e-12, atol=1e-14)
    np.testing.assert_array_equal(pred_c, model.predict(12345.6))


def _daily_olm(grid: Grid, seed: int = 3) -> OfflineMemory:
    rng = np.random.default_rng(seed)
    t = np.arange(48) * 1800.0
    base = rng.random(grid.shape) * 0.02
    series = base[None] * (1.0 + np.cos(2 * np.pi * t / 86400.0))[:, None, None]
    return OfflineMemory(grid, FreMEn(order=2, n_periods=8).fit(t, series))


def test_total_is_the_sum_of_the_map_or_falls_back_to_it():
    grid = Grid((0.0, 0.0), 0.1, (60, 80))
    olm = _daily_olm(grid)
    for t in (1234.5, 20000.0, 50000.3):
        total, bound = olm.model.predict_total(t)
        full = float(olm.model.predict(t).sum())
        assert abs(total - full) <= bound + 1e-15 * full  # the clipped sum lies in [total, total + bound]
        fresh = OfflineMemory(grid, olm.model)
        assert fresh.total(t) == pytest.approx(full, rel=TOTAL_RTOL + 1e-14)
    # at the daily trough nearly nobody is predicted: the bound is not small beside the total, so the
    # map is predicted and summed
    fresh = OfflineMemory(grid, olm.model)
    assert fresh.total(43200.0) == float(olm.model.predict(43200.0).sum())
    static = OfflineMemory(grid, StaticCounts(np.full(grid.shape, 0.5)))
    assert static.total(7.0) == 0.5 * grid.ny * grid.nx


def test_printed_estimate_reads_the_olm_where_it_fuses_and_equals_the_full_map():
    """Three quarters of the map seen: the cells path (OLM on the unseen and the evidence cells, its total in
    closed form) gives the full-map composition of eq. 14 + 25-30 to 1e-12."""
    grid = Grid((0.0, 0.0), 0.1, (60, 80))
    olm = _daily_olm(grid)
    ppum = PPUM(olm)
    fov = np.zeros(grid.shape, bool)
    fov[:, :60] = True
    people = np.array([[0.5, 1.0], [1.0, 4.0], [1.5, 2.5]])
    for k in range(5):
        ppum.observe(people + 0.01 * k, fov, 100.0 + 0.1 * k)
    t = 100.45
    est = ppum.estimate(t).values.ravel()
    c_f = olm.model.predict(t).ravel()
    m_f = c_f / c_f.sum()
    s = ppum.seen.ravel()
    nz = np.flatnonzero(ppum.ev_counts.ravel() > 0.0)
    assert nz.size and (~s).sum() and 2 * ((~s).sum() + nz.size) <= s.size  # the cells path ran
    want = m_f * ~s
    from memory.fusion import combine_unchecked

    want[nz] = combine_unchecked(ppum.ev_mass.ravel()[nz], m_f[nz], ppum.ev_w.ravel()[nz], "paper")
    np.testing.assert_allclose(est, want, rtol=1e-12, atol=1e-300)


def test_no_compiler_falls_back_to_numpy_and_says_why(monkeypatch, tmp_path):
    monkeypatch.delenv(_ckernels.ENV_KERNELS, raising=False)
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    monkeypatch.setenv("RHO_BENCH_CACHE", str(tmp_path / "cache"))  # no cached library either
    _ckernels.load_library.cache_clear()
    _ckernels._c_loops.cache_clear()
    try:
        lib, why = _ckernels.load_library()
        assert lib is None and "no C compiler" in why
        assert _ckernels.loops() is None
    finally:
        _ckernels.load_library.cache_clear()
        _ckernels._c_loops.cache_clear()


def test_a_copied_ppum_goes_on_as_the_original():
    """``copy.deepcopy`` (how instances hand out memories) copies the flat views the loops write
    apart from their maps: the copy must rebuild them, and go on exactly as the original does."""
    import copy

    grid = Grid((0.0, 0.0), 0.1, (60, 80))
    olm = _daily_olm(grid)
    fov = np.zeros(grid.shape, bool)
    fov[:, :60] = True
    people = np.array([[0.5, 1.0], [1.0, 4.0], [1.5, 2.5]])
    a = PPUM(olm)
    for k in range(4):
        a.observe(people + 0.01 * k, fov, 100.0 + 0.1 * k)
    b = copy.deepcopy(a)
    for m in (a, b):
        for k in range(4, 8):
            m.observe(people + 0.01 * k, fov, 100.0 + 0.1 * k)
    np.testing.assert_array_equal(a.in_view, b.in_view)
    assert int(b.in_view.max()) == 8
    np.testing.assert_array_equal(a.estimate(100.75).values, b.estimate(100.75).values)


def _association_case(rng, ties: bool):
    """Tracks and detections packed close enough for contested gates; with ``ties``, duplicated tracks
    and detections (assignments of exactly equal cost, where only the tie rules decide)."""
    n, m = int(rng.integers(1, 40)), int(rng.integers(1, 40))
    spread = float(rng.choice([0.3, 1.0, 3.0]))
    x = np.zeros((n, 4))
    x[:, :2] = rng.uniform(0, spread, (n, 2))
    x[:, 2:] = rng.normal(0, 1, (n, 2))
    a = rng.normal(0, 1, (n, 4, 4)) * rng.choice([0.05, 0.3], (n, 1, 1))
    p = a @ np.transpose(a, (0, 2, 1)) + 0.01 * np.eye(4)
    z = rng.uniform(0, spread, (m, 2))
    if ties:
        x[n // 2 :], p[n // 2 :] = x[: n - n // 2], p[: n - n // 2]
        z[m // 2 :] = z[: m - m // 2]
    return x, p, rng.random(n) < 0.6, z


@needs_c
@pytest.mark.parametrize("ties", [False, True])
def test_association_matches_the_numpy_and_scipy_form(ties):
    """The C association (gating, cascade, assignment) pairs exactly as the numpy form with
    scipy.optimize.linear_sum_assignment does, contested gates and exact ties included."""
    from memory.tracker import _associate_numpy

    rng = np.random.default_rng(7 + ties)
    k = _ckernels.loops()
    contested = 0
    for _ in range(400):
        x, p, conf, z = _association_case(rng, ties)
        t1, d1 = _associate_numpy(x, p, conf, z, 0.1, 13.82)
        t2, d2 = k.associate(x, p, conf, z, 0.1 * 0.1, 13.82)
        pairs = [sorted(zip(t.tolist(), d.tolist(), strict=True)) for t, d in ((t1, d1), (t2, d2))]
        assert pairs[0] == pairs[1]
        contested += len(t1) < min(len(x), len(z))
    assert contested > 40  # the cases left tracks or detections unmatched: the assignment decided


@needs_c
def test_the_c_tracker_step_keeps_the_numpy_steps_tracks(monkeypatch):
    """A crowd tracked over 60 steps (births, deaths, crossings, false alarms): the same tracks,
    states, covariances and bookkeeping, bit for bit, whether the whole step runs in C, only the
    association, or neither (numpy + scipy; the Kalman loops are C in all three)."""
    from memory import MultiTargetTracker

    rng = np.random.default_rng(3)
    start, vel = rng.uniform(0, 6, (40, 2)), rng.normal(0, 0.8, (40, 2))
    frames = []
    for k in range(60):
        pts = start + vel * 0.1 * k
        pts = pts[rng.random(len(pts)) > 0.1]  # misses
        frames.append(np.vstack([pts + rng.normal(0, 0.05, pts.shape), rng.uniform(0, 6, (2, 2))]))
    runs, states = [], []
    for form in ("c", "c-association", "numpy"):
        if form == "c-association":
            monkeypatch.setattr(_ckernels._CLoops, "tracker_step", None)
        if form == "numpy":
            monkeypatch.setattr(_ckernels._CLoops, "associate", None)
        tr, out = MultiTargetTracker(r=0.05), []
        for k, z in enumerate(frames):
            out.append(tr.step(z, 0.1 * k))
        runs.append(out)
        states.append((tr.x, tr.P, tr.ids, tr.hits, tr.misses, tr.confirmed, tr._next_id))
    assert max(len(t) for t in runs[0]) > 20
    for steps in zip(*runs, strict=True):
        for b in steps[1:]:
            a = steps[0]
            assert np.array_equal(a.ids, b.ids)
            assert np.array_equal(a.positions, b.positions) and np.array_equal(a.covariances, b.covariances)
            assert np.array_equal(a.velocities, b.velocities)
    for b in states[1:]:
        assert all(np.array_equal(u, v) for u, v in zip(states[0], b, strict=True))
