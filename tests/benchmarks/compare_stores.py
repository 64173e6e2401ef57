"""Compare two ``rho-bench run`` result stores row by row on every non-timing column.

Usage::

    python tests/benchmarks/compare_stores.py STORE_A STORE_B

A speed change must leave every result column unchanged; only the timing and provenance columns
(:data:`TIMING`, and ``profile_*``) may move. Rows are matched by ``run_key``; numbers are compared
by value (NaN equals NaN), arrays element by element, text (the stored ``path``) exactly. Prints
the columns compared, the statuses and every difference (run key, column, both values); exit
status 1 if any.
"""

from __future__ import annotations

import math
import numbers
import sys
from pathlib import Path

import numpy as np
import pandas as pd

#: Columns that may differ between two runs of the same numbers (times, host, code version).
TIMING = {
    "plan_time_s", "build_time_s", "solve_time_s", "wall_time_s", "instance_time_s", "evaluation_time_s",
    "started_at", "finished_at", "host", "cpu", "python", "versions", "git_commit", "git_dirty",
}  # fmt: skip


def _same(x: object, y: object) -> bool:
    """Equal values: numbers by value (an int column read as float where another row is NaN),
    NaN equal to NaN, arrays (paths) element by element and by shape, anything else by ``==``."""
    if isinstance(x, numbers.Number) and isinstance(y, numbers.Number):
        fx, fy = float(x), float(y)  # type: ignore[arg-type]
        return fx == fy or (math.isnan(fx) and math.isnan(fy))
    if isinstance(x, np.ndarray | list) or isinstance(y, np.ndarray | list):
        try:
            return bool(np.array_equal(np.asarray(x), np.asarray(y)))
        except (TypeError, ValueError):
            return False
    return bool(x == y) or repr(x) == repr(y)


def main(argv: list[str]) -> int:
    a, b = (pd.read_parquet(Path(d) / "results.parquet").set_index("run_key").sort_index() for d in argv[:2])
    if list(a.index) != list(b.index):
        print(f"different runs: {sorted(set(a.index) ^ set(b.index))}")
        return 1
    cols = [c for c in a.columns if c in b.columns and c not in TIMING and not c.startswith("profile_")]
    statuses = a["status"].value_counts().to_dict()
    print(f"{len(a)} rows, {len(cols)} non-timing columns compared; statuses {statuses}")
    n = 0
    for key in a.index:
        for c in cols:
            if not _same(a.at[key, c], b.at[key, c]):
                n += 1
                print(f"DIFF {key} {c}: {str(a.at[key, c])[:60]!r} vs {str(b.at[key, c])[:60]!r}")
    print("all non-timing columns equal" if n == 0 else f"{n} differences")
    return 1 if n else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
