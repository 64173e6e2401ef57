"""Figures of the "Real crowds" section (:mod:`rho_bench.report.tables_real`).

- :func:`real_path_example`: every planner's path of one recorded instance (the first ATC hour's,
  else the first recorded scene's, lowest seed) over the recorded people's density when a robot at
  the calibrated free speed would arrive (the stored snapshot's ``arrival`` layer);
- :func:`real_encounters`: distinct recorded people within 1.2 m per planner, mean ± 95 % CI over
  the plans that reached, one panel per dataset.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from rho_bench.report.figures import path_example  # noqa: E402
from rho_bench.report.stats import mean_ci  # noqa: E402
from rho_bench.report.table_kit import label_key  # noqa: E402
from rho_bench.report.tables_real import _col, _encounter_source, real_runs  # noqa: E402

__all__ = ["real_path_example", "real_encounters"]


def real_path_example(df: pd.DataFrame, path: Path) -> Path | None:
    """The planned paths of one recorded instance over the recorded people at arrival (None: no rows)."""
    runs = real_runs(df)
    if not len(runs) or "path" not in runs:
        return None
    scenes = sorted(set(runs["scenario"]), key=lambda s: (not s.startswith("recorded:atc"), s))
    title = "Real crowds: planned paths over the recorded people at arrival"
    return path_example(df, path, scenes[0], title, layer="arrival")


def real_encounters(df: pd.DataFrame, path: Path) -> Path | None:
    """Personal-zone encounters per planner with 95 % CIs, one panel per dataset (None: no rows)."""
    runs = real_runs(df)
    if not len(runs):
        return None
    src = _encounter_source(runs)
    ok = runs["success"].fillna(False).astype(bool)
    datasets = sorted(set(runs["dataset"]))
    fig, axes = plt.subplots(1, len(datasets), figsize=(4.2 * len(datasets), 3.8), squeeze=False)
    for ax, ds in zip(axes[0], datasets, strict=True):
        g = runs[(runs["dataset"] == ds) & ok]
        labels = sorted(set(g["label"]), key=label_key)
        stats = [mean_ci(_col(g[g["label"] == lab], f"{src}_personal_people")) for lab in labels]
        means = np.array([s[0] for s in stats], dtype=float)
        halves = np.nan_to_num(np.array([s[1] for s in stats], dtype=float))
        ax.bar(range(len(labels)), means, yerr=halves, capsize=3, color="tab:blue", alpha=0.8)
        ax.set_xticks(range(len(labels)))
        ax.set_xticklabels(labels, rotation=60, ha="right", fontsize=8)
        ax.set_title(ds)
        ax.set_ylabel("people within 1.2 m per plan")
    fig.suptitle(f"Encounters with recorded people ({src}_personal_people, mean ± 95 % CI)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90, metadata={"Software": None})
    plt.close(fig)
    return path
