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
:mod:`solvers.cvxpy.model` (this family's internal helper).

Registered: ``cvxpy-clarabel``, ``cvxpy-ecos``, ``cvxpy-scs`` (conic model), ``cvxpy-piqp``,
``cvxpy-daqp``, ``cvxpy-osqp``, ``cvxpy-proxqp``, ``cvxpy-highs``, ``cvxpy-qpalm`` (QP model). OSQP runs
polished (ADMM tolerance 1e-3, as in :mod:`solvers.qp.sqp`: at 1e-6 it hit its cap on most models and
solved 2 of the 4 conformance sub-problems), with an iteration cap, adaptive ρ, and CVXPY's warm start of its
primal and dual from the previous solve; ProxQP
is solved cold (CVXPY 1.9.3's warm path calls proxsuite's ``update()`` with arguments it rejects)
and reports most elastic models primal infeasible; HiGHS once aborted the process after a failure
(``free(): invalid pointer``), which is why experiment runs are isolated in child processes. They are
in the race anyway: a solver that struggles shows it in its success rate. ``cvxpy-qpalm``: OSQP's rule
(most of the 4 conformance sub-problems solved, then fewest convex solves) ties at 4/4 in 4 for
``eps_abs = eps_rel`` of 1e-3, 1e-5, 1e-6 (margin twice it) and CVXPY's own 1e-8 / 1e-9 (1e-4: 7
solves); our tie-break, as for ``qp-qpalm``: the plans on random maps 0-2 that agree with
``cvxpy-daqp``'s (the same QP model, solved exactly) by the rule of tests/reference_check.py, most, then
the loosest: 0/3, 1/3, 1/3 and 2/3, so CVXPY's own settings. Left out (see
:data:`EXCLUDED`): SCIPY (LP only) and ECOS_BB (ECOS again), which cannot solve these models at all.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import cvxpy as cp
import numpy as np

from solvers.cvxpy.loop import ConvexResult, ScpCompiledBase, ScpOptions
from solvers.cvxpy.osqp_updates import watch
from solvers.family_kit import BackendBase, silence_highs_banner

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
    # CVXPY's own QPALM settings (eps_abs 1e-8, eps_rel 1e-9), chosen by OSQP's rule (module docstring)
    "QPALM": SolverSpec("qp", cold_first=True),  # its warm start is the previous solve's (x, y)
}

#: CVXPY solvers that cannot solve these models at all, with the reason (CVXPY 1.9.3).
EXCLUDED: dict[str, str] = {
    "SCIPY": "LP only (no quadratic or conic terms)",
    "ECOS_BB": "ECOS again (branch and bound is for integer variables)",
}


class CvxpyCompiled(ScpCompiledBase):
    """A sub-problem shape compiled to one DPP ``cvxpy.Problem``; :meth:`solve` runs the SCP loop
    (:class:`solvers.cvxpy.loop.ScpCompiledBase`).

    Per convex solve CVXPY does only what it must: ``Problem.get_problem_data`` re-applies the
    packed parameter vector to the cached DPP parameter map (no re-canonicalisation;
    ``ignore_dpp=False``), the solving chain calls the solver, and the chain's inverse maps the
    solution back; the solution is read from that inverse directly instead of
    ``Problem.unpack_results`` (which also stores every variable and dual value and re-evaluates the
    objective's expression tree, ~1 ms here).

    Attributes
    ----------
    name : str
        Back-end name, e.g. ``"cvxpy-clarabel"``.
    subproblem : SubProblem
    build_time_s : float
        Time (s) to build the model and canonicalise it (one solve on a dummy instance).
    """

    def _setup(self) -> None:
        spec = SOLVERS[self.solver]
        self.kind, self.default_margin = spec.kind, spec.margin
        self.warm = spec.warm_start
        self.cold_first = spec.cold_first
        self.solver_kwargs = {**spec.options, **self.options.solver_options}
        if self.solver == "HIGHS":
            silence_highs_banner()

    def _prepare(self) -> None:
        """Canonicalise the problem once (CVXPY caches the DPP parameter map) on dummy values."""
        self._dummy_values()
        try:
            self.model.problem.solve(solver=self.solver, warm_start=self.warm, **self.solver_kwargs)
        except cp.error.SolverError:
            pass  # the dummy instance only serves to build CVXPY's cache

    def _start(self) -> None:
        if self.cold_first:  # CVXPY keeps the last solution per solver name in this private cache
            self.model.problem._solver_cache.pop(self.solver, None)

    def _convex_solve(self) -> ConvexResult:
        prob, kw = self.model.problem, dict(self.solver_kwargs)
        data, chain, inverse = prob.get_problem_data(self.solver, ignore_dpp=False, solver_opts=kw)
        t0 = time.perf_counter()
        if self.solver == "OSQP":
            raw = self._osqp_call(prob, data, chain, kw)
        else:
            raw = chain.solve_via_data(prob, data, self.warm, False, kw)
        wall = time.perf_counter() - t0
        sol = chain.invert(raw, inverse)
        own = sol.attr.get("solve_time")
        own = float(own) if isinstance(own, int | float) else wall
        mdl = self.model
        W, sigma = sol.primal_vars.get(mdl.W.id), sol.primal_vars.get(mdl.sigma.id)
        if sol.status not in cp.settings.SOLUTION_PRESENT or W is None or sigma is None:
            return ConvexResult(None, sol.status, float("nan"), own)
        W = np.asarray(W, dtype=float).reshape(self.n - 1, 2)
        return ConvexResult(W, sol.status, mdl.objective_value(W, float(np.squeeze(sigma))), own)

    def _osqp_call(self, prob: cp.Problem, data: dict, chain: object, kw: dict) -> object:
        """OSQP's call on ``data``, never answering stale data (:mod:`solvers.cvxpy.osqp_updates`).

        CVXPY warm-starts from the cached ``osqp.OSQP`` object by updating its data; a
        :class:`~solvers.cvxpy.osqp_updates.RefusalWatch` records whether OSQP refused that update. A
        refused call is recorded on the solve clock (a failed solver call, its answer discarded)
        and the model is solved again cold, from a fresh set-up on ``data``. An ``osqp.OSQP`` of
        an unknown layout, which cannot be watched, is never warm-updated.
        """
        cache = prob._solver_cache  # CVXPY's per-solver cache: (osqp.OSQP, data, results)
        entry = cache.get(self.solver)
        w = watch(entry[0]) if entry is not None else None
        if entry is not None and w is None:
            cache.pop(self.solver, None)
        raw = chain.solve_via_data(prob, data, self.warm, False, kw)
        refused = w.take() if w is not None else []
        if refused:
            clock = self._clock
            clock.add_refusal(f"OSQP {refused[0]}")
            clock.calls += 1  # the refused call; the cold one is the call the loop times
            cache.pop(self.solver, None)
            raw = chain.solve_via_data(prob, data, self.warm, False, dict(self.solver_kwargs))
        return raw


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
