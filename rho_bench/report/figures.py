"""Report figures (matplotlib, Agg). Each function writes one PNG and returns its path, or returns
None when its data is absent (the report then says so in one line)."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from memory.fusion import combine  # noqa: E402
from rho_bench.experiments.snapshots import read_snapshot  # noqa: E402
from rho_bench.report.paper import CASE1_PREFIX, CASE1_SCENARIOS, CASE2_SCENARIO, CASE3_CORRIDOR  # noqa: E402
from rho_bench.report.plots import plot_paths  # noqa: E402
from rho_bench.report.stats import charged_times, mean_ci  # noqa: E402
from rho_bench.report.tables import plan_runs, rmse_columns, row_yardsticks  # noqa: E402

__all__ = [
    "fusion_surface",
    "performance_profile",
    "case1_error_curves",
    "error_curves",
    "path_example",
    "case2_example",
    "memory_map_example",
    "corridor_timeline",
]


def _save(fig: Any, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90, metadata={"Software": None})
    plt.close(fig)
    return path


def fusion_surface(path: Path, weights: tuple[float, ...] = (0.6, 0.75, 0.9)) -> Path:
    """Paper Fig. 3: the fused mass m'(C) over (m_s, m_f) for a few sensor weights w_s."""
    ms, mf = np.meshgrid(np.linspace(0.0, 1.0, 26), np.linspace(0.0, 1.0, 26))
    fig = plt.figure(figsize=(4.2 * len(weights), 3.8), layout="tight")
    for i, w in enumerate(weights):
        ax = fig.add_subplot(1, len(weights), i + 1, projection="3d")
        z = combine(ms, mf, w)
        ax.plot_surface(ms, mf, z, cmap="viridis", linewidth=0, antialiased=True)
        ax.set_xlabel("m_s (sensor)")
        ax.set_ylabel("m_f (off-line)")
        ax.set_zlabel("fused m(C)")
        ax.set_title(f"w_s = {w:g}")
    fig.suptitle("Weighted-balance evidence fusion (eq. 26 + 30)")
    return _save(fig, path)


def performance_profile(df: pd.DataFrame, path: Path, experiment: str, scenario: str) -> Path | None:
    """Fraction of runs solved within time t, per solver label, for one experiment's plan runs on
    one scenario (failures never count as solved)."""
    runs = plan_runs(df)
    if len(runs):
        runs = runs[(runs["experiment"] == experiment) & (runs["scenario"].fillna("-") == scenario)]
    if not len(runs):
        return None
    fig, ax = plt.subplots(figsize=(6.4, 4.2), layout="tight")
    tmax = float(runs["time_limit_s"].max())
    for label, g in sorted(runs.groupby("label"), key=lambda kv: kv[0]):
        ok = g["success"].fillna(False).astype(bool).to_numpy()
        t = charged_times(g["plan_time_s"], ok, g["time_limit_s"])
        solved = np.sort(t[ok])
        n = len(g)
        if solved.size == 0:
            ax.step([1e-4, tmax], [0, 0], where="post", label=f"{label} (0/{n})")
            continue
        xs = np.concatenate([[max(1e-4, solved[0] * 0.9)], solved, [tmax]])
        ys = np.concatenate([[0.0], np.arange(1, solved.size + 1) / n, [solved.size / n]])
        ax.step(xs, ys, where="post", label=f"{label} ({solved.size}/{n})")
    ax.set_xscale("log")
    ax.set_xlabel("plan time t (s)")
    ax.set_ylabel("fraction of runs solved within t")
    ax.set_ylim(0, 1.02)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    ax.set_title(f"Runtime performance profile: {experiment} / {scenario}")
    return _save(fig, path)


