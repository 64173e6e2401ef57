"""The fidelity rule (case2-fidelity-dev.toml): joint grid, ties to the cheaper, edges flagged."""

from __future__ import annotations

import json

import pandas as pd

from rho_bench.report.selection import on_edge, select_fidelity, select_joint

DEFAULTS = {"alpha": 0.3, "d_l": 5.0, "init_samples": 4.0, "beta": 8.0}


def _rows(spec):
    """spec: list of (planner, memory, options, status, travel time, solves)."""
    return pd.DataFrame(
        [
            {"planner": p, "memory": m, "options": json.dumps(o), "status": s, "travel_time_s": t,
             "subproblem_solves": n}  # fmt: skip
            for p, m, o, s, t, n in spec
        ]
    )


def test_lowest_mean_wins_and_ties_go_to_fewer_solves():
    spec = []
    for a, t, n in ((0.3, 110.0, 100), (1.0, 100.0, 300), (3.0, 100.5, 200)):
        spec += [("rho", "truth", {"alpha": a, "d_l": 5.0}, "reached", t, n)] * 3
    chosen, cands = select_joint(_rows(spec), "rho", "truth", ("alpha", "d_l"), DEFAULTS)
    assert chosen == {"alpha": 3.0, "d_l": 5.0}  # 1.0 and 3.0 tie within 1 %; 3.0 needs fewer solves
    assert [c.values["alpha"] for c in cands] == [0.3, 1.0, 3.0]
    assert on_edge(chosen, cands, "alpha") == "high"


def test_a_candidate_that_fails_more_than_one_percent_is_not_admissible():
    # 2 of 90 do not reach: more than ceil(1 % of 90) = 1
    spec = [("rho", "ppum", {"alpha": 1.0}, "reached", 90.0, 10)] * 88
    spec += [("rho", "ppum", {"alpha": 1.0}, "stalled", 0.0, 10)] * 2
    spec += [("rho", "ppum", {"alpha": 3.0}, "reached", 95.0, 10)] * 90
    chosen, cands = select_joint(_rows(spec), "rho", "ppum", ("alpha",), DEFAULTS)
    assert chosen == {"alpha": 3.0}
    assert not cands[0].admissible and cands[1].admissible


def test_select_fidelity_runs_both_stages_per_memory_and_the_baselines():
    spec = []
    for a, t in ((1.0, 100.0), (3.0, 90.0), (10.0, 95.0)):
        spec += [("rho", "truth", {"alpha": a, "d_l": 10.0, "init_samples": 4}, "reached", t, 50)] * 2
    for k, t, n in ((1, 91.0, 20), (2, 89.5, 30), (8, 85.0, 90)):
        spec += [("rho", "truth", {"alpha": 3.0, "d_l": 10.0, "init_samples": k}, "reached", t, n)] * 2
    for b, t in ((4.0, 80.0), (8.0, 79.9), (16.0, 90.0)):
        spec += [("cg1", "olm", {"beta": b}, "reached", t, None)] * 2
    res = select_fidelity(_rows(spec))
    assert res["rho@truth"]["chosen"] == {"alpha": 3.0, "d_l": 10.0, "init_samples": 8.0}
    assert res["rho@truth"]["k_edges"] == {"init_samples": "high"}  # rule 4: K grid to be extended
    assert res["cg1@olm"]["chosen"] == {"beta": 8.0}  # a tie (within 1 %) goes to the previous 8
    assert "rho@ppum" not in res
