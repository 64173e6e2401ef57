"""Figures of the comparisons: T_s with CIs beside the paper's, plan-time distributions, paired seeds.

Each function writes one PNG and returns its path, or None when its data is absent. Every figure
names its yardstick in its title; T_s is on ``robot-crowd`` (the yardstick calibrated on the paper).

- :func:`ts_figure` — per paper table (II, III, IV): our paired per-seed T_s (mean ± 95 % CI over
  seeds) and the paper's ratio of means, beside the paper's T_s, per benchmark;
- :func:`plan_time_figure` — per planner label, the distribution of plan times (box: quartiles,
  whiskers 5–95 %), one panel per experiment;
- :func:`paired_scatter` — the headline comparison (Case 2, ``rho+ppum`` vs CG1 + OLM): per seed,
  the benchmark's travel time against RHO's, by crowd.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from rho_bench.report import paper  # noqa: E402
from rho_bench.report.stats import mean_ci, ratio_of_means_ts  # noqa: E402
from rho_bench.report.table_kit import label_key, plan_runs, planner_of, row_yardsticks  # noqa: E402
from rho_bench.report.tables_case3 import _period_min, paired_seed_times  # noqa: E402
from rho_bench.report.verdict import YARDSTICK, comparison, verdict_rows  # noqa: E402

__all__ = ["ts_figure", "plan_time_figure", "paired_scatter", "TS_TABLES"]

#: The paper tables a T_s figure is drawn for.
TS_TABLES = ("II", "III", "IV")
_BENCHES = (("astar", "truth"), ("cg1", "olm"), ("cg2", "pum"))


def _save(fig, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90, metadata={"Software": None})
    plt.close(fig)
    return path


def _ts_case2(df: pd.DataFrame) -> dict[str, list[tuple[float, float, float, float, float]]]:
    rows = verdict_rows(df)
    out: dict[str, list[tuple[float, float, float, float, float]]] = {}
    if not len(rows):
        return out
    for bench in _BENCHES:
        for crowd in sorted(int(c) for c in rows["crowd"].dropna().unique()):
            c = comparison(rows, ("rho", "ppum"), bench, crowd)
            if not c or not c["pairs"]:
                continue
            m, h, _ = c["ts_paired"]
            pv = paper.TABLE_II_TS.get(bench[0], {}).get(crowd, math.nan)
            out.setdefault(bench[0], []).append((crowd, m, h, c["ts_ratio"], pv))
    return out


def _ts_case3(df: pd.DataFrame, scenario: str) -> dict[str, list[tuple[float, float, float, float, float]]]:
    runs = plan_runs(df)
    out: dict[str, list[tuple[float, float, float, float, float]]] = {}
    if not len(runs):
        return out
    runs = runs[runs["scenario"] == scenario]
    runs = runs[row_yardsticks(runs) == YARDSTICK] if len(runs) else runs
    if not len(runs) or runs["travel_time_s"].notna().sum() == 0:
        return out
    runs = runs.assign(t_plan_s=runs["t_plan_s"].astype(float).fillna(-1.0))
    refs = sorted(
        (x for x in runs["label"].unique() if planner_of(x) == "rho" and "+" not in x), key=label_key
    )
    if not refs:
        return out
    if scenario == paper.CASE3_CITY:
        runs = runs.assign(x=runs["n_a"].astype(float))
        table = paper.TABLE_IV_TS
    else:
        runs = runs.assign(x=_period_min(runs["t_plan_s"].clip(lower=0)).astype(float))
        table = paper.TABLE_III_TS
    for label in sorted(runs["label"].unique(), key=label_key):
        if planner_of(label).startswith("rho"):
            continue
        for x, g in runs.groupby("x", sort=True):
            per = paired_seed_times(g[g["label"] == label], g[g["label"] == refs[0]])
            if not len(per):
                continue
            m, h, _ = mean_ci(per["ts"].to_numpy())
            ratio = ratio_of_means_ts(per["t_ben"].to_numpy(), per["t_rho"].to_numpy())
            pv = table.get(planner_of(label), {}).get(int(x), math.nan)
            out.setdefault(label, []).append((float(x), m, h, ratio, pv))
    return out


def ts_figure(df: pd.DataFrame, path: Path, table: str) -> Path | None:
    """Paper Table ``table`` (``II``, ``III``, ``IV``): T_s of RHO vs each benchmark beside the paper's."""
    if table == "II":
        data, xlabel = _ts_case2(df), "crowd size (people)"
    elif table == "III":
        data, xlabel = _ts_case3(df, paper.CASE3_CORRIDOR), "planning time, end of 5-min period (min)"
    elif table == "IV":
        data, xlabel = _ts_case3(df, paper.CASE3_CITY), "observed anomalies N_a"
    else:
        raise ValueError(f"table: one of {TS_TABLES}, got {table!r}")
    if not data:
        return None
    fig, ax = plt.subplots(figsize=(7.0, 4.2), layout="constrained")
    for k, (bench, pts) in enumerate(sorted(data.items(), key=lambda kv: label_key(kv[0]))):
        arr = np.asarray(pts, dtype=float)
        dx = (k - 1) * 0.012 * (np.nanmax(arr[:, 0]) - np.nanmin(arr[:, 0]) + 1.0)
        line = ax.errorbar(arr[:, 0] + dx, 100 * arr[:, 1], yerr=100 * np.nan_to_num(arr[:, 2]), fmt="o-",
                           capsize=3, label=f"ours vs {bench}: paired mean ± 95 % CI")  # fmt: skip
        color = line[0].get_color()
        ax.plot(arr[:, 0] + dx, 100 * arr[:, 3], "x", color=color, label=f"ours vs {bench}: ratio of means")
        if np.isfinite(arr[:, 4]).any():
            ax.plot(arr[:, 0], 100 * arr[:, 4], "s--", mfc="none", color=color, label=f"paper vs {bench}")
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("T_s of RHO (%)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=6, loc="best")
    ax.set_title(
        f"Paper Table {table}: T_s of RHO + PPUM vs each benchmark, yardstick {YARDSTICK}", fontsize=9
    )
    return _save(fig, path)


def plan_time_figure(df: pd.DataFrame, path: Path) -> Path | None:
    """Per planner label, the plan times (s) of its runs, one panel per experiment (log scale)."""
    runs = plan_runs(df)
    if not len(runs) or "plan_time_s" not in runs:
        return None
    runs = runs[runs["plan_time_s"].notna() & (runs["task"] != "benchmark")]
    runs = runs.drop_duplicates([c for c in ("experiment", "label", "scenario", "crowd", "seed", "n_a",
                                             "t_plan_s") if c in runs])  # fmt: skip
    if not len(runs):
        return None
    exps = sorted(runs["experiment"].astype(str).unique())
    fig, axes = plt.subplots(len(exps), 1, figsize=(8.0, 2.6 * len(exps) + 0.6), squeeze=False,
                             layout="constrained")  # fmt: skip
    for ax, exp in zip(axes[:, 0], exps, strict=True):
        g = runs[runs["experiment"].astype(str) == exp]
        labels = sorted(g["label"].unique(), key=label_key)
        data = [np.maximum(g.loc[g["label"] == lab, "plan_time_s"].to_numpy(float), 1e-5) for lab in labels]
        ax.boxplot(data, whis=(5, 95), showfliers=False)
        ax.set_xticks(range(1, len(labels) + 1), labels, rotation=30, ha="right", fontsize=7)
        ax.set_yscale("log")
        ax.set_ylabel("plan time (s)")
        ax.set_title(
            f"{exp}: plan time per planner (box: quartiles; whiskers: 5–95 %; no yardstick)", fontsize=9
        )
        ax.grid(True, axis="y", which="both", alpha=0.3)
    return _save(fig, path)


def paired_scatter(df: pd.DataFrame, path: Path, bench: tuple[str, str] = ("cg1", "olm")) -> Path | None:
    """Per seed: the benchmark's travel time (x) against RHO + PPUM's (y), Case 2, ``robot-crowd``."""
    rows = verdict_rows(df)
    if not len(rows):
        return None
    fig, ax = plt.subplots(figsize=(5.2, 5.0), layout="constrained")
    drawn, lo, hi = False, math.inf, -math.inf
    for crowd in sorted(int(c) for c in rows["crowd"].dropna().unique()):
        c = comparison(rows, ("rho", "ppum"), bench, crowd)
        if not c or not c["pairs"]:
            continue
        g = rows[rows["crowd"] == crowd]
        r = g[(g["planner"] == "rho") & (g["memory"] == "ppum")].drop_duplicates("seed").set_index("seed")
        b = (
            g[(g["planner"] == bench[0]) & (g["memory"] == bench[1])]
            .drop_duplicates("seed")
            .set_index("seed")
        )
        x = b.loc[c["seeds"], "travel_time_s"].to_numpy(float)
        y = r.loc[c["seeds"], "travel_time_s"].to_numpy(float)
        ax.scatter(x, y, s=14, label=f"crowd {crowd} (n = {len(x)}; RHO faster on {int((y < x).sum())})")
        lo, hi, drawn = min(lo, x.min(), y.min()), max(hi, x.max(), y.max()), True
    if not drawn:
        plt.close(fig)
        return None
    ax.plot([lo, hi], [lo, hi], "k--", lw=0.8, label="equal (below: RHO faster)")
    ax.set_xlabel(f"{bench[0]} + {bench[1]} travel time (s)")
    ax.set_ylabel("rho + ppum travel time (s)")
    ax.set_title(f"Case 2, per seed, yardstick {YARDSTICK}", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    return _save(fig, path)
