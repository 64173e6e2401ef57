"""The one result type every planner returns (RHO over any back-end, A*, CG1, CG2)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "PlanStatus",
    "STATUSES",
    "STATUS_MEANINGS",
    "PROFILE_PARTS",
    "PROFILE_EXTRA",
    "IterationRecord",
    "PlanResult",
    "profile_from_iterations",
]

PlanStatus = Literal[
    "reached", "stalled", "max_iterations", "infeasible", "solver_error", "timeout", "no_path"
]
#: What each plan status means — the one place they are documented. ``reached`` is the only success.
STATUS_MEANINGS: dict[str, str] = {
    "reached": "the path ends at the goal and the exact clearance check passed on every segment "
    "(start == goal: a one-point path)",
    "stalled": "RHO: the end-to-goal distance stopped improving (a local minimum the restarts did not leave)",
    "max_iterations": "an iteration cap was hit before the goal: RHO's own, or a sub-problem solver's",
    "timeout": "a time cap was hit: a sub-problem solver's, or the harness's per-run limit",
    "infeasible": "a sub-problem had no feasible point, or the finished path failed the exact check",
    "solver_error": "a solver raised or returned no usable point",
    "no_path": "grid planners: no obstacle-free grid path joins start and goal",
}
#: Every status a :class:`PlanResult` may carry (:data:`STATUS_MEANINGS`).
STATUSES: tuple[str, ...] = tuple(STATUS_MEANINGS)


@dataclass
class IterationRecord:
    """One receding-horizon iteration (RHO) or one search (grid planners).

    Attributes
    ----------
    solve_time_s : float
        Wall time of the sub-problem solve (s).
    iterations : int
        Inner solver iterations.
    d_e2g : float
        Distance (m) from the sub-path's end to the goal after this iteration.
    status : str
        The sub-problem's status as the back-end reported it.
    model_time_s : float
        The back-end layer's share of ``solve_time_s`` (s): model assembly, parameter updates, merit
        evaluations (:attr:`solvers.contract.SubSolution.model_time_s`).
    solver_time_s : float
        Wall time inside the solver's own calls (s), part of ``solve_time_s``.
    solver_own_time_s : float
        The time the solver reports for itself (s), NaN if it reports none.
    check_time_s : float
        Exact checks of the sub-problem (s): the back-end's in-loop ones and the final one.
    solver_calls : int
        Solver calls (QPs, NLP or convex solves) in this iteration.
    setup_time_s : float
        Planner-side set-up of the sub-problem (s): building its parameters, their validation, the
        random initial sub-paths (``rho_init="random"``) and the calls into the back-end, outside
        ``solve_time_s`` and the checks.
    shift_time_s : float
        Building the next warm start (s): the shifted sub-path.
    fallback : str
        ``""`` when the sub-problem's own solution was used; otherwise what the safeguard of
        :class:`~rho_bench.planners.rho_config.RHOConfig` (``fallback``) used instead: ``"cold"`` (a second
        solve from the initial guess), ``"tail"`` (the warm start, exactly feasible) or ``"guess"``
        (the formulation's feasible initial guess).
    candidates : int
        Starts solved for this sub-problem (RHO): 1 with ``rho_init="warm"``; with ``"random"`` the
        random initial sub-paths drawn plus the warm start. 0 for grid searches.
    solves : int
        Back-end solves (``Compiled.solve`` calls) of this sub-problem: the candidates plus the
        safeguard's retry, if any; the times and counts above sum over all of them. 0 for grid
        searches.
    chosen : int
        Which candidate's solution was used: 0 the warm start, ``i ≥ 1`` the i-th random start, -1
        none (the safeguard's, :attr:`fallback`, or the plan ended).
    """

    solve_time_s: float
    iterations: int
    d_e2g: float
    status: str = "optimal"
    model_time_s: float = 0.0
    solver_time_s: float = 0.0
    solver_own_time_s: float = float("nan")
    check_time_s: float = 0.0
    solver_calls: int = 0
    setup_time_s: float = 0.0
    shift_time_s: float = 0.0
    fallback: str = ""
    candidates: int = 0
    solves: int = 0
    chosen: int = -1


#: Keys of :attr:`PlanResult.profile` (s) whose sum is ``plan_time_s``, in print order.
PROFILE_PARTS: tuple[str, ...] = ("model", "solver", "checks", "setup", "shift", "rest")
#: Further keys of :attr:`PlanResult.profile` (s), outside that sum: the solver's self-reported time
#: (a part of ``solver``) and the exact check of the finished path (after the plan's clock stops).
PROFILE_EXTRA: tuple[str, ...] = ("solver_own", "path_check")


@dataclass
class PlanResult:
    """A planned global path and how it was obtained.

    Attributes
    ----------
    planner : str
        ``"rho"``, ``"rho-warm"``, ``"rho-guided"``, ``"astar"``, ``"cg1"``, ``"cg2"``, ...
    backend : str or None
        The solver back-end name for RHO (``"qp-daqp"``, ...), None for grid planners.
    backend_form : str
        How the back-end evaluated the sub-problems when its family has several ways (the compiled
        object's ``form``, e.g. CasADi's ``"C (...)"`` or ``"interpreted (no C compiler ...)"``),
        else empty.
    status : str
        One of :data:`STATUSES`.
    path : ndarray, shape (N, 2)
        Waypoints (m), from the start; ends at the goal when ``status == "reached"``.
    plan_time_s : float
        Wall time of the whole plan (s), build time excluded.
    build_time_s : float
        One-off set-up time (s): compiling a back-end, building a graph.
    iterations : list of IterationRecord
    message : str
        Why it failed, or empty.
    profile : dict of str to float
        Where ``plan_time_s`` went (s), RHO only (empty for grid planners): the keys of
        :data:`PROFILE_PARTS` (model building in the back-end layer, solver calls, exact checks,
        sub-problem set-up, warm-start shift, the rest of the loop) sum to ``plan_time_s``; the keys of
        :data:`PROFILE_EXTRA` are outside that sum (``solver_own`` NaN when the solver reports no time).
    rho_init : str
        RHO: how each sub-problem was started (``"random"``, ``"warm"``; ``RHOConfig.rho_init``);
        empty for grid planners.
    init_samples : int
        RHO: random initial sub-paths per sub-problem (K; 0 with ``"warm"`` and for grid planners).
    """

    planner: str
    status: str
    path: NDArray[np.float64]
    plan_time_s: float
    backend: str | None = None
    backend_form: str = ""
    build_time_s: float = 0.0
    iterations: list[IterationRecord] = field(default_factory=list)
    message: str = ""
    profile: dict[str, float] = field(default_factory=dict)
    rho_init: str = ""
    init_samples: int = 0

    def __post_init__(self) -> None:
        if self.status not in STATUSES:
            raise ValueError(f"status: must be one of {STATUSES}, got {self.status!r}")
        p = np.asarray(self.path, dtype=float).reshape(-1, 2)
        self.path = p

    @property
    def success(self) -> bool:
        """True if the goal was reached by a path that passed the exact clearance check."""
        return self.status == "reached"

    @property
    def length_m(self) -> float:
        """Length of the polyline (m)."""
        if self.path.shape[0] < 2:
            return 0.0
        return float(np.linalg.norm(np.diff(self.path, axis=0), axis=1).sum())

    @property
    def solve_time_s(self) -> float:
        """Sum of the per-iteration solve times (s)."""
        return float(sum(r.solve_time_s for r in self.iterations))

    @property
    def n_iterations(self) -> int:
        """Number of receding-horizon iterations (or searches)."""
        return len(self.iterations)

    @property
    def subproblem_solves(self) -> int:
        """Back-end solves over the whole plan (RHO; the cost of the initialisation in solves), 0 for
        grid planners."""
        return int(sum(r.solves for r in self.iterations))

    @property
    def inner_iterations(self) -> int:
        """Sum of the inner solver iterations."""
        return int(sum(r.iterations for r in self.iterations))

    def to_dict(self) -> dict:
        """A JSON-ready dict (path as a list of ``[x, y]``)."""
        d = asdict(self)
        d["path"] = self.path.tolist()
        d["length_m"] = self.length_m
        d["success"] = self.success
        return d


def profile_from_iterations(
    records: list[IterationRecord], plan_time_s: float, path_check_s: float = 0.0
) -> dict[str, float]:
    """:attr:`PlanResult.profile` (s) from a plan's iteration records and its total time.

    ``rest`` is ``plan_time_s`` minus the other parts (the loop's own bookkeeping), never below 0.
    """
    model = float(sum(r.model_time_s for r in records))
    solver = float(sum(r.solver_time_s for r in records))
    checks = float(sum(r.check_time_s for r in records))
    setup = float(sum(r.setup_time_s for r in records))
    shift = float(sum(r.shift_time_s for r in records))
    owns = [r.solver_own_time_s for r in records if r.solver_own_time_s == r.solver_own_time_s]
    return {
        "model": model,
        "solver": solver,
        "checks": checks,
        "setup": setup,
        "shift": shift,
        "rest": max(float(plan_time_s) - model - solver - checks - setup - shift, 0.0),
        "solver_own": float(sum(owns)) if owns else float("nan"),
        "path_check": float(path_check_s),
    }
