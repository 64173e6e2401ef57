"""The report's "Real crowds" section (:mod:`rho_bench.report.tables_real`, ``section_real``).

A hand-made result table: on ATC, RHO meets 2 fewer people than A* on every seed (its interval is
below zero: "fewer"), CG1 on the mean OLM meets 1 more than on FreMEn (FreMEn "beat" the mean), WHyTe
ties the mean ("did not beat"); on Edinburgh one pair only (too few to tell). The table holds one row
per dataset × planner with the CIs of the values put in, and the report carries the section.
"""

from __future__ import annotations

import json

import pandas as pd

from rho_bench.report.build import SECTIONS
from rho_bench.report.section_real import real_crowds_section
from rho_bench.report.stats import mean_ci
from rho_bench.report.tables_real import real_crowd_sentences, real_crowd_tables, real_runs

SCENE = "recorded:atc_20121024/atc-1024-14_test"


def _row(scene, seed, planner, label, memory, personal, olm=None, tt=50.0, success=True):
    return {
        "task": "plan",
        "scenario": scene,
        "seed": seed,
        "planner": planner,
        "label": label,
        "memory": memory,
        "options": json.dumps({"yardstick": "robot-crowd", **({"olm": olm} if olm else {})}),
        "success": success,
        "status": "reached" if success else "infeasible",
        "travel_time_s": tt,
        "social_personal_people": personal,
        "social_intimate_people": 0,
        "social_personal_s": 0.5 * personal,
        "social_min_distance_m": 1.0,
        "closed_loop_status": "reached",
        "replay_success": seed % 2 == 0,
    }


def _frame() -> pd.DataFrame:
    rows = []
    for seed in range(6):
        a = 3 + seed % 3
        rows.append(_row(SCENE, seed, "astar", "astar", "truth", a, tt=60.0))
        rows.append(_row(SCENE, seed, "rho", "rho/qp-daqp", "ppum", a - 2, tt=54.0))
        rows.append(_row(SCENE, seed, "cg1", "cg1", "olm", a))
        rows.append(_row(SCENE, seed, "cg1", "cg1", "olm", a + 1, olm="mean"))
        rows.append(_row(SCENE, seed, "cg1", "cg1", "olm", a + 1, olm="whyte"))
    edi = "recorded:edinburgh_forum/tracks.24Aug"
    rows.append(_row(edi, 0, "astar", "astar", "truth", 1))
    rows.append(_row(edi, 0, "rho", "rho/qp-daqp", "ppum", 0))
    rows.append(_row(edi, 1, "rho", "rho/qp-daqp", "ppum", 0, success=False))
    rows.append(_row("case2", 0, "astar", "astar", "truth", 9))  # not recorded: left out
    return pd.DataFrame(rows)


def test_runs_and_labels():
    runs = real_runs(_frame())
    assert set(runs["dataset"]) == {"ATC", "Edinburgh"}
    assert {"cg1+olm", "cg1+olm[mean]", "cg1+olm[whyte]", "rho/qp-daqp", "astar"} <= set(runs["label"])


def test_table_values_and_cis():
    (t,) = real_crowd_tables(_frame())
    f = t.frame.set_index(["dataset", "planner"])
    assert len(f) == 5 + 2
    a = [3 + s % 3 for s in range(6)]
    m, h, _ = mean_ci(a)
    assert f.loc[("ATC", "astar"), "personal people"] == f"{m:.2f} ± {h:.2f}"
    assert f.loc[("ATC", "rho/qp-daqp"), "personal people"] == f"{m - 2:.2f} ± {h:.2f}"
    assert f.loc[("Edinburgh", "rho/qp-daqp"), "reached"] == "50 %"
    assert f.loc[("ATC", "astar"), "closed loop ok (replay)"] == "50 % (6)"
    assert f.loc[("ATC", "astar"), "closed loop ok (tethered)"] == "100 % (6)"


def test_sentences():
    s = real_crowd_sentences(real_runs(_frame()))
    rho = [x for x in s if x.startswith("ATC: rho/qp-daqp")]
    assert len(rho) == 1 and "met fewer real people than A*" in rho[0] and "6 paired plans" in rho[0]
    assert "T_s against A* 10.0 ± 0.0 %" in rho[0]  # (60 - 54) / 60 on every pair
    cg1 = [x for x in s if x.startswith("ATC: cg1+olm ")]
    assert "met as many real people as A* (no difference at 95 %)" in cg1[0]
    fremen = [x for x in s if "fremen OLM" in x]
    whyte = [x for x in s if "whyte OLM" in x]
    assert "beat the time-averaged mean" in fremen[0] and "-1.00 ± 0.00" in fremen[0]
    assert "did not beat" in whyte[0]
    edi = [x for x in s if x.startswith("Edinburgh: rho")]
    assert "too few paired plans to tell" in edi[0]


def test_section_lines_and_figures(tmp_path):
    assert "Real crowds" in SECTIONS
    lines = real_crowds_section(_frame(), tmp_path, figures=True)
    text = "\n".join(lines)
    assert lines[0] == "## Real crowds"
    assert "| ATC | rho/qp-daqp |" in text and "met fewer real people than A*" in text
    assert (tmp_path / "fig_real_encounters.png").is_file()
    assert "![Real crowds: encounters per planner](fig_real_encounters.png)" in text
    assert real_crowds_section(_frame().iloc[-1:], tmp_path) == [
        "## Real crowds",
        "",
        "No plans on recorded scenes.",
        "",
    ]
