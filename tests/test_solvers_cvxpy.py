"""The CVXPY SCP back-ends (solvers.cvxpy.scp): DPP model, exact feasibility, monotone cost, errors."""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest
from test_solvers_cases import backend_params

from formulations import Params, Shape, SubProblem
from memory.grid import DensityMap, Grid
from solvers.cvxpy import model as cvxpy_model
from solvers.cvxpy import scp as cvxpy_scp

GRID = Grid((0.0, 0.0), 0.2, (100, 100))  # 20 m × 20 m
BACKENDS = sorted(cvxpy_scp.backends())


def _density(rng: np.random.Generator) -> DensityMap:
    X, Y = np.meshgrid(GRID.x_centers, GRID.y_centers)
    v = np.zeros_like(X)
    for _ in range(4):
        cx, cy = rng.uniform(2, 18, 2)
        s = rng.uniform(1.0, 3.0)
        v += np.exp(-((X - cx) ** 2 + (Y - cy) ** 2) / (2 * s * s))
    return DensityMap(GRID, v / v.max())


def make_case(
    seed: int, n: int = 10, n_circles: int = 15, alpha: float = 0.5, near_goal: bool = False
) -> tuple[SubProblem, Params]:
    """A seeded sub-problem: random start/goal, circles kept clear of both, a smooth crowd field."""
    rng = np.random.default_rng(seed)
    start = rng.uniform(2, 18, 2)
    if near_goal:
        ang = rng.uniform(0, 2 * np.pi)
        goal = start + 0.8 * np.array([np.cos(ang), np.sin(ang)])
    else:
        goal = rng.uniform(2, 18, 2)
    circles: list[np.ndarray] = []
    while len(circles) < n_circles:
        c = np.r_[rng.uniform(0, 20, 2), rng.uniform(0.3, 1.2)]
        if min(np.linalg.norm(c[:2] - start), np.linalg.norm(c[:2] - goal)) > c[2] + 0.5:
            circles.append(c)
    params = Params(
        start=start,
        goal=goal,
        d_e2g=float(np.linalg.norm(goal - start)),
        alpha=alpha,
        d_I=0.5,
        d_l=5.0,
        d_r=1.0,
        d_safe=0.3,
        circles=np.array(circles).reshape(-1, 3),
        density=_density(rng),
        n=n,
    )
    return SubProblem(Shape(n, n_circles, GRID)), params


@pytest.fixture(scope="module")
def compiled() -> dict:
    sp, _ = make_case(0)
    return {name: cvxpy_scp.backends()[name]().compile(sp) for name in BACKENDS}


def test_registered_names_and_dpp() -> None:
    assert "cvxpy-clarabel" in BACKENDS and "cvxpy-ecos" in BACKENDS and "cvxpy-scs" in BACKENDS
    assert set(BACKENDS) <= {f"cvxpy-{s.lower()}" for s in cvxpy_scp.REGISTERED}
    for kind in ("conic", "qp"):
        for m, c, slots in ((9, 15, 6), (1, 3, 6), (4, 0, 6), (9, 40, 4)):
            model = cvxpy_model.ConvexModel(kind, m, c, slots, 16, 1e3)
            assert model.problem.is_dpp(), (kind, m, c)
            assert model.c == min(c, slots)


@pytest.mark.parametrize("name", backend_params(BACKENDS, failing=("cvxpy-osqp", "cvxpy-proxqp")))
def test_solves_seeded_subproblems_exactly_feasible(name: str, compiled: dict) -> None:
    comp = compiled[name]
    sp = comp.subproblem
    for seed in range(3):
        _, params = make_case(seed)
        cold = comp.solve(params)
        assert cold.status in ("optimal", "feasible"), (seed, cold.status, cold.message)
        assert sp.is_feasible(cold.x, params, tol=1e-6) and cold.success
        assert cold.waypoints.shape == (sp.n, 2) and np.allclose(cold.waypoints[0], params.start)
        # warm start from a feasible point: the result is never worse than it
        warm = sp.initial_guess(params)
        assert sp.is_feasible(warm, params)
        sol = comp.solve(params, warm)
        assert sol.success, (seed, sol.status, sol.message)
        assert sol.cost <= sp.cost(warm, params) + 1e-9
        # re-solving from the optimum stays there (up to the stopping tolerance)
        again = comp.solve(params, cold.x)
        assert again.success and cold.cost - 1e-3 * cold.cost <= again.cost <= cold.cost + 1e-9


@pytest.mark.parametrize("name", backend_params(BACKENDS, failing=("cvxpy-proxqp",)))
def test_hard_starts(name: str, compiled: dict) -> None:
    """An infeasible warm start (through obstacles), waypoints piled on wp_1 and a near-goal sub-problem."""
    comp = compiled[name]
    sp = comp.subproblem
    _, params = make_case(5)
    line = params.start + np.linspace(0, 1, sp.n)[1:, None] * (params.goal - params.start)
    through = line.reshape(-1)
    sol = comp.solve(params, through)
    assert sol.success, (sol.status, sol.message)
    piled = np.tile(params.start, sp.n - 1)  # every segment has zero length
    sol = comp.solve(params, piled)
    assert sol.success and sol.cost < sp.cost(piled, params)
    _, near = make_case(6, near_goal=True)
    sol = comp.solve(near)
    assert sol.success, (sol.status, sol.message)
    steps = np.linalg.norm(np.diff(sol.waypoints, axis=0), axis=1)
    assert steps.max() <= near.d_I / sp.n + 1e-6 and steps.sum() <= near.d_e2g + 1e-6


