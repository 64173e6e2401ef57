"""CVXPY sequential convex programming back-ends: ``cvxpy-<solver>``.

The RHO sub-problem (paper eq. 31–37) is non-convex only through the crowd density ``P`` and the
obstacle clearances. Each SCP iteration solves one convex model around the current iterate
``x_k`` (waypoints ``wp_2..wp_n``, ``(n-1, 2)`` m):

* goal distance ``Σ ‖wp_i − goal‖`` — exact second-order-cone terms (conic model), or, for QP
  solvers, their second-order Taylor model at ``x_k`` (gradient plus the PSD curvature
  ``(I − uuᵀ)/‖wp_i − goal‖``, written as a sum of squares);
* density ``α·d_e2g·Σ P(wp_i)`` — its gradient at ``x_k`` plus the convex part of its Hessian
  (negative eigenvalues clipped, as two rank-one squares per waypoint); the factor ``α·d_e2g`` is
  folded into these parameters so that no product of two parameters appears (DPP);
* step bound ``‖wp_{i+1} − wp_i‖ ≤ step_max`` and length bound ``Σ ‖·‖ ≤ length_max`` — exact
  SOC (conic model), or an inscribed polygon whose vertices cluster around the current step
  direction (QP model: an inner approximation, exact along the current direction, within
  ``1 − cos 1.8°`` of the circle for ±3.7° around it with the default 16 sides);
* segment clearance (which covers point clearance) — one separating half-plane per (segment,
  circle): its normal points from the centre to the nearest point of the current segment, and both
  end points of the new segment must lie at least ``r + d_safe`` beyond the centre along it. Both
  end points in a half-plane puts the whole segment there, so the model is an *inner*
  approximation: every model-feasible sub-path is exactly clear. A zero-length segment is no
  special case (its nearest point is the waypoint itself, the normal stays defined); a waypoint
  exactly on a centre takes a fixed normal. Each segment has ``obstacles_per_segment`` half-plane
  slots, filled every iteration with the circles of least clearance, so the model does not grow
  with long wall chains; circles left out are still judged by the exact merit;
* elastic ℓ∞ slack ``σ ≥ 0`` with penalty ``μ`` on every constraint, so the model is always feasible
  even from an infeasible warm start;
* an ∞-norm trust region ``|x − x_k| ≤ Δ``.

Steps are accepted on the *true* merit ``cost(x) + μ·violation(x)`` of the formulation (exact
segment–circle distances) — and, once the iterate is feasible, only if they keep it feasible — and
``Δ`` grows or shrinks with the ratio of actual to predicted decrease. The loop stops when the
predicted or actual decrease falls below ``ftol·(1 + |merit|)``, after an accepted step shorter than
``xtol``, when ``Δ`` collapses, or at ``max_iter`` (``"max_iterations"`` unless the iterate is feasible). A
convex solve the solver reports as failed is treated as a rejected step (``Δ`` shrinks); three in a
row end the solve (``"solver_error"`` if no convex solve succeeded, else ``"feasible"`` at a
feasible iterate).

Each back-end builds ONE DPP ``cvxpy.Problem`` per :class:`~formulations.subproblem.Shape` at
:meth:`CvxpyBackend.compile` time (canonicalised there by one solve on dummy data); all its
parameters live in one packed parameter vector, so a solve is a numpy fill, one ``.value``
assignment and ``Problem.solve(warm_start=...)``. The model itself lives in
:mod:`solvers.cvxpy_model` (this family's internal helper).

Registered: ``cvxpy-clarabel``, ``cvxpy-ecos``, ``cvxpy-scs`` (conic model), ``cvxpy-piqp``,
``cvxpy-daqp``, ``cvxpy-osqp``, ``cvxpy-proxqp``, ``cvxpy-highs`` (QP model). OSQP runs polished (ADMM
tolerance 1e-3, as in :mod:`solvers.qp_sqp`: at 1e-6 it hit its cap on most models and solved 2 of
the 4 conformance sub-problems), with an iteration cap, adaptive ρ, and CVXPY's warm start of its
primal and dual from the previous solve; ProxQP
is solved cold (CVXPY 1.9.3's warm path calls proxsuite's ``update()`` with arguments it rejects)
and reports most elastic models primal infeasible; HiGHS once aborted the process after a failure
(``free(): invalid pointer``), which is why experiment runs are isolated in child processes. They are
in the race anyway: a solver that struggles shows it in its success rate. Left out (see
:data:`EXCLUDED`): SCIPY (LP only) and ECOS_BB (ECOS again), which cannot solve these models at all.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import cvxpy as cp
import numpy as np
from numpy.typing import NDArray

from formulations.subproblem import Params
from solvers.base import (
    BackendBase,
    CompiledBase,
    SolveClock,
    SubSolution,
    check_bool,
    check_float,
    check_int,
    check_mapping,
    finish,
    freeze,
    prepare_warm_start,
    silence_highs_banner,
)
from solvers.cvxpy_model import ConvexModel

__all__ = [
    "ScpOptions",
    "CvxpyBackend",
    "CvxpyCompiled",
    "backends",
    "excluded",
    "SOLVERS",
    "EXCLUDED",
    "REGISTERED",
]


@dataclass(frozen=True)
class SolverSpec:
    """How one CVXPY solver is driven.

    Parameters
    ----------
    kind : str
        ``"conic"`` (SOC model) or ``"qp"`` (quadratic model, polygonal step bounds).
    options : dict
        Default solver settings passed to ``cvxpy.Problem.solve``.
    margin : float
        Inward tightening (m) of every bound, so that the solver's own feasibility tolerance
        cannot push the sub-path outside the exact check (1e-6 m).
    warm_start : bool
        Whether to let CVXPY re-use the solver's workspace / previous solution.
    cold_first : bool
        Start every sub-problem's first convex solve cold: for solvers whose CVXPY warm start is
        the previous *solution* (SCS), which would otherwise carry over from one sub-problem solve
        to the next and make a repeated solve differ (~1e-7 m). Later SCP iterations of the same
        solve still warm-start.
    """

    kind: str
    options: dict = field(default_factory=dict)
    margin: float = 1e-7
    warm_start: bool = True
    cold_first: bool = False


#: The CVXPY solvers this module drives and registers (each passes tests/test_solvers_cvxpy.py).
SOLVERS: dict[str, SolverSpec] = {
    "CLARABEL": SolverSpec("conic"),
    "ECOS": SolverSpec("conic"),
    "SCS": SolverSpec("conic", {"eps_abs": 1e-8, "eps_rel": 1e-8, "max_iters": 20000}, 5e-7, cold_first=True),
    "PIQP": SolverSpec("qp"),
    "DAQP": SolverSpec("qp"),
    # OSQP 1.x names (polishing, not the ADMM tolerance, gives the accuracy; see the module docstring)
    "OSQP": SolverSpec(
        "qp",
        {
            "eps_abs": 1e-3,
            "eps_rel": 1e-3,
            "max_iter": 10000,
            "polishing": True,
            "polish_refine_iter": 3,
            "adaptive_rho": True,
        },
        4e-6,
        cold_first=True,  # its warm start is the previous solve's (x, y): not across sub-problems
    ),
    "PROXQP": SolverSpec("qp", {"eps_abs": 1e-9, "eps_rel": 0.0, "max_iter": 10000}, warm_start=False),
    "HIGHS": SolverSpec("qp", {}, 2e-7),
}

#: CVXPY solvers that cannot solve these models at all, with the reason (CVXPY 1.9.3).
EXCLUDED: dict[str, str] = {
    "SCIPY": "LP only (no quadratic or conic terms)",
    "ECOS_BB": "ECOS again (branch and bound is for integer variables)",
}

_USABLE = (cp.OPTIMAL, cp.OPTIMAL_INACCURATE)
# An accepted step never raises the exact violation above max(current, this) (m).
_FEAS_KEEP = 1e-7
# The exact check's tolerance (m), as in SubProblem.is_feasible.
_FEAS_TOL = 1e-6
# Consecutive failed convex solves (solver failure or unusable status) before giving up.
_MAX_FAILS = 3


@dataclass(frozen=True)
class ScpOptions:
    """Settings of the SCP loop.

    Parameters
    ----------
    max_iter : int
        Cap on convex solves per sub-problem (≥ 1).
    trust_radius : float or None
        Initial ∞-norm trust radius Δ₀ (m); ``None`` uses the sub-problem's ``step_max``.
    trust_min : float
        Stop when a rejected step shrinks Δ below this (m).
    xtol : float
        Stop after an accepted step whose ∞-norm is below this (m).
    ftol : float
        Stop when the predicted or the actual merit decrease is below ``ftol·(1 + |merit|)``.
    penalty : float
        μ, the exact-penalty weight on the ℓ∞ violation (cost units per m).
    polygon_sides : int
        Sides (even, ≥ 8) of the inscribed polygon that replaces each SOC step bound in the QP
        model; its vertices cluster around the current step direction (see ``_polygon_faces``).
    obstacles_per_segment : int
        Half-plane slots per segment (≥ 1): each iteration fills them with the circles of least
        clearance to the current segment, so the model's size does not grow with the number of
        circles (wall chains). Circles left out are still judged by the exact merit.
    margin : float or None
        Inward tightening of every bound (m); ``None`` uses the solver's default.
    accept_model_optimum : bool
        Also stop after an accepted, feasible step that the model predicted well
        (``|ρ − 1| < 0.1``), that ends inside the trust region (``< Δ/2``) and is short
        (``< step_max/4``), saving the confirming convex solve.
    solver_options : mapping
        Extra keyword arguments for ``cvxpy.Problem.solve`` (solver settings), merged over the
        back-end's defaults; stored read-only.
    """

    max_iter: int = 30
    trust_radius: float | None = None
    trust_min: float = 1e-7
    xtol: float = 1e-4
    ftol: float = 1e-5
    penalty: float = 1e3
    polygon_sides: int = 16
    obstacles_per_segment: int = 6
    margin: float | None = None
    accept_model_optimum: bool = True
    solver_options: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        freeze(self, "max_iter", check_int("max_iter", self.max_iter, 1))
        freeze(self, "trust_radius", check_float("trust_radius", self.trust_radius, 0.0, True, True, "m"))
        for name in ("trust_min", "xtol", "ftol", "penalty"):
            freeze(self, name, check_float(name, getattr(self, name), 0.0, strict=True))
        sides = check_int("polygon_sides", self.polygon_sides, 8)
        if sides % 2:
            raise ValueError(f"polygon_sides: must be an even integer >= 8, got {sides}")
        freeze(self, "polygon_sides", sides)
        freeze(
            self, "obstacles_per_segment", check_int("obstacles_per_segment", self.obstacles_per_segment, 1)
        )
        freeze(self, "margin", check_float("margin", self.margin, 0.0, none=True, unit="m"))
        freeze(self, "accept_model_optimum", check_bool("accept_model_optimum", self.accept_model_optimum))
        freeze(self, "solver_options", check_mapping("solver_options", self.solver_options))


@dataclass(frozen=True)
class _Local:
    """The circles one solve can meet: those within ``reach`` (m) of ``wp_1``, plus clearance."""

    params: Params
    reach: float

    @classmethod
    def of(cls, params: Params, x: NDArray, length_max: float) -> _Local:
        W = x.reshape(-1, 2)
        length = float(np.linalg.norm(W[0] - params.start) + np.linalg.norm(np.diff(W, axis=0), axis=1).sum())
        reach = 1.25 * max(length_max, length) + 1.0
        c = params.circles
        if not c.shape[0]:
            return cls(params, np.inf)
        gap = np.linalg.norm(c[:, :2] - params.start, axis=1) - c[:, 2] - params.d_safe
        keep = gap <= reach
        if keep.all():
            return cls(params, np.inf)
        return cls(replace(params, circles=c[keep]), reach)


class CvxpyCompiled(CompiledBase):
    """A sub-problem shape compiled to one DPP ``cvxpy.Problem``; :meth:`solve` runs the SCP loop.

    A solver exception becomes status ``"solver_error"`` (message kept, last accepted iterate
    returned); a warm start of the wrong size or not finite is replaced by the formulation's
    initial guess.

    Attributes
    ----------
    name : str
        Back-end name, e.g. ``"cvxpy-clarabel"``.
    subproblem : SubProblem
    build_time_s : float
        Time (s) to build the model and canonicalise it (one solve on a dummy instance).
    """

    options: ScpOptions

    def _build(self) -> None:
        options, subproblem = self.options, self.subproblem
        spec = SOLVERS[self.solver]
        self.warm = spec.warm_start
        self.cold_first = spec.cold_first
        self.margin = spec.margin if options.margin is None else options.margin
        self.solver_kwargs = {**spec.options, **options.solver_options}
        if self.solver == "HIGHS":
            silence_highs_banner()
        self.n = subproblem.shape.n
        self.model = ConvexModel(
            spec.kind,
            self.n - 1,
            subproblem.shape.n_circles,
            options.obstacles_per_segment,
            options.polygon_sides,
            options.penalty,
        )
        #: set to a list to record ``(iteration, predicted, actual, step, radius, violation)``
        self.trace: list | None = None
        self._clock = SolveClock()  # the current solve's (replaced at the start of each)
        self._warm_up()

    def _warm_up(self) -> None:
        """Canonicalise the problem once (CVXPY caches the DPP parameter map) on dummy values."""
        pk = self.model.pack
        pk.buf[:] = 1.0
        pk["center"] = 0.0
        pk["start"] = 0.0
        if self.model.c:
            pk["off"] = -1.0
        pk.push()
        try:
            self.model.problem.solve(solver=self.solver, warm_start=self.warm, **self.solver_kwargs)
        except cp.error.SolverError:
            pass  # the dummy instance only serves to build CVXPY's cache

    def _merit(self, x: NDArray, params: Params, local: _Local) -> tuple[float, float]:
        """True merit ``cost + μ·violation`` and the exact violation (m) at ``x``.

        Judged against ``local.params`` (only the circles a sub-path of length ≤ ``local.reach``
        can touch) when ``x`` is that short — the same numbers as with every circle — else against
        ``params``.
        """
        sp = self.subproblem
        W = x.reshape(-1, 2)
        length = float(np.linalg.norm(W[0] - params.start) + np.linalg.norm(np.diff(W, axis=0), axis=1).sum())
        p = local.params if length <= local.reach else params
        with self._clock.check():
            cost, v = sp.evaluate(x, p)
        return cost + self.options.penalty * v, v

    def _solve(self, params: Params, warm_start: NDArray | None, t0: float) -> SubSolution:
        sp, opt, mdl = self.subproblem, self.options, self.model
        self._clock = clock = SolveClock()
        x = prepare_warm_start(sp, params, warm_start)
        if self.cold_first:  # CVXPY keeps the last solution per solver name in this private cache
            mdl.problem._solver_cache.pop(self.solver, None)
        step_max, length_max = float(sp.step_max(params)), float(sp.length_max(params))
        delta = step_max if opt.trust_radius is None else opt.trust_radius
        delta = max(delta, 10 * opt.trust_min)
        local = _Local.of(params, x, length_max)
        merit, viol = self._merit(x, params, local)
        converged, broke, message, it, solved, fails = False, False, "", 0, 0, 0
        while it < opt.max_iter:
            it += 1
            Wk = x.reshape(-1, 2)
            try:
                mk = mdl.set_point(Wk, local.params, step_max, length_max, delta, self.margin)
                with clock.solver(), warnings.catch_warnings():  # "inaccurate": the exact merit judges
                    warnings.simplefilter("ignore", UserWarning)
                    mdl.problem.solve(solver=self.solver, warm_start=self.warm, **self.solver_kwargs)
                own = getattr(mdl.problem.solver_stats, "solve_time", None)
                if isinstance(own, int | float):
                    clock.add_own(float(own))
                Wn, model_status = mdl.W.value, mdl.problem.status
            except cp.error.SolverError as exc:  # the solver reported a failure: like a rejected step
                Wn, model_status = None, f"SolverError: {exc}"
            except Exception as exc:  # anything else is a bug in the solver stack: a status, no raise
                msg = f"{self.solver} raised {type(exc).__name__}: {exc}"
                return finish(sp, params, x, "solver_error", it, t0, self.build_time_s, msg, clock=clock)
            if model_status not in _USABLE or Wn is None:
                fails += 1
                delta *= 0.25
                message = f"{self.solver}: convex model status {model_status!r}"
                if fails >= _MAX_FAILS or delta < opt.trust_min:
                    broke = True
                    break
                continue
            fails = 0
            solved += 1
            tol = opt.ftol * (1.0 + abs(merit))
            pred = mk - float(mdl.problem.value)
            if pred <= tol:
                converged = True
                break
            xn = Wn.reshape(-1)
            mn, vn = self._merit(xn, params, local)
            actual = merit - mn
            step = float(np.max(np.abs(xn - x)))
            ratio = actual / pred
            if self.trace is not None:
                self.trace.append((it, pred, actual, step, delta, vn))
            # once feasible, stay feasible: a step that trades cost for violation is rejected
            if ratio >= 0.1 and vn <= max(viol, _FEAS_KEEP):
                x, merit, viol = xn, mn, vn
                if ratio > 0.75 and step > 0.9 * delta:
                    delta = min(2.0 * delta, 4.0 * max(length_max, step_max))
                elif ratio < 0.25:
                    delta = 0.5 * delta
                if step < opt.xtol or actual <= tol:
                    converged = True
                    break
                # the model was right (ρ ≈ 1) and its minimiser lies inside the trust region: the
                # step is a Newton-like step of an accurate local model, and what is left after it
                # is second order in its length — stop if that length is small
                if (
                    opt.accept_model_optimum
                    and abs(ratio - 1.0) < 0.1
                    and step < 0.5 * delta
                    and step < 0.25 * step_max
                    and vn <= _FEAS_KEEP
                ):
                    converged = True
                    break
            else:
                delta = 0.5 * min(delta, step)
                if delta < opt.trust_min:
                    converged = True
                    break
        feasible = viol <= _FEAS_TOL  # exact (see _merit); finish() judges again with every circle
        if broke and feasible and solved:
            status = "feasible"
        elif broke:
            # the convex solver's own iteration/time cap (CVXPY cannot tell which) vs. a failure
            capped = model_status == cp.USER_LIMIT and not feasible
            status = "max_iterations" if capped else "solver_error"
        elif converged:
            status = "optimal" if feasible else "infeasible"
        elif feasible:
            status = "feasible"
            message = message or f"stopped after {it} convex solves"
        else:
            status = "max_iterations" if it >= opt.max_iter else "infeasible"
        return finish(sp, params, x, status, it, t0, self.build_time_s, message, clock=clock)


class CvxpyBackend(BackendBase):
    """``cvxpy-<solver>``: SCP over one DPP ``cvxpy.Problem`` per shape.

    Parameters
    ----------
    solver : str
        CVXPY solver name, a key of :data:`SOLVERS` (any case).
    **options
        Fields of :class:`ScpOptions`.
    """

    family = "cvxpy"
    Options = ScpOptions
    Compiled = CvxpyCompiled

    def check_solver(self, solver: str) -> str:
        solver = solver.upper()
        if solver in EXCLUDED:
            raise ValueError(f"solver: {solver} is not supported here: {EXCLUDED[solver]}")
        if solver not in SOLVERS:
            raise ValueError(f"solver: unknown CVXPY solver {solver!r}; supported: {sorted(SOLVERS)}")
        return solver


#: Solvers registered as back-ends (when CVXPY finds them installed).
REGISTERED: tuple[str, ...] = tuple(SOLVERS)


def backends() -> dict[str, Callable[..., CvxpyBackend]]:
    """Factories of the ``cvxpy-<solver>`` back-ends whose solver CVXPY finds installed."""
    installed = set(cp.installed_solvers())
    out: dict[str, Callable[..., CvxpyBackend]] = {}
    for solver in REGISTERED:
        if solver in installed:
            out[f"cvxpy-{solver.lower()}"] = lambda solver=solver, **options: CvxpyBackend(solver, **options)
    return out


def excluded() -> dict[str, str]:
    """``cvxpy-<solver>`` names this family knows but cannot offer here, with the reason."""
    installed = set(cp.installed_solvers())
    out = {f"cvxpy-{name.lower()}": why for name, why in EXCLUDED.items() if name in installed}
    for solver in REGISTERED:
        if solver not in installed:
            out[f"cvxpy-{solver.lower()}"] = f"CVXPY {cp.__version__} finds no {solver} solver installed"
    return out
