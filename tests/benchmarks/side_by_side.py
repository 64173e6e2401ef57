"""Time whole random-map plans of several checkouts of this project side by side, in one process.

Usage (from the project root)::

    PYTHONPATH=. OPENBLAS_NUM_THREADS=1 python tests/benchmarks/side_by_side.py \\
        --tree before=/tmp/rho-base --tree after=. --seeds 0 1 2 --rounds 7

Each ``--tree LABEL=DIR`` is imported in turn (its ``formulations``, ``solvers``, ``memory`` and
``rho_bench`` packages, with the modules of the previous tree dropped from ``sys.modules``), and one
compiled RHO planner per tree and seed is kept; then the rounds alternate between the trees, so a
loaded machine slows every tree alike. Printed per seed: best-of-``rounds`` plan time (ms) of the
pure-Python A* yardstick (``test_bench_solvers.astar_yardstick`` of the current tree), our compiled
A* and RHO on ``--backend`` for every tree, and each tree's profile split (best-round plan) when it
keeps one. Figures only; nothing is asserted.
"""

from __future__ import annotations

import argparse
import importlib
import math
import sys
import time
from pathlib import Path
from typing import Any

PACKAGES = ("formulations", "solvers", "memory", "rho_bench", "test_bench_solvers")


def _load(tree: Path) -> dict[str, Any]:
    """Import one checkout's packages; returns the callables needed."""
    for name in list(sys.modules):
        if name.split(".")[0] in PACKAGES:
            del sys.modules[name]
    sys.path[:0] = [str(tree), str(tree / "tests" / "benchmarks")]
    try:
        rho = importlib.import_module("rho_bench.planners.rho")
        maps = importlib.import_module("rho_bench.worlds.random_map")
        reg = importlib.import_module("rho_bench.planners.registry")
        bench = importlib.import_module("test_bench_solvers")
    finally:
        del sys.path[:2]
    return {
        "planner": rho.RHOPlanner,
        "world": maps.random_world,
        "run": reg.run_planner,
        "astar_py": bench.astar_yardstick,
    }


def _best(fn: Any, rounds: int) -> tuple[float, Any]:
    best, out = math.inf, None
    for _ in range(rounds):
        t0 = time.perf_counter()
        r = fn()
        dt = time.perf_counter() - t0
        if dt < best:
            best, out = dt, r
    return best, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--tree", action="append", required=True, metavar="LABEL=DIR")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--backend", default="qp-daqp")
    args = ap.parse_args()
    trees = [(t.split("=", 1)[0], Path(t.split("=", 1)[1]).resolve()) for t in args.tree]
    loaded = {label: _load(path) for label, path in trees}
    last = loaded[trees[-1][0]]
    for seed in args.seeds:
        cases = {}
        for label, m in loaded.items():
            w = m["world"](seed)
            p = m["planner"](args.backend)
            p.plan(w)  # compile outside the timing
            cases[label] = (p, w)
        w = last["world"](seed)
        times: dict[str, float] = {"A* pure Python": math.inf, "astar (ours)": math.inf}
        results: dict[str, Any] = {}
        for _ in range(args.rounds):  # alternate: one plan of each per round
            t, _r = _best(lambda w=w: last["astar_py"](w), 1)
            times["A* pure Python"] = min(times["A* pure Python"], t)
            t, _r = _best(lambda w=w: last["run"]("astar", w), 1)
            times["astar (ours)"] = min(times["astar (ours)"], t)
            for label, (p, wl) in cases.items():
                t, r = _best(lambda p=p, wl=wl: p.plan(wl), 1)
                key = f"rho/{args.backend} {label}"
                if t < times.get(key, math.inf):
                    times[key], results[key] = t, r
        ref = times["A* pure Python"]
        print(f"seed {seed}  (best of {args.rounds}, ms; ratio to the pure-Python A*)")
        for key, t in times.items():
            r = results.get(key)
            extra = f"  {r.status}, {r.n_iterations} sub-problems, {r.inner_iterations} QPs" if r else ""
            print(f"  {key:<28} {1e3 * t:8.1f}  {t / ref:5.2f}x{extra}")
        for key, r in results.items():
            prof = getattr(r, "profile", None)
            if prof:
                parts = ", ".join(f"{k} {1e3 * v:.1f}" for k, v in prof.items() if v == v)
                print(f"  profile {key}: {parts}")


if __name__ == "__main__":
    main()
