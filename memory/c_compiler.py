"""The system C compiler, found once per process, and one cached shared library built from C source.

Shared by everything that compiles C (:mod:`solvers.casadi.codegen` for CasADi's generated
functions, :mod:`solvers.qp.kernels` for the sequential QP's model, :mod:`memory._ckernels` for the
memory's sensor-rate loops); it imports no solver library. It lives in :mod:`memory`, the lowest layer,
so that every layer may import it (:mod:`solvers.c_compiler` re-exports it). The compiler is ``$CC``
if set, else the first of ``cc``, ``gcc``, ``clang`` on the ``PATH`` that runs; :func:`find_compiler`
says why none was found. A compiler that runs but cannot build a shared library shows at the first
compile (:func:`shared_library` raises ``RuntimeError``; the callers then fall back to their
interpreted or numpy form and say why).

:func:`shared_library` names the library by the SHA-256 of its source, the compiler's
``--version`` banner and the flags, so a changed source or compiler misses every older entry; it
compiles to a temporary file in the cache folder and ``os.replace``-s it into place, so concurrent
workers see either no library or a whole one.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from memory.cache_location import artefact_dir

__all__ = ["Compiler", "find_compiler", "shared_library", "load_compiled"]


@dataclass(frozen=True)
class Compiler:
    """A working C compiler: its command and its ``--version`` first line."""

    command: str
    version: str


@lru_cache(maxsize=8)
def _probe(command: str) -> tuple[Compiler | None, str]:
    """``command``'s ``--version`` banner (a few ms), or why it cannot be run. Whether it builds a
    shared library is left to the first real compile, whose failure every caller handles (a test
    compile here cost ~0.6 s per process)."""
    path = shutil.which(command)
    if path is None:
        return None, f"{command}: not on the PATH"
    try:
        banner = subprocess.run([path, "--version"], capture_output=True, text=True, timeout=30, check=True)
    except (OSError, subprocess.SubprocessError) as exc:
        return None, f"{command}: does not run ({type(exc).__name__}: {exc})"
    first = (banner.stdout or banner.stderr).strip().splitlines()
    return Compiler(path, first[0] if first else Path(path).name), ""


def find_compiler() -> tuple[Compiler | None, str]:
    """The C compiler to use, or None and why not (``$CC``, else ``cc``, ``gcc``, ``clang``: the
    first that runs and prints a ``--version`` banner)."""
    env = os.environ.get("CC", "").strip()
    reasons = []
    for command in [env] if env else ["cc", "gcc", "clang"]:
        found, why = _probe(command)
        if found is not None:
            return found, ""
        reasons.append(why)
    return None, "no C compiler: " + "; ".join(reasons)


def shared_library(
    source: str, stem: str, compiler: Compiler, flags: Sequence[str], folder: Path
) -> tuple[Path, bool]:
    """The shared library built from C ``source`` in ``folder``: ``(path, built_now)``.

    Parameters
    ----------
    source : str
        The whole C translation unit.
    stem : str
        File-name prefix (the library is ``<stem>-<hash>.so``).
    compiler : Compiler
        From :func:`find_compiler`.
    flags : sequence of str
        Compiler flags (part of the cache key).
    folder : Path
        Cache folder (created if missing).

    Raises
    ------
    RuntimeError
        If the compiler fails (the message holds the tail of its output).
    """
    flags = tuple(flags)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    key = "\n".join([compiler.version, " ".join(flags), stem, source])
    lib = folder / f"{stem}-{hashlib.sha256(key.encode('utf-8')).hexdigest()[:32]}.so"
    if lib.exists():
        return lib, False
    fd, src_name = tempfile.mkstemp(prefix=f".{stem}-", suffix=".c", dir=folder)
    with os.fdopen(fd, "w") as fh:
        fh.write(source)
    tmp_lib = Path(src_name[:-2] + ".so")
    cmd = [compiler.command, *flags, "-fPIC", "-shared", src_name, "-o", str(tmp_lib), "-lm"]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    finally:
        Path(src_name).unlink(missing_ok=True)
    if proc.returncode != 0 or not tmp_lib.exists():
        tmp_lib.unlink(missing_ok=True)
        log = (proc.stdout + proc.stderr)[-400:]
        raise RuntimeError(f"C compile of {stem} failed: exit {proc.returncode}: {log}")
    os.replace(tmp_lib, lib)
    return lib, True


def load_compiled(
    source: str, stem: str, flags: Sequence[str], subdir: str
) -> tuple[ctypes.CDLL | None, str]:
    """Build (or take from the cache) and load the shared library of C ``source``.

    Parameters
    ----------
    source, stem, flags
        As :func:`shared_library`.
    subdir : str
        The cache sub-folder (:func:`memory.cache_location.artefact_dir`), e.g. ``"qp-c"``.

    Returns
    -------
    (ctypes.CDLL or None, str)
        The loaded library (its functions' ``argtypes`` still to be set by the caller) and a
        description ``"C (<compiler>, <flags>; built|cached)"``, or ``None`` and why not (no compiler,
        or the compile failed). A cache entry that does not load is rebuilt once.
    """
    compiler, why = find_compiler()
    if compiler is None:
        return None, why
    folder = artefact_dir(subdir)
    try:
        path, built = shared_library(source, stem, compiler, flags, folder)
        try:
            lib = ctypes.CDLL(str(path))
        except OSError:  # a corrupt cache entry: rebuild it once
            path.unlink(missing_ok=True)
            path, built = shared_library(source, stem, compiler, flags, folder)
            lib = ctypes.CDLL(str(path))
    except (OSError, RuntimeError) as exc:
        return None, f"{type(exc).__name__}: {exc}"
    return lib, f"C ({compiler.version}, {' '.join(flags)}; {'built' if built else 'cached'})"
