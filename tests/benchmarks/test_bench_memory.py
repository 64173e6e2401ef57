"""Benchmarks of the memory module (pytest-benchmark; figures go in reports, never asserted).

Run: ``.venv/bin/pytest tests/benchmarks/test_bench_memory.py --benchmark-only --benchmark-enable``.

- group ``memory-wm-ppum``: one sensor step of a PPUM (tracker + working memory + per-cell evidence)
  plus ``estimate`` (OLM prediction and fusion) with 100 tracked pedestrians on a 200 × 200 grid, in
  the form users run (``default``: the C loops of :mod:`memory._ckernels` where a compiler works)
  and the numpy twin (``numpy``, ``RHO_BENCH_MEMORY_KERNELS=numpy``), the form in
  ``extra_info["form"]``; beside it the truncated rasterisation of those 100 tracks (the yardstick:
  goal ≤ 2× it) and the dense, untruncated reference.
- group ``memory-fremen``: FreMEn fit on a 200 × 200 × 1000 float32 series plus one ``predict``.
  In the plain test run (``--benchmark-disable``, the default addopts) the series is cut to
  200 × 200 × 100 unless ``RHO_BENCH_FULL`` is set; with benchmarking enabled it is always full size.
"""

import os

import numpy as np
import pytest

from memory import (
    PPUM,
    FreMEn,
    Grid,
    OfflineMemory,
    WorkingMemory,
    _ckernels,
    _kernels,
    rasterize_gmm,
    rasterize_gmm_dense,
)
from memory.tracker import MultiTargetTracker

GRID = Grid((0.0, 0.0), 0.1, (200, 200))  # 20 m × 20 m
N_PED = 100
DT = 0.1


class Crowd:
    """100 pedestrians walking circles (radius 1.5–2.5 m, ~1 m/s) inside the map."""

    def __init__(self, seed: int = 0) -> None:
        rng = np.random.default_rng(seed)
        self.c = rng.uniform(3.0, 17.0, (N_PED, 2))
        self.r = rng.uniform(1.5, 2.5, N_PED)
        self.w = rng.uniform(0.8, 1.2, N_PED) / self.r * rng.choice([-1.0, 1.0], N_PED)
        self.p0 = rng.uniform(0, 2 * np.pi, N_PED)
        self.rng = np.random.default_rng(seed + 1)

    def detections(self, t: float) -> np.ndarray:
        a = self.w * t + self.p0
        p = self.c + self.r[:, None] * np.stack([np.cos(a), np.sin(a)], axis=1)
        return np.clip(p + self.rng.normal(0.0, 0.05, p.shape), 0.01, 19.99)


def make_olm(seed: int = 3) -> OfflineMemory:
    rng = np.random.default_rng(seed)
    t = np.arange(48) * 1800.0
    daily = 1.0 + np.cos(2 * np.pi * t / 86400.0)
    base = rng.random(GRID.shape) * 0.02
    series = base[None] * daily[:, None, None]
    return OfflineMemory(GRID, FreMEn(order=2, n_periods=8).fit(t, series))


@pytest.fixture(scope="module")
def olm():
    return make_olm()


