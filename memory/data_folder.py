"""Where the recorded crowd data live: one rule for every reader and for ``rho-bench data``.

In order:

1. ``$RHO_BENCH_DATA``, if set (and not blank), whether or not it exists;
2. ``<project root>/../shared/data/crowds``, if that folder exists (a checkout beside a shared
   data folder);
3. the user's data folder ``$XDG_DATA_HOME/rho-bench/crowds``, else
   ``~/.local/share/rho-bench/crowds`` (where ``rho-bench data fetch`` puts the files on a fresh
   clone or install).

It lives in :mod:`memory`, the lowest layer that reads the data (:mod:`memory.atc`), so that every
layer above resolves the same folder.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["ENV_DATA", "ORIGINS", "data_root", "resolve_data_root", "shared_data_dir", "user_data_dir"]

#: Environment variable naming the crowd-data folder.
ENV_DATA = "RHO_BENCH_DATA"
#: Where :func:`resolve_data_root` can find the folder, in its order of preference.
ORIGINS = ("$RHO_BENCH_DATA", "../shared/data/crowds", "user data folder")


def shared_data_dir() -> Path:
    """``<project root>/../shared/data/crowds``: the folder a checkout finds beside itself."""
    return Path(__file__).resolve().parent.parent.parent / "shared" / "data" / "crowds"


def user_data_dir() -> Path:
    """``$XDG_DATA_HOME/rho-bench/crowds``, else ``~/.local/share/rho-bench/crowds``."""
    xdg = os.environ.get("XDG_DATA_HOME", "").strip()
    base = Path(xdg).expanduser() if xdg else Path.home() / ".local" / "share"
    return base / "rho-bench" / "crowds"


def resolve_data_root() -> tuple[Path, str]:
    """The crowd-data folder now in force and where it came from (one of :data:`ORIGINS`)."""
    env = os.environ.get(ENV_DATA, "").strip()
    if env:
        return Path(env).expanduser(), ORIGINS[0]
    shared = shared_data_dir()
    if shared.is_dir():
        return shared, ORIGINS[1]
    return user_data_dir(), ORIGINS[2]


def data_root() -> Path:
    """The crowd-data folder (see the module docstring for the rule)."""
    return resolve_data_root()[0]
