"""The one road: ``rho-bench plan`` and ``rho-bench run`` give the same row; stored reference plans hold.

``tests/reference/plans.json`` holds paths planned on main before the refactor that made the task
road (random maps × every planner on several back-ends, a Case 2 instance on three memories); a
plan must match its reference in what holds on every CPU (``tests/reference_check.py``: status,
iterations, waypoints, eq. 31 cost and length within bounds derived from the stop rules, exact
feasibility here, no case on a cap; the grid planners to 1e-9 m). The Case 2 plans were made on the
room before per-seed gatherings, kept as ``case2-roaming`` (same numbers).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from reference_check import cap_findings, case_id, load_cases, mismatches

import solvers
from rho_bench.cli import main
from rho_bench.experiments.rows import TIMING_COLUMNS
from rho_bench.experiments.store import read_results
from rho_bench.planners.registry import PLANNERS, run_planner
from rho_bench.worlds.instances import make_instance
from rho_bench.worlds.random_map import random_world

REFERENCE = load_cases()
#: Columns that differ between two executions of one spec by design: identity of the sweep, timings,
#: the machine.
NOT_COMPARED = {*TIMING_COLUMNS, "experiment", "run_key", "host", "cpu", "python", "versions", "map_file"}


_case_id = case_id


@pytest.mark.parametrize("case", [c for c in REFERENCE if c["world"] == "random"], ids=_case_id)
def test_random_map_reference_plans(case):
    assert case["backend"] is None or case["backend"] in solvers.available()
    world = random_world(case["seed"])
    r = run_planner(case["planner"], world, case["backend"], **case.get("options", {}))
    assert mismatches(r, case, world) == []
    if case["backend"] is not None:
        assert cap_findings(r) == [], "a reference case must not sit on a cap"


#: The room the stored Case 2 plans were made on (``case2`` gathers at per-seed spots since).
CASE2_REFERENCE_SCENARIO = "case2-roaming"


@pytest.mark.slow
def test_case2_reference_plans():
    cases = [c for c in REFERENCE if c["world"] == "case2"]
    assert cases
    for c in cases:
        inst = make_instance(CASE2_REFERENCE_SCENARIO, c["seed"], crowd=c["crowd"], memory=c["memory"])
        r = run_planner(c["planner"], inst.world, c["backend"], **c.get("options", {}))
        assert mismatches(r, c, inst.world) == [], _case_id(c)
        if c["backend"] is not None:
            assert cap_findings(r) == [], _case_id(c)


def _experiment(tmp_path: Path, planners: list[str]) -> Path:
    toml = tmp_path / "same.toml"
    toml.write_text(
        "\n".join(
            [
                'description = "plan vs run"',
                "seeds = [3]",
                "[[runs]]",
                'task = "plan"',
                'scenario = "case2"',
                "crowd = 30",
                f"planner = {json.dumps(planners)}",
                'backend = "qp-daqp"',
                "options = { duration = 40.0 }",
            ]
        )
    )
    return toml


@pytest.mark.slow
def test_plan_command_and_run_give_the_same_row(tmp_path, capsys):
    """Every planner: the JSON of ``plan --json`` equals the row ``run`` stores (but timings)."""
    planners = PLANNERS.names()
    out = tmp_path / "store"
    assert main(["run", str(_experiment(tmp_path, planners)), "--out", str(out), "--no-progress",
                 "--executor", "serial"]) == 0  # fmt: skip
    capsys.readouterr()
    stored = read_results(out).set_index("planner")
    rc = main(["plan", "--scenario", "case2", "--crowd", "30", "--seed", "3", "--duration", "40",
               "--planner", ",".join(planners), "--json"])  # fmt: skip
    assert rc in (0, 1)
    rows = json.loads(capsys.readouterr().out)
    assert [r["planner"] for r in rows] == planners
    for r in rows:
        s = stored.loc[r["planner"]]
        for k, v in r.items():
            if k in NOT_COMPARED or k not in s.index:
                continue
            sv = s[k]
            if k == "path":
                assert json.loads(sv) == v, k
            elif isinstance(v, float) or isinstance(sv, float):
                assert (v is None and (sv is None or np.isnan(sv))) or v == pytest.approx(sv, rel=1e-9), k
            elif k == "options":
                assert json.loads(sv) == json.loads(v), k
            else:
                assert (None if (isinstance(sv, float) and np.isnan(sv)) else sv) == v, (r["planner"], k)
    by = {r["planner"]: r for r in rows}
    # the memory rule: each planner on its own memory, so CG1 (OLM) and CG2 (PUM) see different maps
    assert by["cg1"]["memory"] == "olm" and by["cg2"]["memory"] == "pum" and by["rho"]["memory"] == "ppum"
    assert by["astar"]["memory"] == "truth"
