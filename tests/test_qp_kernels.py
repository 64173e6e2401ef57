"""The sequential QP's model in C (``solvers/qp/kernels.c``) against its numpy twin.

Per kernel the two forms agree to 1e-12 on random iterates (zero-length segments, no circles,
with and without the length gauges and the density term); whole plans agree in status and in
eq. 31 path cost within 0.5 %. Round-off differences between the forms can move a plan's later
waypoints (the sub-problems' accept and stop tests are thresholds), which is why the reference plans
pin the numpy form (``tests/conftest.py``) and this file holds the C form to it.
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from reference_check import cap_findings, case_id, load_cases, mismatches

import solvers
from formulations import Params, Shape, SubProblem
from formulations.field import SplineField
from rho_bench.evaluation.metrics import eq31_cost
from rho_bench.planners.rho import RHOConfig, RHOPlanner
from rho_bench.worlds.random_map import random_world
from solvers.qp import kernels as qk
from solvers.qp.sqp import _polygon_edges

LIB, WHY = qk.load_library()
needs_c = pytest.mark.skipif(LIB is None, reason=f"C kernels unavailable: {WHY}")


def _pair(k: int, m: int):
    phi, c_e = _polygon_edges((4.0, 20.0, 60.0, 120.0))
    cph, sph = np.cos(phi), np.sin(phi)
    return qk.NumpyKernels(k, m, cph, sph, c_e), qk.CKernels(LIB, k, m, cph, sph, c_e, "C")


def _state(rng: np.random.Generator, k: int, m: int):
    world = random_world(int(rng.integers(0, 50)))
    W = np.cumsum(rng.uniform(-0.4, 0.6, (k + 1, 2)), axis=0) + rng.uniform(1.0, 10.0, 2)
    if k > 2:
        W[2] = W[1]  # a zero-length segment
    O = np.ascontiguousarray(rng.uniform(0.0, 12.0, (m, 2)))
    R = rng.uniform(0.2, 0.9, m)
    goal = rng.uniform(0.0, 20.0, 2)
    lam = np.where(rng.random(k + 1) < 0.5, rng.uniform(0.0, 3.0, k + 1), 0.0)
    return world.density, W, O, R, goal, lam


@needs_c
@pytest.mark.parametrize("m", [0, 1, 8])
@pytest.mark.parametrize("beta", [0.0, 2.5])
def test_c_kernels_match_numpy(m: int, beta: float):
    rng = np.random.default_rng(100 + m + int(10 * beta))
    k = 9
    npk, ck = _pair(k, m)
    for trial in range(20):
        density, W, O, R, goal, lam = _state(rng, k, m)
        field_ = SplineField.of(density)
        S, L = 0.5, 3.0 if trial % 2 else 10.0
        a = npk.point(W, 0, O, R, S, L, goal, beta, density, field_)
        b = ck.point(W, trial % 2, O, R, S, L, goal, beta, density, field_)
        for x, y in zip(a, b, strict=True):
            if x is None:
                assert y is None
            else:
                np.testing.assert_allclose(y, x, rtol=1e-12, atol=1e-12)
        g1, B1 = npk.model(W, a[0], a[1], goal, beta, field_, lam, 1e-4)
        g2, B2 = ck.model(W, a[0], a[1], goal, beta, field_, lam, 1e-4)
        np.testing.assert_allclose(g2, g1, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(B2, B1, rtol=1e-12, atol=1e-12)
        use_len = bool(trial % 2)
        nv = 2 * k + (k if use_len else 0) + 1
        reach = float(rng.uniform(0.1, 1.5))
        r1 = npk.rows(W, a[0], a[1], a[2], a[3], goal, O, R, S, L, 1e-6, reach, 1e-3, use_len, nv)
        r2 = ck.rows(W, a[0], a[1], a[2], a[3], goal, O, R, S, L, 1e-6, reach, 1e-3, use_len, nv)
        assert r1[0].shape == r2[0].shape
        np.testing.assert_allclose(r2[0], r1[0], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(r2[1], r1[1], rtol=1e-12, atol=1e-12)
        np.testing.assert_array_equal(r2[2], r1[2])
        np.testing.assert_array_equal(r2[3], r1[3])
        assert r2[4] == r1[4]


@needs_c
@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_c_plans_match_numpy_plans(seed: int):
    w = random_world(seed)
    a = RHOPlanner("qp-daqp", compiled=False).plan(w)
    b = RHOPlanner("qp-daqp", compiled=True).plan(w)
    assert a.backend_form.startswith("numpy") and b.backend_form.startswith("C (")
    assert a.status == b.status == "reached"
    ca = eq31_cost(a.path, w.goal, w.density, RHOConfig().alpha)
    cb = eq31_cost(b.path, w.goal, w.density, RHOConfig().alpha)
    assert abs(cb - ca) <= 5e-3 * abs(ca)


@needs_c
def test_c_form_is_deterministic():
    w = random_world(2)
    p = RHOPlanner("qp-daqp", compiled=True)
    a, b = p.plan(w), p.plan(w)
    assert np.array_equal(a.path, b.path)


def test_environment_and_option_choose_the_form(monkeypatch: pytest.MonkeyPatch):
    sp = SubProblem(Shape(10, 4, random_world(0).density.grid))
    monkeypatch.setenv(qk.ENV_KERNELS, "numpy")
    assert solvers.get("qp-daqp").compile(sp).form.startswith("numpy")
    monkeypatch.delenv(qk.ENV_KERNELS)
    form = solvers.get("qp-daqp").compile(sp).form
    assert form.startswith("C (") if LIB is not None else form.startswith("numpy (")
    assert solvers.get("qp-daqp", compiled=False).compile(sp).form.startswith("numpy")
    with pytest.raises(TypeError, match="compiled"):
        solvers.get("qp-daqp", compiled="yes")


def test_no_compiler_falls_back_to_numpy(monkeypatch: pytest.MonkeyPatch, tmp_path):
    monkeypatch.delenv(qk.ENV_KERNELS, raising=False)
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    monkeypatch.setenv("RHO_BENCH_CACHE", str(tmp_path / "cache"))  # no cached library either
    qk.load_library.cache_clear()
    try:
        phi, c_e = _polygon_edges((4.0, 20.0, 60.0, 120.0))
        kern = qk.make(9, 4, np.cos(phi), np.sin(phi), c_e, None)
        assert isinstance(kern, qk.NumpyKernels) and "no C compiler" in kern.form
        with pytest.raises(RuntimeError, match="no C compiler"):
            qk.make(9, 4, np.cos(phi), np.sin(phi), c_e, True)
    finally:
        qk.load_library.cache_clear()


@needs_c
def test_corrupt_cached_library_is_rebuilt(tmp_path):
    """A cache entry that does not load is compiled again (checked in fresh processes: a process
    that has loaded a library keeps its mapping under that path)."""
    env = {**os.environ, "RHO_BENCH_CACHE": str(tmp_path)}
    code = (
        "from solvers.qp.kernels import load_library as f; lib, form = f(); print(lib is not None, form)"
    )

    def load() -> str:
        return subprocess.run(
            [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
        ).stdout

    first = load()
    assert first.startswith("True C (") and "built" in first, first
    (so,) = (tmp_path / "qp-c").glob("qp_sqp_kernels-*.so")
    assert "cached" in load()
    so.write_bytes(b"not a library")
    out = load()
    assert out.startswith("True C (") and "built" in out, out
    assert so.stat().st_size > 1000


@needs_c
def test_c_form_with_no_circles_plans_a_straight_line():
    w = random_world(0)
    p = Params(
        start=np.array([1.0, 1.0]),
        goal=np.array([5.0, 1.0]),
        d_e2g=4.0,
        alpha=0.0,
        d_I=0.5,
        d_l=4.5,
        d_r=1.0,
        d_safe=0.1,
        circles=np.zeros((0, 3)),
        density=w.density,
        n=10,
    )
    sol = solvers.get("qp-daqp", compiled=True).compile(SubProblem(Shape(10, 0, w.density.grid))).solve(p)
    assert sol.success
    assert np.abs(sol.waypoints[:, 1] - 1.0).max() < 1e-6


QP_REFERENCE = [c for c in load_cases() if c["world"] == "random" and str(c["backend"]).startswith("qp-")]


@needs_c
@pytest.mark.parametrize("case", QP_REFERENCE, ids=case_id)
def test_c_form_plans_match_the_reference(case):
    """The form users run by default, held to the stored references by the cross-CPU rule."""
    world = random_world(case["seed"])
    r = RHOPlanner(case["backend"], compiled=True).plan(world)
    assert r.backend_form.startswith("C"), r.backend_form
    assert mismatches(r, case, world) == []
    assert cap_findings(r) == []


@pytest.mark.parametrize("compiled", [pytest.param(True, marks=needs_c), False])
def test_returned_cost_and_violation_are_the_formulations(compiled: bool):
    """The family hands ``finish`` its kernels' exact cost and violation at the returned point
    (with the map-bounds excess) instead of a second evaluation: they must be what
    ``SubProblem.evaluate`` says, on solved, warm-started and clipped (off-map) starts alike."""
    from test_solvers_cases import plan_case

    rng = np.random.default_rng(5)
    checked = 0
    for seed in (0, 3, 7):
        params = plan_case(seed)
        sp = SubProblem(Shape(params.n, params.circles.shape[0], params.density.grid))
        c = solvers.get("qp-daqp", compiled=compiled).compile(sp)
        lo, hi = params.box(params.n - 1)
        for warm in (None, sp.initial_guess(params) + rng.normal(0.0, 0.3, sp.nx), np.clip(
            sp.initial_guess(params) + rng.normal(0.0, 5.0, sp.nx), lo - 1.0, hi + 1.0
        )):
            sol = c.solve(params, warm)
            cost, viol = sp.evaluate(sol.x, params)
            assert np.isfinite(sol.x).all()
            assert sol.cost == pytest.approx(cost, rel=1e-12, abs=1e-12)
            assert sol.violation == pytest.approx(viol, rel=1e-12, abs=1e-12)
            assert sol.feasible == (viol <= 1e-6)
            checked += 1
    assert checked == 9