@pytest.mark.parametrize("form", ["default", "numpy"])
@pytest.mark.parametrize("mode", ["normalized", "occupancy"])
@pytest.mark.benchmark(group="memory-wm-ppum")
def test_bench_wm_update_and_ppum_fusion(benchmark, monkeypatch, olm, mode, form):
    if form == "numpy":
        monkeypatch.setenv(_ckernels.ENV_KERNELS, "numpy")
    else:
        monkeypatch.delenv(_ckernels.ENV_KERNELS, raising=False)
    k = _kernels.kernels()
    benchmark.extra_info.update(
        {"form_case": form, "form": "numpy" if k is None else getattr(k, "form", "numba"), "mode": mode}
    )
    crowd = Crowd()
    tracker = MultiTargetTracker(r=0.05, q=0.5, birth_hits=3, death_misses=3)
    ppum = PPUM(olm, mode=mode, working_memory=WorkingMemory(GRID, tracker))
    fov = np.ones(GRID.shape, bool)
    state = {"t": 0.0}
    for _ in range(10):  # warm up: all 100 tracks confirmed
        ppum.observe(crowd.detections(state["t"]), fov, state["t"])
        state["t"] += DT

    def step():
        t = state["t"]
        ppum.observe(crowd.detections(t), fov, t)
        est = ppum.estimate(t)
        state["t"] = t + DT
        return est

    est = benchmark(step)
    assert len(ppum.wm.tracks) == N_PED
    assert est.values.shape == GRID.shape
    assert 0.0 <= est.values.min() and est.values.max() <= 1.0
    assert ppum.wm.counts.sum() == pytest.approx(N_PED, rel=1e-3)
    # the fused map differs from the OLM's where people are (relative to the map's scale: the printed
    # normalized reading holds masses ~ 1/cells)
    base = PPUM(olm, mode=mode).estimate(est.t).values
    assert np.abs(est.values - base).max() > 0.1 * base.max()


def _tracks_for_raster():
    crowd = Crowd()
    tracker = MultiTargetTracker(r=0.05, q=0.5, birth_hits=3)
    for k in range(10):
        tr = tracker.step(crowd.detections(k * DT), k * DT)
    return tr


@pytest.mark.benchmark(group="memory-wm-ppum")
def test_bench_rasterise_truncated(benchmark):
    tr = _tracks_for_raster()
    out = benchmark(rasterize_gmm, GRID, tr.positions, tr.covariances, np.ones(len(tr)))
    assert len(tr) == N_PED
    assert out.sum() == pytest.approx(N_PED, rel=1e-3)


@pytest.mark.benchmark(group="memory-wm-ppum")
def test_bench_rasterise_dense_untruncated(benchmark):
    tr = _tracks_for_raster()
    out = benchmark(rasterize_gmm_dense, GRID, tr.positions, tr.covariances, np.ones(len(tr)))
    # Point samples of Gaussians with σ ≈ 0.4 cells: the total is ~2 % off and single cells far more
    # (the truncated path integrates each cell exactly instead).
    assert out.sum() == pytest.approx(N_PED, rel=5e-2)
    trunc = rasterize_gmm(GRID, tr.positions, tr.covariances, np.ones(len(tr)))
    assert np.array_equal(out > 1e-3, (out > 1e-3) & (trunc > 0))


@pytest.fixture(scope="module")
def fremen_series(request):
    cfg = request.config
    # pytest-benchmark's own rule: disabled = --benchmark-disable and not --benchmark-enable
    disabled = cfg.getoption("benchmark_disable", False) and not cfg.getoption("benchmark_enable", False)
    n_t = 1000 if (not disabled or os.environ.get("RHO_BENCH_FULL")) else 100
    t = 1.35e9 + np.arange(n_t) * 60.0
    t_max = n_t * 60.0
    rng = np.random.default_rng(0)
    mean = rng.uniform(0.5, 2.0, GRID.shape).astype(np.float32)
    amp = (mean * rng.uniform(0.2, 0.9, GRID.shape)).astype(np.float32)
    wave = np.cos(2 * np.pi * t / (t_max / 4)).astype(np.float32)
    series = mean[None] + amp[None] * wave[:, None, None]
    return t, series, mean, amp, t_max


@pytest.mark.benchmark(group="memory-fremen")
def test_bench_fremen_fit_and_predict(benchmark, fremen_series):
    t, series, mean, amp, t_max = fremen_series

    def fit_predict():
        m = FreMEn(order=2, n_periods=24, t_max=t_max).fit(t, series)
        return m, m.predict(t[-1] + 3600.0)

    model, pred = benchmark.pedantic(fit_predict, rounds=3, iterations=1)
    assert pred.shape == GRID.shape and pred.min() >= 0.0
    np.testing.assert_allclose(model.periods[0], t_max / 4)
    np.testing.assert_allclose(model.amplitudes[0], amp, rtol=2e-3, atol=2e-4)
    np.testing.assert_allclose(model.mean, mean, rtol=1e-4)
