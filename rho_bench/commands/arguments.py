"""Argument helpers shared by the sub-commands: the disk-cache flags, a non-negative integer type,
``KEY=VALUE`` run options.

The disk-cache flags are shared by ``plan``, ``run`` and ``memory-eval``.

``--cache-dir DIR`` and ``--no-cache`` are applied by :func:`rho_bench.cli.main` around the
command (:func:`rho_bench.worlds.disk_cache.settings`): they become the environment variables
``RHO_BENCH_CACHE`` / ``RHO_BENCH_NO_CACHE`` for its duration, so worker children inherit them.
"""

from __future__ import annotations

import argparse
from typing import Any

__all__ = ["add_cache_arguments", "nonneg_int", "parse_option"]


def add_cache_arguments(p: argparse.ArgumentParser) -> None:
    """Add ``--cache-dir DIR`` and ``--no-cache`` to a sub-command's parser."""
    p.add_argument(
        "--cache-dir",
        metavar="DIR",
        default=None,
        help="folder of the simulated-crowd and fitted-OLM cache (default $RHO_BENCH_CACHE, else "
        "$XDG_CACHE_HOME/rho-bench or ~/.cache/rho-bench)",
    )
    p.add_argument("--no-cache", action="store_true", help="neither read nor write the on-disk world cache")


def nonneg_int(text: str) -> int:
    """argparse type: an integer >= 0 (argparse names the flag in its error)."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {v}")
    return v


def parse_option(text: str, flag: str = "--option") -> tuple[str, Any]:
    """``KEY=VALUE`` as ``(key, value)``: the value as a JSON scalar of a run spec's options.

    ``true``/``false`` become bools, an integer literal an int, any other float literal a float
    (``nan`` and ``inf`` too: the option's owner judges them, e.g. "alpha: must be finite"), anything
    else the string itself.

    Raises
    ------
    ValueError
        ``flag: expected KEY=VALUE ...`` when there is no ``=`` or the key is not an identifier.
    """
    key, eq, raw = str(text).partition("=")
    key = key.strip()
    if not eq or not key.isidentifier():
        raise ValueError(f"{flag}: expected KEY=VALUE with KEY a name (e.g. init_samples=8), got {text!r}")
    raw = raw.strip()
    value: Any
    if raw.lower() in ("true", "false"):
        value = raw.lower() == "true"
    else:
        try:
            value = int(raw)
        except ValueError:
            try:
                value = float(raw)
            except ValueError:
                value = raw
    return key, value
