"""The ``rho-bench`` command line.

Each sub-command lives in its own module under :mod:`rho_bench.commands` and exposes
``register(subparsers)``, which adds its parser and sets ``func`` (taking the parsed arguments and
returning an exit code. Bad input (a ``ValueError``) ends with one line naming it and exit code 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from rho_bench.worlds.disk_cache import settings as cache_settings

#: Sub-command modules, in the order ``--help`` lists them.
COMMANDS = ("run", "report", "plan", "memory_eval", "list")


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every available sub-command."""
    parser = argparse.ArgumentParser(
        prog="rho-bench",
        description="Crowd-aware path planning: PPUM memory, RHO planner, baselines, benchmarks.",
    )
    parser.add_argument("--debug", action="store_true", help="show the traceback of an error")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"rho_bench.commands.{name}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        with cache_settings(getattr(args, "cache_dir", None), getattr(args, "no_cache", False)):
            return int(args.func(args) or 0)
    except (ValueError, TypeError) as exc:  # bad input: one clear line, no traceback
        if args.debug:
            raise
        print(f"rho-bench {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # the environment: a missing, unreadable or unwritable path
        if args.debug:
            raise
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"rho-bench {args.command}: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into `head` and the like
        sys.stderr.close()
        return 0


if __name__ == "__main__":
    sys.exit(main())
