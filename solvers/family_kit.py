"""The template kit every built-in back-end family is built from (the contract is :mod:`solvers.contract`).

* :class:`BackendBase` — ``XBackend(solver: str, **options)``: checks ``solver``
  (:meth:`BackendBase.check_solver`) and builds the family's *frozen* options dataclass
  (:attr:`BackendBase.Options`) with :func:`make_options` (unknown key → ``ValueError`` naming it
  and the allowed ones; a wrong type or value → ``TypeError``/``ValueError`` naming the field, see
  the ``check_*`` helpers); ``compile(subproblem)`` returns ``Compiled(backend, subproblem)``.
* :class:`CompiledBase` — times the family's ``_build()`` into ``build_time_s``; ``solve`` validates
  the parameters, answers the degenerate ``length_max == 0`` sub-problem itself, and runs the
  family's ``_solve(params, warm_start, t0)`` under :func:`guarded_solve`.
* :func:`finish` — the only way a family builds its :class:`~solvers.contract.SubSolution`: it stops
  the clock and takes cost and violation of the returned point from ``SubProblem.evaluate`` (the
  formulation); :class:`SolveClock` times the solver calls and exact checks it reports.
* :class:`WarmMemory` — solver state carried from one solve to the next (multipliers) replayed for
  a repeated ``(params, warm_start)``, so one compiled object answers the same question the same way.
* :func:`silence_highs_banner` — keeps HiGHS's start-up banner off stdout (every family that drives
  HiGHS calls it once).
"""

from __future__ import annotations

import dataclasses
import os
import sys
import time
from collections import OrderedDict
from collections.abc import Callable, Mapping
from types import MappingProxyType
from typing import Any, ClassVar, TypeVar

import numpy as np
from numpy.typing import NDArray

from formulations.subproblem import Params, SubProblem
from solvers.contract import SUCCESS_STATUSES, SubSolution

__all__ = [
    "BackendBase",
    "CompiledBase",
    "WarmMemory",
    "make_options",
    "check_int",
    "check_float",
    "check_bool",
    "check_choice",
    "check_mapping",
    "freeze",
    "finish",
    "failed",
    "guarded_solve",
    "prepare_warm_start",
    "SolveClock",
    "silence_highs_banner",
]


class SolveClock:
    """Accumulates the time a family spends in its solver's calls and in exact checks (s).

    A family creates one per solve, wraps each solver call in ``with clock.solver():`` (adding the
    solver's self-reported time to :attr:`own_s` when it has one) and each in-loop exact check in
    ``with clock.check():``, and passes it to :func:`finish`, which copies the totals into the
    :class:`SubSolution`. Costs two ``perf_counter`` calls per block.

    Attributes
    ----------
    solver_s : float
        Wall time inside solver calls (s).
    own_s : float
        Time the solver reported for itself (s), NaN until one is added.
    check_s : float
        Wall time of in-loop exact checks (s).
    calls : int
        Solver calls timed.
    refused : list of str
        One line per solver call whose data update the solver refused (see
        :attr:`SubSolution.refused_updates`), added by the family with :meth:`add_refusal`.
    """

    __slots__ = ("solver_s", "own_s", "check_s", "calls", "refused", "_t")

    def __init__(self) -> None:
        self.solver_s = 0.0
        self.own_s = float("nan")
        self.check_s = 0.0
        self.calls = 0
        self.refused: list[str] = []
        self._t = 0.0

    def add_refusal(self, what: str) -> None:
        """Record a solver call whose data update was refused (``what`` says how)."""
        self.refused.append(what)

    def add_own(self, seconds: float) -> None:
        """Add a self-reported solver time (s); NaN or negative values are ignored."""
        if seconds >= 0.0:  # False for NaN
            self.own_s = seconds if self.own_s != self.own_s else self.own_s + seconds

    def solver(self) -> _Block:
        """Context manager timing one solver call into :attr:`solver_s`."""
        return _Block(self, "solver_s", True)

    def check(self) -> _Block:
        """Context manager timing one exact check into :attr:`check_s`."""
        return _Block(self, "check_s", False)


