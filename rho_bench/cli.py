"""The ``rho-bench`` command line.

Each sub-command lives in its own module under :mod:`rho_bench.commands` and exposes
``register(subparsers)``, which adds its parser and sets ``func`` (taking the parsed arguments and
returning an exit code. Bad input (a ``ValueError``) ends with one line naming it and exit code 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from rho_bench.commands import COMMANDS


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The top-level parser.

    Parameters
    ----------
    only : str, optional
        Import and register the full parser of this sub-command alone; the others are listed by name
        and help only (what ``rho-bench --help`` needs). Default: every sub-command in full.
    """
    parser = argparse.ArgumentParser(
        prog="rho-bench",
        description="Crowd-aware path planning: PPUM memory, RHO planner, baselines, benchmarks.",
    )
    parser.add_argument("--debug", action="store_true", help="show the traceback of an error")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module, text) in COMMANDS.items():
        if only is None or name == only:
            importlib.import_module(f"rho_bench.commands.{module}").register(sub)
        else:
            sub.add_parser(name, help=text)
    return parser


def _command_of(argv: list[str]) -> str | None:
    """The sub-command named in ``argv`` (the first word that is not an option), if any."""
    for a in argv:
        if not a.startswith("-"):
            return a if a in COMMANDS else None
    return None


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script; returns the exit code."""
    words = sys.argv[1:] if argv is None else list(argv)
    command = _command_of(words)
    try:  # a command's parser imports its floors
        parser = build_parser(only=command) if command is not None else build_parser(only="")
    except ModuleNotFoundError as exc:  # the environment: a library not installed (the message says which)
        if "--debug" in words:
            raise
        print(f"rho-bench {command}: error: {exc}", file=sys.stderr)
        return 2
    args = parser.parse_args(words)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        # deferred: importing the worlds floor (numpy, pandas, ...) is the command's cost, not --help's
        from rho_bench.worlds.disk_cache import settings as cache_settings  # noqa: PLC0415

        with cache_settings(getattr(args, "cache_dir", None), getattr(args, "no_cache", False)):
            return int(args.func(args) or 0)
    except ModuleNotFoundError as exc:  # the environment: a library not installed (the message says which)
        if args.debug:
            raise
        print(f"rho-bench {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except (ValueError, TypeError) as exc:  # bad input: one clear line, no traceback
        if args.debug:
            raise
        print(f"rho-bench {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into `head` and the like
        sys.stderr.close()
        return 0
    except OSError as exc:  # the environment: a missing, unreadable or unwritable path
        if args.debug:
            raise
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"rho-bench {args.command}: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
