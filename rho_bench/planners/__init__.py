"""Planners, the second floor of :mod:`rho_bench`: the receding-horizon driver over any back-end
(:mod:`~rho_bench.planners.rho`, its parameters in :mod:`~rho_bench.planners.rho_config`) and the
grid baselines (A*, CG1, CG2), all taking a :class:`~rho_bench.worlds.snapshot.World` and returning
a :class:`PlanResult`.

:data:`PLANNERS` (:mod:`rho_bench.planners.registry`) names them with the memory each plans on. A new
planner is one module plus one registry line. Imports :mod:`rho_bench.worlds` only (and
:mod:`solvers`, :mod:`formulations`, :mod:`memory`).
"""

from rho_bench.planners import astar, cg1, cg2
from rho_bench.planners.registry import PLANNERS, PlannerKind, parse_planners, planner_memory, run_planner
from rho_bench.planners.result import STATUSES, IterationRecord, PlanResult
from rho_bench.planners.rho import RHOPlanner, plan_rho
from rho_bench.planners.rho_config import RHOConfig

__all__ = [
    "PLANNERS",
    "STATUSES",
    "IterationRecord",
    "PlanResult",
    "PlannerKind",
    "RHOConfig",
    "RHOPlanner",
    "astar",
    "cg1",
    "cg2",
    "parse_planners",
    "plan_rho",
    "planner_memory",
    "run_planner",
]
