"""Back-end timings, grouped by back-end: one warm sub-problem and one whole plan each, plus a yardstick.

Run with ``pytest tests/benchmarks/test_bench_solvers.py --benchmark-only`` (add
``--benchmark-json FILE`` to keep the numbers). Each benchmark group is one back-end (its warm
sub-problem and its whole plan); group ``yardstick`` holds a pure-Python-heap 8-connected A* on the
same map, the target the fastest back-end's whole plan should meet. ``extra_info`` records status,
cost (``eq31_cost``), length, inner iterations and, for whole plans, the plan's time split
(``profile_<part>_s``, :attr:`PlanResult.profile`). In the normal suite (``--benchmark-disable``) each
benchmark runs once and its result is checked; back-ends outside the ``qp`` family then run only the
sub-problem (their whole plans are covered by ``tests/test_planner_rho.py``). The forms are what
users run (:mod:`forms`: ``default`` with the C kernels and CasADi's generated C; the tests' pinned
``numpy`` and ``interpreted`` forms as their own cases, ``[name-numpy]``), the form that ran in
``extra_info["form"]``; CasADi's C (seconds to compile per shape) runs only with timing enabled.
"""

from __future__ import annotations

import heapq
import math

import numpy as np
import pytest
from forms import DEFAULT, compiles_c, forms_of, use_form

import solvers
from formulations import Params, Shape, SubProblem, is_path_clear
from rho_bench.evaluation.metrics import eq31_cost
from rho_bench.planners.result import PROFILE_PARTS
from rho_bench.planners.rho import RHOConfig, RHOPlanner
from rho_bench.worlds.random_map import random_world

BACKENDS = solvers.available()
#: Every back-end, the struggling ones of tests/test_solvers_cases.py included: each solves this
#: warm sub-problem (measured: cvxpy-highs, cvxpy-osqp and cvxpy-proxqp pass it).
PARAMS = BACKENDS
#: (back-end, form case) for every back-end and form.
FORMS = [(n, f) for n in PARAMS for f in forms_of(n)]
WORLD = random_world(0)
CFG = RHOConfig()


def astar_yardstick(world, cell: float = 0.1) -> tuple[np.ndarray, float]:
    """Plain 8-connected A* on the world's grid (pure Python heap), obstacles inflated by
    ``d_safe`` plus half a cell diagonal; returns the cell-centre path (m) and its length (m)."""
    g = world.density.grid
    ny, nx = g.shape
    C = g.centers()
    free = np.ones((ny, nx), dtype=bool)
    for x, y, r in world.obstacles.circles:
        free &= np.hypot(C[..., 0] - x, C[..., 1] - y) > r + world.d_safe + cell * math.sqrt(2) / 2
    blocked = (~free).tolist()
    (sy, sx), (gy, gx) = (tuple(int(v) for v in g.world_to_index(p)[0]) for p in (world.start, world.goal))
    moves = [(-1, -1, math.sqrt(2)), (-1, 0, 1.0), (-1, 1, math.sqrt(2)), (0, -1, 1.0), (0, 1, 1.0)]
    moves += [(1, -1, math.sqrt(2)), (1, 0, 1.0), (1, 1, math.sqrt(2))]
    dist = {(sy, sx): 0.0}
    parent = {}
    heap = [(math.hypot(gy - sy, gx - sx), 0.0, sy, sx)]
    done = set()
    while heap:
        _, d, y, x = heapq.heappop(heap)
        if (y, x) in done:
            continue
        if (y, x) == (gy, gx):
            break
        done.add((y, x))
        for dy, dx, w in moves:
            v, u = y + dy, x + dx
            if 0 <= v < ny and 0 <= u < nx and not blocked[v][u]:
                nd = d + w
                if nd < dist.get((v, u), math.inf):
                    dist[(v, u)] = nd
                    parent[(v, u)] = (y, x)
                    heapq.heappush(heap, (nd + math.hypot(gy - v, gx - u), nd, v, u))
    node, cells = (gy, gx), [(gy, gx)]
    while node != (sy, sx):
        node = parent[node]
        cells.append(node)
    path = g.index_to_world(np.array(cells[::-1]))
    return path, dist[(gy, gx)] * cell


