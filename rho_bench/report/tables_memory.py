"""Report tables of memories: the paper's Table I (Case 1), RMSE elsewhere, and the real-crowd OLMs."""

from __future__ import annotations

import json

import pandas as pd

from rho_bench.report import paper
from rho_bench.report.fusion import table_i_fusion
from rho_bench.report.paper import CASE1_SCENARIOS
from rho_bench.report.provenance import source_of
from rho_bench.report.stats import fmt_ci, mean_ci
from rho_bench.report.table_kit import Table, fmt_num

__all__ = ["rmse_columns", "table_i", "memory_tables", "real_olm_tables"]

_MEMORY_ORDER = {"olm": 0, "pum": 1, "ppum": 2}


def rmse_columns(df: pd.DataFrame) -> list[str]:
    """The ``rmse_<memory>`` columns holding at least one value, in paper order then by name."""
    cols = [c for c in df.columns if c.startswith("rmse_") and df[c].notna().any()]
    return sorted(cols, key=lambda c: (_MEMORY_ORDER.get(c[5:], 9), c))


def _memory_eval_runs(df: pd.DataFrame) -> pd.DataFrame:
    if not len(df):
        return df
    return df[df["task"] == "memory-eval"]


def table_i(df: pd.DataFrame) -> list[Table]:
    """Paper Table I (Case 1) per experiment and protocol (robot, paper): every memory's average RMSE
    ± 95 % CI over seeds, paired differences to the OLM and PUM, the paper's values, and a sentence on
    whether PPUM < PUM < OLM holds (see :func:`rho_bench.report.fusion.table_i_fusion`)."""
    runs = _memory_eval_runs(df)
    runs = runs[runs["scenario"].isin(list(CASE1_SCENARIOS.values()))] if len(runs) else runs
    out = []
    for title, frame, note in table_i_fusion(df):
        exp = next((e for e in sorted(runs["experiment"].astype(str).unique(), key=len, reverse=True)
                    if f", {e}, " in title), None) if len(runs) else None  # fmt: skip
        rows = runs[runs["experiment"].astype(str) == exp] if exp is not None else runs
        out.append(Table(title, frame, note, source_of(rows)))
    return out


def memory_tables(df: pd.DataFrame) -> list[Table]:
    """RMSE per memory for memory evaluations outside Case 1 (e.g. real crowds)."""
    runs = _memory_eval_runs(df)
    if not len(runs):
        return []
    runs = runs[~runs["scenario"].isin(list(CASE1_SCENARIOS.values()))]
    tables = []
    for scen, g in runs.groupby("scenario", sort=True):
        cols = rmse_columns(g)
        if not cols:
            continue
        rows = []
        for col in cols:
            m, half, n = mean_ci(g[col])
            rows.append({"memory": col[5:], "RMSE": fmt_ci(m, half, 4), "runs": n})
        tables.append(
            Table(
                f"Memory RMSE on {scen}, mean ± 95 % CI over seeds", pd.DataFrame(rows), source=source_of(g)
            )
        )
    return tables


def real_olm_tables(df: pd.DataFrame) -> list[Table]:
    """The "real crowds" table: RMSE (×10⁻³) per OLM per evaluated hour or day, beside the per-cell
    mean (OLM ``mean``), from stored ``real-olm`` rows (:mod:`rho_bench.evaluation.real_olms`)."""
    if not len(df) or "units_json" not in df:
        return []
    runs = df[(df["task"] == "real-olm") & (df["status"] == "ok")]
    tables = []
    for _, r in runs.sort_values(["scenario", "experiment"]).iterrows():
        units = json.loads(r["units_json"])
        olms = [c[5:] for c in r.index if c.startswith("rmse_") and pd.notna(r[c])]
        olms = sorted(olms, key=lambda o: (o == "mean", o))  # the per-cell mean last, as the yardstick
        rows = []
        for unit, v in units.items():
            row = {"evaluated": unit}
            for o in olms:
                row[f"{o} RMSE"] = fmt_num(1e3 * v[o], 3) if o in v and v[o] is not None else "–"
                if o != "mean" and "mean" in v and v.get(o) is not None and v["mean"]:
                    row[f"{o} / mean"] = f"{v[o] / v['mean']:.3f}"
            row["bins (60 s)"] = v.get("bins", "–")
            row["empty bins"] = v.get("empty_bins", "–")
            rows.append(row)
        missing = json.loads(r.get("missing_json") or "[]") if "missing_json" in r else []
        note = "Absent from the data folder: " + ", ".join(missing) + "." if missing else ""
        title = paper.REAL_OLM_TITLES.get(str(r["scenario"]), str(r["scenario"])) + (
            "; RMSE ×10⁻³ of the normalised maps, mean over the unit's 60 s bins"
        )
        tables.append(
            Table(title, pd.DataFrame(rows), note, source_of(runs[runs["scenario"] == r["scenario"]]))
        )
    return tables
