"""The planner registry: every planner by name, with the memory it plans on and whether it takes a back-end.

A planner is a function ``plan(world, **options) -> PlanResult`` (RHO also takes ``backend``). Its
entry says which crowd memory it plans on when a run names none — the paper's Case 3 frameworks:
RHO + PPUM, CG1 + OLM, CG2 + PUM, and A* on no memory (it ignores the crowd). A run that names a
memory (``--memory``, ``memory = ...`` in an experiment) gives it to every planner of the run: the
paper's Case 2, "all the planning algorithms utilized the same memory information".

A new planner is one module with its ``plan`` function plus one ``PLANNERS.add`` line below (or an
entry point in the group ``rho_bench.planners``: a callable returning ``{name: PlannerKind}``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Any

from rho_bench.planners import astar, cg1, cg2, rho
from rho_bench.planners.result import PlanResult
from rho_bench.registry import Registry
from rho_bench.worlds.snapshot import World

__all__ = ["PLANNERS", "PlannerKind", "run_planner", "planner_memory", "parse_planners"]

#: The memory a run builds for a planner that reads no crowd (A*): the ground truth, the
#: cheapest world (no training runs); the planner never looks at it.
NO_MEMORY = "truth"


@dataclass(frozen=True)
class PlannerKind:
    """One registered planner.

    Attributes
    ----------
    name : str
    plan : callable
        ``plan(world, **options) -> PlanResult``; with ``takes_backend``, also ``backend=NAME``.
    memory : str or None
        The memory it plans on when the run names none (a ``MEMORIES`` name), or None if it ignores
        the crowd map.
    takes_backend : bool
        Whether the planner solves sub-problems with a :mod:`solvers` back-end.
    description : str
    """

    name: str
    plan: Callable[..., PlanResult]
    memory: str | None
    takes_backend: bool
    description: str


#: Every planner, built-ins first.
PLANNERS: Registry[PlannerKind] = Registry("planner", "rho_bench.planners")


def _plan_rho(world: World, backend: str = "qp-daqp", **options: Any) -> PlanResult:
    """RHO; ``options`` that are :class:`~rho_bench.planners.rho.RHOConfig` fields configure the planner,
    the others go to the back-end."""
    names = {f.name for f in fields(rho.RHOConfig)}
    config = rho.RHOConfig(**{k: v for k, v in options.items() if k in names})
    return rho.plan_rho(world, backend, config, **{k: v for k, v in options.items() if k not in names})


def _plan_rho_guided(world: World, backend: str = "qp-daqp", **options: Any) -> PlanResult:
    """RHO whose sub-problems aim at a carrot on a congestion-aware guide route (``guide="route"``)."""
    if options.get("guide", "route") != "route":
        raise ValueError(f"guide: rho-guided always plans with guide='route', got {options['guide']!r}")
    return _plan_rho(world, backend, **{**options, "guide": "route"})


PLANNERS.add("rho", PlannerKind("rho", _plan_rho, "ppum", True, "receding-horizon optimisation (paper)"))
PLANNERS.add(
    "rho-guided",
    PlannerKind(
        "rho-guided", _plan_rho_guided, "ppum", True, "RHO aiming along a guide route (ours, not the paper's)"
    ),
)
PLANNERS.add("astar", PlannerKind("astar", astar.plan, None, False, "shortest grid path (A*)"))
PLANNERS.add("cg1", PlannerKind("cg1", cg1.plan, "olm", False, "congestion-aware A* (Zhang 2020)"))
PLANNERS.add("cg2", PlannerKind("cg2", cg2.plan, "pum", False, "congestion-aware A* on PUM (Ge 2023)"))


def planner_memory(planner: str, memory: str | None = None) -> str:
    """The memory a run of ``planner`` plans on: ``memory`` if given, else the planner's own.

    A planner that ignores the crowd gets :data:`NO_MEMORY` unless a memory is named.
    """
    if memory is not None:
        return memory
    own = PLANNERS.get(planner).memory
    return NO_MEMORY if own is None else own


def run_planner(name: str, world: World, backend: str | None = None, **options: Any) -> PlanResult:
    """Plan with planner ``name`` on ``world``.

    Parameters
    ----------
    name : str
        A :data:`PLANNERS` name.
    world : World
    backend : str, optional
        Solver back-end, for planners that take one (ignored by the others).
    **options
        Keyword options of the planner's ``plan`` function.

    Raises
    ------
    ValueError
        On an unknown planner, or an option the planner does not take.
    """
    kind = PLANNERS.get(name)
    if not isinstance(world, World):
        raise ValueError(f"world: expected a rho_bench.worlds.World, got {type(world).__name__}")
    world.check()  # every planner, a plug-in's too, refuses a start or goal off the map before any work
    if kind.takes_backend and backend is not None:
        options["backend"] = backend
    try:
        return kind.plan(world, **options)
    except TypeError as exc:
        if "unexpected keyword argument" in str(exc):
            raise ValueError(f"options: planner {name!r} {str(exc).split('() ', 1)[-1]}") from None
        raise


def parse_planners(values: str | list[str] | tuple[str, ...] | None, default: str = "rho") -> list[str]:
    """Planner names from repeated and/or comma-separated values, order kept, no repeats.

    Raises
    ------
    ValueError
        On a name that is not registered, or when no name is given.
    """
    if values is None:
        values = [default]
    if isinstance(values, str):
        values = [values]
    out: list[str] = []
    for v in values:
        for name in (s.strip().lower() for s in str(v).split(",")):
            if not name:
                continue
            PLANNERS.get(name)
            if name not in out:
                out.append(name)
    if not out:
        raise ValueError(f"planner: give at least one of {', '.join(PLANNERS.names())}")
    return out