def error_curves(ax: Any, runs: pd.DataFrame, memories: Sequence[str]) -> None:
    """Draw on ``ax`` each memory's error curve, the mean over the rows of ``runs`` (paper Fig. 9).

    ``runs`` holds memory-eval rows: ``curve_t`` (JSON list of times, s) and per memory
    ``curve_rmse_<memory>`` (JSON list of RMSE values, one per time). A row whose curve is missing
    or of another length than the first row's is left out; a memory without any curve is not drawn.
    """
    for name in memories:
        ccol = "curve_rmse_" + name
        if ccol not in runs:
            continue
        curves, ts = [], None
        for t_raw, c_raw in zip(runs["curve_t"], runs[ccol], strict=True):
            if not isinstance(t_raw, str) or not isinstance(c_raw, str):
                continue
            t, c = np.asarray(json.loads(t_raw), float), np.asarray(json.loads(c_raw), float)
            if ts is None:
                ts = t
            if t.shape == ts.shape:
                curves.append(c)
        if curves and ts is not None:
            ax.plot(ts, np.mean(curves, axis=0), label=name)


def case1_error_curves(df: pd.DataFrame, path: Path) -> Path | None:
    """Paper Fig. 9: RMSE over time per memory (mean over seeds), Anomaly 1 and 2.

    Needs memory-eval rows with ``curve_t`` (JSON list, s) and ``curve_rmse_<memory>`` (JSON lists).
    """
    runs = df[
        (df["task"] == "memory-eval")
        & df["scenario"].isin([CASE1_SCENARIOS[("robot", a)] for a in ("Anomaly 1", "Anomaly 2")])
    ]
    if not len(runs) or "curve_t" not in runs or runs["curve_t"].isna().all():
        return None
    scens = sorted(runs["scenario"].unique())
    fig, axes = plt.subplots(1, len(scens), figsize=(6.0 * len(scens), 3.8), squeeze=False, layout="tight")
    for ax, scen in zip(axes[0], scens, strict=True):
        g = runs[runs["scenario"] == scen]
        error_curves(ax, g, [col[5:] for col in rmse_columns(g)])
        ax.set_xlabel("time (s)")
        ax.set_ylabel("RMSE vs ground truth")
        ax.set_title(scen)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("Case 1: memory error over time (mean over seeds)")
    return _save(fig, path)


def _results_root(df: pd.DataFrame) -> Path | None:
    root = df.attrs.get("results_root")
    return Path(root) if root else None


def path_example(
    df: pd.DataFrame,
    path: Path,
    scenario: str,
    title: str,
    crowd: int | None = None,
    n_a: int | None = None,
    layer: str | tuple[str, ...] = "truth",
) -> Path | None:
    """Every stored path of one scenario instance (lowest seed, given crowd / N_a) over its stored map.

    The map (obstacles, ground-truth density at planning time) is the run's map snapshot
    (``map_file`` beside the result table, :mod:`rho_bench.experiments.snapshots`); without one the
    paths are drawn alone and the title says so. ``layer`` names the snapshot's map(s) drawn under
    the paths (``truth``: at planning time; ``("truth", "arrival")``: beside it the truth at arrival);
    layers a snapshot lacks are left out.
    """
    runs = plan_runs(df)
    if not len(runs):
        return None
    runs = runs[(runs["scenario"] == scenario) & runs["path"].notna()]
    if crowd is not None and len(runs):
        sel = runs[runs["crowd"] == crowd]
        runs = sel if len(sel) else runs
    if n_a is not None and len(runs):
        sel = runs[runs["n_a"] == n_a]
        runs = sel if len(sel) else runs
    if not len(runs):
        return None
    first = runs.sort_values(["seed", "run_key"]).iloc[0]
    same = runs[(runs["seed"] == first["seed"]) & _same(runs, first, ("crowd", "n_a", "t_plan_s"))]
    snap = None
    root = _results_root(df)
    if root is not None and "map_file" in same:
        for rel in same["map_file"].dropna():
            snap = read_snapshot(root, str(rel))
            if snap is not None:
                break
    paths = {}
    for _, row in same.sort_values("label").iterrows():
        p = np.asarray(json.loads(row["path"]), dtype=float).reshape(-1, 2)
        if p.shape[0] >= 2:
            paths[f"{row['label']} ({row['status']})"] = p  # the label names a baseline's memory
    desc = f"seed {int(first['seed'])}"
    for k in ("crowd", "n_a", "t_plan_s"):
        v = first.get(k)
        if v is not None and not (isinstance(v, float) and math.isnan(v)):
            desc += f", {k} {v:g}"
    note = "" if snap is not None else " (no stored map)"
    layers = (layer,) if isinstance(layer, str) else tuple(layer)
    if snap is not None:
        layers = tuple(k for k in layers if k in snap.layers) or ("truth",)
    shown: str | tuple[str, ...] = layers[0] if len(layers) == 1 else layers
    return plot_paths(path, snap, paths, layer=shown, title=f"{title}: {scenario}, {desc}{note}", dpi=90)