class _Block:
    __slots__ = ("clock", "attr", "count", "t0")

    def __init__(self, clock: SolveClock, attr: str, count: bool) -> None:
        self.clock, self.attr, self.count, self.t0 = clock, attr, count, 0.0

    def __enter__(self) -> _Block:
        self.t0 = time.perf_counter()
        return self

    def __exit__(self, *exc: object) -> None:
        c = self.clock
        setattr(c, self.attr, getattr(c, self.attr) + time.perf_counter() - self.t0)
        if self.count:
            c.calls += 1


def finish(
    subproblem: SubProblem,
    params: Params,
    x: NDArray[np.float64] | None,
    status: str,
    iterations: int,
    t0: float,
    build_time_s: float,
    message: str = "",
    tol: float = 1e-6,
    clock: SolveClock | None = None,
    evaluated: tuple[float, float] | None = None,
) -> SubSolution:
    """Build a :class:`SubSolution`: stop the clock started at ``t0`` (``time.perf_counter()``),
    then take the cost and the exact violation of ``x`` from ``SubProblem.evaluate``, or from
    ``evaluated`` when the family has just evaluated them exactly at ``x``.

    Parameters
    ----------
    x : ndarray, shape (nx,), or None
        The returned point (m); None or a wrong size or non-finite vector means "no point".
    status : str
        The family's status (:data:`solvers.contract.SUB_STATUSES`). A success claim at a point
        that fails the exact check is kept as the solver said (``success`` will be False); a missing
        or non-finite ``x`` turns a success claim into ``solver_error``.
    tol : float
        Exact-check tolerance (m).
    clock : SolveClock, optional
        The family's solver and check times for this solve (:class:`SubSolution` profile fields).
    evaluated : (float, float), optional
        ``(cost, violation)`` of ``x`` (m, m) that the family computed with the formulas of
        ``SubProblem.evaluate`` (eq. 31 and the exact step, length, bounds and segment-clearance
        excesses) while accepting ``x``; used instead of a second evaluation when ``x`` is a
        finite ``(nx,)`` vector. Ours: the sequential QP's compiled kernels evaluate every
        accepted iterate exactly, so repeating it here only cost time
        (``tests/test_qp_kernels.py`` holds the two to 1e-12 m; the planner's whole-path check
        stays ``SubProblem``-independent and exact).
    """
    solve_time = time.perf_counter() - t0
    nx = subproblem.nx
    if x is None:
        xa = np.full(nx, np.nan)
    else:
        xa = np.asarray(x, dtype=float).reshape(-1)
        if xa.shape != (nx,):
            xa = np.full(nx, np.nan)
            message = message or f"solver returned a vector of the wrong size ({np.size(x)} != {nx})"
    t_check = time.perf_counter()
    if evaluated is not None and np.isfinite(xa).all():
        cost, viol = evaluated
    else:
        cost, viol = subproblem.evaluate(xa, params)
    final_check = time.perf_counter() - t_check
    feasible = bool(viol <= tol)
    if not np.isfinite(xa).all() and status in SUCCESS_STATUSES:
        status = "solver_error"
        message = message or "solver returned no finite point"
    refused = clock.refused if clock is not None else []
    if refused:
        note = (
            f"{len(refused)} solver call(s) refused the warm-start data update ({refused[0]}); "
            "their stale answers were discarded and the models solved again cold"
        )
        message = f"{message}; {note}" if message else note
    return SubSolution(
        x=xa,
        waypoints=subproblem.waypoints(xa, params),
        cost=float(cost),
        status=status,
        iterations=int(iterations),
        solve_time_s=solve_time,
        build_time_s=build_time_s,
        violation=float(viol),
        feasible=feasible,
        message=message,
        solver_time_s=clock.solver_s if clock is not None else 0.0,
        solver_own_time_s=clock.own_s if clock is not None else float("nan"),
        check_time_s=(clock.check_s if clock is not None else 0.0) + final_check,
        final_check_time_s=final_check,
        solver_calls=clock.calls if clock is not None else 0,
        refused_updates=len(refused),
    )


