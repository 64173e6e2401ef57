"""Whole plans on the task road, grouped by scenario: RHO on a few back-ends beside the grid planners.

Each benchmark times the planner call of :func:`rho_bench.experiments.tasks.execute` — the
function ``rho-bench plan`` and ``rho-bench run`` call — on a run spec whose world was built before
the timing (a Case 2 instance, a random map), without the scoring that follows it: ``run_planner``
exactly as the task calls it (a fresh planner, so its compile from the disk cache is included; it
is also in ``extra_info["build_time_s"]``). The forms are what users run (:mod:`forms`): the
``default`` case with the C kernels and CasADi's generated C, the pinned forms of the tests
(``numpy``, ``interpreted``) as their own labelled cases; ``extra_info["form"]`` is the form that
ran. Run with ``pytest tests/benchmarks/test_bench_plans.py --benchmark-only``; ``extra_info`` also
holds the row's planner, backend, status, cost, length and the plan's time split (``plan_time_s``
of the planner, ``profile_<part>_s``), so ``rho-bench report --from-benchmark-json FILE`` can turn
``--benchmark-json FILE`` into the report's solver table. In the normal suite
(``--benchmark-disable``) each plan runs once and the task's row is checked (the slower-to-compile
back-ends, and CasADi's C, only with benchmarks enabled).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from forms import compiles_c, forms_of, use_form

from rho_bench.experiments.rows import PROFILE_COLUMNS
from rho_bench.experiments.spec import RunSpec
from rho_bench.experiments.tasks import RANDOM_MAP_KINDS, execute, instance_for, scenario_of
from rho_bench.planners.registry import run_planner
from rho_bench.planners.result import STATUSES
from rho_bench.worlds.snapshot import World
from solvers.c_compiler import find_compiler

#: Back-ends planned once in the normal suite; the others only when benchmarks are enabled.
CHEAP = {None, "qp-daqp"}
PLANNERS = [
    ("rho", "qp-daqp"),
    ("rho", "casadi-ipopt"),
    ("rho", "cvxpy-clarabel"),
    ("astar", None),
    ("cg1", None),
]
#: (planner, backend, form case): every planner in the form users run, and the pinned forms.
CASES = [(p, b, f) for p, b in PLANNERS for f in forms_of(b)]
#: Back-ends with more than one form.
FORMED = {b for _, b, f in CASES if f != "default"}


def _spec(scenario: str, planner: str, backend: str | None) -> RunSpec:
    """The random map of seed 0, or a Case 2 snapshot (crowd 60, ground truth at t = 30 s)."""
    if scenario == "random":
        return RunSpec("bench", "random-map", scenario="random", planner=planner, backend=backend, seed=0)
    opts = (("closed_loop", False), ("duration", 32.0))
    return RunSpec(
        "bench", "plan", scenario="case2", crowd=60, memory="truth", planner=planner, backend=backend,
        seed=0, options=opts,
    )  # fmt: skip


def _world(spec: RunSpec) -> World:
    """The world the task plans on, built (and cached) as the task builds it."""
    if spec.task == "random-map":
        return scenario_of(spec, RANDOM_MAP_KINDS).world(int(spec.seed))
    return instance_for(spec)[0].world


def _case_id(case: tuple[str, str | None, str]) -> str:
    planner, backend, form = case
    return "-".join(x for x in (planner, backend, None if form == "default" else form) if x)


@pytest.mark.parametrize("scenario", ["random", "case2"])
@pytest.mark.parametrize(("planner", "backend", "form"), CASES, ids=map(_case_id, CASES))
def test_plan(benchmark, monkeypatch, scenario, planner, backend, form):
    if benchmark.disabled and (backend not in CHEAP or compiles_c(backend, form)):
        pytest.skip(f"{backend} ({form}): compiled per map, seconds per plan; runs with --benchmark-only")
    use_form(monkeypatch, backend, form)
    spec = _spec(scenario, planner, backend)
    row = execute(spec)  # the world is built (and cached) and the row scored outside the timing
    world = _world(spec)
    benchmark.group = f"plan:{scenario}"
    result = benchmark.pedantic(
        run_planner, args=(planner, world, backend), kwargs={"seed": int(spec.seed)}, rounds=3, iterations=1
    )
    benchmark.extra_info.update(
        {
            "planner": planner,
            "backend": backend,
            "scenario": scenario,
            "form_case": form,
            "form": result.backend_form or row.get("backend_form") or "",
            "status": row["status"],
            "cost": row.get("eq31_cost"),
            "length": row.get("path_length_m"),
            "iterations": row.get("iterations"),
            "plan_time_s": result.plan_time_s,
            "build_time_s": result.build_time_s,
            # the plan's time split (s; None for grid planners): model, solver, checks, set-up, ...
            **{c: row.get(c) for c in PROFILE_COLUMNS},
        }
    )
    assert result.status == row["status"], (result.status, row["status"])
    assert row["status"] in STATUSES, row.get("message")
    assert row.get("backend_form", "") == result.backend_form  # the task ran the form timed here
    if form != "default":  # a pinned case runs its pinned form; the default one C where a compiler works
        assert not result.backend_form.startswith("C"), result.backend_form
    elif backend in FORMED and find_compiler()[0] is not None:
        assert result.backend_form.startswith("C"), result.backend_form
    if planner != "rho":  # the grid search always finds a path on these maps
        assert row["status"] == "reached", row["message"]
    path = np.asarray(json.loads(row["path"]))
    if row["status"] == "reached":
        assert row["success"], "a reached row passed the exact clearance check"
        direct = float(np.linalg.norm(path[-1] - path[0]))
        assert direct <= row["path_length_m"] < 1.6 * direct
    else:
        assert row["message"], "a failed plan says why"
