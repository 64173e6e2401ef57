"""``rho-bench report``: Markdown + PNG report of a result store (or of pytest-benchmark JSON)."""

from __future__ import annotations

import argparse
import shlex
import sys

from rho_bench.commands import COMMANDS
from rho_bench.commands.run import check_out_dir
from rho_bench.report import read_benchmark_json, write_report

__all__ = ["register", "main"]


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``report`` sub-command."""
    p = subparsers.add_parser(
        "report",
        help=COMMANDS["report"][1],
        description=(
            "Write OUT/report.md (solver comparison, the paper's Tables I-IV beside ours, figures), "
            "its PNG figures and OUT/results.csv from a result store written by `rho-bench run`, a "
            ".parquet/.csv table, or pytest-benchmark JSON (--from-benchmark-json)."
        ),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument(
        "results", nargs="?", default=None, metavar="RESULTS", help="result store dir or table file"
    )
    p.add_argument("--out", default="reports", help="output directory")
    p.add_argument(
        "--from-benchmark-json", default=None, metavar="FILE", help="pytest --benchmark-json output"
    )
    p.add_argument(
        "--benchmark-json",
        default=None,
        metavar="FILE",
        help="pytest --benchmark-json output of tests/benchmarks/test_bench_crowd.py for the section "
        "'Crowd simulator throughput' (JuPedSim agent-steps/s per model x crowd); with "
        "--from-benchmark-json that file is used",
    )
    p.add_argument(
        "--no-figures",
        action="store_true",
        help="tables only (the example figures rebuild scenario instances, which can take minutes)",
    )
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    """Write the report and print its path."""

    if (args.results is None) == (args.from_benchmark_json is None):
        raise ValueError("results: give either RESULTS or --from-benchmark-json FILE")
    check_out_dir(args.out)
    command = "rho-bench " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    source = read_benchmark_json(args.from_benchmark_json) if args.from_benchmark_json else args.results
    path = write_report(
        source,
        out=args.out,
        command=command,
        figures=not args.no_figures,
        benchmark_json=args.benchmark_json or args.from_benchmark_json,
    )
    print(f"report written to {path}")
    return 0