def failed(
    subproblem: SubProblem, params: Params, t0: float, build_time_s: float, exc: BaseException
) -> SubSolution:
    """A ``solver_error`` :class:`SubSolution` for a solver that raised ``exc``."""
    return finish(
        subproblem, params, None, "solver_error", 0, t0, build_time_s, f"{type(exc).__name__}: {exc}"
    )


def guarded_solve(
    subproblem: SubProblem,
    params: Params,
    build_time_s: float,
    body: Callable[[float], SubSolution],
) -> SubSolution:
    """Validate ``params`` (ValueError propagates), start the clock, run ``body(t0)``, and turn any
    other exception into a ``solver_error`` solution with the message kept."""
    subproblem.validate(params)
    t0 = time.perf_counter()
    try:
        return body(t0)
    except Exception as exc:  # solver trouble is a status, never an uncaught exception
        return failed(subproblem, params, t0, build_time_s, exc)


def prepare_warm_start(
    subproblem: SubProblem, params: Params, warm_start: NDArray[np.float64] | None
) -> NDArray[np.float64]:
    """``warm_start`` as a float ``(nx,)`` copy, or the formulation's initial guess when it is None,
    of the wrong size, or not finite."""
    if warm_start is not None:
        w = np.asarray(warm_start, dtype=float).reshape(-1)
        if w.shape == (subproblem.nx,) and np.isfinite(w).all():
            return w.copy()
    return subproblem.initial_guess(params)


# ---- options: frozen dataclasses built from keyword arguments -------------------------------
O = TypeVar("O")


def make_options(cls: type[O], options: Mapping[str, object], owner: str) -> O:
    """``cls(**options)`` for a (frozen) options dataclass, refusing unknown keys.

    Raises
    ------
    ValueError
        For a key that is not a field of ``cls`` (the message names it and lists the allowed
        ones), or a bad value (raised by ``cls`` itself, naming the field).
    TypeError
        For a value of the wrong type (raised by ``cls``, naming the field).
    """
    allowed = [f.name for f in dataclasses.fields(cls)]  # type: ignore[arg-type]
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        raise ValueError(f"options: unknown {owner} option(s) {unknown}; allowed: {allowed}")
    return cls(**options)


def _is_real(v: object) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))


def check_int(name: str, v: object, lo: int | None = None) -> int:
    """``v`` as an int ≥ ``lo``; ``TypeError`` if it is not an integer, ``ValueError`` if too small."""
    if not _is_real(v) or int(v) != v:  # type: ignore[call-overload]
        raise TypeError(f"{name}: must be an integer, got {v!r}")
    if lo is not None and v < lo:  # type: ignore[operator]
        raise ValueError(f"{name}: must be an integer >= {lo}, got {v}")
    return int(v)  # type: ignore[call-overload]


def check_float(
    name: str, v: object, lo: float | None = None, strict: bool = False, none: bool = False, unit: str = ""
) -> float | None:
    """``v`` as a finite float (``> lo`` if ``strict`` else ``≥ lo``), or None if ``none`` allows it.

    ``TypeError`` if it is not a real number, ``ValueError`` if not finite or out of range.
    """
    if v is None and none:
        return None
    if not _is_real(v):
        raise TypeError(f"{name}: must be a real number{' or None' if none else ''}, got {v!r}")
    f = float(v)  # type: ignore[arg-type]
    bad = not np.isfinite(f) or (lo is not None and (f <= lo if strict else f < lo))
    if bad:
        rule = "finite" if lo is None else f"finite and {'>' if strict else '>='} {lo}"
        raise ValueError(f"{name}: must be {rule}{(' ' + unit) if unit else ''}, got {v}")
    return f


def check_bool(name: str, v: object) -> bool:
    """``v`` if it is a bool (numpy's too), else ``TypeError``."""
    if not isinstance(v, (bool, np.bool_)):
        raise TypeError(f"{name}: must be True or False, got {v!r}")
    return bool(v)


def check_choice(name: str, v: object, choices: tuple[object, ...]) -> object:
    """``v`` if it is one of ``choices``, else ``ValueError`` listing them."""
    if v not in choices:
        raise ValueError(f"{name}: must be one of {choices}, got {v!r}")
    return v


