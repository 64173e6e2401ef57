"""``rho-bench run``: run an experiment into a result store."""

from __future__ import annotations

import argparse
import os
import shlex
import sys
from pathlib import Path

from rho_bench.commands import COMMANDS
from rho_bench.commands.arguments import add_cache_arguments
from rho_bench.experiments.runner import EXECUTORS, ORDERS, run_experiment

__all__ = ["register", "main"]


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``run`` sub-command."""
    p = subparsers.add_parser(
        "run",
        help=COMMANDS["run"][1],
        description=(
            "Run every run of an experiment and store one row per run (Parquet parts under OUT/parts). "
            "Runs already stored are skipped, so a killed sweep restarts where it stopped; --rerun "
            "redoes them. Built-in experiments: see `rho-bench list`."
        ),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("experiment", metavar="EXPERIMENT|FILE", help="built-in experiment name or a .toml file")
    p.add_argument("--out", default="results", help="result store directory")
    p.add_argument("--seeds", type=int, default=None, help="override the number of seeds of every block")
    p.add_argument("--executor", choices=EXECUTORS, default="process", help="where runs execute")
    p.add_argument("--workers", type=int, default=2, help="parallel workers (process, dask-local)")
    p.add_argument(
        "--scheduler", default=None, help="Dask scheduler address tcp://HOST:PORT (--executor dask)"
    )
    p.add_argument("--rerun", action="store_true", help="redo runs that are already stored")
    p.add_argument(
        "--retry-errors",
        action="store_true",
        help="also redo stored runs whose status is 'error' (a crash the harness caught), keep the rest",
    )
    p.add_argument(
        "--order",
        choices=ORDERS,
        default="longest",
        help="hand runs out by instance, longest first by the times the store holds (else a prior per "
        "task kind), or in the experiment file's order; results are the same",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_cache_arguments(p)
    p.set_defaults(func=main)


def check_out_dir(out: str, flag: str = "--out") -> None:
    """``out`` must be a folder, or not exist yet with an existing, writable parent.

    Raises
    ------
    ValueError
        Naming ``flag`` and the path.
    """
    p = Path(out)
    if p.exists() and not p.is_dir():
        raise ValueError(f"{flag}: {out!r} is a file, not a folder")
    parent = p if p.exists() else p.resolve().parent
    while not parent.exists():
        parent = parent.parent
    if not os.access(parent, os.W_OK):
        raise ValueError(f"{flag}: {str(parent)!r} is not writable")


def main(args: argparse.Namespace) -> int:
    """Run the experiment; exit code 0 even if some runs failed (their status is stored)."""
    check_out_dir(args.out)
    if args.workers < 1 or args.workers > 256:
        raise ValueError(f"--workers: must be in [1, 256], got {args.workers}")
    command = "rho-bench " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv[1:] else None
    summary = run_experiment(
        args.experiment,
        out=args.out,
        seeds=args.seeds,
        executor=args.executor,
        workers=args.workers,
        scheduler=args.scheduler,
        rerun=args.rerun,
        retry_errors=args.retry_errors,
        progress=not args.no_progress,
        command=command,
        order=args.order,
    )
    statuses = ", ".join(f"{k} {v}" for k, v in sorted(summary.statuses.items())) or "none"
    print(
        f"{summary.total} runs: {summary.done} executed ({statuses}), {summary.skipped} already stored; "
        f"{summary.wall_time_s:.1f} s; results in {summary.store}/"
    )
    return 0
