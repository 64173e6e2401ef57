"""The map each planner was given, scored against the truth (issue "PPUM measured honestly").

For every stored plan instance of Case 2 and Case 3, the memory's estimate at planning time (map
snapshot layer ``estimate``) is compared with the ground truth at planning time (``truth``) and at
the straight-line arrival time (``arrival``), after the scaling the planners apply (each map divided
by its maximum, so both lie in [0, 1]): Pearson correlation and RMSE over the cells. The layers are
the stored ones (mean-pooled to ≤ 120 cells a side, :mod:`rho_bench.experiments.snapshots`), so the
scores are those of the pooled maps.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from rho_bench.experiments.snapshots import read_snapshot
from rho_bench.report.outcomes import per_seed_mean_ci
from rho_bench.report.paper import PLANNING_PREFIXES
from rho_bench.report.provenance import source_of
from rho_bench.report.stats import fmt_ci
from rho_bench.report.tables import Table, plan_runs

__all__ = ["map_agreement", "map_scores"]


def map_agreement(estimate: np.ndarray, truth: np.ndarray) -> tuple[float, float]:
    """Correlation and RMSE of two maps (same shape) after dividing each by its maximum.

    Returns NaN for the correlation when either map is constant, and for both when a map is all 0.
    """
    e = np.asarray(estimate, dtype=float)
    t = np.asarray(truth, dtype=float)
    if e.shape != t.shape:
        raise ValueError(f"maps: shapes differ, {e.shape} vs {t.shape}")
    if e.max() <= 0 or t.max() <= 0:
        return math.nan, math.nan
    e, t = e / e.max(), t / t.max()
    rmse = float(np.sqrt(np.mean((e - t) ** 2)))
    if e.std() == 0 or t.std() == 0:
        return math.nan, rmse
    return float(np.corrcoef(e.ravel(), t.ravel())[0, 1]), rmse


def map_scores(df: pd.DataFrame) -> list[Table]:
    """One table per scenario: per memory and crowd, correlation and RMSE (mean ± 95 % CI over the
    stored instances) of its estimate against the truth at planning time and at arrival."""
    root = df.attrs.get("results_root")
    runs = plan_runs(df)
    if root is None or not len(runs) or "map_file" not in runs:
        return []
    runs = runs[runs["scenario"].astype(str).str.startswith(PLANNING_PREFIXES) & runs["map_file"].notna()]
    runs = runs[runs["memory"].notna() & (runs["memory"] != "truth")]
    if not len(runs):
        return []
    recs = []
    for rel, g in runs.groupby("map_file"):
        snap = read_snapshot(Path(root), str(rel))
        if snap is None or "estimate" not in snap.layers:
            continue
        first = g.iloc[0]
        rec = {
            "scenario": first["scenario"],
            "memory": first["memory"],
            "crowd": first.get("crowd"),
            "seed": first.get("seed"),
        }
        for ref in ("truth", "arrival"):
            if ref in snap.layers:
                corr, rmse = map_agreement(snap.layers["estimate"], snap.layers[ref])
                rec[f"corr_{ref}"], rec[f"rmse_{ref}"] = corr, rmse
        recs.append(rec)
    if not recs:
        return []
    scores = pd.DataFrame(recs)
    tables = []
    for scenario, g in scores.groupby("scenario", sort=True):
        rows = []
        for (memory, crowd), h in g.groupby(["memory", "crowd"], dropna=False, sort=True):
            row = {
                "memory": memory,
                "crowd": "–" if pd.isna(crowd) else int(crowd),
                "instances": len(h),
                "seeds": int(h["seed"].nunique()),
            }
            for ref, name in (("truth", "planning time"), ("arrival", "arrival")):
                for kind, digits in (("corr", 3), ("rmse", 4)):
                    col = f"{kind}_{ref}"
                    m, half, _ = (
                        per_seed_mean_ci(h[col].astype(float), h["seed"])
                        if col in h
                        else (math.nan, math.nan, 0)
                    )
                    what = "correlation" if kind == "corr" else "RMSE"
                    row[f"{what} vs truth at {name}"] = fmt_ci(m, half, digits)
            rows.append(row)
        tables.append(
            Table(
                f"The map each planner got, {scenario}: the memory's estimate at planning time vs the "
                f"ground truth at planning time and at arrival, each divided by its maximum (stored maps; "
                f"each instance averaged within its seed first, then mean ± 95 % CI over seeds)",
                pd.DataFrame(rows),
                source=source_of(runs[runs["scenario"] == scenario]),
            )
        )
    return tables
