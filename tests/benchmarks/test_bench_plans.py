"""Whole plans, grouped by scenario: RHO on a few back-ends beside the grid planners on the same map.

Run the timings with ``pytest tests/benchmarks/test_bench_plans.py --benchmark-only``; every
benchmark records ``extra_info`` (planner, backend, status, cost, length) so that
``rho-bench report --from-benchmark-json FILE`` can turn ``--benchmark-json FILE`` into the report's
solver table. In the normal suite (``--benchmark-disable``) each plan runs once and its result is
checked (the slower-to-compile back-ends only with benchmarks enabled).
"""

from __future__ import annotations

import pytest

from rho_bench.evaluation.metrics import is_success, paper_cost
from rho_bench.evaluation.scenario_plan import _rho_alpha, run_planner
from rho_bench.worlds.random_map import random_world
from rho_bench.planners.result import STATUSES

#: Back-ends planned once in the normal suite; the others only when benchmarks are enabled.
CHEAP = {None, "qp-daqp"}
PLANNERS = [
    ("rho", "qp-daqp"),
    ("rho", "casadi-ipopt"),
    ("rho", "cvxpy-clarabel"),
    ("astar", None),
    ("cg1", None),
]


@pytest.fixture(scope="module")
def worlds():
    """One random map and one Case 2 snapshot (crowd 60, ground-truth density at t = 30 s)."""
    from rho_bench.worlds.instances import make_instance

    inst = make_instance("case2", 0, crowd=60, memory="truth", duration=32.0)
    return {"random": random_world(0), "case2": inst.world}


def _available(backend):
    import solvers

    return backend is None or backend in solvers.available()


@pytest.mark.parametrize("scenario", ["random", "case2"])
@pytest.mark.parametrize(("planner", "backend"), PLANNERS, ids=[f"{p}-{b}" if b else p for p, b in PLANNERS])
def test_plan(benchmark, worlds, scenario, planner, backend):
    if not _available(backend):
        pytest.skip(f"back-end {backend} is not available on this machine")
    if benchmark.disabled and backend not in CHEAP:
        pytest.skip(f"{backend}: compiled per map, seconds per plan; runs with --benchmark-only")
    world = worlds[scenario]
    benchmark.group = f"plan:{scenario}"
    result = benchmark.pedantic(run_planner, args=(planner, world, backend), rounds=3, iterations=1)
    ok = is_success(result.path, result.status, world.goal, world.obstacles, world.d_safe)
    benchmark.extra_info.update(
        {
            "planner": planner,
            "backend": backend,
            "scenario": scenario,
            "status": result.status,
            "cost": paper_cost(result.path, world.goal, world.density, _rho_alpha()),
            "length": result.length_m,
            "iterations": result.n_iterations,
        }
    )
    assert result.status in STATUSES
    if planner != "rho":  # the grid search always finds a path on these maps
        assert result.status == "reached", result.message
    if result.status == "reached":
        assert ok, "a reached path must pass the exact clearance check"
        direct = float(((world.goal - world.start) ** 2).sum() ** 0.5)
        assert direct <= result.length_m < 1.6 * direct
    else:
        assert result.message, "a failed plan says why"