def test_infeasible_start_is_repaired_clarabel() -> None:
    """A warm start whose segments cross a circle ends exactly clear of it."""
    sp, params = make_case(3, n_circles=1)
    mid = 0.5 * (params.start + params.goal)
    params.circles = np.array([[*mid, 0.6]])
    params.d_e2g = float(np.linalg.norm(params.goal - params.start))
    line = params.start + np.linspace(0, 1, sp.n)[1:, None] * (params.goal - params.start) * 0.9
    line = line.reshape(-1)
    assert sp.violation(line, params) > 0.1
    comp = cvxpy_scp.CvxpyBackend("CLARABEL").compile(sp)
    sol = comp.solve(params, line)
    assert sol.success and sol.violation <= 1e-6


@pytest.mark.parametrize("name", BACKENDS[:1])
def test_many_circles_fewer_slots(name: str) -> None:
    """40 circles (e.g. a wall chain), 4 half-plane slots per segment: still exactly clear."""
    sp, params = make_case(7, n_circles=40)
    comp = cvxpy_scp.backends()[name](obstacles_per_segment=4).compile(sp)
    assert comp.model.c == 4
    for w in (None, sp.initial_guess(params)):
        sol = comp.solve(params, w)
        assert sol.success, (sol.status, sol.message)


def test_no_circles_and_two_waypoints() -> None:
    sp, params = make_case(8, n=2, n_circles=0)
    comp = cvxpy_scp.CvxpyBackend("ECOS").compile(sp)
    sol = comp.solve(params)
    assert sol.success
    # one free waypoint, one step of d_I straight at the goal (no density can beat 0.5 m of progress here)
    assert np.linalg.norm(sol.waypoints[1] - params.start) == pytest.approx(params.d_I, abs=1e-5)


def test_solver_exception_becomes_error(monkeypatch: pytest.MonkeyPatch) -> None:
    sp, params = make_case(1)
    comp = cvxpy_scp.CvxpyBackend("CLARABEL").compile(sp)

    def boom(*args, **kwargs):
        raise RuntimeError("solver exploded")

    from cvxpy.reductions.solvers.solving_chain import SolvingChain

    monkeypatch.setattr(SolvingChain, "solve_via_data", boom)  # the solver call, per convex solve
    sol = comp.solve(params)
    assert sol.status == "solver_error" and "solver exploded" in sol.message and not sol.success

    def fails(*args, **kwargs):
        raise cp.error.SolverError("numerical trouble")

    monkeypatch.setattr(SolvingChain, "solve_via_data", fails)
    sol = comp.solve(params)
    assert sol.status == "solver_error" and "numerical trouble" in sol.message


def test_bad_input() -> None:
    sp, params = make_case(2)
    comp = cvxpy_scp.CvxpyBackend("CLARABEL").compile(sp)
    params.d_I = -1.0
    with pytest.raises(ValueError, match="d_I"):
        comp.solve(params)
    with pytest.raises(ValueError, match="solver"):
        cvxpy_scp.CvxpyBackend("NOPE")
    for excluded in cvxpy_scp.EXCLUDED:  # tried here and left out: the reason is in the message
        with pytest.raises(ValueError, match="not supported"):
            cvxpy_scp.CvxpyBackend(excluded)
        assert f"cvxpy-{excluded.lower()}" not in BACKENDS
    with pytest.raises(ValueError, match="max_iter"):
        cvxpy_scp.CvxpyBackend("ECOS", max_iter=0)
    with pytest.raises(ValueError, match="options"):
        cvxpy_scp.CvxpyBackend("ECOS", bogus=1)


def test_far_circles_change_nothing() -> None:
    """Circles no sub-path of this length can reach are left out of the merit: same result exactly."""
    sp, params = make_case(4)
    far = np.array([[60.0 + 0.5 * i, 60.0, 0.4] for i in range(50)])
    sp_far = SubProblem(Shape(sp.n, sp.m + len(far), GRID))
    params_far = Params(**{**params.__dict__, "circles": np.vstack([params.circles, far])})
    near_sol = cvxpy_scp.CvxpyBackend("ECOS").compile(sp).solve(params)
    far_sol = cvxpy_scp.CvxpyBackend("ECOS").compile(sp_far).solve(params_far)
    assert near_sol.success and far_sol.success
    assert far_sol.cost == pytest.approx(near_sol.cost, abs=1e-9)
    assert far_sol.violation == sp_far.violation(far_sol.x, params_far) == 0.0
