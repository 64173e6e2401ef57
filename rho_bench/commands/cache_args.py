"""The disk-cache flags shared by ``plan``, ``run`` and ``memory-eval``.

``--cache-dir DIR`` and ``--no-cache`` are applied by :func:`rho_bench.cli.main` around the
command (:func:`rho_bench.worlds.disk_cache.settings`): they become the environment variables
``RHO_BENCH_CACHE`` / ``RHO_BENCH_NO_CACHE`` for its duration, so worker children inherit them.
"""

from __future__ import annotations

import argparse

__all__ = ["add_cache_arguments"]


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
