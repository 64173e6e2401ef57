"""``rho-bench export-qps``: write the QPs RHO meets along its plans as a qpbenchmark test set.

The work is :func:`rho_bench.experiments.qp_export.export_qps` (its docstring gives the file
format); this module parses and checks the arguments and reports progress on stderr.
"""

from __future__ import annotations

import argparse
import sys

from rho_bench.commands import COMMANDS
from rho_bench.commands.run import check_out_dir
from rho_bench.experiments.qp_export import MAX_PLANS, check_qp_backend, export_qps
from solvers import DEFAULT_BACKEND

__all__ = ["register", "main"]


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``export-qps`` sub-command."""
    p = subparsers.add_parser(
        "export-qps",
        help=COMMANDS["export-qps"][1],
        description=(
            "Plan RHO with a sequential-QP back-end on the built-in random maps (seeds 0..N-1) and write "
            "every QP its solver was given: OUT/<name>.npz (P, q, G, h, A, b, lb, ub, A and b None as "
            "qpsolvers writes None; reference x, obj, status; numpy.savez, read without pickle; "
            "qpsolvers.Problem.load reads it), OUT/index.csv (name, n, m_ineq, m_eq, seed, subproblem, "
            "iteration, solver, status, ref_objective), OUT/README.txt (the format) and OUT/rho_qps.py, "
            "a qpbenchmark test set: `qpbenchmark OUT/rho_qps.py --results-path OUT/r.csv run --author NAME` "
            "(without --author qpbenchmark asks for the name its report gives). "
            "Earlier rho-s*.npz files in OUT are replaced."
        ),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--out", required=True, metavar="DIR", help="folder to write (created if missing)")
    p.add_argument("--plans", type=int, default=10, metavar="N", help=f"plans, seeds 0..N-1 (1..{MAX_PLANS})")
    p.add_argument(
        "--backend", default=DEFAULT_BACKEND, help="qp-<solver> back-end; its solver is the reference"
    )
    p.add_argument("--no-progress", action="store_true", help="no progress lines on stderr")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    """Check the arguments, export, print a summary; exit code 0."""
    if not 1 <= args.plans <= MAX_PLANS:
        raise ValueError(f"--plans: must be in [1, {MAX_PLANS}], got {args.plans}")
    try:
        check_qp_backend(args.backend)
    except ValueError as exc:
        raise ValueError(f"--backend: {str(exc).removeprefix('backend: ')}") from None
    check_out_dir(args.out)

    def progress(seed: int, count: int, status: str) -> None:
        if not args.no_progress:
            print(f"plan {seed + 1}/{args.plans} (seed {seed}): {count} QPs, plan {status}", file=sys.stderr)

    s = export_qps(args.out, plans=args.plans, backend=args.backend, on_plan=progress)
    statuses = ", ".join(f"{k} {v}" for k, v in sorted(s.statuses.items())) or "none"
    plans = ", ".join(f"{k} {v}" for k, v in sorted(s.plan_statuses.items()))
    print(f"{s.problems} QPs ({statuses}) from {s.plans} plans ({plans}) by {s.backend}; in {s.out}/")
    return 0
