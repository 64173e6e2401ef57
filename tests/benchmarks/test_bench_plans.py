"""Whole plans on the task road, grouped by scenario: RHO on a few back-ends beside the grid planners.

Each benchmark times :func:`rho_bench.experiments.tasks.execute` on a run spec — the function
``rho-bench plan`` and ``rho-bench run`` call — so the figures are those of the rows a sweep stores
(plan, exact check, travel time). Run with ``pytest tests/benchmarks/test_bench_plans.py
--benchmark-only``; ``extra_info`` holds the row's planner, backend, status, cost, length and the
time split (``plan_time_s`` of the planner, the rest scoring; ``profile_<part>_s`` of the plan), so
``rho-bench report --from-benchmark-json FILE`` can turn ``--benchmark-json FILE`` into the report's
solver table. In the normal suite (``--benchmark-disable``) each plan runs once and its row is checked
(the slower-to-compile back-ends only with benchmarks enabled).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from rho_bench.experiments.rows import PROFILE_COLUMNS
from rho_bench.experiments.spec import RunSpec
from rho_bench.experiments.tasks import execute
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


def _spec(scenario: str, planner: str, backend: str | None) -> RunSpec:
    """The random map of seed 0, or a Case 2 snapshot (crowd 60, ground truth at t = 30 s)."""
    if scenario == "random":
        return RunSpec("bench", "random-map", scenario="random", planner=planner, backend=backend, seed=0)
    opts = (("closed_loop", False), ("duration", 32.0))
    return RunSpec(
        "bench", "plan", scenario="case2", crowd=60, memory="truth", planner=planner, backend=backend,
        seed=0, options=opts,
    )  # fmt: skip


@pytest.mark.parametrize("scenario", ["random", "case2"])
@pytest.mark.parametrize(("planner", "backend"), PLANNERS, ids=[f"{p}-{b}" if b else p for p, b in PLANNERS])
def test_plan(benchmark, scenario, planner, backend):
    if benchmark.disabled and backend not in CHEAP:
        pytest.skip(f"{backend}: compiled per map, seconds per plan; runs with --benchmark-only")
    spec = _spec(scenario, planner, backend)
    execute(spec)  # the instance is built (and cached) outside the timing
    benchmark.group = f"plan:{scenario}"
    row = benchmark.pedantic(execute, args=(spec,), rounds=3, iterations=1)
    benchmark.extra_info.update(
        {
            "planner": planner,
            "backend": backend,
            "scenario": scenario,
            "status": row["status"],
            "cost": row.get("eq31_cost"),
            "length": row.get("path_length_m"),
            "iterations": row.get("iterations"),
            "plan_time_s": row.get("plan_time_s"),
            # the plan's time split (s; None for grid planners): model, solver, checks, set-up, ...
            **{c: row.get(c) for c in PROFILE_COLUMNS},
        }
    )
    assert row["status"] in STATUSES, row.get("message")
    if planner != "rho":  # the grid search always finds a path on these maps
        assert row["status"] == "reached", row["message"]
    path = np.asarray(json.loads(row["path"]))
    if row["status"] == "reached":
        assert row["success"], "a reached row passed the exact clearance check"
        direct = float(np.linalg.norm(path[-1] - path[0]))
        assert direct <= row["path_length_m"] < 1.6 * direct
    else:
        assert row["message"], "a failed plan says why"
