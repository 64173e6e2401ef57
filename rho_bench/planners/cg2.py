"""CG2: congestion-aware grid search on the PUM map (after Ge et al. 2023).

CG2 *is* CG1's search (:func:`rho_bench.planners.cg1.plan`, edge cost ``d·(1 + β·ρ)``) run on the PUM
estimate: the difference between the two baselines lies only in the memory that fills
``world.density``. The planner registry (:data:`rho_bench.planners.registry.PLANNERS`) records PUM as
CG2's memory; a run that names one memory for every planner (the paper's Case 2) makes CG1 and CG2
plan the same path.
"""

from __future__ import annotations

from rho_bench.planners import cg1
from rho_bench.planners.grid_search import DEFAULT_CELL
from rho_bench.planners.result import PlanResult
from rho_bench.worlds.snapshot import World

__all__ = ["NAME", "plan"]

NAME = "cg2"


def plan(
    world: World,
    *,
    beta: float = cg1.DEFAULT_BETA,
    density_scale: str = "max",
    cell: float = DEFAULT_CELL,
    smooth: bool = True,
    connect_radius: float | None = None,
) -> PlanResult:
    """CG1's search on ``world.density`` (meant to hold the PUM estimate), recorded as ``"cg2"``.

    Parameters are those of :func:`rho_bench.planners.cg1.plan`.
    """
    return cg1.plan(
        world,
        beta=beta,
        density_scale=density_scale,
        cell=cell,
        smooth=smooth,
        connect_radius=connect_radius,
        name=NAME,
    )
