"""The qpsolvers solvers of the sequential-QP family and their settings (data only).

Chosen by the rules written beside each entry; :mod:`solvers.qp.sqp` applies them.
"""

from __future__ import annotations

__all__ = ["SOLVER_DEFAULTS", "SOLVER_MARGIN", "EXCLUDED", "SUPPORTED"]

#: Per-solver settings for accurate QPs of this size (≤ 30 variables, ≤ 150 rows). OSQP (1.x names):
#: its documented route to high accuracy, solution polishing (an exact solve on the active set
#: ADMM found) with refinement steps, adaptive ρ and an iteration cap; the ADMM tolerance is the
#: one of {1e-3, 1e-4, 1e-5, 1e-6} under which the sequential QP solved most of the conformance
#: sub-problems, then with the fewest QPs (4/4 in 1-2 QPs each at 1e-3, 4/4 in 2-4 at 1e-4, 3/4 at
#: 1e-5, 0/4 at 1e-6, where ADMM hits the cap):
#: polishing, not ADMM's tolerance, gives the accuracy, and the row check after every solve rejects
#: an unpolished answer that misses the rows. ProxQP: tight absolute tolerance with no relative
#: one (as qpbenchmark's high-accuracy settings), an iteration cap, and its primal-infeasibility
#: solving mode (see :data:`_CLOSEST_FEASIBLE`). QPALM (qpalm 1.3): ``eps_abs = eps_rel`` by OSQP's rule,
#: ``κ`` twice it (:data:`SOLVER_MARGIN`); {1e-3, 1e-4, 1e-5, 1e-6} all solve 4/4 conformance
#: sub-problems in 4 QPs, so (our tie-break, as for ``cvxpy-qpalm``) whole plans decide: most
#: ``rho-warm`` plans that hold to qp-daqp's plan of the same map by the cross-CPU rule
#: (tests/reference_check.py), then the loosest. On development maps 100-102 (never in a report):
#: 0/3 at 1e-3, 1/3 at 1e-4, 2/3 at 1e-5 and 1e-6, so 1e-5 (`python tests/benchmarks/qpalm_rule.py`: each map
#: planned by qp-daqp, then by qp-qpalm at each tolerance, held by ``mismatches``). First chosen on the stored
#: reference maps 0-2 (0/3, 2/3, 3/3, 3/3: the same choice), which the solvers race also shows.
SOLVER_DEFAULTS: dict[str, dict] = {
    "daqp": {"primal_tol": 1e-10},
    "quadprog": {},
    "piqp": {},
    "clarabel": {},
    "osqp": {
        "eps_abs": 1e-3,
        "eps_rel": 1e-3,
        "max_iter": 10000,
        "polishing": True,
        "polish_refine_iter": 3,
        "adaptive_rho": True,
    },
    "proxqp": {"eps_abs": 1e-9, "eps_rel": 0.0, "max_iter": 10000, "primal_infeasibility_solving": True},
    "highs": {"time_limit": 1.0},
    "ecos": {},
    "scs": {"eps_abs": 1e-9, "eps_rel": 1e-9, "max_iters": 20000},
    "qpalm": {"eps_abs": 1e-5, "eps_rel": 1e-5, "max_iter": 10000},
}
#: Tightening ``κ`` (m) of the linearised rows per solver: at least twice the solver's own primal
#: tolerance, so that an accepted QP step is exactly feasible for the rows.
SOLVER_MARGIN: dict[str, float] = {"osqp": 4e-5, "scs": 4e-6, "highs": 2e-5, "qpalm": 2e-5}
#: Solvers qpsolvers has that this family does not register, and why. Empty: every solver in
#: :data:`SOLVER_DEFAULTS` is in the race; one that struggles shows it in its success rate (OSQP
#: often stops at its iteration cap on these small degenerate QPs, whose steps are chains of
#: active rows: ADMM converges slowly there, and a QP it does not solve shrinks the trust region).
EXCLUDED: dict[str, str] = {}
#: Solvers this family offers when qpsolvers has them.
SUPPORTED: tuple[str, ...] = tuple(s for s in SOLVER_DEFAULTS if s not in EXCLUDED)
#: ProxQP's status when, in primal-infeasibility solving mode, it returns the closest primal
#: feasible point: it reports PROXQP_PRIMAL_INFEASIBLE on some feasible QPs of this family (13 of
#: 111 exported from two random-map plans). Its closest point is a solution of the QP whenever it
#: satisfies the rows (distance 0), which the row check that follows every solve decides.
_CLOSEST_FEASIBLE = "PROXQP_SOLVED_CLOSEST_PRIMAL_FEASIBLE"
_SPARSE_ONLY = {"clarabel", "osqp", "highs", "scs", "qpalm"}
