"""Report tables of Case 3: the paper's Tables III (corridor) and IV (city), and the crowd each path met."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from rho_bench.report import paper
from rho_bench.report.identical_plans import SEP, merge_identical
from rho_bench.report.outcomes import closed_loop_arrival_s, outcome_table, per_seed_mean_ci
from rho_bench.report.provenance import source_of
from rho_bench.report.stats import fmt_ci, mean_ci, ratio_of_means_ts
from rho_bench.report.table_kit import (
    Table,
    fmt_num,
    label_key,
    memory_note,
    plan_runs,
    planner_of,
    row_yardsticks,
    succeeded,
    travel_times,
    yardstick_note,
)
from rho_bench.report.tables_case2 import PAPER_YARDSTICK

__all__ = ["table_iii", "table_iv", "case3_crowd_met", "paired_seed_times", "sweep_time_s"]


def _period_min(t_plan_s: pd.Series) -> pd.Series:
    return (np.ceil(t_plan_s.astype(float) / 300.0) * 5).astype(int)


_planner_of = planner_of


def _with_yardstick(runs: pd.DataFrame) -> pd.DataFrame:
    yard = row_yardsticks(runs)
    return runs.assign(yardstick=yard)


def _rho_refs(runs: pd.DataFrame) -> list[str]:
    """The RHO labels on their own memory (PPUM): ``rho`` (the paper's form) and named variants
    (``rho-guided``), each compared with every benchmark."""
    labels = runs.loc[runs["planner"].astype(str).str.startswith("rho"), "label"].unique()
    return sorted((str(v) for v in labels if "+" not in str(v)), key=label_key)


def _per_seed(h: pd.DataFrame) -> pd.Series:
    """Per seed: the mean travel time (s) of its successful runs (NaN when none succeeded)."""
    t = h["travel_time_s"].astype(float).where(succeeded(h))
    return t.groupby(h["seed"].to_numpy()).mean()


def paired_seed_times(b: pd.DataFrame, r: pd.DataFrame) -> pd.DataFrame:
    """Per seed, over the (seed, planning time) pairs where both succeeded: the benchmark's and RHO's
    mean travel time (s) and the mean per-pair T_s; columns ``t_ben``, ``t_rho``, ``ts``, index seed."""
    tb, tr = travel_times(b, ["seed", "t_plan_s"]).align(travel_times(r, ["seed", "t_plan_s"]), join="inner")
    ok = np.isfinite(tb.to_numpy()) & np.isfinite(tr.to_numpy()) & (tb.to_numpy() > 0)
    if not ok.any():
        return pd.DataFrame(columns=["t_ben", "t_rho", "ts"])
    b_, r_ = tb.to_numpy()[ok], tr.to_numpy()[ok]
    pairs = pd.DataFrame({"t_ben": b_, "t_rho": r_, "ts": (b_ - r_) / b_}, index=tb.index[ok])
    return pairs.groupby(level="seed").mean()


def _paired_seed_ts(b: pd.DataFrame, r: pd.DataFrame) -> tuple[float, float, int, float]:
    """T_s = (T_ben − T_RHO) / T_ben per (seed, planning time) where both succeeded, averaged per seed,
    then mean ± 95 % CI over seeds (fractions) and the number of seeds; and the paper's ratio of
    means, (T̄_ben − T̄_RHO) / T̄_ben of the per-seed mean times of the same pairs."""
    per = paired_seed_times(b, r)
    if not len(per):
        return math.nan, math.nan, 0, math.nan
    m, h, n = mean_ci(per["ts"].to_numpy())
    return m, h, n, ratio_of_means_ts(per["t_ben"].to_numpy(), per["t_rho"].to_numpy())


def sweep_time_s(rows: pd.DataFrame) -> float:
    """Wall time (s) from the first row's start to the last row's end (NaN without the columns)."""
    if not len(rows) or "started_at" not in rows or "finished_at" not in rows:
        return math.nan
    a, b = (
        pd.to_numeric(rows["started_at"], errors="coerce"),
        pd.to_numeric(rows["finished_at"], errors="coerce"),
    )
    return float(b.max() - a.min()) if a.notna().any() and b.notna().any() else math.nan


def _notes(g: pd.DataFrame, ystick: str, groups: list[list[str]]) -> str:
    notes = [yardstick_note(ystick)]
    if groups:
        notes.append(
            "Identical plans on every seed, shown once: " + "; ".join(SEP.join(x) for x in groups) + "."
        )
    notes.append(memory_note(g))
    return " ".join(n for n in notes if n)


def _case3_runs(df: pd.DataFrame, scenario: str) -> pd.DataFrame:
    runs = plan_runs(df)
    runs = runs[runs["scenario"] == scenario] if len(runs) else runs
    if not len(runs) or runs["travel_time_s"].notna().sum() == 0:
        return runs.iloc[0:0]
    runs = _with_yardstick(runs)
    return runs.assign(t_plan_s=runs["t_plan_s"].astype(float).fillna(-1.0))


def table_iii(df: pd.DataFrame) -> list[Table]:
    """Paper Table III (Case 3.1): travel time per 5-min period and framework, paired T_s.

    One table per yardstick. A row is a 5-min period of planning times (a path every minute; ``all``
    is the 20 min). Travel time: per seed the mean over the period's successful paths, then mean ±
    95 % CI over seeds. T_s of each RHO label (``rho``, ``rho-guided``) vs each benchmark: per (seed,
    minute) where both succeeded, averaged per seed, mean ± 95 % CI over seeds. Paper numbers beside.
    """
    runs = _case3_runs(df, paper.CASE3_CORRIDOR)
    if not len(runs):
        return []
    runs = runs.assign(period=_period_min(runs["t_plan_s"].clip(lower=0)))
    tables = []
    for ystick, g0 in runs.groupby("yardstick", sort=True):
        g, groups = merge_identical(g0)
        refs = _rho_refs(g)
        labels = sorted(g["label"].unique(), key=label_key)
        rows = []
        for period in [*sorted(g["period"].unique()), 0]:
            row = {"time (min)": "all" if period == 0 else str(int(period))}
            sel = g if period == 0 else g[g["period"] == period]
            for label in labels:
                planner = _planner_of(label)
                m, half, n = mean_ci(_per_seed(sel[sel["label"] == label]))
                row[f"{label} (s)"] = fmt_ci(m, half) + f" (n={n})"
                pv = paper.TABLE_III.get(planner, {}).get(int(period))
                if planner in paper.TABLE_III and ystick == PAPER_YARDSTICK:  # times: calibrated one only
                    row[f"{planner} paper (s)"] = fmt_num(pv, 2) if pv is not None else "–"
            for ref in refs:
                for label in labels:
                    planner = _planner_of(label)
                    if planner.startswith("rho"):
                        continue
                    tm, th, _, tr = _paired_seed_ts(sel[sel["label"] == label], sel[sel["label"] == ref])
                    row[f"T_s {_planner_of(ref)} vs {label}: ratio of means"] = fmt_ci(
                        tr, math.nan, 1, 100.0, " %"
                    )
                    row[f"T_s {_planner_of(ref)} vs {label}: paired"] = fmt_ci(tm, th, 1, 100.0, " %")
                    if _planner_of(ref) == "rho":
                        ps = paper.TABLE_III_TS.get(planner, {}).get(int(period))
                        row[f"T_s vs {planner} paper"] = f"{100 * ps:.2f} %" if ps is not None else "–"
            rows.append(row)
        title = (
            f"Table III, Case 3.1 corridor, yardstick {ystick}: travel time (s) per 5-min period of "
            f"planning times, mean ± 95 % CI over seeds (n = seeds); T_s of {', '.join(refs) or '–'} vs "
            "each: the paper's ratio of means (of per-seed mean times over the pairs), and the paired "
            "per-seed mean ± 95 % CI over seeds; each framework on its own memory"
        )
        tables.append(Table(title, pd.DataFrame(rows), _notes(g, str(ystick), groups), source_of(g0)))
        t = outcome_table(g, [], f"Outcomes, Case 3.1 corridor, the 20 min, yardstick {ystick}")
        tables += [t] if t is not None else []
    return tables


def table_iv(df: pd.DataFrame) -> list[Table]:
    """Paper Table IV (Case 3.2): average T_s of each RHO label vs each benchmark per N_a.

    One table per city scenario (``case3-city`` and its variants, e.g. ``case3-city-sparse``) and
    yardstick; T_s per (seed, path sample) where both succeeded, averaged per seed (the paper's "mean
    value calculated from three path samples"), mean ± 95 % CI over seeds. Each table's note states
    its seeds, the crowd on the straight start–goal line and the sweep time of its rows.
    """
    tables: list[Table] = []
    for scenario in _city_scenarios(df):
        tables += _table_iv_one(_case3_runs(df, scenario), scenario)
    return tables


def _city_scenarios(df: pd.DataFrame) -> list[str]:
    """The Case 3.2 scenarios of the rows: ``case3-city`` first, then its variants."""
    if "scenario" not in df or not len(df):
        return []
    names = {str(s) for s in df["scenario"].dropna().unique() if str(s).startswith(paper.CASE3_CITY)}
    return sorted(names, key=lambda s: (s != paper.CASE3_CITY, s))


def _table_iv_one(runs: pd.DataFrame, scenario: str) -> list[Table]:
    if not len(runs):
        return []
    where = "Case 3.2 city" if scenario == paper.CASE3_CITY else f"Case 3.2 city variant {scenario}"
    tables = []
    for ystick, g0 in runs.groupby("yardstick", sort=True):
        g, groups = merge_identical(g0)
        refs = _rho_refs(g)
        levels = sorted(int(v) for v in g["n_a"].dropna().unique())
        rows = []
        for ref in refs:
            for label in sorted(g["label"].unique(), key=label_key):
                planner = _planner_of(label)
                if planner.startswith("rho"):
                    continue
                row = {"RHO": ref, "benchmark": label}
                for na in levels:
                    at = g[g["n_a"] == na]
                    tm, th, tn, tr = _paired_seed_ts(at[at["label"] == label], at[at["label"] == ref])
                    row[f"N_a={na}: ratio of means"] = fmt_ci(tr, math.nan, 1, 100.0, " %")
                    row[f"N_a={na}: paired"] = fmt_ci(tm, th, 1, 100.0, " %") + f" (n={tn})"
                    ps = paper.TABLE_IV_TS.get(planner, {}).get(na) if _planner_of(ref) == "rho" else None
                    row[f"N_a={na}: paper"] = f"{100 * ps:.2f} %" if ps is not None else "–"
                rows.append(row)
        if not rows:
            continue
        title = (
            f"Table IV, {where}, yardstick {ystick}: average T_s of each RHO label vs each benchmark "
            "per N_a: the paper's ratio of means (of per-seed mean times over the path samples both "
            "planned), and the paired T_s (per path sample, averaged per seed) mean ± 95 % CI over seeds "
            "(n = seeds)"
        )
        tables.append(
            Table(
                title,
                pd.DataFrame(rows),
                _city_note(g0) + " " + _notes(g, str(ystick), groups),
                source_of(g0),
            )
        )
        t = outcome_table(g, [], f"Outcomes, {where}, every N_a and path sample, yardstick {ystick}")
        tables += [t] if t is not None else []
    return tables


def _city_note(g: pd.DataFrame) -> str:
    """Seeds, the crowd along the straight start–goal line and the sweep time of the city's rows."""
    seeds = int(g["seed"].nunique())
    parts = [f"{seeds} seeds."]
    if set(g["scenario"].dropna()) == {paper.CASE3_CITY}:
        parts.append(
            f"The city `{paper.CASE3_CITY}` is ours, not as printed: its anomaly attractors stand on the "
            "start–goal line; the paper's four at the cross points are `case3-city-sparse`."
        )
    if "room_line_mean" in g and g["room_line_mean"].notna().any():
        inst = g.drop_duplicates(["seed", "n_a", "t_plan_s"])
        m, h, n = per_seed_mean_ci(inst["room_line_mean"].astype(float), inst["seed"])
        parts.append(
            f"The crowd on the straight start–goal line at planning time: {fmt_ci(m, h, 3)} people/m² "
            f"(per seed, then mean ± 95 % CI over {n} seeds)."
        )
    t = sweep_time_s(g)
    if math.isfinite(t):
        parts.append(f"Sweep time of these rows (first start to last end): {t / 60.0:.1f} min.")
    return " ".join(parts)


def case3_crowd_met(df: pd.DataFrame) -> list[Table]:
    """The crowd each framework's paths met in Case 3 (per scenario, yardstick, N_a).

    Per label: runs, success %, and over successful paths (per seed means, then mean ± 95 % CI over
    seeds): the density integral ∫ρ ds of the ground truth at the planning time along the path
    (people/m), the travel time above the free time (s, the crowd's delay under the yardstick), and the
    ORCA closed loop's arrival time (s) where it ran.
    """
    tables = []
    for scenario in (paper.CASE3_CORRIDOR, *_city_scenarios(df)):
        runs = _case3_runs(df, scenario)
        if not len(runs):
            continue
        na = runs["n_a"] if "n_a" in runs else pd.Series(np.nan, runs.index)
        runs = runs.assign(n_a=na.fillna(-1).astype(int))
        for (ystick, level), g in runs.groupby(["yardstick", "n_a"], sort=True):
            rows = []
            for label in sorted(g["label"].unique(), key=label_key):
                h = g[g["label"] == label]
                ok = succeeded(h)
                good = h[ok]
                row = {"framework": label, "runs": len(h), "success %": fmt_num(100.0 * ok.mean(), 1)}
                for col, name in (
                    ("density_integral", "density met ∫ρ ds (people/m)"),
                    ("_delay", "crowd delay (s)"),
                    ("_arrival", "closed loop (s), arrived only"),
                ):
                    if col == "_delay" and "free_time_s" in good:
                        v = good["travel_time_s"].astype(float) - good["free_time_s"].astype(float)
                    elif col == "_arrival":
                        v = closed_loop_arrival_s(good)
                    elif col in good:
                        v = good[col].astype(float)
                    else:
                        v = pd.Series(np.nan, good.index)
                    m, half, _ = mean_ci(v.groupby(good["seed"].to_numpy()).mean())
                    row[name] = fmt_ci(m, half, 3 if col == "density_integral" else 2)
                rows.append(row)
            where = f"{scenario}" + (f", N_a = {level}" if level >= 0 else "")
            title = (
                f"Crowd met on {where}, yardstick {ystick}: per framework, means over successful paths "
                "(per seed, then mean ± 95 % CI over seeds)"
            )
            tables.append(Table(title, pd.DataFrame(rows), yardstick_note(str(ystick)), source_of(g)))
    return tables
