"""Where rho-bench keeps its on-disk caches: one rule for every layer that writes one.

``$RHO_BENCH_CACHE`` if set, else ``$XDG_CACHE_HOME/rho-bench``, else ``~/.cache/rho-bench``;
``RHO_BENCH_NO_CACHE=1`` (or ``yes``, ``true``, ``on``) turns caching off. The worlds cache
(:mod:`rho_bench.worlds.disk_cache`), the compiled back-ends (:mod:`solvers.casadi.codegen`,
:mod:`solvers.cvxpy.cvxpygen_scp`) and the memory's compiled loops (:mod:`memory._ckernels`) all resolve
their folder here. It lives in :mod:`memory`, the lowest layer that caches anything, so that no layer
imports one above it (:mod:`solvers.cache_location` re-exports it).
"""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile
from functools import cache
from pathlib import Path

__all__ = ["ENV_DIR", "ENV_OFF", "TRUE_VALUES", "cache_root", "artefact_dir"]

#: Environment variable naming the cache folder.
ENV_DIR = "RHO_BENCH_CACHE"
#: Environment variable that turns the disk cache off when set to one of :data:`TRUE_VALUES`.
ENV_OFF = "RHO_BENCH_NO_CACHE"
#: Values of an environment switch that mean "on".
TRUE_VALUES = frozenset({"1", "true", "yes", "on"})


def cache_root() -> Path | None:
    """The cache folder now in force, or ``None`` when caching is off (:data:`ENV_OFF`)."""
    if os.environ.get(ENV_OFF, "").strip().lower() in TRUE_VALUES:
        return None
    d = os.environ.get(ENV_DIR, "").strip()
    if d:
        return Path(d).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME", "").strip()
    return (Path(xdg).expanduser() if xdg else Path.home() / ".cache") / "rho-bench"


def artefact_dir(subdir: str) -> Path:
    """``<cache root>/<subdir>`` for compiled artefacts; with caching off, a per-process temporary
    folder (removed at exit), since a compiled library must live in some file to be loaded."""
    root = cache_root()
    return _process_tmp(subdir) if root is None else root / subdir


@cache
def _process_tmp(subdir: str) -> Path:
    d = Path(tempfile.mkdtemp(prefix=f"rho-bench-{subdir}-"))
    atexit.register(shutil.rmtree, d, True)
    return d
