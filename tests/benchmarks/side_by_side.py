"""Time whole random-map plans of several checkouts of this project side by side, in one process.

Usage (from the project root)::

    PYTHONPATH=. OPENBLAS_NUM_THREADS=1 python tests/benchmarks/side_by_side.py \\
        --tree before=/tmp/rho-base --tree after=. --seeds 0 1 2 --rounds 7

    # several back-ends (with options) of one tree, e.g. CasADi compiled vs interpreted:
    PYTHONPATH=. OPENBLAS_NUM_THREADS=1 python tests/benchmarks/side_by_side.py --tree now=. \\
        --backend qp-daqp --backend casadi-sqp:compiled=False --backend casadi-sqp:compiled=True

Each ``--tree LABEL=DIR`` is imported in turn (its ``formulations``, ``solvers``, ``memory`` and
``rho_bench`` packages, with the modules of the previous tree dropped from ``sys.modules``), and one
compiled RHO planner per tree and seed is kept; then the rounds alternate between the trees, so a
loaded machine slows every tree alike. Printed per seed: best-of-``rounds`` plan time (ms) of the
pure-Python A* yardstick (``test_bench_solvers.astar_yardstick`` of the current tree), our compiled
A* and RHO on every ``--backend NAME[:KEY=VALUE,...]`` (repeatable; values are Python literals) for
every tree, the ratio to the first back-end, the back-end's form (CasADi compiled or interpreted),
and each plan's profile split (best-round plan) when it keeps one, with its whole plan over the
solver's own reported time and the inner (solver) iterations per sub-problem; at the end, the median over the
maps of every line and its ratio to the pure-Python A*'s median (the issue's table). Compile time is
excluded (one untimed plan first). Figures only; nothing is asserted.

``--clock cpu`` times each plan by this process's CPU time (``time.process_time``) instead of the
wall clock: on a machine shared with other jobs a plan's wall time includes the time it waited for
a core, its CPU time does not (the plans' own profile splits stay wall-clock figures).
"""

from __future__ import annotations

import argparse
import ast
import importlib
import math
import sys
import time
from pathlib import Path
from typing import Any

PACKAGES = ("formulations", "solvers", "memory", "rho_bench", "test_bench_solvers", "test_solvers_cases")


def _load(tree: Path) -> dict[str, Any]:
    """Import one checkout's packages; returns the callables needed."""
    for name in list(sys.modules):
        if name.split(".")[0] in PACKAGES:
            del sys.modules[name]
    sys.path[:0] = [str(tree), str(tree / "tests" / "benchmarks"), str(tree / "tests")]
    try:
        rho = importlib.import_module("rho_bench.planners.rho")
        maps = importlib.import_module("rho_bench.worlds.random_map")
        reg = importlib.import_module("rho_bench.planners.registry")
        bench = importlib.import_module("test_bench_solvers")
    finally:
        del sys.path[:3]
    return {
        "planner": rho.RHOPlanner,
        "world": maps.random_world,
        "run": reg.run_planner,
        "astar_py": bench.astar_yardstick,
    }


_CLOCK = {"wall": time.perf_counter, "cpu": time.process_time}
_clock = time.perf_counter


def _best(fn: Any, rounds: int) -> tuple[float, Any]:
    best, out = math.inf, None
    for _ in range(rounds):
        t0 = _clock()
        r = fn()
        dt = _clock() - t0
        if dt < best:
            best, out = dt, r
    return best, out


