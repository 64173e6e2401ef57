"""qp-daqp's whole plan over the CPU time spent inside DAQP, for checkouts side by side in one process.

Usage (from the project root)::

    PYTHONPATH=. OPENBLAS_NUM_THREADS=1 python tests/benchmarks/daqp_cpu_ratio.py \\
        --tree before=/work/main --tree after=. --seeds 6 --rounds 7

DAQP's own ``solve_time + setup_time`` is a wall-clock figure: on a loaded machine a preempted
call counts the time it waited, and the sum can exceed the plan's CPU time. Here each tree's
``daqp.solve`` is wrapped to add the call's thread CPU time (DAQP's Cython wrapper included, so the
ratio is a little below "plan / DAQP's own time"); per map the round of least plan CPU counts, and
the median over random maps 0 .. seeds-1 (rho-warm, the default) is printed. Figures only.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import time

import numpy as np

PACKAGES = ("formulations", "solvers", "memory", "rho_bench")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tree", action="append", required=True, metavar="LABEL=DIR")
    ap.add_argument("--seeds", type=int, default=6)
    ap.add_argument("--rounds", type=int, default=7)
    args = ap.parse_args()
    inside = [0.0]

    def timed(solve):
        def call(*a, **k):
            t = time.thread_time()
            out = solve(*a, **k)
            inside[0] += time.thread_time() - t
            return out

        return call

    plans = {}
    labels = []
    for spec in args.tree:
        label, tree = spec.split("=", 1)
        labels.append(label)
        for name in list(sys.modules):
            if name.split(".")[0] in PACKAGES:
                del sys.modules[name]
        sys.path.insert(0, tree)
        try:
            rho = importlib.import_module("rho_bench.planners.rho")
            maps = importlib.import_module("rho_bench.worlds.random_map")
        finally:
            sys.path.pop(0)
        for s in range(args.seeds):
            world = maps.random_world(s)
            planner = rho.RHOPlanner("qp-daqp")
            first = planner.plan(world)  # compiles; untimed
            for c in planner._compiled.values():
                c._daqp = timed(c._daqp)
            plans[(label, s)] = (planner, world, first)
    cpu = {k: np.inf for k in plans}
    daqp = {k: np.inf for k in plans}
    for _ in range(args.rounds):  # the trees alternate, so load slows them alike
        for k, (planner, world, _) in plans.items():
            inside[0] = 0.0
            t = time.thread_time()
            planner.plan(world)
            dt = time.thread_time() - t
            if dt < cpu[k]:
                cpu[k], daqp[k] = dt, inside[0]
    for s in range(args.seeds):
        cells = "  ".join(
            f"{lb}: plan {1e3 * cpu[(lb, s)]:.1f} ms, DAQP {1e3 * daqp[(lb, s)]:.1f} ms, "
            f"{cpu[(lb, s)] / daqp[(lb, s)]:.2f}x"
            for lb in labels
        )
        same = all(np.array_equal(plans[(lb, s)][2].path, plans[(labels[0], s)][2].path) for lb in labels)
        print(f"map {s}: {cells}  paths equal {same}")
    for lb in labels:
        r = np.median([cpu[(lb, s)] / daqp[(lb, s)] for s in range(args.seeds)])
        print(f"{lb}: median plan CPU {1e3 * np.median([cpu[(lb, s)] for s in range(args.seeds)]):.1f} ms, "
              f"median plan / DAQP CPU {r:.2f}x")  # fmt: skip


if __name__ == "__main__":
    main()
