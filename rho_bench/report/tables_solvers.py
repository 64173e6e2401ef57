"""Report tables of runs and solvers: runs per status, the solver comparison, pytest-benchmark rows."""

from __future__ import annotations

import math

import pandas as pd

from rho_bench.report.identical_plans import SEP, merge_identical
from rho_bench.report.outcomes import ARRIVED, COLLISION, TIMEOUT, closed_loop_arrival_s, closed_loop_outcome
from rho_bench.report.provenance import source_of
from rho_bench.report.table_kit import (
    Table,
    fmt_num,
    label_key,
    plan_runs,
    row_yardsticks,
    sgm_plan_time,
    succeeded,
    yardstick_note,
)

__all__ = ["run_overview", "solver_summary", "benchmark_tables"]


def run_overview(df: pd.DataFrame) -> list[Table]:
    """Runs per experiment and status."""
    if not len(df):
        return []
    counts = df.groupby(["experiment", "status"]).size().unstack(fill_value=0)
    counts = counts.reindex(sorted(counts.columns), axis=1)
    out = counts.reset_index()
    out.insert(1, "runs", counts.sum(axis=1).to_numpy())
    return [Table("Runs per experiment and status", out.astype(str), source=source_of(df))]


def _group_name(experiment: str, scenario: object, crowd: object) -> str:
    s = f"{experiment} / {scenario}"
    if crowd is not None and not (isinstance(crowd, float) and math.isnan(crowd)):
        s += f" / crowd {int(crowd)}"
    return s


def solver_summary(df: pd.DataFrame) -> list[Table]:
    """Per planner/back-end: success rate, SGM plan time (normalised, failures charged the limit),
    mean eq. 31 cost, length and travel time over successful runs, and the closed loop's arrived /
    collision / timeout shares with the clean arrivals' mean time; one table per experiment,
    scenario, crowd size and yardstick (a travel time is never averaged over two yardsticks).
    Labels whose plans are identical on every seed are shown once (the first label's plan times)."""
    runs = plan_runs(df)
    tables: list[Table] = []
    if not len(runs):
        return tables
    runs = runs.assign(yardstick=row_yardsticks(runs))
    keys = ["experiment", "scenario", "crowd", "yardstick"]
    for (exp, scen, crowd, ystick), g0 in runs.groupby(keys, dropna=False, sort=True):
        g, groups = merge_identical(g0)
        outcome = closed_loop_outcome(g)
        arrival = closed_loop_arrival_s(g)
        ran_any = outcome.isin([ARRIVED, COLLISION, TIMEOUT]).any()
        rows = []
        sgms = {label: sgm_plan_time(h) for label, h in g.groupby("label")}
        best = min((v for v in sgms.values() if math.isfinite(v)), default=math.nan)
        for label in sorted(sgms, key=label_key):
            sel = (g["label"] == label).to_numpy()
            h = g[sel]
            ok = succeeded(h)
            good = h[ok]
            row = {
                "solver": label,
                "runs": len(h),
                "success %": fmt_num(100.0 * ok.mean(), 1),
                "SGM plan time (s)": fmt_num(sgms[label], 4),
                "SGM normalised": fmt_num(sgms[label] / best if best > 0 else math.nan, 2),
                "eq. 31 cost": fmt_num(good["eq31_cost"].mean(), 2),
                "length (m)": fmt_num(good["path_length_m"].mean(), 2),
                f"travel time (s), {ystick}": fmt_num(good["travel_time_s"].mean(), 2),
            }
            if ran_any:
                o = outcome[sel]
                ran = o.isin([ARRIVED, COLLISION, TIMEOUT]).any()
                for name, what in (
                    ("arrived %", ARRIVED),
                    ("collision %", COLLISION),
                    ("timeout %", TIMEOUT),
                ):
                    share = 100.0 * float((o == what).mean()) if ran else math.nan
                    row[f"closed loop {name}"] = fmt_num(share, 1)
                row["closed loop (s), arrived only"] = fmt_num(arrival[sel].mean(), 2)
            rows.append(row)
        title = (
            f"Solvers on {_group_name(exp, scen, crowd)}, yardstick {ystick}: success, shifted geometric "
            f"mean of plan time (shift 10 ms, failures charged the time limit, best = 1.00), means over "
            f"successful runs; closed-loop shares of all runs"
        )
        note = yardstick_note(str(ystick))
        if groups:
            note += (
                " Identical plans on every seed, shown once: " + "; ".join(SEP.join(x) for x in groups) + "."
            )
        tables.append(Table(title, pd.DataFrame(rows), note, source_of(g0)))
    return tables


def benchmark_tables(df: pd.DataFrame) -> list[Table]:
    """pytest-benchmark rows (see :mod:`rho_bench.report.benchmark_json`): one table per group."""
    if not len(df) or "bench_rounds" not in df:
        return []
    runs = df[df["task"] == "benchmark"]
    tables = []
    for group, g in runs.groupby("scenario", sort=True):
        rows = []
        for _, r in g.sort_values(["label", "run_key"]).iterrows():
            rows.append(
                {
                    "benchmark": r["run_key"].rsplit("::", 1)[-1],
                    "label": r["label"],
                    "form": _form(r.get("backend_form")),
                    "median (ms)": fmt_num(1e3 * r["plan_time_s"], 3),
                    "mean (ms)": fmt_num(1e3 * r["bench_mean_s"], 3),
                    "stddev (ms)": fmt_num(1e3 * r["bench_stddev_s"], 3),
                    "rounds": int(r["bench_rounds"]),
                    "status": r["status"],
                    "cost": fmt_num(r["eq31_cost"], 3) if r["eq31_cost"] is not None else "–",
                    "length (m)": fmt_num(r["path_length_m"], 3) if r["path_length_m"] is not None else "–",
                }
            )
        tables.append(
            Table(f"pytest-benchmark group {group}: round times and extra_info", pd.DataFrame(rows))
        )
    return tables


def _form(value: object) -> str:
    """The form that ran (``backend_form``), or "–" when none was recorded."""
    return value if isinstance(value, str) and value else "–"