def _backend(text: str) -> tuple[str, str, dict[str, Any]]:
    """``NAME[:KEY=VALUE,...]`` → (label, name, options)."""
    name, _, rest = text.partition(":")
    options: dict[str, Any] = {}
    for item in filter(None, rest.split(",")):
        key, _, value = item.partition("=")
        try:
            options[key.strip()] = ast.literal_eval(value.strip())
        except (ValueError, SyntaxError):
            options[key.strip()] = value.strip()
    return text, name, options


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--tree", action="append", required=True, metavar="LABEL=DIR")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--backend", action="append", metavar="NAME[:KEY=VALUE,...]")
    ap.add_argument("--clock", choices=sorted(_CLOCK), default="wall", help="wall (default) or cpu time")
    args = ap.parse_args()
    global _clock
    _clock = _CLOCK[args.clock]
    backends = [_backend(b) for b in (args.backend or ["qp-daqp"])]
    trees = [(t.split("=", 1)[0], Path(t.split("=", 1)[1]).resolve()) for t in args.tree]
    loaded = {label: _load(path) for label, path in trees}
    last = loaded[trees[-1][0]]
    medians: dict[str, list[float]] = {}
    for seed in args.seeds:
        cases = {}
        for label, m in loaded.items():
            for blabel, bname, bopts in backends:
                w = m["world"](seed)
                p = m["planner"](bname, **bopts)
                p.plan(w)  # compile outside the timing
                cases[f"rho/{blabel} {label}" if len(loaded) > 1 else f"rho/{blabel}"] = (p, w)
        w = last["world"](seed)
        times: dict[str, float] = {"A* pure Python": math.inf, "astar (ours)": math.inf}
        results: dict[str, Any] = {}
        for _ in range(args.rounds):  # alternate: one plan of each per round
            t, _r = _best(lambda w=w: last["astar_py"](w), 1)
            times["A* pure Python"] = min(times["A* pure Python"], t)
            t, _r = _best(lambda w=w: last["run"]("astar", w), 1)
            times["astar (ours)"] = min(times["astar (ours)"], t)
            for key, (p, wl) in cases.items():
                t, r = _best(lambda p=p, wl=wl: p.plan(wl), 1)
                if t < times.get(key, math.inf):
                    times[key], results[key] = t, r
        for key, t in times.items():
            medians.setdefault(key, []).append(t)
        ref = times["A* pure Python"]
        first = times[next(iter(cases))]
        print(
            f"seed {seed}  (best of {args.rounds}, ms; ratio to the pure-Python A*; to {next(iter(cases))})"
        )
        for key, t in times.items():
            r = results.get(key)
            extra = (
                f"  {t / first:5.2f}x  {r.status}, {r.n_iterations} sub-problems, {r.inner_iterations} solves"
                if r
                else ""
            )
            form = getattr(r, "backend_form", "") if r else ""
            print(f"  {key:<40} {1e3 * t:8.1f}  {t / ref:5.2f}x{extra}{'  [' + form + ']' if form else ''}")
        for key, r in results.items():
            prof = getattr(r, "profile", None)
            if prof:
                parts = ", ".join(f"{k} {1e3 * v:.1f}" for k, v in prof.items() if v == v)
                own = prof.get("solver_own", math.nan)
                ratio = f"; plan / solver_own {r.plan_time_s / own:.1f}x" if own == own and own > 0 else ""
                print(f"  profile {key}: {parts}{ratio}")
                its = sorted(rec.iterations for rec in r.iterations)
                if its:
                    print(
                        f"  inner iterations per sub-problem {key}: median {its[len(its) // 2]}, "
                        f"max {its[-1]}, total {sum(its)} over {len(its)}"
                    )

    _summary(medians, len(args.seeds))


def _summary(times: dict[str, list[float]], n_maps: int) -> None:
    """The issue's table: median whole-plan time over the maps and its ratio to the pure-Python A*'s."""
    med = {
        key: sorted(v)[len(v) // 2] if len(v) % 2 else 0.5 * sum(sorted(v)[len(v) // 2 - 1 : len(v) // 2 + 1])
        for key, v in times.items()
    }
    ref = med["A* pure Python"]
    print(f"\nmedian whole plan over {n_maps} maps (best of the rounds per map)")
    print(f"  {'planner':<40} {'median ms':>10}  vs pure-Python A*")
    for key, t in med.items():
        print(f"  {key:<40} {1e3 * t:10.1f}  {t / ref:5.2f}x")


if __name__ == "__main__":
    main()
