"""``rho-bench merge``: merge finished result stores into one, for one report of every sweep."""

from __future__ import annotations

import argparse
import shlex
import sys

from rho_bench.commands import COMMANDS
from rho_bench.commands.run import check_out_dir
from rho_bench.experiments.store_merge import merge_stores

__all__ = ["register", "main"]


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``merge`` sub-command."""
    p = subparsers.add_parser(
        "merge",
        help=COMMANDS["merge"][1],
        description=(
            "Merge result stores written by `rho-bench run` into TARGET (created if absent; rows it "
            "holds are kept): each SRC's rows become one part of TARGET, its map snapshots are copied "
            "and every sweep record of its meta/ is kept (the report's 'What the sweeps cost'). "
            "Running it again is safe: unchanged sources are left as they are, a source swept further "
            "replaces its part. A run key in two sources keeps its newest row. Every SRC is checked "
            "before anything is written."
        ),
    )
    p.add_argument("target", metavar="TARGET", help="store folder to merge into")
    p.add_argument("sources", nargs="+", metavar="SRC", help="store folders to merge")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    """Merge and print what was written."""
    check_out_dir(args.target, flag="TARGET")
    command = "rho-bench " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv[1:] else None
    s = merge_stores(args.target, args.sources, command=command)
    for src, n in s.written.items():
        print(f"{src}: {n} rows written")
    for src, n in s.unchanged.items():
        print(f"{src}: {n} rows, unchanged")
    print(
        f"{args.target}: {s.rows} rows, {s.sweeps} sweep records, {s.maps_copied} map snapshots copied"
        + (
            f", {s.duplicate_keys} run keys in more than one source (newest row kept)"
            if s.duplicate_keys
            else ""
        )
    )
    return 0
