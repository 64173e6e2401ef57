"""The runner's order: instances longest first by the times a store holds, priors otherwise, ties stable."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from rho_bench.experiments.scheduling import (
    BACKEND_PRIOR_S,
    DEFAULT_PRIOR_S,
    PRIOR_S,
    expected_durations,
    longest_first,
)
from rho_bench.experiments.spec import RunSpec
from rho_bench.experiments.tasks import affinity_key


def _plan(seed: int, crowd: int, planner: str, t_plan: float | None = None, **options) -> RunSpec:
    backend = "qp-daqp" if planner == "rho" else None
    return RunSpec(
        "e", "plan", "case2", crowd=crowd, planner=planner, backend=backend, seed=seed, t_plan_s=t_plan,
        options=tuple(sorted(options.items())),
    )  # fmt: skip


def _row(spec: RunSpec, seconds: float, experiment: str | None = None, t0: float = 1000.0) -> dict:
    return {
        "experiment": experiment or spec.experiment,
        "run_key": spec.key + ("" if experiment is None else experiment),
        "task": spec.task,
        "scenario": spec.scenario,
        "crowd": spec.crowd,
        "planner": spec.planner,
        "backend": spec.backend,
        "options": json.dumps(spec.options_dict(), sort_keys=True),
        "started_at": t0,
        "finished_at": t0 + seconds,
    }


def test_groups_longest_first_by_stored_times_each_group_in_its_own_order():
    # stored: crowd 100 plans take 10 s and 30 s, crowd 30 plans 1 s and 2 s (rows of seed 9 only)
    rows = pd.DataFrame(
        [
            _row(_plan(9, 100, "astar"), 10.0),
            _row(_plan(9, 100, "rho"), 30.0),
            _row(_plan(9, 30, "astar"), 1.0),
            _row(_plan(9, 30, "rho"), 2.0),
            _row(_plan(9, 30, "astar"), 500.0, experiment="other"),  # another experiment: ignored
        ]
    )
    specs = [
        _plan(s, c, p, t)
        for c in (30, 100)
        for t in (900.0, 1800.0)
        for p in ("astar", "rho")
        for s in (0, 1)
    ]
    assert expected_durations([specs[0], _plan(0, 100, "rho")], rows) == [1.0, 30.0]
    out = longest_first(specs, rows)
    assert sorted(s.key for s in out) == sorted(s.key for s in specs)
    keys = [affinity_key(s) for s in out]
    # groups contiguous, crowd 100 first, ties (seed 0 vs 1) in the experiment's order
    assert [k[2] for k in keys] == [100] * 8 + [30] * 8
    assert [k[4] for k in keys] == [0] * 4 + [1] * 4 + [0] * 4 + [1] * 4
    for g in {affinity_key(s) for s in specs}:  # inside a group: the experiment's order (t_plan rising)
        assert [s for s in out if affinity_key(s) == g] == [s for s in specs if affinity_key(s) == g]


def test_runs_of_unknown_kind_take_their_task_prior_and_options_fall_back_a_level():
    rows = pd.DataFrame([_row(_plan(0, 60, "astar"), 4.0), _row(_plan(0, 60, "cg1", yardstick="x"), 50.0)])
    mem = RunSpec("e", "memory-eval", "case1-anomaly1", seed=0)
    odd = RunSpec("e", "no-such-task", "s", seed=0)
    cg1_other = _plan(1, 60, "cg1", yardstick="y")  # no row with these options: the planner level
    unseen = _plan(1, 60, "cg2")  # no row of cg2: the (task, scenario) level, mean of both rows
    got = expected_durations([mem, odd, cg1_other, unseen, _plan(3, 60, "astar")], rows)
    assert got == [PRIOR_S["memory-eval"], DEFAULT_PRIOR_S, 50.0, 27.0, 4.0]
    # with nothing stored every run takes its prior: a random map's IPOPT and CVXPY runs lead, then
    # the qpsolvers one, then plans without a back-end (A*), then the (cached) memory evaluation
    maps = [
        RunSpec("e", "random-map", "random", planner=p, backend=b, seed=s)
        for s in (0, 1)
        for p, b in (("astar", None), ("rho", "qp-daqp"), ("rho", "casadi-ipopt"), ("rho", "cvxpy-clarabel"))
    ]
    b, p = BACKEND_PRIOR_S, PRIOR_S
    assert expected_durations(maps[:4], None) == [p["random-map"], b["qp"], b["casadi-ipopt"], b["cvxpy"]]
    plans = [_plan(s, 60, "astar") for s in range(3)]
    out = longest_first([mem, *plans, *maps], None)
    assert out == [*maps, *plans, mem]  # seed 0's map group (ties: the experiment's order), seed 1's, ...


def test_ties_keep_the_experiment_order():
    specs = [_plan(s, 60, p) for s in range(5) for p in ("astar", "cg1")]
    assert longest_first(specs, pd.DataFrame()) == specs
    assert longest_first(specs[::-1], None) == [
        x for s in range(4, -1, -1) for x in specs[::-1] if x.seed == s
    ]


@pytest.mark.parametrize("bad", ["fastest", ""])
def test_unknown_order_is_refused(tmp_path, bad):
    from rho_bench.experiments.runner import run_specs
    from rho_bench.experiments.store import ResultStore

    with pytest.raises(ValueError, match="order: must be one of longest, file"):
        run_specs([_plan(0, 60, "astar")], ResultStore(tmp_path / "r"), order=bad)
