"""Two result stores row by row on every non-timing column (a speed change must change no number).

    python tests/benchmarks/compare_stores.py STORE_BEFORE STORE_AFTER

Rows are matched by ``run_key``; every column except the timing ones (:data:`TIMING_COLUMNS`), the
provenance (``git_commit``, ``git_dirty``) and the C kernels' compile-cache marker in
``backend_form`` (``built`` / ``cached``) must be equal, floats bit for bit (NaN equals NaN).
Exit 1 when any cell differs.
"""

from __future__ import annotations

import math
import re
import sys

import pandas as pd

from rho_bench.experiments.rows import TIMING_COLUMNS

IGNORED = {*TIMING_COLUMNS, "git_commit", "git_dirty"}


def _missing(v: object) -> bool:
    return v is None or (isinstance(v, float) and math.isnan(v))


def main(before: str, after: str) -> int:
    a, b = (
        pd.read_parquet(f"{s}/results.parquet").set_index("run_key").sort_index() for s in (before, after)
    )
    if list(a.index) != list(b.index):
        print(f"the stores hold different runs ({len(a)} vs {len(b)} rows)")
        return 1
    for df in (a, b):
        df["backend_form"] = df["backend_form"].map(
            lambda v: re.sub(r"; (built|cached)\)", ")", v) if isinstance(v, str) else v
        )
    cols = [c for c in a.columns if c not in IGNORED]
    only = sorted(set(a.columns) ^ set(b.columns))
    differ = 0
    for c in cols:
        for k in a.index:
            x, y = a.at[k, c], b.at[k, c]
            if (_missing(x) and _missing(y)) or x == y:
                continue
            differ += 1
            if differ <= 20:
                print(f"DIFF {k} {c}: {x!r} vs {y!r}")
    print(
        f"{before} vs {after}: {len(a)} rows x {len(cols)} non-timing columns = {len(a) * len(cols)} cells,"
        f" {differ} differ; columns in one store only: {only or 'none'}"
    )
    return int(differ > 0 or bool(only))


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:3]))
