"""Case 2 report parts: Table II with the closed loop as a third yardstick, both RHO forms paired,
the sign sentence, the crowd-met table, and the parameter-selection rule."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from rho_bench.report.selection import select
from rho_bench.report.stats import mean_ci
from rho_bench.report.tables import CLOSED_LOOP, crowd_met, table_ii

PATH = json.dumps([[1.0, 1.0], [19.0, 19.0]])


def _rows() -> pd.DataFrame:
    rows = []
    for seed in range(6):
        for planner, backend, label, base in (
            ("rho", "qp-daqp", "rho/qp-daqp", 130.0),
            ("rho-guided", "qp-daqp", "rho-guided/qp-daqp", 100.0),
            ("astar", None, "astar", 120.0),
        ):
            for ystick, scale, cl in (("weidmann", 0.2, True), ("robot-crowd", 1.0, False)):
                rows.append(
                    {
                        "experiment": "case2",
                        "task": "plan",
                        "scenario": "case2",
                        "crowd": 100,
                        "seed": seed,
                        "planner": planner,
                        "backend": backend,
                        "label": label,
                        "memory": {"astar": "truth"}.get(planner, "ppum"),
                        "status": "reached",
                        "success": True,
                        "travel_time_s": scale * (base + seed),
                        "yardstick": ystick,
                        "path": PATH,
                        "closed_loop_time_s": ({"rho": 20.0, "rho-guided": 25.0}.get(planner, 30.0) + seed)
                        if cl
                        else None,
                        "closed_loop_status": "reached" if cl else None,
                        "options": json.dumps({"yardstick": ystick, "closed_loop": cl}),
                        "plan_time_s": 0.1,
                        "time_limit_s": 60.0,
                        "path_length_m": 25.0,
                        "density_integral": 25.0 * {"rho": 0.4, "rho-guided": 0.05, "astar": 0.3}[planner],
                        "room_frac_above_0.5": 0.2,
                        "room_frac_above_1": 0.1,
                        "room_frac_above_2": 0.02,
                        "room_area_above_1.5_m2": 20.0 + seed,
                        "room_peak": 3.0,
                        "room_line_mean": 0.3,
                        "n_a": None,
                        "t_plan_s": None,
                    }
                )
    return pd.DataFrame(rows)


def test_table_ii_has_three_yardsticks_both_forms_and_a_sign_sentence():
    every = table_ii(_rows())
    tables = [t for t in every if t.title.startswith("Table II")]
    outcomes = [t.title for t in every if t.title.startswith("Outcomes")]
    assert len(tables) == 3 and any(CLOSED_LOOP in t.title for t in tables)
    # beside each yardstick's table, how its runs ended (the closed loop's endings are in each)
    assert [o.split(":")[0] for o in outcomes] == [
        "Outcomes, case2, yardstick robot-crowd",
        "Outcomes, case2, yardstick weidmann",
    ]
    for t in tables:
        cols = set(t.frame.columns)
        assert {
            "T_s rho: ratio of means",
            "T_s rho: paired per seed",
            "T_s rho-guided: paired per seed",
        } <= cols
        assert ("paper (s)" in cols) == (
            "robot-crowd" in t.title
        )  # the paper beside its calibrated yardstick
        assert t.source is not None and t.source.seeds == tuple(range(6))
        astar = t.frame[t.frame["planner"] == "astar"].iloc[0]
        assert "(wins 6/6)" in astar["T_s rho-guided: paired per seed"]  # guided is faster on every seed
        assert "Yardstick " in t.note and "Memory each row planned on" in t.note
    # the paper form is slower than A* under weidmann/robot-crowd but faster in the closed loop
    note = tables[2].note
    assert "rho-guided faster than astar (under closed-loop, robot-crowd, weidmann)" in note
    assert "rho vs astar" in note


def test_a_collision_or_timeout_never_enters_a_closed_loop_mean():
    rows = _rows()
    cl = rows["closed_loop_status"].eq("reached") & rows["planner"].eq("astar")
    idx = rows.index[cl]
    rows.loc[idx[0], "closed_loop_status"] = "collision"  # seed 0: arrived at 30 s after a contact
    rows.loc[idx[1], "closed_loop_status"] = "timeout"  # seed 1: never arrived
    rows.loc[idx[1], "closed_loop_time_s"] = None
    tables = table_ii(rows)
    (closed,) = [t for t in tables if CLOSED_LOOP in t.title]
    astar = closed.frame.set_index("planner").loc["astar", "travel time (s)"]
    mean, _, n = mean_ci([30.0 + s for s in range(2, 6)])  # seeds 2..5 only
    assert astar.startswith(f"{mean:.2f} ± ") and astar.endswith("(n=4)")
    out = tables[-1].frame.set_index("planner").loc["astar"]
    assert out["collision %"].startswith("16.7 ± ") and out["timeout %"].startswith("16.7 ± ")
    assert out["closed loop: arrived %"].startswith("66.7 ± ")
    assert out["closed-loop arrival (s), arrived only"].endswith("(n=4)")


def test_rows_without_a_closed_loop_status_never_count_as_arrivals():
    rows = _rows().drop(columns=["closed_loop_status"])  # a store from before the status column
    tables = table_ii(rows)
    (closed,) = [t for t in tables if CLOSED_LOOP in t.title]
    assert closed.frame["travel time (s)"].str.endswith("(n=0)").all()
    out = tables[-1].frame
    assert "arrived, contacts not stored %" in out.columns


def test_identical_plans_are_shown_once_with_both_labels():
    rows = _rows()
    twin = rows[rows["planner"] == "astar"].assign(memory="ppum")  # the label says +ppum
    other = twin.assign(
        label="cg1", planner="cg1", travel_time_s=twin["travel_time_s"] + 1.0,
        closed_loop_time_s=twin["closed_loop_time_s"] + 1.0,
    )  # fmt: skip
    tables = [t for t in table_ii(pd.concat([rows, twin, other], ignore_index=True)) if "Table II" in t.title]
    for t in tables:
        labels = list(t.frame["planner"])
        assert "astar = astar+ppum" in labels and "astar" not in labels and "astar+ppum" not in labels
        assert "cg1+ppum" in labels  # same path but another travel time: another plan
        assert "shown once: astar = astar+ppum" in t.note


def test_crowd_met_reports_room_and_paths():
    (t,) = crowd_met(_rows())
    f = t.frame.set_index("what")
    assert f.loc["room: peak (/m²)", "crowd 100"].startswith("3.00")
    assert f.loc["room: share > 1 /m²", "crowd 100"].startswith("10.00")
    assert f.loc["path: rho-guided/qp-daqp", "crowd 100"].startswith("0.050")
    assert f.loc["path: rho/qp-daqp", "crowd 100"].startswith("0.400")


def test_selection_rule_prefers_admissible_then_fastest_then_nearest_default():
    rows = []
    for value, times, fails in ((0.3, 100.0, 0), (1.0, 99.5, 0), (3.0, 80.0, 5), (10.0, 99.2, 1)):
        for i in range(100):
            rows.append(
                {
                    "planner": "rho",
                    "options": json.dumps({"alpha": value}),
                    "status": "stalled" if i < fails else "reached",
                    "travel_time_s": times,
                }
            )
    chosen, cands = select(pd.DataFrame(rows), "rho", "alpha", 0.3)
    by = {c.value: c for c in cands}
    assert not by[3.0].admissible and by[10.0].admissible  # 5 % failed vs 1 %
    # 10.0 is fastest among admissible (99.2); 0.3 and 1.0 lie within 1 %: nearest to 0.3 wins
    assert chosen == 0.3
    assert np.isclose(by[1.0].mean_travel_time_s, 99.5)
    with pytest.raises(ValueError, match="no 'cg1' rows"):
        select(pd.DataFrame(rows), "cg1", "beta", 2.0)


def test_map_agreement_scales_by_the_maximum():
    from rho_bench.report.maps import map_agreement

    t = np.zeros((4, 4))
    t[1, 1] = 2.0
    c, r = map_agreement(3.0 * t, t)  # the same map in another unit: perfect after scaling
    assert c == pytest.approx(1.0) and r == pytest.approx(0.0)
    c, r = map_agreement(np.rot90(t), t)
    assert c < 0.1 and r > 0.3
    assert all(np.isnan(v) for v in map_agreement(np.zeros((4, 4)), t))
    with pytest.raises(ValueError, match="shapes"):
        map_agreement(np.zeros((3, 3)), t)
