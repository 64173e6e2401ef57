"""CG1: congestion-aware grid search (after Zhang et al. 2020, whose exact cost is not public).

Our reading: the search of :mod:`rho_bench.planners.grid_search` with edge cost ``d·(1 + β·ρ)``,
``d`` the move length (m) and ρ the crowd map in ``world.density`` — whatever memory the caller put
there (OLM in the paper's Case 3, the same memory as every planner in Case 2). By default ρ is
divided by the map maximum (``density_scale="max"``, ρ ∈ [0, 1]) so β means the same for any memory,
as RHO scales its P; β = :data:`DEFAULT_BETA` unless given. With an empty map (all zeros) CG1 is A*.
Any-angle smoothing is on by default and never raises the search cost.
"""

from __future__ import annotations

from rho_bench.planners.grid_search import DEFAULT_CELL, plan_on_grid
from rho_bench.planners.result import PlanResult
from rho_bench.worlds.snapshot import World

__all__ = ["NAME", "DEFAULT_BETA", "plan"]

NAME = "cg1"
#: Congestion weight β (dimensionless with ``density_scale="max"``): a metre through the busiest
#: cell of the map costs ``1 + β`` metres. Ours (the paper gives none), chosen by the rule written in
#: ``experiments/builtin/case2-dev.toml`` (applied by ``python -m rho_bench.report.selection``) among
#: {0.5, 1, 2, 4, 8} on Case 2's development seeds 100–109 (OLM, robot-crowd yardstick, 90 plans,
#: all reached): mean travel time 161.1 / 161.4 / 157.7 / 155.2 / 147.9 s. 8 is the grid's edge.
DEFAULT_BETA: float = 8.0


def plan(
    world: World,
    *,
    beta: float = DEFAULT_BETA,
    density_scale: str = "max",
    cell: float = DEFAULT_CELL,
    smooth: bool = True,
    connect_radius: float | None = None,
    name: str = NAME,
) -> PlanResult:
    """Congestion-aware path from ``world.start`` to ``world.goal`` on ``world.density``.

    Parameters
    ----------
    world : World
    beta : float
        Congestion weight β ≥ 0 (default :data:`DEFAULT_BETA`).
    density_scale : {"max", "none"}
        ``"max"`` divides ρ by the map maximum; ``"none"`` uses the map's own unit.
    cell : float
        Planning-cell side (m), default 0.1.
    smooth : bool
        Any-angle shortcutting after the search (default True).
    connect_radius : float, optional
        Search radius (m) for joining start/goal to the grid.
    name : str
        Planner name recorded in the result.

    Returns
    -------
    PlanResult
    """
    return plan_on_grid(
        world,
        planner=name,
        beta=beta,
        cell=cell,
        density_scale=density_scale,
        smooth=smooth,
        connect_radius=connect_radius,
    )
