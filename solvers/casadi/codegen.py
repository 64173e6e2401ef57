"""CasADi-family internal: SX functions generated as C, compiled by the system compiler, cached on disk.

Used only by :mod:`solvers.casadi.nlp` (and so by the ``casadi-*`` back-ends of
:mod:`solvers.casadi.backend`, option ``compiled``).

:func:`compile_functions` turns expanded SX :class:`casadi.Function` objects into
``casadi.external`` functions loaded from a shared library. One library per function: its C code
comes from :class:`casadi.CodeGenerator` (a fraction of a second), and the library's file name is
the SHA-256 of that code, the CasADi version, the compiler's ``--version`` banner and the flags, so
a changed shape, formulation, CasADi or compiler misses every older entry. Missing libraries are
compiled concurrently (one compiler process each). Writes go to a temporary file in the cache folder
and are ``os.replace``-d into place, so concurrent workers see either no library or a whole one; a
library that fails to load is rebuilt.

Location: ``<cache>/casadi-c`` where ``<cache>`` is ``$RHO_BENCH_CACHE`` if set, else
``$XDG_CACHE_HOME/rho-bench``, else ``~/.cache/rho-bench`` (the project's cache conventions, read
here from the environment because ``solvers`` does not import ``rho_bench``); with
``RHO_BENCH_NO_CACHE=1`` the libraries go to a temporary folder of the process. The compiler is
found by :func:`solvers.c_compiler.find_compiler` (``$CC``, else ``cc``, ``gcc``, ``clang``),
re-exported here.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import tempfile
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import casadi as ca

from solvers.c_compiler import Compiler, find_compiler
from solvers.cache_location import artefact_dir

__all__ = [
    "CACHE_SUBDIR",
    "ENV_CODEGEN",
    "DEFAULT_FLAGS",
    "Compiler",
    "CodegenReport",
    "cache_dir",
    "codegen_enabled_by_env",
    "find_compiler",
    "compile_functions",
]

#: Sub-folder of the project cache holding the compiled libraries.
CACHE_SUBDIR = "casadi-c"
#: Environment variable: ``0``/``no``/``false``/``off`` makes ``compiled=None`` (auto) mean interpreted.
ENV_CODEGEN = "RHO_BENCH_CASADI_CODEGEN"
#: Compiler flags of the generated code. ``-O1``: the generated functions are one long basic block
#: each, on which ``-O2`` costs twice the compile time for no speed (measured on the random-map shape).
DEFAULT_FLAGS: tuple[str, ...] = ("-O1",)
_FALSE = {"0", "no", "false", "off"}


@dataclass(frozen=True)
class CodegenReport:
    """What :func:`compile_functions` did.

    Attributes
    ----------
    compiler : Compiler
    flags : tuple of str
    built : int
        Libraries compiled now (the others came from the cache).
    cached : int
        Libraries found in the cache.
    compile_time_s : float
        Wall time (s) of code generation, compiling and loading.
    folder : str
        Where the libraries live.
    """

    compiler: Compiler
    flags: tuple[str, ...]
    built: int
    cached: int
    compile_time_s: float
    folder: str

    def describe(self) -> str:
        """One line for a result row, e.g. ``"C (cc 12.2.0, -O1; 5 cached)"``."""
        what = ", ".join(
            s
            for s in (
                f"{self.built} built" if self.built else "",
                f"{self.cached} cached" if self.cached else "",
            )
            if s
        )
        return f"C ({self.compiler.version}, {' '.join(self.flags)}; {what})"


def codegen_enabled_by_env() -> bool:
    """False if :data:`ENV_CODEGEN` is set to a false value (what ``compiled=None`` then means)."""
    return os.environ.get(ENV_CODEGEN, "").strip().lower() not in _FALSE


def cache_dir() -> Path:
    """The folder of compiled libraries (:func:`solvers.cache_location.artefact_dir`)."""
    return artefact_dir(CACHE_SUBDIR)


def _generate(function: ca.Function, reverse: bool, extra: str = "") -> str:
    cg = ca.CodeGenerator("rho_codegen.c", {"with_header": False})
    cg.add(function)
    if reverse:  # CasADi's external finds it by its name (adj1_<name>) and differentiates with it
        cg.add(function.reverse(1))
    return cg.dump() + extra


def _load(name: str, path: Path) -> ca.Function | None:
    try:
        return ca.external(name, str(path))
    except Exception:  # unreadable or corrupt library: rebuilt by the caller
        return None


def compile_functions(
    functions: Sequence[ca.Function],
    compiler: Compiler,
    flags: Sequence[str] = DEFAULT_FLAGS,
    folder: Path | None = None,
    reverse: Sequence[str] = (),
    wrappers: Mapping[str, tuple[str, str, tuple[str, ...]]] | None = None,
) -> tuple[list[ca.Function], CodegenReport]:
    """``casadi.external`` twins of ``functions`` (same names, inputs, outputs and sparsity).

    Parameters
    ----------
    functions : sequence of casadi.Function
        Functions that CasADi can generate as C (SX, or MX without callbacks), with names unique
        within the process (the library exports that name).
    compiler : Compiler
        From :func:`find_compiler`.
    flags : sequence of str
        Compiler flags (part of the cache key).
    folder : Path, optional
        Cache folder; default :func:`cache_dir`.
    reverse : sequence of str
        Names of the functions whose first-order reverse derivative goes into their library too, so
        that CasADi can differentiate the external (e.g. for a derivative a solver builds but the
        caller does not supply).
    wrappers : mapping, optional
        Function name → ``(export, C code, link arguments)``: the C code is appended to that
        function's generated file (it may call the generated function), the library is linked with
        the arguments (part of the cache key) and the external loaded is ``export`` instead (e.g.
        :func:`solvers.casadi.hessian_clip.clip_source`).

    Raises
    ------
    RuntimeError
        If the compiler fails on the generated code (the message holds its output's tail).
    """
    t0 = time.perf_counter()
    flags = tuple(flags)
    folder = cache_dir() if folder is None else Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    out: list[ca.Function | None] = [None] * len(functions)
    jobs: list[tuple[int, Path, Path, subprocess.Popen]] = []
    cached = 0
    wrappers = dict(wrappers or {})
    export = [wrappers.get(f.name(), (f.name(), "", ()))[0] for f in functions]
    for i, f in enumerate(functions):
        _, extra, link = wrappers.get(f.name(), ("", "", ()))
        code = _generate(f, f.name() in reverse, extra)
        key = "\n".join([ca.__version__, compiler.version, " ".join(flags), " ".join(link), f.name(), code])
        digest = hashlib.sha256(key.encode("utf-8")).hexdigest()[:32]
        lib = folder / f"{export[i]}-{digest}.so"
        if lib.exists():
            loaded = _load(export[i], lib)
            if loaded is not None:
                out[i] = loaded
                cached += 1
                continue
        fd, src_name = tempfile.mkstemp(prefix=f".{f.name()}-", suffix=".c", dir=folder)
        with os.fdopen(fd, "w") as fh:
            fh.write(code)
        tmp_lib = Path(src_name[:-2] + ".so")
        cmd = [compiler.command, *flags, "-fPIC", "-shared", src_name, "-o", str(tmp_lib), *link, "-lm"]
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        jobs.append((i, lib, tmp_lib, proc))
    errors = []
    for i, lib, tmp_lib, proc in jobs:
        log, _ = proc.communicate()
        src = Path(str(tmp_lib)[:-3] + ".c")
        src.unlink(missing_ok=True)
        if proc.returncode != 0 or not tmp_lib.exists():
            tmp_lib.unlink(missing_ok=True)
            errors.append(f"{functions[i].name()}: exit {proc.returncode}: {log[-400:]}")
            continue
        os.replace(tmp_lib, lib)
        loaded = _load(export[i], lib)
        if loaded is None:
            errors.append(f"{functions[i].name()}: the compiled library {lib} does not load")
            continue
        out[i] = loaded
    if errors:
        raise RuntimeError("C compile failed: " + " | ".join(errors))
    report = CodegenReport(compiler, flags, len(jobs), cached, time.perf_counter() - t0, str(folder))
    return [f for f in out if f is not None], report