def _warm_case(name: str):
    """A compiled back-end and a mid-plan sub-problem with the shifted previous solution as warm start."""
    circles = WORLD.obstacles.circles
    sp = SubProblem(Shape(CFG.n, circles.shape[0], WORLD.density.grid))
    compiled = solvers.get(name).compile(sp)
    vmax = float(WORLD.density.values.max())

    def params(start, d_e2g):
        return Params(
            start=start,
            goal=WORLD.goal,
            d_e2g=d_e2g,
            alpha=CFG.alpha / vmax,
            d_I=CFG.d_I,
            d_l=CFG.d_l,
            d_r=CFG.d_r,
            d_safe=WORLD.d_safe,
            circles=circles,
            density=WORLD.density,
            n=CFG.n,
        )

    p0 = params(np.array([5.0, 4.0]), 12.0)
    first = compiled.solve(p0)
    W = first.waypoints
    p1 = params(W[1], float(np.linalg.norm(W[-1] - WORLD.goal)))
    warm = np.concatenate([W[2:].reshape(-1), W[-1]])
    return compiled, p1, warm


def _form_id(case: tuple[str, str]) -> str:
    return case[0] if case[1] == DEFAULT else f"{case[0]}-{case[1]}"


def _use(benchmark, monkeypatch, name: str, form: str) -> None:
    """The form case's environment; CasADi's C only when timing (it compiles for seconds)."""
    if benchmark.disabled and compiles_c(name, form):
        pytest.skip(f"{name}: CasADi's C compiles per shape (seconds); runs with --benchmark-only")
    use_form(monkeypatch, name, form)
    benchmark.extra_info["form_case"] = form


@pytest.mark.parametrize(("name", "form"), FORMS, ids=map(_form_id, FORMS))
def test_subproblem_warm(benchmark, monkeypatch, name, form):
    _use(benchmark, monkeypatch, name, form)
    compiled, p1, warm = _warm_case(name)
    compiled.solve(p1, warm)  # first call outside the timing (lazy set-up in some back-ends)
    benchmark.group = name
    sol = benchmark(compiled.solve, p1, warm)
    benchmark.extra_info.update(
        {
            "kind": "subproblem",
            "form": compiled.form,
            "status": sol.status,
            "cost": sol.cost,
            "iterations": sol.iterations,
        }
    )
    assert sol.success, (sol.status, sol.message)


@pytest.mark.parametrize(("name", "form"), FORMS, ids=map(_form_id, FORMS))
def test_whole_plan(benchmark, monkeypatch, name, form):
    if benchmark.disabled and not name.startswith("qp-"):
        pytest.skip("whole plans of this family run in tests/test_planner_rho.py; here only when timing")
    _use(benchmark, monkeypatch, name, form)
    planner = RHOPlanner(name)
    planner.plan(WORLD)  # compile outside the timing
    benchmark.group = name
    r = benchmark(planner.plan, WORLD)
    benchmark.extra_info.update(
        {
            "kind": "plan",
            "form": r.backend_form,
            "status": r.status,
            "cost": eq31_cost(r.path, WORLD.goal, WORLD.density, CFG.alpha),
            "length_m": r.length_m,
            "iterations": r.n_iterations,
            "inner_iterations": r.inner_iterations,
            # the time split of the last timed plan (s): model, solver, checks, set-up, shift, rest
            **{f"profile_{k}_s": v for k, v in r.profile.items()},
        }
    )
    assert r.success, r.message
    assert abs(sum(r.profile[k] for k in PROFILE_PARTS) - r.plan_time_s) <= 1e-6 + 1e-3 * r.plan_time_s


def test_astar_yardstick(benchmark):
    benchmark.group = "yardstick"
    path, length = benchmark(astar_yardstick, WORLD)
    benchmark.extra_info.update({"kind": "plan", "status": "reached", "length_m": length})
    assert np.allclose(path[0], WORLD.start, atol=0.1) and np.allclose(path[-1], WORLD.goal, atol=0.1)
    assert is_path_clear(path, WORLD.obstacles, WORLD.d_safe)
    assert 25.4 < length < 32.0  # the straight line is 25.46 m