#: The frameworks' labels in a Case 2 store (each planner on its own memory).
_FRAMEWORK_BASELINES = ("astar", "cg1+olm", "cg2+pum")
#: The RHO forms whose paths Fig. 11 may draw.
RHO_PLANNERS = ("rho", "rho-warm", "rho-guided")


def case2_example(
    df: pd.DataFrame, path: Path, crowd: int = 100, yardstick: str = "robot-crowd"
) -> Path | None:
    """Fig. 11: one Case 2 instance (lowest seed with every framework) with at most five paths.

    A*, CG1+OLM, CG2+PUM and the best and the worst RHO label (paper form, warm start or guided, by
    travel time on this instance), over the truth at planning time and beside it the truth at arrival
    (stored map layers ``truth`` and ``arrival``). Legend outside the axes.
    """
    runs = plan_runs(df)
    if not len(runs):
        return None
    runs = runs[(runs["scenario"] == CASE2_SCENARIO) & runs["path"].notna() & (runs["crowd"] == crowd)]
    if "yardstick" in runs:
        runs = runs[row_yardsticks(runs) == yardstick]
    rho = runs["planner"].isin(RHO_PLANNERS) & ~runs["label"].str.contains("+", regex=False)
    runs = runs[rho | runs["label"].isin(_FRAMEWORK_BASELINES)]
    ok = runs[runs["status"] == "reached"]
    for seed in sorted(ok["seed"].unique()):
        g = ok[ok["seed"] == seed]
        r = g[g["planner"].isin(RHO_PLANNERS)].sort_values("travel_time_s")
        if not len(r) or not set(_FRAMEWORK_BASELINES) <= set(g["label"]):
            continue
        pick = [g[g["label"] == b].iloc[0] for b in _FRAMEWORK_BASELINES] + [r.iloc[0]]
        if len(r) > 1:
            pick.append(r.iloc[-1])
        paths = {}
        for row in pick:
            p = np.asarray(json.loads(row["path"]), dtype=float).reshape(-1, 2)
            paths[f"{row['label']} ({row['travel_time_s']:.0f} s)"] = p
        root = _results_root(df)
        snap = None
        if root is not None and isinstance(r.iloc[0].get("map_file"), str):
            snap = read_snapshot(root, str(r.iloc[0]["map_file"]))
        note = "" if snap is not None else " (no stored map)"
        title = (
            f"Case 2 example: crowd {crowd}, seed {int(seed)}, each planner on its own memory; travel time "
            f"under {yardstick}{note}"
        )
        return plot_paths(path, snap, paths, layer=("truth", "arrival"), title=title, dpi=90)
    return None


def _same(runs: pd.DataFrame, first: pd.Series, cols: tuple[str, ...]) -> pd.Series:
    mask = pd.Series(True, index=runs.index)
    for c in cols:
        v = first.get(c)
        if v is None or (isinstance(v, float) and math.isnan(v)):
            mask &= runs[c].isna()
        else:
            mask &= runs[c] == v
    return mask


