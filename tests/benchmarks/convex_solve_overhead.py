"""Time ONE convex solve of the CVXPY families' model, best of N, at fixed parameters.

Usage (from the project root)::

    PYTHONPATH=.:tests OPENBLAS_NUM_THREADS=1 python tests/benchmarks/convex_solve_overhead.py --rounds 200

For every solver: ``cvxpy.Problem.solve`` followed by reading ``W.value`` and ``problem.value`` (what
the ``cvxpy-*`` family did per solve before it was trimmed), the ``cvxpy-*`` family's convex solve now
(parameters re-applied to the cached DPP map, the chain's solver call and inverse, the model value in
numpy), and the ``cvxpygen-*`` family's (the generated C), each as wall time and as the part outside
the solver's own reported time. The model is the conformance shape's (10 waypoints, 15 circles),
built at the start of ``test_solvers_cases.make_case(1, False)``. Figures only.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
from test_solvers_cases import make_case, subproblem

import solvers


def _best(fn, rounds: int) -> tuple[float, float, str]:
    best = outside = math.inf
    status = ""
    for _ in range(rounds):
        t0 = time.perf_counter()
        own, status = fn()
        dt = time.perf_counter() - t0
        best = min(best, dt)
        outside = min(outside, dt - (own if own == own else 0.0))
    return best, outside, status


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rounds", type=int, default=200)
    ap.add_argument("--solvers", nargs="+", default=["clarabel", "ecos", "scs", "daqp", "piqp", "osqp"])
    args = ap.parse_args()
    sp, p = subproblem(), make_case(1, False)
    known = solvers.available()
    print(f"one convex solve, best of {args.rounds} (ms: wall / outside the solver's own time)")
    for solver in args.solvers:
        cells = []
        for fam in ("cvxpy", "cvxpygen"):
            name = f"{fam}-{solver}"
            if name not in known:
                cells.append(f"{name}: not registered")
                continue
            c = solvers.get(name).compile(sp)
            c.model.set_point(np.tile(p.start, (sp.n - 1, 1)) + 0.01, p, 1.0, 5.0, 0.5, 1e-7)
            prob = c.model.problem
            if fam == "cvxpy":

                def before(c=c, prob=prob):
                    prob.solve(solver=c.solver, warm_start=c.warm, **c.solver_kwargs)
                    _ = (c.model.W.value, prob.value)
                    return float(prob.solver_stats.solve_time or float("nan")), prob.status

                t, o, _st = _best(before, args.rounds)
                cells.append(f"{name} Problem.solve {1e3 * t:.3f} / {1e3 * o:.3f}")

            def now(c=c):
                c._start()
                r = c._convex_solve()
                return r.own_time_s, r.status

            t, o, st = _best(now, args.rounds)
            cells.append(f"{name} {1e3 * t:.3f} / {1e3 * o:.3f} ({st})")
        print("  " + " | ".join(cells))


if __name__ == "__main__":
    main()
