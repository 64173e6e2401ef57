"""Seeded RHO sub-problems shared by the back-end tests (`from test_solvers_cases import ...`)."""

from __future__ import annotations

import numpy as np

from formulations import Params, Shape, SubProblem
from formulations.obstacles import point_segment_distance
from rho_bench.worlds.random_map import random_world

N = 10
M = 15
D_SAFE = 0.3
_WORLD = random_world(seed=12345)
GRID = _WORLD.density.grid
DENSITY = _WORLD.density.scaled_to_max()
SHAPE = Shape(N, M, GRID)


def make_case(seed: int, convex: bool) -> Params:
    """One sub-problem on a 20 m map: a random clear start, a goal 6–20 m away, 15 circles.

    ``convex=True`` keeps every obstacle at least 1.5 m (plus its inflated radius) away from the first
    6 m of the straight line towards the goal and uses a small density weight (α = 0.02), so the
    sub-problem has one clear optimum; otherwise obstacles are anywhere and α = 0.3. Seeds ≡ 3 mod 4
    put the goal within d_r of the look-ahead (the near-goal bounds).
    """
    rng = np.random.default_rng(seed)
    while True:
        start = rng.uniform(2.0, 18.0, 2)
        ang = rng.uniform(0, 2 * np.pi)
        near = seed % 4 == 3
        dist = rng.uniform(0.6, 0.95) if near else rng.uniform(6.0, 20.0)
        goal = start + dist * np.array([np.cos(ang), np.sin(ang)])
        if np.all((goal > 0.5) & (goal < 19.5)):
            break
    u = (goal - start) / np.linalg.norm(goal - start)
    reach = start + u * min(6.0, float(np.linalg.norm(goal - start)))
    circles = []
    while len(circles) < M:
        c = rng.uniform(0.5, 19.5, 2)
        r = rng.uniform(0.3, 1.0)
        if np.linalg.norm(c - start) < r + D_SAFE + 0.2 or np.linalg.norm(c - goal) < r + D_SAFE + 0.2:
            continue
        if convex and point_segment_distance(c, start, reach) < r + D_SAFE + 1.5:
            continue
        circles.append((c[0], c[1], r))
    d_e2g = float(np.linalg.norm(goal - start))
    return Params(
        start=start,
        goal=goal,
        d_e2g=d_e2g,
        alpha=0.02 if convex else 0.3,
        d_I=0.5,
        d_l=5.0,
        d_r=1.0,
        d_safe=D_SAFE,
        circles=np.array(circles),
        density=DENSITY,
        n=N,
    )


def plan_case(seed: int) -> Params:
    """RHO's first sub-problem on the random map of ``seed``, posed as the planner poses it (the
    default :class:`~rho_bench.planners.rho.RHOConfig`, α over the map's peak density, the map bounds).

    Seed 8's is the one on which OSQP (1.1.3, through CVXPY) refuses a warm-start data update
    (:mod:`solvers.cvxpy.osqp_updates`).
    """
    from rho_bench.planners.rho import RHOConfig

    cfg, w = RHOConfig(), random_world(seed=seed)
    assert w.density.grid == GRID and w.obstacles.circles.shape == (M, 3) and cfg.n == N
    return Params(
        start=np.array(w.start),
        goal=np.array(w.goal),
        d_e2g=float(np.linalg.norm(w.goal - w.start)),
        alpha=cfg.alpha / float(w.density.values.max()),
        d_I=cfg.d_I,
        d_l=cfg.d_l,
        d_r=cfg.d_r,
        d_safe=w.d_safe,
        circles=w.obstacles.circles,
        density=w.density,
        n=cfg.n,
        bounds=np.asarray(w.bounds, dtype=float),
    )


#: 24 cases: even seeds convex-like, odd seeds anywhere.
CASES = [(seed, seed % 2 == 0) for seed in range(24)]

#: Back-ends in the race that struggle on these sub-problems (measured, CVXPY 1.9.3, proxsuite 0.8,
#: highspy 1.16, osqp 1.1): every honesty check of a returned point still applies to them, but not
#: the demands that most cases be solved or the best cost matched.
STRUGGLING: dict[str, str] = {
    "cvxpy-proxqp": "ProxQP (through CVXPY, solved cold) reports the always-feasible elastic models "
    "primal infeasible",
    "cvxpy-highs": "HiGHS raises SolverError on some of these QP models",
    "cvxpy-osqp": "OSQP's inexact convex solves can end the SCP early, above the optimum",
}


def backend_params(names: list[str], failing: tuple[str, ...]) -> list:
    """``names`` as pytest parameters, those in ``failing`` (:data:`STRUGGLING` back-ends measured to
    fail the test at hand) marked as expected to fail, strictly: a struggling back-end that starts to
    pass the test is reported (XPASS fails), so its entry here is removed rather than left stale."""
    import pytest

    unknown = [n for n in failing if n not in STRUGGLING]
    if unknown:
        raise ValueError(f"failing: {unknown} are not in STRUGGLING (give the reason there)")
    return [
        pytest.param(n, marks=pytest.mark.xfail(reason=STRUGGLING[n], strict=True)) if n in failing else n
        for n in names
    ]


def subproblem() -> SubProblem:
    """The sub-problem every case fits."""
    return SubProblem(SHAPE)


def test_cases_are_valid_deterministic_and_mixed():
    sp = subproblem()
    for seed, convex in CASES:
        p = make_case(seed, convex)
        sp.validate(p)
        assert sp.is_feasible(sp.initial_guess(p), p)
        q = make_case(seed, convex)
        assert np.array_equal(p.circles, q.circles) and np.array_equal(p.start, q.start)
    near = [make_case(s, c).near_goal for s, c in CASES]
    assert any(near) and not all(near)
