"""Compare two result stores row by row on every non-timing column, and their map snapshots.

Usage (the proof a speed-up changed no number: the same sweep on two checkouts, two stores)::

    python tests/benchmarks/compare_stores.py STORE_A STORE_B

Rows are matched by ``(scenario, seed, run_key)``; every column but the timing and provenance ones
(:data:`TIMING`; ``backend_form``'s compile-cache marker aside) must be equal exactly
(NaN equal to NaN; array cells element by element), and every
``maps/*.npz`` snapshot array by array. Prints the counts of differences (and the first 20) and the
mean ``wall_time_s`` per scenario of each store. Exit status 1 if anything differs.
"""

from __future__ import annotations

import os
import re
import sys

import numpy as np
import pandas as pd

from rho_bench.experiments.rows import TIMING_COLUMNS

#: Columns allowed to differ: times and where / with what / which commit the run ran.
TIMING = {*TIMING_COLUMNS, "host", "cpu", "python", "versions", "git_commit", "git_dirty"}


def _form(v: object) -> object:
    """``backend_form`` without the C kernels' compile-cache marker (``; built`` / ``; cached``)."""
    return re.sub(r"; (built|cached)\)", ")", v) if isinstance(v, str) else v


def _same(x: object, y: object) -> bool:
    if x is None or y is None:
        return x is None and y is None
    if isinstance(x, float) and isinstance(y, float) and np.isnan(x) and np.isnan(y):
        return True
    try:
        ax, ay = np.asarray(x), np.asarray(y)
        return ax.shape == ay.shape and bool(np.array_equal(ax, ay, equal_nan=ax.dtype.kind == "f"))
    except (TypeError, ValueError):
        return x == y


def main(a_dir: str, b_dir: str) -> int:
    key = ["scenario", "seed", "run_key"]
    a, b = (
        pd.read_parquet(os.path.join(d, "results.parquet")).sort_values(key).reset_index(drop=True)
        for d in (a_dir, b_dir)
    )
    for df in (a, b):
        if "backend_form" in df:
            df["backend_form"] = df["backend_form"].map(_form)
    if list(a[key].itertuples(index=False)) != list(b[key].itertuples(index=False)):
        print("the stores hold different runs")
        return 1
    if set(a.columns) != set(b.columns):
        print("columns differ:", sorted(set(a.columns) ^ set(b.columns)))
        return 1
    cols = [c for c in a.columns if c not in TIMING]
    diff = [
        (c, a.at[i, "scenario"], a.at[i, "seed"], a.at[i, c], b.at[i, c])
        for c in cols
        for i in range(len(a))
        if not _same(a.at[i, c], b.at[i, c])
    ]
    print(f"{len(a)} rows x {len(cols)} non-timing columns compared: {len(diff)} differ")
    for d in diff[:20]:
        print("  differs:", d)
    ma, mb = (sorted(os.listdir(os.path.join(d, "maps"))) if os.path.isdir(os.path.join(d, "maps")) else []
              for d in (a_dir, b_dir))  # fmt: skip
    n_maps = 0 if ma == mb else 1
    for f in ma if ma == mb else []:
        with np.load(os.path.join(a_dir, "maps", f)) as za, np.load(os.path.join(b_dir, "maps", f)) as zb:
            n_maps += sorted(za.files) != sorted(zb.files)
            n_maps += sum(not _same(za[k], zb[k]) for k in za.files if k in zb.files)
    print(f"{len(ma)} map snapshots compared array by array: {n_maps} differ")
    ta, tb = a["wall_time_s"], b["wall_time_s"]
    print(f"wall_time_s per run: mean {ta.mean():.2f} s vs {tb.mean():.2f} s", end=" ")
    print(f"(sum {ta.sum():.1f} vs {tb.sum():.1f} s)")
    for s in sorted(a["scenario"].unique()):
        print(f"  {s:34s} {ta[a.scenario == s].mean():7.2f} s -> {tb[b.scenario == s].mean():7.2f} s")
    return 1 if diff or n_maps else 0


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit("usage: compare_stores.py STORE_A STORE_B")
    sys.exit(main(sys.argv[1], sys.argv[2]))
