"""cvxpygen back-ends: ``cvxpygen-<solver>``, the CVXPY family's SCP with its convex model compiled to C.

Same DPP model (:class:`solvers.cvxpy.model.ConvexModel`) and the same SCP loop
(:class:`solvers.cvxpy.loop.ScpCompiledBase`) as the ``cvxpy-*`` family; only the convex solve
differs. At compile time `cvxpygen <https://github.com/cvxgrp/cvxpygen>`_ canonicalises the model
once and generates C code of the parameter → solver-data map and of the solver itself, which is
compiled into a Python extension (pybind11 + CMake, through ``pip install --target``). Per convex
solve the packed parameter vector is handed to that extension, which updates the solver's data in
place and solves — no CVXPY on the solve path.

Cache: one extension per (shape, model options, solver, the code of :mod:`solvers.cvxpy.model` and
of the source patches, the versions of CVXPY, cvxpygen and Python, the compiler; run-time settings
are not part of it), in
``<cache>/cvxpygen/rho_cpg_<sha>`` where ``<cache>`` is ``$RHO_BENCH_CACHE``, else
``$XDG_CACHE_HOME/rho-bench``, else ``~/.cache/rho-bench`` (``RHO_BENCH_NO_CACHE=1``: a temporary
folder of the process). An extension is built in a private temporary folder and renamed into place,
so concurrent workers never load a half-written one; an entry that does not load is rebuilt.
Building takes tens of seconds per shape and solver (the solver's C sources are compiled each time).

Registered (when cvxpygen and a C compiler are present): see :data:`SOLVERS`; the solvers
cvxpygen supports that are left out, and why, are in :data:`EXCLUDED` (:func:`excluded`).

The generated solver keeps one static workspace per extension: two compiled objects of the same
shape and solver share it. Every solve passes all parameters, and the first convex solve of each
sub-problem starts cold (where the solver has a warm start), so a solve does not depend on what the
other object did before.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.machinery
import importlib.util
import inspect
import io
import os
import re
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from types import ModuleType
from typing import Any

import cvxpy as cp
import numpy as np

from solvers.cache_location import artefact_dir
from solvers.cvxpy import model as cvxpy_model
from solvers.cvxpy.loop import ConvexResult, ScpCompiledBase, ScpOptions
from solvers.family_kit import BackendBase

try:  # optional dependency: without it the family registers nothing (see excluded())
    import cvxpygen
    from cvxpygen.compiler import PythonModuleCompiler
    from cvxpygen.generator import Generator

    _CVXPYGEN_ERROR = ""
except Exception as exc:  # pragma: no cover - depends on the machine
    cvxpygen = None  # type: ignore[assignment]
    _CVXPYGEN_ERROR = f"cvxpygen does not import ({type(exc).__name__}: {exc})"

__all__ = ["CpgBackend", "CpgCompiled", "SOLVERS", "EXCLUDED", "backends", "excluded"]

#: Sub-folder of the project cache holding the generated extensions.
CACHE_SUBDIR = "cvxpygen"
#: Version of the entry layout (part of the cache key).
FORMAT = "2"


@dataclass(frozen=True)
class CpgSpec:
    """How one solver is generated and driven.

    Attributes
    ----------
    kind : str
        ``"conic"`` (SOC model) or ``"qp"`` (quadratic model, polygonal step bounds), as in the
        ``cvxpy-*`` family.
    settings : dict
        Solver settings set once after loading (``set_solver_<name>`` of the extension).
    status : dict
        The solver's status (as the extension reports it, lower-cased if a string) → CVXPY status.
    margin : float
        Inward tightening (m) of every bound.
    warm : str or None
        The extension's warm-start setting (turned off for the first convex solve of a sub-problem).
    """

    kind: str
    settings: dict[str, Any] = field(default_factory=dict)
    status: dict[int | str, str] = field(default_factory=dict)
    margin: float = 1e-7
    warm: str | None = None


#: OSQP (strings of its embedded build). Its iteration cap returns ADMM's last iterate: kept as
#: "inaccurate", so the SCP loop's exact merit and feasibility rule decide whether to step there.
_OSQP_STATUS: dict[int | str, str] = {
    "solved": cp.OPTIMAL,
    "solved inaccurate": cp.OPTIMAL_INACCURATE,
    "maximum iterations reached": cp.OPTIMAL_INACCURATE,
    "primal infeasible": cp.INFEASIBLE,
    "primal infeasible inaccurate": cp.INFEASIBLE_INACCURATE,
    "dual infeasible": cp.UNBOUNDED,
    "dual infeasible inaccurate": cp.UNBOUNDED_INACCURATE,
    "run time limit reached": cp.USER_LIMIT,
    1: cp.OPTIMAL,
    2: cp.OPTIMAL_INACCURATE,
    7: cp.OPTIMAL_INACCURATE,
}
_ECOS_STATUS = {
    0: cp.OPTIMAL,
    10: cp.OPTIMAL_INACCURATE,
    1: cp.INFEASIBLE,
    2: cp.UNBOUNDED,
    -1: cp.USER_LIMIT,
}
_SCS_STATUS: dict[int | str, str] = {
    "solved": cp.OPTIMAL,
    "solved inaccurate": cp.OPTIMAL_INACCURATE,
    "solved (inaccurate - reached max_iters)": cp.OPTIMAL_INACCURATE,
    "solved (inaccurate - reached time_limit_secs)": cp.OPTIMAL_INACCURATE,
    "infeasible": cp.INFEASIBLE,
    "infeasible inaccurate": cp.INFEASIBLE_INACCURATE,
    "unbounded": cp.UNBOUNDED,
    "unbounded inaccurate": cp.UNBOUNDED_INACCURATE,
    1: cp.OPTIMAL,
    2: cp.OPTIMAL_INACCURATE,
    -2: cp.INFEASIBLE,
    -1: cp.UNBOUNDED,
}

#: The solvers registered as ``cvxpygen-<solver>`` (when cvxpygen and a compiler are present); the
#: conic solvers keep the settings of the ``cvxpy-*`` family. OSQP was built and tried (see
#: :data:`EXCLUDED`; its status map and ρ reset stay below, for when its embedded build is
#: deterministic): ``CpgSpec("qp", {"eps_abs": 1e-7, "eps_rel": 1e-7, "max_iter": 20000},
#: _OSQP_STATUS, margin=1e-6, warm="warm_starting")``.
SOLVERS: dict[str, CpgSpec] = {
    "ECOS": CpgSpec("conic", {}, _ECOS_STATUS),
    "SCS": CpgSpec(
        "conic",
        # cvxpygen's SCS defaults leave Anderson acceleration off; SCS's own default is 10
        {"eps_abs": 1e-8, "eps_rel": 1e-8, "max_iters": 20000, "verbose": 0, "acceleration_lookback": 10},
        _SCS_STATUS,
        5e-7,
        "warm_start",
    ),
}
#: Solvers cvxpygen supports that are not registered here, with the reason.
EXCLUDED: dict[str, str] = {
    "OSQP": "built and tried: the embedded OSQP's answer to a sub-problem depends on the solves before it "
    "(the conformance test's same-question-same-answer fails in a fresh session even with warm starting "
    "off and rho reset), and it needed 18-29 s per plan at eps 1e-7 (no polishing in the embedded build)",
    "CLARABEL": "cvxpygen builds Clarabel.cpp, which needs Eigen3 (libeigen3-dev) for CMake and a Rust "
    "toolchain; not installed here",
    "QOCO": "not built here: no other family drives QOCO (no cvxpy-qoco or qp-qoco to compare the "
    "generated solver with), and each build costs ~25 s of CPU in every fresh test session",
    "PDAQP": "explicit (multi-parametric) QP: cvxpygen starts Julia to pre-solve it",
}


# ---------------------------------------------------------------------------------------------
# Availability
# ---------------------------------------------------------------------------------------------
@lru_cache(maxsize=1)
def _toolchain() -> str:
    """Empty if cvxpygen can build here, else why not."""
    if cvxpygen is None:
        return _CVXPYGEN_ERROR
    missing = [t for t in ("cmake",) if shutil.which(t) is None and not _python_cmake()]
    cc = os.environ.get("CC") or next((c for c in ("cc", "gcc", "clang") if shutil.which(c)), "")
    cxx = os.environ.get("CXX") or next((c for c in ("c++", "g++", "clang++") if shutil.which(c)), "")
    if not cc:
        missing.append("a C compiler")
    if not cxx:
        missing.append("a C++ compiler")
    return f"cvxpygen needs {', '.join(missing)}" if missing else ""


def _python_cmake() -> bool:
    return importlib.util.find_spec("cmake") is not None


def excluded() -> dict[str, str]:
    """``cvxpygen-<solver>`` names that are not registered here, with the reason."""
    why = _toolchain()
    out = {f"cvxpygen-{s.lower()}": why for s in SOLVERS} if why else {}
    out.update({f"cvxpygen-{s.lower()}": r for s, r in EXCLUDED.items()})
    return out


# ---------------------------------------------------------------------------------------------
# Building and loading the extension
# ---------------------------------------------------------------------------------------------
def cache_dir() -> Path:
    """The folder of generated extensions (:func:`solvers.cache_location.artefact_dir`)."""
    return artefact_dir(CACHE_SUBDIR)


@lru_cache(maxsize=1)
def _compiler_banner() -> str:
    cc = os.environ.get("CC") or "cc"
    try:
        out = subprocess.run([cc, "--version"], capture_output=True, text=True, timeout=30).stdout
    except (OSError, subprocess.SubprocessError):
        return cc
    return (out.strip().splitlines() or [cc])[0]


def _key(model_args: tuple, solver: str) -> str:
    """The cache key (settings are not part of it: they are set at run time)."""
    parts = [
        FORMAT,
        repr(model_args),
        solver,
        inspect.getsource(cvxpy_model),
        cp.__version__,
        getattr(cvxpygen, "__version__", "") or _dist_version("cvxpygen"),
        _compiler_banner(),
        sys.version.split()[0],
    ]
    parts.append(inspect.getsource(_patch_sources))
    if solver in SOURCE_PATCHES:
        parts.append(repr(SOURCE_PATCHES[solver]))
    return hashlib.sha256("\n".join(parts).encode("utf-8")).hexdigest()[:24]


def _dist_version(name: str) -> str:
    import importlib.metadata

    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        return ""


#: C added to the generated code of a solver (function, declaration, binding), part of the cache key.
#: OSQP adapts ρ during a solve and keeps it (and its factorisation) for the next one, so a solve
#: would depend on the previous one; ``reset_rho`` puts ρ back to its set-up value (OSQP's default
#: ``OSQP_RHO``, which cvxpygen's set-up uses; ``settings->rho`` holds the adapted value), called at
#: the start of every sub-problem solve.
SOURCE_PATCHES: dict[str, tuple[str, str, str]] = {
    "OSQP": (
        "\nvoid rho_cpg_reset_rho(){\n  osqp_update_rho(&solver, OSQP_RHO);\n}\n",
        "    void rho_cpg_reset_rho();\n",
        '    m.def("reset_rho", &rho_cpg_reset_rho);\n',
    )
}


def _patch_sources(code: Path, name: str, solver: str) -> None:
    """Give the generated extension the module name ``name`` instead of ``cpg_module`` (CPython
    keeps one single-phase extension module per name, so every shape's extension needs its own),
    and add the solver's :data:`SOURCE_PATCHES`."""
    cmake = code / "CMakeLists.txt"
    text = cmake.read_text()
    for head in (
        "pybind11_add_module(",
        "target_include_directories(",
        "target_link_libraries(",
        "install(TARGETS ",
    ):
        text = text.replace(head + "cpg_module", head + name)
    cmake.write_text(text)
    src = code / "cpp" / "src" / "cpg_module.cpp"
    text = src.read_text().replace("PYBIND11_MODULE(cpg_module,", f"PYBIND11_MODULE({name},")
    patch = SOURCE_PATCHES.get(solver)
    if patch is not None:
        c_fn, decl, binding = patch
        solve_c = code / "c" / "src" / "cpg_solve.c"
        solve_c.write_text(solve_c.read_text() + c_fn)
        text = text.replace('extern "C" {\n', 'extern "C" {\n' + decl, 1)
        solve_def = re.compile(r'\n    m\.def\("solve", &\w*solve_cpp\);\n')  # prefixed name
        text, found = solve_def.subn(lambda mt: mt.group(0) + binding, text, count=1)
        if not found:
            raise RuntimeError(f"cvxpygen: the generated binding of {solver} has no solve() to extend")
    src.write_text(text)


def _load(entry: Path) -> ModuleType | None:
    """The extension module in ``entry`` (named as the folder), or None."""
    name = entry.name
    libs = sorted(entry.glob(f"{name}*.so")) + sorted(entry.glob(f"{name}*.pyd"))
    if not libs:
        return None
    try:
        loader = importlib.machinery.ExtensionFileLoader(name, str(libs[0]))
        spec = importlib.util.spec_from_file_location(name, str(libs[0]), loader=loader)
        if spec is None:
            return None
        module = importlib.util.module_from_spec(spec)
        loader.exec_module(module)
        module.solve  # noqa: B018 - the entry points must be there
    except Exception:
        return None
    return module


def build_or_load(model: cvxpy_model.ConvexModel, model_args: tuple, solver: str) -> ModuleType:
    """The compiled extension of ``model`` for ``solver`` (from the cache, else generated and built).

    Raises
    ------
    RuntimeError
        If cvxpygen fails (its output's tail in the message).
    """
    digest = _key(model_args, solver)
    folder = cache_dir()
    folder.mkdir(parents=True, exist_ok=True)
    name = f"rho_cpg_{digest}"
    final = folder / name
    if final.is_dir():
        module = _load(final)
        if module is not None:
            return module
        shutil.rmtree(final, ignore_errors=True)  # corrupt or half-removed entry: rebuild
    work = Path(tempfile.mkdtemp(prefix=".build-", dir=folder))
    log = io.StringIO()
    cwd = os.getcwd()
    try:
        os.chdir(work)  # cvxpygen writes code_dir relative to the working directory
        with contextlib.redirect_stdout(log):
            Generator(solver=solver, prefix=f"r{digest[:12]}").generate(
                model.problem, code_dir=name, wrapper=False
            )
            _patch_sources(work / name, name, solver)
            env_level = os.environ.get("CMAKE_BUILD_PARALLEL_LEVEL")
            os.environ.setdefault("CMAKE_BUILD_PARALLEL_LEVEL", str(os.cpu_count() or 1))
            try:
                PythonModuleCompiler(problem=model.problem, code_dir=name).compile()
            finally:
                if env_level is None:
                    os.environ.pop("CMAKE_BUILD_PARALLEL_LEVEL", None)
        built = work / name
        if _load(built) is None:
            raise RuntimeError(f"cvxpygen built no loadable extension for {solver}: {log.getvalue()[-600:]}")
        for sub in ("c", "cpp"):  # sources and CMake build trees are not needed to load it
            shutil.rmtree(built / sub, ignore_errors=True)
        try:
            os.replace(built, final)
        except OSError:  # another worker put its (equal) entry there first
            pass
    except RuntimeError:
        raise
    except Exception as exc:
        raise RuntimeError(
            f"cvxpygen failed for {solver}: {type(exc).__name__}: {exc}; {log.getvalue()[-600:]}"
        ) from exc
    finally:
        os.chdir(cwd)
        shutil.rmtree(work, ignore_errors=True)
    module = _load(final)
    if module is None:
        raise RuntimeError(f"the cvxpygen extension {final} does not load")
    return module


# ---------------------------------------------------------------------------------------------
# The back-end
# ---------------------------------------------------------------------------------------------
class CpgCompiled(ScpCompiledBase):
    """A sub-problem shape's convex model generated as C by cvxpygen; :meth:`solve` runs the SCP loop.

    Attributes
    ----------
    name : str
        Back-end name, e.g. ``"cvxpygen-osqp"``.
    build_time_s : float
        Time (s) to build the model and generate, compile and load the extension (or load it from
        the cache).
    form : str
        ``"C (cvxpygen <version>, ...)"``.
    """

    def _setup(self) -> None:
        spec = SOLVERS[self.solver]
        self.kind, self.default_margin, self.spec = spec.kind, spec.margin, spec
        self.settings = {**spec.settings, **self.options.solver_options}

    def _prepare(self) -> None:
        mdl, opt = self.model, self.options
        self._dummy_values()
        args = (
            mdl.kind,
            mdl.m,
            self.subproblem.shape.n_circles,
            opt.obstacles_per_segment,
            mdl.p,
            mdl.penalty,
        )
        self._module = module = build_or_load(mdl, args, self.solver)
        prefix = f"r{_key(args, self.solver)[:12]}_"
        self._upd = getattr(module, prefix + "cpg_updated")()
        self._upd.theta = True
        self._par = getattr(module, prefix + "cpg_params")()
        self._apply_settings(warm=True)
        self._first = True
        self.form = f"C (cvxpygen {_dist_version('cvxpygen')}, {self.solver})"

    def _apply_settings(self, warm: bool) -> None:
        m = self._module
        m.set_solver_default_settings()
        for key, value in self.settings.items():
            setter = getattr(m, f"set_solver_{key}", None)
            if setter is None:
                raise ValueError(f"solver_options: {self.solver} (cvxpygen) has no setting {key!r}")
            setter(value)
        if self.spec.warm is not None:
            getattr(m, f"set_solver_{self.spec.warm}")(warm)

    def _start(self) -> None:
        self._first = True
        # the extension's solver is global C state, shared by every compiled object of one shape:
        # put its settings back before each sub-problem so that no other object's choices leak in
        self._apply_settings(warm=True)
        reset = getattr(self._module, "reset_rho", None)
        if reset is not None:
            reset()

    def _cpg_solve(self) -> Any:
        """One call of the generated solver at the model's current parameter vector."""
        if self.spec.warm is not None and self._first:
            getattr(self._module, f"set_solver_{self.spec.warm}")(False)
        self._par.theta = self.model.pack.buf.tolist()
        res = self._module.solve(self._upd, self._par)
        if self.spec.warm is not None and self._first:
            getattr(self._module, f"set_solver_{self.spec.warm}")(True)
        self._first = False
        return res

    def _convex_solve(self) -> ConvexResult:
        res = self._cpg_solve()
        info = res.cpg_info
        code = info.status
        key = code.strip().lower() if isinstance(code, str) else int(code)
        status = self.spec.status.get(key, cp.SOLVER_ERROR)
        if status not in cp.settings.SOLUTION_PRESENT:
            return ConvexResult(None, status, float("nan"), float(info.time))
        m = self.n - 1
        W = np.asarray(res.cpg_prim.W, dtype=float).reshape((m, 2), order="F")
        sigma = float(np.asarray(res.cpg_prim.sigma, dtype=float).reshape(()))
        if not (np.isfinite(W).all() and np.isfinite(sigma)):
            return ConvexResult(None, cp.SOLVER_ERROR, float("nan"), float(info.time))
        return ConvexResult(W, status, self.model.objective_value(W, sigma), float(info.time))


class CpgBackend(BackendBase):
    """``cvxpygen-<solver>``: the CVXPY family's SCP with the convex model compiled by cvxpygen.

    Parameters
    ----------
    solver : str
        A key of :data:`SOLVERS` (any case).
    **options
        Fields of :class:`solvers.cvxpy.loop.ScpOptions` (``solver_options`` are the generated
        solver's settings, ``set_solver_<name>``).
    """

    family = "cvxpygen"
    Options = ScpOptions
    Compiled = CpgCompiled

    def check_solver(self, solver: str) -> str:
        solver = solver.upper()
        if solver in EXCLUDED:
            raise ValueError(f"solver: {solver} is not supported here: {EXCLUDED[solver]}")
        if solver not in SOLVERS:
            raise ValueError(f"solver: unknown cvxpygen solver {solver!r}; supported: {sorted(SOLVERS)}")
        return solver


def backends() -> dict[str, Callable[..., CpgBackend]]:
    """Factories of the ``cvxpygen-<solver>`` back-ends (none without cvxpygen or a compiler)."""
    if _toolchain():
        return {}
    return {
        f"cvxpygen-{s.lower()}": (lambda solver=s, **options: CpgBackend(solver, **options)) for s in SOLVERS
    }