def check_mapping(name: str, v: object) -> Mapping[str, Any]:
    """A read-only copy of the mapping ``v`` (string keys), else ``TypeError``."""
    if not isinstance(v, Mapping):
        raise TypeError(f"{name}: must be a dict, got {type(v).__name__}")
    if not all(isinstance(k, str) for k in v):
        raise TypeError(f"{name}: keys must be strings, got {list(v)}")
    return MappingProxyType(dict(v))


def freeze(obj: object, name: str, value: object) -> None:
    """Set a field of a frozen dataclass from its ``__post_init__`` (a normalised value)."""
    object.__setattr__(obj, name, value)


# ---- the back-end template ---------------------------------------------------------------------
class BackendBase:
    """``XBackend(solver, **options)``: a named route ``f"{family}-{solver}"`` with frozen options.

    A family sets the class attributes and, if its solver names need it, overrides
    :meth:`check_solver`.

    Parameters
    ----------
    solver : str
        The family's solver (``"daqp"``, ``"ipopt"``, ``"CLARABEL"``, ...).
    **options
        Fields of :attr:`Options` (unknown keys raise ``ValueError``).
    """

    #: Registry prefix without the dash (``"qp"``, ``"casadi"``, ``"cvxpy"``).
    family: ClassVar[str] = ""
    #: The frozen options dataclass.
    Options: ClassVar[type]
    #: The compiled class, called as ``Compiled(backend, subproblem)``.
    Compiled: ClassVar[type[CompiledBase]]

    def __init__(self, solver: str, **options: object) -> None:
        if not isinstance(solver, str):
            raise TypeError(f"solver: must be a string, got {type(solver).__name__}")
        self.solver = self.check_solver(solver)
        self.name = f"{self.family}-{self.solver.lower()}"
        self.options = make_options(self.Options, options, self.name)

    def check_solver(self, solver: str) -> str:
        """The normalised solver name; ``ValueError`` (listing the choices) if unsupported."""
        return solver

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.solver!r}, {self.options})"

    def compile(self, subproblem: SubProblem) -> CompiledBase:
        """Build what solving sub-problems of ``subproblem.shape`` needs (untimed by the caller)."""
        return self.Compiled(self, subproblem)


class CompiledBase:
    """A :class:`BackendBase` compiled for one shape: ``Compiled(backend, subproblem)``.

    A family implements ``_build()`` (called once, timed into :attr:`build_time_s`) and
    ``_solve(params, warm_start, t0) -> SubSolution`` (ending in :func:`finish`).

    Attributes
    ----------
    backend : BackendBase
    name : str
        The back-end's registry name.
    subproblem : SubProblem
    options : frozen dataclass
        The back-end's options.
    build_time_s : float
        Compile time (s).
    form : str
        How this object evaluates the sub-problem when the family has more than one way (e.g.
        ``"C (gcc ..., -O1; 5 cached)"`` or ``"interpreted (no C compiler: ...)"`` for CasADi);
        empty when it has one. Stored in a result row's ``backend_form``.
    """

    form: str = ""

    def __init__(self, backend: BackendBase, subproblem: SubProblem) -> None:
        if not isinstance(subproblem, SubProblem):
            raise ValueError(
                f"subproblem: expected a formulations.SubProblem, got {type(subproblem).__name__}"
            )
        t0 = time.perf_counter()
        self.backend = backend
        self.name = backend.name
        self.solver = backend.solver
        self.subproblem = subproblem
        self.options = backend.options
        self._build()
        self.build_time_s = time.perf_counter() - t0

    def _build(self) -> None:
        """Family hook: build solver objects for ``self.subproblem.shape``."""

    def reset(self) -> None:
        """Forget the state carried from one solve to the next (multipliers, the last point), so
        that what follows does not depend on earlier solves; the RHO planner calls it when a plan
        starts, which makes a plan independent of the plans before it."""
        self._reset()

    def _reset(self) -> None:
        """Family hook of :meth:`reset` (nothing to forget by default)."""

    def solve(self, params: Params, warm_start: NDArray[np.float64] | None = None) -> SubSolution:
        """Solve for ``params`` from ``warm_start`` ``(nx,)`` (m) or the formulation's initial guess.

        Raises ``ValueError`` for bad ``params`` only; solver trouble is a status.
        """
        return guarded_solve(
            self.subproblem, params, self.build_time_s, lambda t0: self._dispatch(params, warm_start, t0)
        )

    def _dispatch(self, params: Params, warm_start: NDArray[np.float64] | None, t0: float) -> SubSolution:
        if params.length_max <= 0.0:
            return self._pinned(params, t0, "length_max = 0: every waypoint stays at wp_1")
        return self._solve(params, warm_start, t0)

    def _pinned(self, params: Params, t0: float, message: str) -> SubSolution:
        """Every waypoint at ``wp_1``: the only point of a zero-length sub-path (``optimal`` when
        ``length_max == 0`` and it is clear, else ``feasible``/``infeasible`` by the exact check)."""
        sp = self.subproblem
        x = np.tile(params.start, sp.n - 1)
        viol = sp.violation(x, params)
        status = "infeasible" if viol > 1e-6 else ("optimal" if params.length_max <= 0.0 else "feasible")
        return finish(sp, params, x, status, 0, t0, self.build_time_s, message)

    def _solve(self, params: Params, warm_start: NDArray[np.float64] | None, t0: float) -> SubSolution:
        raise NotImplementedError


