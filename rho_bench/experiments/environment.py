"""What machine and software a result came from: package versions and CPU, computed once per process."""

from __future__ import annotations

import functools
import json
import os
import platform
import socket
import subprocess
from importlib import metadata
from pathlib import Path

__all__ = ["PACKAGES", "environment_info", "package_versions", "cpu_name", "git_state"]

#: Packages whose versions are recorded with every row.
PACKAGES: tuple[str, ...] = (
    "rho-bench",
    "numpy",
    "scipy",
    "pandas",
    "casadi",
    "cvxpy",
    "qpsolvers",
    "osqp",
    "clarabel",
    "daqp",
    "proxsuite",
    "piqp",
    "highspy",
    "quadprog",
    "ecos",
    "scs",
    "qpalm",
    "scikit-image",
    "jupedsim",
    "pyrvo",
    "pyarrow",
    "dask",
    "distributed",
)


@functools.cache
def package_versions() -> dict[str, str]:
    """Installed versions of :data:`PACKAGES` (missing ones left out)."""
    out: dict[str, str] = {}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return out


@functools.cache
def cpu_name() -> str:
    """The CPU's brand string and logical core count, cached per process.

    On Linux the brand is the first ``model name`` of ``/proc/cpuinfo`` (read in microseconds; the
    string py-cpuinfo reports there); elsewhere, or if that file has none, py-cpuinfo's, which
    takes seconds (it probes the CPU in a child process) and used to delay every sweep's start.
    """
    brand = _proc_cpuinfo_brand()
    if not brand:
        try:
            import cpuinfo  # noqa: PLC0415 - slow to import, read once per process

            info = cpuinfo.get_cpu_info()
            brand = info.get("brand_raw") or info.get("arch_string_raw") or platform.processor()
        except Exception:  # py-cpuinfo failing must not stop a sweep
            brand = platform.processor() or platform.machine()
    return f"{brand} ({os.cpu_count()} logical cores)"


def _proc_cpuinfo_brand(path: str = "/proc/cpuinfo") -> str:
    """The first ``model name`` in a Linux cpuinfo file, or "" (no file, no such line)."""
    try:
        with open(path, encoding="utf-8", errors="replace") as f:
            for line in f:
                key, sep, value = line.partition(":")
                if sep and key.strip() == "model name" and value.strip():
                    return value.strip()
    except OSError:
        pass
    return ""


def git_state(root: str | os.PathLike[str] | None = None) -> tuple[str, bool | None]:
    """The code's commit and whether its tracked files differ from it.

    Parameters
    ----------
    root : path, optional
        A folder inside the checkout (default: this package's source folder).

    Returns
    -------
    (str, bool or None)
        The full commit hash and ``True`` when a tracked file is modified (``git status
        --porcelain --untracked-files=no`` prints anything); ``("", None)`` when the code is not a
        git checkout (an installed wheel) or git is missing: a row then says it cannot tell.
    """
    where = Path(root) if root is not None else Path(__file__).resolve().parent
    try:
        commit = subprocess.run(
            ["git", "-C", str(where), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10
        )
        if commit.returncode != 0:
            return "", None
        status = subprocess.run(
            ["git", "-C", str(where), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=30,
        )
    except (OSError, subprocess.SubprocessError):
        return "", None
    dirty = bool(status.stdout.strip()) if status.returncode == 0 else None
    return commit.stdout.strip(), dirty


#: The checkout's state when this process imported the code (:func:`git_state`): read at import, not
#: at the first row, so a commit made while a long sweep runs is not credited to code loaded before it.
_GIT_AT_IMPORT: tuple[str, bool | None] = git_state()


@functools.cache
def environment_info() -> dict[str, str | bool | None]:
    """Columns ``host``, ``cpu``, ``python``, ``versions`` (a JSON object), ``git_commit`` and
    ``git_dirty`` (see :func:`git_state`, read when this module was imported) for result rows,
    computed once per process."""
    commit, dirty = _GIT_AT_IMPORT
    return {
        "host": socket.gethostname(),
        "cpu": cpu_name(),
        "python": platform.python_version(),
        "versions": json.dumps(package_versions(), sort_keys=True),
        "git_commit": commit,
        "git_dirty": dirty,
    }
