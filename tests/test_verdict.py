"""The verdict tables: paired comparisons on one yardstick, the paper's T_s estimator beside the paired."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from rho_bench.report.verdict import comparison, oracle_seeds, verdict_tables


def _row(planner, memory, crowd, seed, t, status="reached", yardstick="robot-crowd", **kw):
    path = [[1.0, 1.0], [10.0, 10.0 + kw.pop("detour", 0.0)], [19.0, 19.0]]
    return {"planner": planner, "memory": memory, "crowd": crowd, "seed": seed, "travel_time_s": t,
            "status": status, "yardstick": yardstick, "scenario": "case2", "backend": None,
            "path": json.dumps(path), "path_length_m": 26.0, "options": json.dumps({"d_l": 10.0}),
            "subproblem_solves": kw.pop("solves", None), **kw}  # fmt: skip


def _frame():
    rows = []
    for s, (tr, tc) in enumerate([(100.0, 110.0), (90.0, 100.0), (120.0, 100.0), (80.0, 100.0)]):
        rows.append(_row("rho", "truth", 100, s, tr, solves=200, detour=0.5))
        rows.append(_row("cg1", "truth", 100, s, tc, detour=4.0))
        rows.append(_row("rho", "truth", 100, s, 999.0, yardstick="weidmann"))  # another yardstick: ignored
    rows.append(_row("rho", "truth", 100, 4, 50.0, status="stalled"))
    rows.append(_row("cg1", "truth", 100, 4, 100.0))
    return pd.DataFrame(rows)


def test_comparison_pairs_reached_seeds_and_gives_both_estimators():
    c = comparison(
        _frame()[lambda d: d["yardstick"] == "robot-crowd"], ("rho", "truth"), ("cg1", "truth"), 100
    )
    assert c["pairs"] == 4 and c["rho_not_reached"] == 1 and c["bench_not_reached"] == 0
    assert c["t_rho"][0] == pytest.approx(97.5) and c["t_bench"][0] == pytest.approx(102.5)
    assert c["ts_ratio"] == pytest.approx((102.5 - 97.5) / 102.5)  # the paper's estimator
    per_seed = [(110 - 100) / 110, (100 - 90) / 100, (100 - 120) / 100, (100 - 80) / 100]
    assert c["ts_paired"][0] == pytest.approx(sum(per_seed) / 4)
    assert c["wins"] == pytest.approx(0.75) and c["solves"] == pytest.approx(200)


def test_tables_use_one_yardstick_and_show_the_detours():
    tables = verdict_tables(_frame())
    assert "truth" in tables[0].title and (tables[0].frame["pairs"] == 4).all()
    seeds = oracle_seeds(_frame())
    assert list(seeds.frame["cg1 detour (m)"])[:4] == ["2.8"] * 4  # 4 m off the diagonal, measured across it
    assert list(seeds.frame["rho d_l (m)"])[0] == "10"


def test_rows_without_paths_give_no_detours():
    seeds = oracle_seeds(_frame().drop(columns=["path"]))
    assert set(seeds.frame["cg1 detour (m)"]) == {"–"} and list(seeds.frame["rho T (s)"])[0] == "100.0"


def test_the_sentence_says_slower_and_whether_the_ci_excludes_zero():
    from rho_bench.report.verdict import verdict_sentences

    rows = _frame()[lambda d: d["yardstick"] == "robot-crowd"]
    text = verdict_sentences(rows, [(("rho", "truth"), ("cg1", "truth"))], [100])
    assert text.startswith("rho+truth against cg1+truth: at crowd 100 4.9 % faster (paired +4.8 ±")
    assert "4 seeds; the uncorrected 95 % CI includes 0" in text