def memory_map_example(df: pd.DataFrame, path: Path) -> Path | None:
    """Paper Fig. 4: ground truth and each memory's map at one Case 1 instant, side by side.

    Drawn from the map snapshot a Case 1 memory evaluation stored (lowest seed of
    ``case1-anomaly1``, else of any Case 1 scenario); None when there is none.
    """
    root = _results_root(df)
    if root is None or "map_file" not in df or "task" not in df:
        return None
    runs = df[(df["task"] == "memory-eval") & df["map_file"].notna()]
    runs = runs[runs["scenario"].astype(str).str.startswith(CASE1_PREFIX)]
    if not len(runs):
        return None
    first = runs.sort_values(["scenario", "seed"]).iloc[0]
    snap = read_snapshot(root, str(first["map_file"]))
    if snap is None or not snap.layers:
        return None
    maps = snap.layers
    x0, x1, y0, y1 = snap.extent
    wide = (x1 - x0) > 2.0 * (y1 - y0)
    n = len(maps)
    shape, size = ((n, 1), (8.0, 1.2 + 1.6 * n)) if wide else ((1, n), (4.5 * n, 3.6))
    fig, axes = plt.subplots(*shape, figsize=size, squeeze=False, layout="constrained")
    vmax = max(float(np.max(m)) for m in maps.values()) or 1.0
    im = None
    for ax, (name, m) in zip(axes.ravel(), maps.items(), strict=True):
        im = ax.imshow(m, origin="lower", extent=tuple(snap.extent), cmap="viridis", vmin=0, vmax=vmax)
        ax.set_title(name, fontsize=9)
        ax.set_aspect("equal")
    fig.colorbar(im, ax=axes.ravel().tolist(), shrink=0.8, label="share of the crowd per cell")
    fig.suptitle(f"Crowd maps at t = {snap.t:g} s of {first['scenario']}, seed {int(first['seed'])}")
    return _save(fig, path)


def corridor_timeline(df: pd.DataFrame, path: Path, scenario: str = CASE3_CORRIDOR) -> Path | None:
    """Case 3.1: travel time (s) of each framework's path against its planning time (min), one panel
    per yardstick; per minute the mean over seeds of the successful paths with a 95 % CI band. The
    dashed line marks the anomaly's removal (10 min). None without Case 3.1 travel times."""
    runs = plan_runs(df)
    if not len(runs):
        return None
    runs = runs[(runs["scenario"] == scenario) & runs["travel_time_s"].notna() & runs["t_plan_s"].notna()]
    runs = runs[runs["success"].fillna(False).astype(bool)]
    if not len(runs):
        return None
    yard = row_yardsticks(runs)
    runs = runs.assign(yardstick=yard)
    ysticks = sorted(runs["yardstick"].unique())
    fig, axes = plt.subplots(
        1, len(ysticks), figsize=(6.2 * len(ysticks), 4.2), layout="constrained", squeeze=False
    )
    for ax, ystick in zip(axes[0], ysticks, strict=True):
        g = runs[runs["yardstick"] == ystick]
        for label in sorted(g["label"].unique()):
            h = g[g["label"] == label]
            ts, ms, lo, hi = [], [], [], []
            for tp, k in h.groupby("t_plan_s"):
                m, half, _ = mean_ci(k.groupby("seed")["travel_time_s"].mean())
                ts.append(float(tp) / 60.0)
                ms.append(m)
                half = half if math.isfinite(half) else 0.0
                lo.append(m - half)
                hi.append(m + half)
            (line,) = ax.plot(ts, ms, "-o", ms=3, label=label)
            ax.fill_between(ts, lo, hi, color=line.get_color(), alpha=0.15, lw=0)
        ax.axvline(10.0, color="k", ls="--", lw=1, label="anomaly removed (10 min)")
        ax.set_xlabel("planning time (min)")
        ax.set_ylabel("estimated travel time (s)")
        ax.set_title(f"Case 3.1 corridor, yardstick {ystick}", fontsize=9)
        ax.legend(fontsize=7)
    return _save(fig, path)
