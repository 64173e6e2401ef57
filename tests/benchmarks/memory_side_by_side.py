"""One PPUM sensor step (WM + PPUM: tracker, rasterisation, evidence, OLM, fusion) beside the truncated
rasterisation alone, for several checkouts of this project in one process, interleaved, best of N.

Usage (from the project root)::

    OPENBLAS_NUM_THREADS=1 python tests/benchmarks/memory_side_by_side.py \\
        --tree before=/tmp/rho-base --tree after=. --rounds 300

The case is ``test_bench_memory.py``'s (100 people walking circles on 200 × 200 cells of 0.1 m, full
view, 10 warm-up steps), taken from each tree's own ``tests/benchmarks``. Each tree is imported in
turn (its ``memory`` package, the previous tree's modules dropped from ``sys.modules``) and keeps its
objects; then the rounds alternate between every tree's ``normalized`` step, ``occupancy`` step and
rasterisation, so a loaded machine slows them alike. Printed: best-of-rounds times (µs) and each
step's ratio to its own tree's rasterisation (the issue's goal: ≤ 2×). Figures only; nothing is
asserted.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import time
from collections.abc import Callable
from pathlib import Path


def _load(tree: Path, rounds: int) -> dict[str, Callable[[], object]]:
    """One tree's three timed calls."""
    for name in list(sys.modules):
        if name.split(".")[0] in ("memory", "test_bench_memory"):
            del sys.modules[name]
    paths = [str(tree), str(tree / "tests" / "benchmarks")]
    sys.path[:0] = paths
    try:
        import numpy as np

        tb = importlib.import_module("test_bench_memory")
    finally:
        for p in paths:
            sys.path.remove(p)
    olm = tb.make_olm()
    calls: dict[str, Callable[[], object]] = {}
    for mode in ("normalized", "occupancy"):
        crowd = tb.Crowd()
        tracker = tb.MultiTargetTracker(r=0.05, q=0.5, birth_hits=3, death_misses=3)
        ppum = tb.PPUM(olm, mode=mode, working_memory=tb.WorkingMemory(tb.GRID, tracker))
        fov = np.ones(tb.GRID.shape, bool)
        t0 = 0.0
        for _ in range(10):
            ppum.observe(crowd.detections(t0), fov, t0)
            t0 += tb.DT
        detections = [crowd.detections(t0 + k * tb.DT) for k in range(rounds)]
        state = {"k": 0}

        def step(ppum=ppum, fov=fov, detections=detections, state=state, t0=t0, dt=tb.DT) -> object:
            k = state["k"]
            state["k"] = k + 1
            t = t0 + k * dt
            ppum.observe(detections[k % len(detections)], fov, t)
            return ppum.estimate(t)

        calls[mode] = step
    tracks = tb._tracks_for_raster()
    weights = np.ones(len(tracks))
    calls["raster"] = lambda: tb.rasterize_gmm(tb.GRID, tracks.positions, tracks.covariances, weights)
    return calls


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--tree", action="append", required=True, help="LABEL=DIR (repeatable)")
    ap.add_argument("--rounds", type=int, default=300)
    args = ap.parse_args(argv)
    trees = [tuple(t.split("=", 1)) for t in args.tree]
    calls = {label: _load(Path(d).resolve(), args.rounds) for label, d in trees}
    best = {(label, k): float("inf") for label in calls for k in calls[label]}
    for _ in range(args.rounds):
        for (label, k) in best:
            t0 = time.perf_counter()
            calls[label][k]()
            best[label, k] = min(best[label, k], time.perf_counter() - t0)
    print(f"best of {args.rounds} interleaved rounds (µs); ratio = step / its tree's truncated rasterisation")
    for label, _ in trees:
        ras = best[label, "raster"]
        parts = [f"raster {1e6 * ras:7.1f}"]
        for mode in ("normalized", "occupancy"):
            parts.append(f"{mode} {1e6 * best[label, mode]:7.1f} ({best[label, mode] / ras:4.2f}x)")
        print(f"  {label:10s} " + "  ".join(parts))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