class WarmMemory:
    """Solver state carried between solves (e.g. multipliers), replayed for a repeated question.

    A family that warm-starts its duals from the previous solve calls :meth:`recall` with the state
    it would carry: for a ``(params, warm_start)`` seen among the last ``size`` solves it gets back
    the state it used then, so the same compiled object solving the same parameters twice gives
    the same answer; otherwise the carried state is recorded and returned unchanged.

    Parameters
    ----------
    size : int
        Questions remembered (least recently used are forgotten).
    """

    def __init__(self, size: int = 16) -> None:
        self.size = int(size)
        self._seen: OrderedDict[tuple, tuple[object, object]] = OrderedDict()

    @staticmethod
    def key(params: Params, warm_start: NDArray[np.float64] | None) -> tuple:
        """A hashable digest of ``params`` and ``warm_start`` (the density map by identity)."""
        w = None if warm_start is None else np.asarray(warm_start, dtype=float).tobytes()
        return (
            params.start.tobytes(),
            params.goal.tobytes(),
            float(params.d_e2g),
            float(params.alpha),
            float(params.d_I),
            float(params.d_l),
            float(params.d_r),
            float(params.d_safe),
            params.circles.tobytes(),
            id(params.density),
            int(params.n),
            None if params.bounds is None else params.bounds.tobytes(),
            w,
        )

    def recall(self, params: Params, warm_start: NDArray[np.float64] | None, carried: Any) -> Any:
        """The state to start this solve from: the one used before for the same question, or
        ``carried`` (recorded for next time)."""
        k = self.key(params, warm_start)
        hit = self._seen.get(k)
        if hit is not None:
            self._seen.move_to_end(k)
            return hit[1]
        # the density object is kept so that its id cannot be reused while the entry lives
        self._seen[k] = (params.density, carried)
        while len(self._seen) > self.size:
            self._seen.popitem(last=False)
        return carried

    def clear(self) -> None:
        """Forget every question (e.g. after a rebuild that invalidates the state)."""
        self._seen.clear()


_HIGHS_QUIET = False


def silence_highs_banner() -> None:
    """HiGHS prints a two-line banner to the process's stdout (C level) on its first ``Highs()``;
    create that first instance with file descriptor 1 pointed at /dev/null so that, e.g.,
    ``rho-bench plan --json`` stays valid JSON (for every family that drives HiGHS)."""
    global _HIGHS_QUIET
    if _HIGHS_QUIET:
        return
    _HIGHS_QUIET = True
    try:
        import highspy

        sys.stdout.flush()
        saved = os.dup(1)
        try:
            with open(os.devnull, "w") as null:
                os.dup2(null.fileno(), 1)
                highspy.Highs()
        finally:
            os.dup2(saved, 1)
            os.close(saved)
    except Exception:  # cosmetic only: never fail a compile over it
        pass
