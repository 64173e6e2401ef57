"""What every back-end returns and promises: the result type, its statuses, the two protocols.

A back-end family module (the built-in ones are :mod:`solvers.qp.sqp`, :mod:`solvers.casadi.backend`,
:mod:`solvers.cvxpy.scp` and :mod:`solvers.cvxpy.cvxpygen_scp`; or a third party's) exposes
``backends() -> dict[str, Callable[..., Backend]]``; see :mod:`solvers.registry`. A :class:`Backend`
compiles a :class:`formulations.SubProblem` once per shape (untimed); the :class:`Compiled` object then
solves it for many :class:`formulations.Params` and returns a :class:`SubSolution`.

``Compiled.solve`` raises ``ValueError`` for bad parameters (via ``SubProblem.validate``) and never
raises for solver trouble: that becomes ``status="solver_error"`` with the message kept. Statuses
are defined once, in :data:`STATUS_MEANINGS`. How the built-in families keep this contract (a base
class per side, the one way to build a :class:`SubSolution`, option checkers) is the template kit,
:mod:`solvers.family_kit`; a third party may use it or only these protocols.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from formulations.subproblem import Params, SubProblem

__all__ = [
    "STATUS_MEANINGS",
    "SUB_STATUSES",
    "SUCCESS_STATUSES",
    "SubSolution",
    "Compiled",
    "Backend",
]


#: Every status a :class:`SubSolution` may carry, and what it means (the one place they are defined).
#: ``optimal``/``feasible`` are successes only if the exact check also passes
#: (:attr:`SubSolution.success`); a cap reached *at* an exactly feasible point is reported as
#: ``feasible``, so ``max_iterations`` and ``timeout`` always come with a point that fails it.
STATUS_MEANINGS: dict[str, str] = {
    "optimal": "the solver converged (its own optimality test passed)",
    "feasible": "the solver stopped early (iteration or time cap, acceptable level, stalled step) at a "
    "point that passes the exact 1e-6 m check",
    "infeasible": "the solver ended at a point that fails the exact check, or proved the sub-problem "
    "infeasible",
    "max_iterations": "the iteration cap was reached at a point that fails the exact check",
    "timeout": "a CPU or wall-time cap was reached at a point that fails the exact check",
    "solver_error": "the solver raised, failed numerically or returned no finite point (message kept)",
}
#: Statuses a :class:`SubSolution` may carry (keys of :data:`STATUS_MEANINGS`).
SUB_STATUSES: tuple[str, ...] = tuple(STATUS_MEANINGS)
#: Statuses that claim success (subject to the exact check).
SUCCESS_STATUSES: tuple[str, ...] = ("optimal", "feasible")


@dataclass
class SubSolution:
    """The result of one sub-problem solve.

    Attributes
    ----------
    x : ndarray, shape (nx,)
        Decision vector ``[x_2, y_2, ..., x_n, y_n]`` (m) of the returned point.
    waypoints : ndarray, shape (n, 2)
        ``wp_1..wp_n`` (m).
    cost : float
        Eq. 31 at ``x`` by the formulation (``SubProblem.evaluate``), NaN if ``x`` is not finite.
    status : str
        One of :data:`SUB_STATUSES`; :data:`STATUS_MEANINGS` says what each means.
    iterations : int
        Inner solver iterations (SQP/SCP outer iterations, IPOPT iterations, ...).
    solve_time_s : float
        Wall time of the solve (s), exact feasibility check excluded.
    build_time_s : float
        The compile time of the back-end that produced it (s).
    violation : float
        Exact largest constraint violation (m) at ``x`` (``SubProblem.evaluate``), inf if not finite.
    feasible : bool
        ``violation ≤ 1e-6`` m.
    message : str
        Solver message (why it failed), or empty.
    solver_time_s : float
        Wall time (s) spent inside the solver's own calls (``qpsolvers.solve_problem``, the CasADi
        ``nlpsol`` call, ``cvxpy.Problem.solve``), part of ``solve_time_s``; 0 if not measured.
    solver_own_time_s : float
        The time (s) the solver itself reports for those calls (DAQP's set-up + solve time, IPOPT's
        ``t_wall_total``, CVXPY's ``solver_stats.solve_time``), NaN if it reports none.
    check_time_s : float
        Wall time (s) of exact checks: those the family runs inside its loop (part of
        ``solve_time_s``) plus the final ``SubProblem.evaluate`` of
        :func:`solvers.family_kit.finish` (outside it).
    final_check_time_s : float
        The part of ``check_time_s`` (s) spent in :func:`solvers.family_kit.finish`'s final check.
    solver_calls : int
        Number of solver calls (QPs, NLP solves, convex solves) behind ``solver_time_s``.
    refused_updates : int
        Solver calls whose warm-start data update the solver refused (OSQP's
        ``osqp_update_data_vec`` returning an error, :mod:`solvers.cvxpy.osqp_updates`). Each is a failed
        call, counted in ``solver_calls``: its answer, to the stale data the solver kept, is
        discarded and the same model solved again cold; ``message`` names the refusal.
    """

    x: NDArray[np.float64]
    waypoints: NDArray[np.float64]
    cost: float
    status: str
    iterations: int
    solve_time_s: float
    build_time_s: float
    violation: float = 0.0
    feasible: bool = True
    message: str = ""
    solver_time_s: float = 0.0
    solver_own_time_s: float = float("nan")
    check_time_s: float = 0.0
    final_check_time_s: float = 0.0
    solver_calls: int = 0
    refused_updates: int = 0

    def __post_init__(self) -> None:
        if self.status not in SUB_STATUSES:
            raise ValueError(f"status: must be one of {SUB_STATUSES}, got {self.status!r}")

    @property
    def success(self) -> bool:
        """Status ``optimal`` or ``feasible`` *and* the point passes the exact check (1e-6 m)."""
        return self.status in SUCCESS_STATUSES and self.feasible

    @property
    def model_time_s(self) -> float:
        """Our layer's share of ``solve_time_s`` (s): model assembly, parameter updates, merit
        evaluations, warm-start handling — everything but the solver calls and in-loop exact checks."""
        inner_checks = max(self.check_time_s - self.final_check_time_s, 0.0)
        return max(self.solve_time_s - self.solver_time_s - inner_checks, 0.0)



@runtime_checkable
class Compiled(Protocol):
    """A back-end compiled for one :class:`formulations.Shape`."""

    name: str
    subproblem: SubProblem
    build_time_s: float

    def solve(self, params: Params, warm_start: NDArray[np.float64] | None = None) -> SubSolution:
        """Solve for ``params``, starting from ``warm_start`` ``(nx,)`` if given (else the
        formulation's ``initial_guess``). Raises ``ValueError`` for bad ``params`` only."""
        ...


@runtime_checkable
class Backend(Protocol):
    """A named solver route (``"qp-daqp"``, ``"casadi-ipopt"``, ``"cvxpy-clarabel"``, ...)."""

    name: str

    def compile(self, subproblem: SubProblem) -> Compiled:
        """Build what is needed to solve sub-problems of ``subproblem.shape`` (untimed)."""
        ...

