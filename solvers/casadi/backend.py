"""CasADi back-ends: IPOPT (``casadi-ipopt``) and ``sqpmethod`` (``casadi-sqp``) on one NLP per shape.

The NLP is built by :class:`solvers.casadi.nlp.CasadiNLP` (density field from
:mod:`solvers.casadi.density`); both are this family's internal helpers.

Solving (:class:`CasadiCompiled`)
---------------------------------
Primal and dual warm start (``lam_g0``/``lam_x0`` of the previous solve, shifted one waypoint on when
the warm start is the shifted previous path; a repeated last waypoint is first moved one step
towards the goal). IPOPT uses a cold and a warm instance (``warm_start_init_point``,
``mu_init`` 1e-6). ``sqpmethod`` uses the exact Hessian, eigen-clipped to positive definite (compiled
C calling numpy's LAPACK, or a small numpy callback; CasADi's ``regularize`` made convergence
linear; its ``eigen-clip`` misbehaves in 3.8.2; BFGS needs ~5× more iterations), with DAQP as
QP solver and a longer line search.
A failed or early-stopped attempt is followed by a cold retry from the formulation's initial guess
and, if still unsolved, by fallbacks of the same plug-in (IPOPT: monotone barrier, then L-BFGS;
sqpmethod: BFGS); the lowest objective among exactly feasible results wins, and ``iterations`` sums
all attempts. Statuses come from ``stats()["return_status"]`` (:func:`map_status`); the exact check
decides success.

Compiled form (option ``compiled``, default: when a C compiler is found): the five expanded SX
functions of the NLP (cost, constraints, cost + gradient, constraints + Jacobian, upper triangle of
the Lagrangian Hessian) are generated as C by CasADi, compiled by the system compiler and loaded as
``casadi.external`` functions (:mod:`solvers.casadi.codegen`; cached on disk by a hash of the code,
CasADi's version, the compiler and its flags; one library set per shape serves both routes). The
coefficient gather and the solvers stay as they are; ``casadi-sqp``'s eigen-clip is compiled too
(option ``convexify``, :mod:`solvers.casadi.hessian_clip`), bit-identical to the numpy callback.
The paths equal the interpreted form's (``tests/test_casadi_codegen.py`` holds them to the
reference plans, 1e-6 m);
:attr:`CasadiCompiled.form` says which form ran, and why when interpreted.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from formulations import expressions as ex
from formulations.obstacles import point_segment_distance
from solvers.casadi.codegen import DEFAULT_FLAGS, ENV_CODEGEN, Compiler, codegen_enabled_by_env, find_compiler
from solvers.casadi.density import DENSITY_MODES
from solvers.casadi.nlp import CasadiNLP
from solvers.family_kit import (
    BackendBase,
    CompiledBase,
    SolveClock,
    WarmMemory,
    check_bool,
    check_choice,
    check_float,
    check_int,
    check_mapping,
    finish,
    freeze,
    prepare_warm_start,
)

__all__ = ["CasadiOptions", "CasadiBackend", "CasadiCompiled", "SQP_DEFAULTS", "backends", "map_status"]

#: Routes of this family: registry suffix → ``nlpsol`` plug-in.
PLUGINS: dict[str, str] = {"ipopt": "ipopt", "sqp": "sqpmethod"}
#: Warm-start modes of :class:`CasadiOptions`.
WARM_STARTS = ("primal-dual", "primal", "none")
#: How ``casadi-sqp`` makes its Hessian positive definite (:class:`CasadiOptions` ``convexify``).
CONVEXIFY = ("clip", "callback", "eigen-clip", "eigen-reflect", "regularize")


# ---------------------------------------------------------------------------------------------
# Status mapping
# ---------------------------------------------------------------------------------------------
#: Solver return statuses that mean "converged".
_CONVERGED = {"Solve_Succeeded"}
#: Statuses of a solver that stopped early; the point is kept as ``feasible`` if it passes the
#: exact check, otherwise the mapped failure status below is reported (an iteration cap is
#: ``max_iterations``, a CPU or wall-time cap ``timeout``; see :data:`solvers.contract.STATUS_MEANINGS`).
#: ``sqpmethod`` (CasADi 3.8) reports only ``Solve_Succeeded``, ``Maximum_Iterations_Exceeded``,
#: ``Search_Direction_Becomes_Too_Small``, ``Non_Regular_Sensitivities`` and ``User_Requested_Stop``.
_EARLY_STOP = {
    "Solved_To_Acceptable_Level": "infeasible",
    "Feasible_Point_Found": "infeasible",
    "Maximum_Iterations_Exceeded": "max_iterations",
    "Maximum_CpuTime_Exceeded": "timeout",
    "Maximum_WallTime_Exceeded": "timeout",
    "Search_Direction_Becomes_Too_Small": "infeasible",
    "Restoration_Failed": "infeasible",
}
#: Statuses that claim infeasibility (kept even if the returned point happens to be feasible).
_INFEASIBLE = {"Infeasible_Problem_Detected", "Infeasible_Problem"}


def map_status(return_status: str, success: bool) -> tuple[str, bool]:
    """CasADi/IPOPT ``return_status`` → (:data:`solvers.contract.SUB_STATUSES` entry, early stop?).

    ``early stop`` True means: report ``feasible`` instead if the exact check passes.
    """
    if return_status in _CONVERGED or (success and return_status not in _EARLY_STOP):
        return "optimal", False
    if return_status in _EARLY_STOP:
        return _EARLY_STOP[return_status], True
    if return_status in _INFEASIBLE:
        return "infeasible", False
    return "solver_error", False


_IPOPT_DEFAULTS: dict[str, Any] = {
    "print_level": 0,
    "sb": "yes",
    "max_iter": 200,
    "max_wall_time": 10.0,
    "mu_strategy": "adaptive",
    "tol": 1e-8,
    "constr_viol_tol": 1e-8,
}
_IPOPT_WARM: dict[str, Any] = {
    "warm_start_init_point": "yes",
    "mu_init": 1e-6,
    "warm_start_bound_push": 1e-9,
    "warm_start_bound_frac": 1e-9,
    "warm_start_slack_bound_push": 1e-9,
    "warm_start_slack_bound_frac": 1e-9,
    "warm_start_mult_bound_push": 1e-9,
}


def _extend_last_waypoint(x0: NDArray[np.float64], params: Any, margin: float = 1e-3) -> NDArray[np.float64]:
    """Replace a repeated last waypoint of a warm start by one step towards the goal.

    The RHO warm start is the previous sub-path shifted by one waypoint, often with its last point
    repeated. A zero-length last segment makes its clearance constraint degenerate (the closest
    point parameter jumps) and leaves the new last waypoint a full step from where it will go;
    IPOPT then needs more iterations warm than cold. The step is taken only if its segment keeps
    ``R_j + margin`` (m) from every obstacle and stays within the step and length bounds.
    """
    if x0.shape[0] < 4:
        return x0
    a, b = x0[-4:-2], x0[-2:]
    if float(np.hypot(*(b - a))) > 1e-9:
        return x0
    v = params.goal - b
    dist = float(np.hypot(*v))
    W = np.vstack([params.start, x0.reshape(-1, 2)])
    used = float(np.sum(np.hypot(*(W[1:] - W[:-1]).T)))
    step = min(params.step_max, dist, params.length_max - used) * (1 - 1e-6)
    if step <= 1e-9:
        return x0
    c = b + v / dist * step
    circ = params.circles
    if circ.size:
        d = point_segment_distance(circ[:, :2], b[None, :], c[None, :])
        if np.any(d < params.clearance + margin):
            return x0
    out = x0.copy()
    out[-2:] = c
    return out


@dataclass(frozen=True)
class CasadiOptions:
    """Settings of a CasADi back-end (frozen; built by :class:`CasadiBackend` from its keywords).

    Attributes
    ----------
    max_iter : int or None
        Iteration cap of the first attempt's ``nlpsol`` (≥ 1); None: the route's default (IPOPT
        200, ``sqpmethod`` 40). Same as ``ipopt={"max_iter": ...}`` / ``sqpmethod={...}``.
    density_mode : {"gather", "bspline"}
        How the density field is evaluated (:class:`solvers.casadi.density.CasadiDensity`).
    point_clearance : bool
        Include the (redundant, smooth) waypoint clearance rows besides the segment rows.
    window_m : float or None
        Half-width (m, > 0) of the density-coefficient window around ``wp_1`` (rebuilt larger on
        demand); None: the whole grid.
    box_bounds : bool
        Implied bounds ``wp_1 ± length_max`` on every waypoint.
    warm_start : {"primal-dual", "primal", "none"}
        What a solve with a ``warm_start`` re-uses.
    fallback : bool
        Try the plug-in's fallbacks (IPOPT: monotone barrier, L-BFGS; sqpmethod: BFGS) after a
        failed cold attempt.
    hessian_floor : float
        Eigenvalue floor (> 0) of the eigen-clipped exact Hessian of ``sqpmethod``.
    convexify : {"clip", "callback", "eigen-clip", "eigen-reflect", "regularize"}
        How ``sqpmethod`` (``casadi-sqp``) gets a positive definite Hessian: ``"clip"`` (default)
        eigen-clips the exact Hessian to ``hessian_floor``: in the compiled form as C that calls
        numpy's own LAPACK/BLAS as numpy does (:mod:`solvers.casadi.hessian_clip`; no Python in
        ``sqpmethod``'s iterations, results bit-identical to the callback's), in the interpreted
        form, or without numpy's scipy-openblas, in the numpy callback; ``"callback"`` always
        uses the numpy callback (the pinned variant, and the form before issue 24's second pass);
        the hand it over unclipped and set ``sqpmethod``'s own ``convexify_strategy`` to that
        name with ``convexify_margin = hessian_floor`` (no Python in the solve loop): a measured
        variant. On CasADi 3.8.2 (compiled form, DAQP, no fallback, the four sub-problems of
        ``tests/test_solvers_casadi.py``) ``"eigen-clip"`` and ``"eigen-reflect"`` reach the
        callback's optimum in the callback's 7/8/10 iterations on three and abort the fourth at
        its second iteration ("Evaluation failed"; also with OSQP, and with ``max_iter_eig`` 500;
        QRQP does not abort but stops at 40 iterations on two), ``"regularize"`` needs 10-40.
    ipopt, ipopt_warm : mapping
        IPOPT options merged over the defaults (quiet, ``max_iter`` 200, ``max_wall_time`` 10 s,
        ``mu_strategy`` adaptive), and extra options of the warm instance (``casadi-ipopt`` only).
        Measured (issue 24; development maps: random seeds 100-103; rule fixed beforehand: same
        statuses, eq. 31 path cost within 0.5 %, then the fewest IPOPT iterations, ≥ 10 % saved):
        baseline 2453 iterations; warm ``mu_init`` 1e-4 or 1e-8 and ``nlp_scaling_method`` none
        change nothing (the adaptive barrier ignores ``mu_init``); ``mu_oracle`` probing 1844,
        warm ``mu_max`` 1e-2 1878, warm probing 2170, cold monotone 2112, warm monotone 2439,
        warm never-monotone globalization 2508; every saving candidate plans seed 102 1.5 %
        cheaper (others +2.5 % on seed 101), so none passed and the defaults stay. Most of the
        iterations are the near-goal sub-problems that hit the 200 cap, then retry.
        Where IPOPT's time goes (issue 24, random map 0, ``print_timing_statistics`` summed over
        the plan's 46 solves, CPU s): whole algorithm 0.50, of which the barrier update 0.30 (the
        adaptive ``mu_strategy``'s quality-function oracle, 0.07 of it the search itself), the
        KKT back-solves 0.12 and symbolic factorisations 0.04 (MUMPS, the only linear solver
        in this build), function evaluations 0.07 (compiled C). ``point_clearance=False``
        (145 rows instead of 280) is not a way out: 10.4× the pure-Python A* against 12.1×
        (median of maps 0-5), with more iterations on four maps and other paths.
    sqpmethod : mapping
        ``sqpmethod`` options merged over :data:`SQP_DEFAULTS` (``casadi-sqp`` only).
    qpsol : str
        QP plug-in of ``sqpmethod`` (``casadi-sqp`` only).
    qpsol_options : mapping
        Its options (``casadi-sqp`` only).
    compiled : bool or None
        Evaluate the NLP's functions (cost, constraints, their derivatives, the Lagrangian Hessian)
        as C generated by CasADi and compiled by the system compiler, cached on disk per shape
        (:mod:`solvers.casadi.codegen`). None (default): yes when a C compiler is found, unless
        ``$RHO_BENCH_CASADI_CODEGEN`` is ``0``/``off``; True: yes when a compiler is found; False:
        interpreted (CasADi's virtual machine). Without a compiler, or if compiling fails, the
        interpreted form runs; :attr:`CasadiCompiled.form` (and the result row's ``backend_form``)
        says which form ran and why. Results are the same to round-off.
    compile_flags : tuple of str
        Compiler flags of the generated C (default ``("-O1",)``).
    """

    max_iter: int | None = None
    density_mode: str = "gather"
    point_clearance: bool = True
    window_m: float | None = 6.0
    box_bounds: bool = True
    warm_start: str = "primal-dual"
    fallback: bool = True
    hessian_floor: float = 1e-6
    convexify: str = "clip"
    ipopt: Mapping[str, Any] = field(default_factory=dict)
    ipopt_warm: Mapping[str, Any] = field(default_factory=dict)
    sqpmethod: Mapping[str, Any] = field(default_factory=dict)
    qpsol: str = "daqp"
    qpsol_options: Mapping[str, Any] = field(default_factory=dict)
    compiled: bool | None = None
    compile_flags: tuple[str, ...] = DEFAULT_FLAGS

    def __post_init__(self) -> None:
        if self.compiled is not None:
            freeze(self, "compiled", check_bool("compiled", self.compiled))
        flags = self.compile_flags
        if isinstance(flags, str) or not all(isinstance(f, str) for f in flags):
            raise TypeError(f"compile_flags: must be a sequence of strings, got {flags!r}")
        freeze(self, "compile_flags", tuple(flags))
        if self.max_iter is not None:
            freeze(self, "max_iter", check_int("max_iter", self.max_iter, 1))
        check_choice("density_mode", self.density_mode, DENSITY_MODES)
        for name in ("point_clearance", "box_bounds", "fallback"):
            freeze(self, name, check_bool(name, getattr(self, name)))
        freeze(self, "window_m", check_float("window_m", self.window_m, 0.0, True, True, "m"))
        check_choice("warm_start", self.warm_start, WARM_STARTS)
        check_choice("convexify", self.convexify, CONVEXIFY)
        freeze(self, "hessian_floor", check_float("hessian_floor", self.hessian_floor, 0.0, strict=True))
        for name in ("ipopt", "ipopt_warm", "sqpmethod", "qpsol_options"):
            freeze(self, name, check_mapping(name, getattr(self, name)))
        if not isinstance(self.qpsol, str):
            raise TypeError(f"qpsol: must be a CasADi conic plug-in name, got {self.qpsol!r}")


class CasadiCompiled(CompiledBase):
    """One CasADi ``nlpsol`` (or a cold/warm pair for IPOPT) for one shape.

    Built by :meth:`CasadiBackend.compile`; see :class:`solvers.contract.Compiled`. Keeps the last
    solution's point and multipliers: a solve with a ``warm_start`` starts from them (shifted one
    waypoint on when ``warm_start`` is the previous solution shifted, as the RHO planner passes
    it); :class:`solvers.family_kit.WarmMemory` replays them for a repeated ``(params, warm_start)``.
    """

    backend: CasadiBackend
    options: CasadiOptions

    def _build(self) -> None:
        self.plugin = PLUGINS[self.solver]
        self._fname = "".join(ch if ch.isalnum() else "_" for ch in self.name).strip("_") or "rho"
        self._fallbacks: list[tuple[str, ca.Function]] = []
        self.tol = 1e-6
        #: The solver's own objective value (CasADi evaluation) at its last returned point.
        self.last_objective = float("nan")
        #: ``(x, lam_g, lam_x)`` of the last solve with a finite point, or None.
        self._last: tuple[NDArray, NDArray, NDArray] | None = None
        self._memory = WarmMemory()
        self._clock = SolveClock()  # the current solve's (replaced at the start of each)
        self._rebuild(self.options.window_m)

    def _reset(self) -> None:
        self._last = None
        self._memory.clear()

    def _compiler(self) -> tuple[Compiler | None, str]:
        """The C compiler to generate the NLP's functions with, or None and why the form is
        interpreted (option ``compiled``)."""
        opt = self.options
        if opt.compiled is False:
            return None, "interpreted (option compiled=False)"
        if opt.compiled is None and not codegen_enabled_by_env():
            return None, f"interpreted (${ENV_CODEGEN} is off)"
        if opt.density_mode != "gather":
            return None, f"interpreted (density_mode={opt.density_mode!r} has no SX functions to compile)"
        compiler, why = find_compiler()
        return compiler, "" if compiler is not None else f"interpreted ({why})"

    def _rebuild(self, reach: float | None) -> None:
        """(Re)build the NLP (coefficient window ``reach`` m, or the whole grid) and its solvers."""
        opt = self.options
        compiler, self.form = self._compiler()

        def nlp(compiler: Compiler | None) -> CasadiNLP:
            return CasadiNLP(
                self.subproblem,
                density_mode=opt.density_mode,
                point_clearance=opt.point_clearance,
                hessian_floor=opt.hessian_floor,
                reach=reach,
                compiler=compiler,
                compile_flags=opt.compile_flags,
                hessian_clip=opt.convexify in ("clip", "callback"),
                clip_in_c=self.plugin == "sqpmethod" and opt.convexify == "clip",
            )

        try:
            self.nlp = nlp(compiler)
        except RuntimeError as exc:  # the compiler failed on the generated code: run interpreted
            self.nlp, self.form = nlp(None), f"interpreted ({str(exc)[:300]})"
        if self.nlp.codegen is not None:
            self.form = self.nlp.codegen.describe()
            if self.plugin == "sqpmethod" and opt.convexify == "clip":
                self.form += f" + Hessian eigen-clip: {self.nlp.clip_form}"
        base = {"print_time": False, "calc_lam_p": False, "expand": False}
        fname = self._fname
        if self.plugin == "ipopt":
            ipopt = {**_IPOPT_DEFAULTS, **({} if opt.max_iter is None else {"max_iter": opt.max_iter})}
            ipopt.update(opt.ipopt)
            warm = {**ipopt, **_IPOPT_WARM, **opt.ipopt_warm}
            base.update(self.nlp.derivatives.get("ipopt", {}))
            cold_s = ca.nlpsol(fname + "_cold", "ipopt", self.nlp.problem, {**base, "ipopt": ipopt})
            warm_s = ca.nlpsol(fname + "_warm", "ipopt", self.nlp.problem, {**base, "ipopt": warm})
            self._cold, self._warm = self.nlp.runner(cold_s), self.nlp.runner(warm_s)
            if opt.fallback:
                # last resorts after a warm and a cold failure, steadier on degenerate sub-problems
                # (collapsed waypoints near the goal): IPOPT's monotone barrier update, then L-BFGS
                mono = {**ipopt, "mu_strategy": "monotone", "mu_init": 1e-2}
                lbfgs = {**ipopt, "hessian_approximation": "limited-memory"}
                self._fallbacks = [
                    (
                        "monotone fallback",
                        self.nlp.runner(
                            ca.nlpsol(fname + "_mono", "ipopt", self.nlp.problem, {**base, "ipopt": mono})
                        ),
                    ),
                    (
                        "L-BFGS fallback",
                        self.nlp.runner(
                            ca.nlpsol(fname + "_lbfgs", "ipopt", self.nlp.problem, {**base, "ipopt": lbfgs})
                        ),
                    ),
                ]
        else:
            sqp = {**SQP_DEFAULTS, **({} if opt.max_iter is None else {"max_iter": opt.max_iter})}
            qp_opts = {"error_on_fail": False, **opt.qpsol_options}
            if opt.convexify not in ("clip", "callback"):
                sqp.update(convexify_strategy=opt.convexify, convexify_margin=opt.hessian_floor)
            sqp.update(qpsol=opt.qpsol, qpsol_options=qp_opts, **opt.sqpmethod)
            opts = {**base, **self.nlp.derivatives.get(self.plugin, {}), **sqp}
            self._cold = self._warm = self.nlp.runner(ca.nlpsol(fname, self.plugin, self.nlp.problem, opts))
            if opts.get("hessian_approximation") == "exact" and opt.fallback:
                # last resort after a warm and a cold exact-Hessian failure: BFGS (slower, steadier
                # where the exact Hessian is badly conditioned, e.g. a waypoint on the goal)
                bfgs = {k: v for k, v in opts.items() if k not in ("hess_lag",)}
                bfgs.update(hessian_approximation="limited-memory", max_iter=150)
                self._fallbacks = [
                    (
                        "BFGS fallback",
                        self.nlp.runner(ca.nlpsol(fname + "_bfgs", self.plugin, self.nlp.problem, bfgs)),
                    )
                ]
        self._lam0 = (np.zeros(self.nlp.ng), np.zeros(self.subproblem.nx))

    def _run(self, solver: ca.Function, args: dict[str, Any]) -> tuple[NDArray, str, bool, int, str, Any]:
        lam_g0, lam_x0 = args.get("lam_g0", self._lam0[0]), args.get("lam_x0", self._lam0[1])
        with self._clock.solver():
            out = solver(
                x0=args["x0"],
                lam_g0=lam_g0,
                lam_x0=lam_x0,
                lbx=args["lbx"],
                ubx=args["ubx"],
                small=args["small"],
                C=args["C"],
            )
        self.last_objective = float(out["f"])
        stats = solver.stats()
        own = stats.get("t_wall_total")
        if isinstance(own, int | float):
            self._clock.add_own(float(own))
        x = np.asarray(out["x"], dtype=float).reshape(-1)
        return_status = str(stats.get("return_status", "unknown"))
        status, early = map_status(return_status, bool(stats.get("success", False)))
        lam = (
            np.asarray(out["lam_g"], dtype=float).reshape(-1),
            np.asarray(out["lam_x"], dtype=float).reshape(-1),
        )
        return x, status, early, int(stats.get("iter_count", 0)), return_status, lam

    def _solve(self, params: Any, warm_start: NDArray[np.float64] | None, t0: float) -> Any:
        sp = self.subproblem
        opt = self.options
        self._clock = clock = SolveClock()
        if opt.warm_start == "none":
            warm_start = None
        if params.length_max < (sp.n - 1) * ex.LENGTH_EPS:
            # the smooth length row (Σ sqrt(‖d‖² + ε_L²) ≤ length_max) has no feasible point: the
            # sub-path has (almost) no room; stay at wp_1, which the exact check accepts
            return self._pinned(params, t0, f"length_max = {params.length_max:.3g} m < (n - 1) ε_L")
        x0 = prepare_warm_start(sp, params, warm_start)
        if warm_start is not None:
            x0 = _extend_last_waypoint(x0, params)
        message = ""
        if not self.nlp.fits(params):
            # the coefficient window is too small for this length bound: rebuild (timed, rare)
            self._rebuild(self.nlp.needs(params) * 1.25)
            self._last = None
            self._memory.clear()
            message = f"rebuilt for a {self.nlp.reach:.2f} m window; "
        small, C = self.nlp.parameters(params)
        # Implied bounds: every waypoint lies within length_max of wp_1. They keep SQP steps finite
        # where a linearised step constraint is vacuous (zero-length segments near the goal).
        if opt.box_bounds:
            reach = params.length_max * (1 + 1e-9) + 1e-9
            lbx = np.tile(params.start - reach, sp.n - 1)
            ubx = np.tile(params.start + reach, sp.n - 1)
        else:
            lbx, ubx = np.full(sp.nx, -np.inf), np.full(sp.nx, np.inf)
        lo, hi = params.box(sp.n - 1)  # the map bounds
        lbx, ubx = np.maximum(lbx, lo), np.minimum(ubx, hi)
        x0 = np.clip(x0, lbx, ubx)
        base = {"small": small, "C": C, "lbx": lbx, "ubx": ubx}
        # the previous solve's point and multipliers (replayed for a repeated question)
        last = self._memory.recall(params, warm_start, self._last)
        warm = warm_start is not None and opt.warm_start == "primal-dual" and last is not None
        attempts: list[tuple[str, ca.Function, dict[str, Any]]] = []
        if warm:
            last_x, lam_g, lam_x = last
            if x0.shape[0] > 2 and np.allclose(x0[:-2], last_x[2:], rtol=0, atol=1e-9):
                lam_g = self.nlp.shift_multipliers(lam_g)
                lam_x = np.concatenate([lam_x[2:], lam_x[-2:]])
            attempts.append(("warm", self._warm, {**base, "x0": x0, "lam_g0": lam_g, "lam_x0": lam_x}))
        else:
            attempts.append(("warm" if warm_start is not None else "cold", self._cold, {**base, "x0": x0}))
        if warm_start is not None:
            # A warm start can strand a local method (e.g. near the goal, where the bounds shrink
            # and the shifted path violates them): retry cold, from the feasible initial guess.
            attempts.append(("cold retry", self._cold, {**base, "x0": None}))
        for label, fb in self._fallbacks:
            attempts.append((label, fb, {**base, "x0": None}))
        self._last = None
        iters = 0
        notes: list[str] = []
        best: tuple[float, tuple] | None = None  # least violation so far
        feasible: tuple[float, tuple] | None = None  # lowest objective among exactly feasible early stops
        guess: NDArray[np.float64] | None = None
        for label, solver, args in attempts:
            if label.endswith("fallback") and feasible is not None:
                break  # a feasible early stop is good enough; the fallback is for failures
            if args["x0"] is None:  # the feasible initial guess, computed only when a retry needs it
                if guess is None:
                    guess = sp.initial_guess(params)
                args["x0"] = guess
            run = self._run(solver, args)
            xr, st, early_r, it, rs, lam = run
            iters += it
            notes.append(f"{label}: {rs}")
            with clock.check():
                viol = sp.violation(xr, params) if np.all(np.isfinite(xr)) else np.inf
            if best is None or viol < best[0]:
                best = (viol, run)
            if viol <= self.tol and (st == "optimal" or early_r):
                # an early stop at a feasible point (e.g. "search direction too small" after one
                # iteration from a degenerate warm start) is kept, but the next attempt may do
                # better; the lowest objective among the feasible results wins
                if feasible is None or self.last_objective < feasible[0]:
                    feasible = (self.last_objective, run, viol)
                if st == "optimal":
                    break
        if feasible is not None:
            best = (feasible[2], feasible[1])
        assert best is not None
        x, status, early, _, return_status, lams = best[1]
        if len(notes) == 1:
            msg = "" if status == "optimal" else f"{self.plugin}: {return_status}"
        else:
            msg = f"{self.plugin}: " + "; ".join(notes)
        # the exact violation of x was just computed (SubProblem.violation, the judge's own
        # formula): finish() takes it with the cost instead of evaluating x a second time
        evaluated = None
        if x.shape == (sp.nx,) and np.all(np.isfinite(x)):
            with clock.check():
                evaluated = (sp.cost(x, params), best[0])
        msg = message + msg
        build = self.build_time_s
        sol = finish(sp, params, x, status, iters, t0, build, msg, clock=clock, evaluated=evaluated)
        if early and sol.feasible:
            sol = replace(sol, status="feasible")
        if np.all(np.isfinite(x)):
            self._last = (x, lams[0], lams[1])
        return sol


class CasadiBackend(BackendBase):
    """A CasADi route: ``CasadiBackend("ipopt")`` is ``casadi-ipopt``, ``CasadiBackend("sqp")``
    ``casadi-sqp`` (``sqpmethod``).

    Parameters
    ----------
    solver : {"ipopt", "sqp"}
        The route (see :data:`PLUGINS`).
    **options
        Fields of :class:`CasadiOptions`.
    """

    family = "casadi"
    Options = CasadiOptions
    Compiled = CasadiCompiled

    def __init__(self, solver: str, **options: object) -> None:
        super().__init__(solver, **options)
        sqp_only = ("sqpmethod", "qpsol", "qpsol_options", "convexify")
        other = sqp_only if solver == "ipopt" else ("ipopt", "ipopt_warm")
        wrong = [k for k in other if k in options]
        if wrong:
            raise ValueError(f"options: {wrong} do not apply to {self.name}")

    def check_solver(self, solver: str) -> str:
        if solver not in PLUGINS:
            raise ValueError(f"solver: must be one of {tuple(PLUGINS)}, got {solver!r}")
        return solver


#: Default ``sqpmethod`` options: exact Hessian (eigen-clipped by the NLP, see ``_EigenClip``).
SQP_DEFAULTS: dict[str, Any] = {
    "hessian_approximation": "exact",
    "max_iter": 40,
    "max_iter_ls": 20,
    "beta": 0.5,
    "print_header": False,
    "print_iteration": False,
    "print_status": False,
    "error_on_fail": False,
    "tol_pr": 1e-8,
    "tol_du": 1e-7,
}
#: QP plug-in of ``casadi-sqp``.
SQP_QPSOL = "daqp"


def backends() -> dict[str, Callable[..., CasadiBackend]]:
    """The CasADi back-ends that work here: ``casadi-ipopt`` and ``casadi-sqp`` (IPOPT, and
    ``sqpmethod`` with the DAQP QP plug-in)."""
    out: dict[str, Callable[..., CasadiBackend]] = {}
    if ca.has_nlpsol("ipopt"):
        out["casadi-ipopt"] = lambda **options: CasadiBackend("ipopt", **options)
    if ca.has_nlpsol("sqpmethod") and ca.has_conic(SQP_QPSOL):
        out["casadi-sqp"] = lambda **options: CasadiBackend("sqp", **options)
    return out
