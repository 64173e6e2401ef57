"""A report a reader can trust at a glance: Holm, both T_s estimators, closed-loop endings as rates
(never an arrival), identical plans merged, per-table provenance, and the findings list first."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

from rho_bench.report import write_report
from rho_bench.report.findings import findings
from rho_bench.report.identical_plans import identical_groups, merge_identical
from rho_bench.report.outcomes import (
    ARRIVED,
    COLLISION,
    NO_PLAN,
    NOT_RUN,
    TIMEOUT,
    UNKNOWN_CONTACT,
    closed_loop_arrival_s,
    closed_loop_outcome,
    outcome_cells,
)
from rho_bench.report.provenance import caption, commit_column, seed_ranges, source_of
from rho_bench.report.stats import holm, one_sample_p, paired_ts, ratio_of_means_ts


def test_holm_on_a_hand_example():
    # sorted 0.01, 0.03, 0.04 of m = 3: 3 × 0.01 = 0.03; 2 × 0.03 = 0.06; max(0.06, 1 × 0.04) = 0.06
    out = holm([0.01, 0.04, 0.03, math.nan])
    assert out[:3] == pytest.approx([0.03, 0.06, 0.06]) and math.isnan(out[3])
    assert holm([0.5, 0.9]) == pytest.approx([1.0, 1.0])  # capped at 1


def test_ratio_of_means_is_not_the_mean_of_ratios():
    ben, rho = [100.0, 200.0], [90.0, 100.0]
    assert ratio_of_means_ts(ben, rho) == pytest.approx((150.0 - 95.0) / 150.0)  # 36.7 %
    assert paired_ts(ben, rho)[0] == pytest.approx((0.10 + 0.50) / 2)  # 30 %
    assert math.isnan(ratio_of_means_ts([math.nan], [1.0]))
    assert one_sample_p([0.0, 0.0]) == 1.0 and math.isnan(one_sample_p([0.2]))


def _plan(seed, status="reached", cl="reached", t=30.0, label="rho", **kw):
    return {
        "experiment": "e", "task": "plan", "scenario": "case3-corridor", "crowd": None, "n_a": None,
        "t_plan_s": kw.pop("t_plan_s", 60.0), "seed": seed, "planner": label.split("+")[0], "label": label,
        "memory": "ppum", "status": status, "success": status == "reached", "travel_time_s": 100.0,
        "closed_loop_status": cl, "closed_loop_time_s": t, "path": kw.pop("path", "[[0, 0], [1, 1]]"),
        "options": json.dumps(kw.pop("options", {})), **kw,
    }  # fmt: skip


def test_every_ending_has_its_name_and_only_clean_arrivals_have_a_time():
    rows = pd.DataFrame(
        [
            _plan(0),
            _plan(0, cl="collision", t=25.0),  # arrived after a contact: its 25 s is no arrival
            _plan(0, cl="timeout", t=None),
            _plan(0, status="stalled", cl=None, t=None),
            _plan(0, cl=None, t=28.0),  # a row from before closed_loop_status
            _plan(0, cl=None, t=None, options={"closed_loop": False}),
        ]
    )
    assert list(closed_loop_outcome(rows)) == [ARRIVED, COLLISION, TIMEOUT, NO_PLAN, UNKNOWN_CONTACT, NOT_RUN]
    t = closed_loop_arrival_s(rows)
    assert t.iloc[0] == 30.0 and t.iloc[1:].isna().all()


def test_rates_are_averaged_within_a_seed_first():
    # seed 0: 4 runs, one collision (25 %); seed 1: 2 runs, none (0 %): 12.5 % over seeds, not 1/6 pooled
    rows = pd.DataFrame(
        [_plan(0, t_plan_s=60.0 * k, cl="collision" if k == 0 else "reached") for k in range(4)]
        + [_plan(1, t_plan_s=60.0 * k) for k in range(2)]
    )
    cells = outcome_cells(rows)
    assert cells["collision %"].startswith("12.5 ± ")
    assert cells["closed loop: arrived %"].startswith("87.5 ± ")
    assert cells["seeds"] == "2" and cells["runs"] == "6"


def test_identical_plans_need_every_shared_instance_identical():
    a = [_plan(s, label="astar") for s in range(3)]
    b = [_plan(s, label="astar+ppum") for s in range(3)]
    c = [
        _plan(s, label="cg1+ppum", path="[[0, 0], [2, 2]]" if s == 2 else "[[0, 0], [1, 1]]")
        for s in range(3)
    ]
    rows = pd.DataFrame(a + b + c)
    assert identical_groups(rows) == [["astar", "astar+ppum"]]  # cg1 differs on seed 2
    merged, groups = merge_identical(rows)
    assert set(merged["label"]) == {"astar = astar+ppum", "cg1+ppum"} and len(merged) == 6
    # a failure matches only a failure
    d = [_plan(s, label="cg2+ppum", status="stalled" if s == 0 else "reached") for s in range(3)]
    assert identical_groups(pd.DataFrame(a + d)) == []
    # two back-ends on one optimum stay two rows of a solver comparison
    e = [_plan(s, label=lab) for s in range(3) for lab in ("rho/qp-daqp", "rho/qp-quadprog")]
    assert identical_groups(pd.DataFrame(e)) == []


def test_provenance_names_seeds_commits_and_commands():
    assert seed_ranges([5, 0, 1, 2, 9, 8]) == "0–2, 5, 8–9"
    rows = pd.DataFrame(
        {
            "experiment": ["case2"] * 3,
            "seed": [0, 1, 2],
            "git_commit": ["abcdef0123456789", "abcdef0123456789", None],
            "git_dirty": [False, True, None],
        }
    )
    assert list(commit_column(rows)) == ["abcdef0123", "abcdef0123 (dirty)", "unknown"]
    assert list(commit_column(rows.drop(columns=["git_commit"]))) == ["unknown"] * 3
    text = caption(source_of(rows), {"case2": "rho-bench run case2 --out r"})
    assert "seeds 0–2 (3)" in text and "`rho-bench run case2 --out r`" in text
    assert "abcdef0123 (1 rows)" in text and "unknown (1 rows)" in text


def _case2(seed, planner, memory, t, crowd=100, **kw):
    return {
        "experiment": "case2", "task": "plan", "scenario": "case2", "crowd": crowd, "n_a": None,
        "t_plan_s": None, "seed": seed, "planner": planner, "memory": memory, "backend": None,
        "label": planner, "status": "reached", "success": True, "travel_time_s": t,
        "yardstick": "robot-crowd", "path": kw.pop("path", json.dumps([[0, 0], [t, 1]])),
        "path_length_m": 26.0, "eq31_cost": 30.0, "options": "{}", "plan_time_s": 0.1, "time_limit_s": 60.0,
        "git_commit": kw.pop("git_commit", None), "git_dirty": False, **kw,
    }  # fmt: skip


def _case2_rows(twins: bool = True) -> pd.DataFrame:
    rows = []
    rng = np.random.default_rng(3)
    for s in range(8):
        rho, astar, cg1 = 80.0 + rng.normal(0, 2), 100.0 + rng.normal(0, 2), 110.0 + s
        rows.append(_case2(s, "rho", "ppum", rho, git_commit="0123456789abcdef"))
        rows.append(_case2(s, "astar", "truth", astar))
        rows.append(_case2(s, "cg1", "olm", cg1))
        # CG2 + PUM planned CG1's very paths on every seed (twins) or its own
        cg2_path = json.dumps([[0, 0], [cg1, 1]]) if twins else json.dumps([[0, 0], [cg1, 2]])
        rows.append(_case2(s, "cg2", "pum", cg1 if twins else cg1 + 1.0, path=cg2_path))
    return pd.DataFrame(rows)


def test_findings_count_identical_benchmarks_once_and_apply_holm():
    found = findings(_case2_rows())
    whats = [f.what for f in found]
    assert whats == [
        "Case 2, crowd 100, robot-crowd: rho+ppum vs astar",
        "Case 2, crowd 100, robot-crowd: rho+ppum vs cg1+olm = cg2+pum",
    ]
    for f in found:
        assert f.p_holm >= f.p and f.n == 8 and f.ts_mean > 0
        assert "agrees with the paper in sign (RHO faster)" in f.sentence()
    lo, hi = sorted(found, key=lambda f: f.p)
    assert lo.p_holm == pytest.approx(min(1.0, 2 * lo.p))  # Holm over the 2 findings
    assert hi.p_holm == pytest.approx(max(lo.p_holm, hi.p))
    assert len(findings(_case2_rows(twins=False))) == 3


def test_the_report_opens_with_its_findings_and_every_table_has_a_caption(tmp_path):
    df = _case2_rows()
    out = tmp_path / "rep"
    md = write_report(df, out=out, command="c", figures=False).read_text()
    body = md.split("\n## ")
    assert body[1].startswith("What this benchmark found\n")
    finding = next(ln for ln in body[1].splitlines() if ln.startswith("1. "))
    f = findings(df)[0]
    ratio = f"{100 * f.ts_ratio:.1f}"
    assert f"T_s {ratio} %" in finding and f"n = {f.n} seeds" in finding
    verdict = next(b for b in body if b.startswith("The verdict"))
    assert f"| {ratio} |" in verdict  # the finding's number stands in the table it names
    # each table title in a section built from rows is followed by its caption line
    lines = md.splitlines()
    for i, ln in enumerate(lines):
        if ln.startswith("**Table II") or ln.startswith("**Solvers on"):
            assert lines[i + 2].startswith("*Rows: ") and "code commit" in lines[i + 2]
    assert "0123456789 (8 rows)" in md and "unknown (24 rows)" in md
    csv = pd.read_csv(out / "results.csv")
    assert set(csv["git_commit"]) == {"0123456789abcdef", "unknown"}


def test_case1_findings_are_the_paired_rmse_differences_of_table_i():
    rows = [
        {"experiment": "case1", "task": "memory-eval", "scenario": "case1-anomaly1", "seed": s,
         "status": "ok", "rmse_olm": 0.0120 + 0.001 * s, "rmse_pum": 0.0100,
         "rmse_ppum": 0.0110 + 0.001 * s - 0.0002 * (s % 2)}
        for s in range(4)
    ]  # fmt: skip
    found = [f for f in findings(pd.DataFrame(rows)) if f.kind == "rmse"]
    assert [f.what for f in found] == [
        "Case 1, case1, protocol robot, Anomaly 1: PPUM − OLM average RMSE",
        "Case 1, case1, protocol robot, Anomaly 1: PPUM − PUM average RMSE",
    ]
    olm, pum = found
    assert olm.ts_mean == pytest.approx(-0.0011) and olm.n == 4  # −1.0e-3 − 0.2e-3 on every other seed
    assert olm.paper_ts == pytest.approx(0.0076 - 0.0118)
    assert "agrees with the paper in sign (PPUM lower)" in olm.sentence()
    assert pum.ts_mean > 0 and "contradicts the paper (PPUM higher" in pum.sentence()
    assert "-1.100 ± " in olm.sentence()


def test_social_metrics_stand_beside_the_rates_and_only_where_stored():
    rows = pd.DataFrame(
        [
            _plan(0, social_min_distance_m=0.4, social_intimate_s=2.0, closed_loop_intimate_s=1.0),
            _plan(0, t_plan_s=120.0, social_min_distance_m=0.8, social_intimate_s=0.0,
                  closed_loop_intimate_s=3.0, cl="collision"),  # a collision's zone time counts
            _plan(1, social_min_distance_m=math.inf, social_intimate_s=0.0, closed_loop_intimate_s=0.0),
        ]
    )  # fmt: skip
    cells = outcome_cells(rows)
    assert cells["open loop: min centre distance to people (m)"] == "0.60"  # seed 1 met nobody: left out
    assert cells["open loop: time < 0.45 m (s)"].startswith("0.50 ± ")  # seeds: 1.0 and 0.0
    assert cells["closed loop: time < 0.45 m (s)"].startswith("1.00 ± ")  # seeds: 2.0 and 0.0
    bare = outcome_cells(rows.drop(columns=["social_min_distance_m", "social_intimate_s"]))
    assert not any(k.startswith("open loop") for k in bare)


def test_the_solver_table_never_averages_two_yardsticks():
    from rho_bench.report.tables import solver_summary

    rc = _case2_rows(twins=False)
    wd = rc.assign(yardstick="weidmann", travel_time_s=rc["travel_time_s"] / 4.0)  # the same plans
    tables = solver_summary(pd.concat([rc, wd], ignore_index=True))
    assert [t.title.split(":")[0].rsplit(", ", 1)[1] for t in tables] == [
        "yardstick robot-crowd",
        "yardstick weidmann",
    ]
    for t, frame in zip(tables, (rc, wd), strict=True):
        by = t.frame.set_index("solver")
        col = next(c for c in by.columns if c.startswith("travel time (s), "))
        assert by.loc["rho", "runs"] == 8  # not 16: one yardstick's rows
        rho = frame[frame["planner"] == "rho"]["travel_time_s"].mean()
        assert by.loc["rho", col] == f"{rho:.2f}"


def test_figures_of_the_comparisons_are_drawn_from_their_rows_only(tmp_path):
    from rho_bench.report import figures_ts as FT

    df = _case2_rows()
    p = FT.ts_figure(df, tmp_path / "ii.png", "II")
    assert p is not None and p.stat().st_size > 1000
    assert FT.ts_figure(df, tmp_path / "iii.png", "III") is None  # no corridor rows
    assert not (tmp_path / "iii.png").exists()
    with pytest.raises(ValueError, match="table"):
        FT.ts_figure(df, tmp_path / "v.png", "V")
    assert FT.paired_scatter(df, tmp_path / "s.png") is not None
    assert FT.paired_scatter(df[df["planner"] != "cg1"], tmp_path / "s2.png") is None  # no CG1 + OLM
    assert FT.plan_time_figure(df, tmp_path / "t.png") is not None
    assert FT.plan_time_figure(df.iloc[0:0], tmp_path / "t2.png") is None
