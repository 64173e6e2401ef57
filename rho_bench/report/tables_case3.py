"""Report tables of Case 3: the paper's Tables III (corridor) and IV (city), and the crowd each path met."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from rho_bench.report import paper
from rho_bench.report.stats import fmt_ci, mean_ci
from rho_bench.report.table_kit import (
    Table,
    fmt_num,
    label_key,
    plan_runs,
    row_yardsticks,
    succeeded,
    travel_times,
)

__all__ = ["table_iii", "table_iv", "case3_crowd_met"]


def _period_min(t_plan_s: pd.Series) -> pd.Series:
    return (np.ceil(t_plan_s.astype(float) / 300.0) * 5).astype(int)


def _planner_of(label: str) -> str:
    return label.split("/")[0].split("+")[0]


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


def _paired_seed_ts(b: pd.DataFrame, r: pd.DataFrame) -> tuple[float, float, int]:
    """T_s = (T_ben − T_RHO) / T_ben per (seed, planning time) where both succeeded, averaged per seed,
    then mean ± 95 % CI over seeds (fractions) and the number of seeds."""
    tb, tr = travel_times(b, ["seed", "t_plan_s"]).align(travel_times(r, ["seed", "t_plan_s"]), join="inner")
    ok = np.isfinite(tb.to_numpy()) & np.isfinite(tr.to_numpy()) & (tb.to_numpy() > 0)
    if not ok.any():
        return math.nan, math.nan, 0
    ts = pd.Series((tb.to_numpy() - tr.to_numpy())[ok] / tb.to_numpy()[ok], index=tb.index[ok])
    return mean_ci(ts.groupby(level="seed").mean())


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
    for ystick, g in runs.groupby("yardstick", sort=True):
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
                if planner in paper.TABLE_III:
                    row[f"{planner} paper (s)"] = fmt_num(pv, 2) if pv is not None else "–"
            for ref in refs:
                for label in labels:
                    planner = _planner_of(label)
                    if planner.startswith("rho"):
                        continue
                    tm, th, _ = _paired_seed_ts(sel[sel["label"] == label], sel[sel["label"] == ref])
                    row[f"T_s {_planner_of(ref)} vs {label}"] = fmt_ci(tm, th, 1, 100.0, " %")
                    if _planner_of(ref) == "rho":
                        ps = paper.TABLE_III_TS.get(planner, {}).get(int(period))
                        row[f"T_s vs {planner} paper"] = f"{100 * ps:.2f} %" if ps is not None else "–"
            rows.append(row)
        title = (
            f"Table III, Case 3.1 corridor, yardstick {ystick}: travel time (s) per 5-min period of "
            f"planning times, mean ± 95 % CI over seeds (n = seeds); paired T_s of {', '.join(refs) or '–'} "
            "vs each, mean ± 95 % CI over seeds; each framework on its own memory"
        )
        tables.append(Table(title, pd.DataFrame(rows)))
    return tables


def table_iv(df: pd.DataFrame) -> list[Table]:
    """Paper Table IV (Case 3.2): average T_s of each RHO label vs each benchmark per N_a.

    One table per yardstick; T_s per (seed, path sample) where both succeeded, averaged per seed
    (the paper's "mean value calculated from three path samples"), mean ± 95 % CI over seeds.
    """
    runs = _case3_runs(df, paper.CASE3_CITY)
    if not len(runs):
        return []
    tables = []
    for ystick, g in runs.groupby("yardstick", sort=True):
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
                    tm, th, tn = _paired_seed_ts(at[at["label"] == label], at[at["label"] == ref])
                    row[f"N_a={na}: ours"] = fmt_ci(tm, th, 1, 100.0, " %") + f" (n={tn})"
                    ps = paper.TABLE_IV_TS.get(planner, {}).get(na) if _planner_of(ref) == "rho" else None
                    row[f"N_a={na}: paper"] = f"{100 * ps:.2f} %" if ps is not None else "–"
                rows.append(row)
        if not rows:
            continue
        title = (
            f"Table IV, Case 3.2 city, yardstick {ystick}: average T_s of each RHO label vs each benchmark "
            "per N_a (T_s per path sample, averaged per seed), mean ± 95 % CI over seeds (n = seeds)"
        )
        tables.append(Table(title, pd.DataFrame(rows)))
    return tables


def case3_crowd_met(df: pd.DataFrame) -> list[Table]:
    """The crowd each framework's paths met in Case 3 (per scenario, yardstick, N_a).

    Per label: runs, success %, and over successful paths (per seed means, then mean ± 95 % CI over
    seeds): the density integral ∫ρ ds of the ground truth at the planning time along the path
    (people/m), the travel time above the free time (s, the crowd's delay under the yardstick), and the
    ORCA closed loop's arrival time (s) where it ran.
    """
    tables = []
    for scenario in (paper.CASE3_CORRIDOR, paper.CASE3_CITY):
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
                    ("closed_loop_time_s", "closed loop (s)"),
                ):
                    if col == "_delay" and "free_time_s" in good:
                        v = good["travel_time_s"].astype(float) - good["free_time_s"].astype(float)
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
            tables.append(Table(title, pd.DataFrame(rows)))
    return tables
