"""The planner registry: every planner by name, with the memory it plans on and whether it takes a back-end.

A planner is a function ``plan(world, **options) -> PlanResult`` (RHO also takes ``backend``). Its
entry says which crowd memory it plans on when a run names none — the paper's Case 3 frameworks:
RHO + PPUM, CG1 + OLM, CG2 + PUM, and A* on no memory (it ignores the crowd). A run that names a
memory (``--memory``, ``memory = ...`` in an experiment) gives it to every planner of the run: the
paper's Case 2, "all the planning algorithms utilized the same memory information".

A new planner is one module with its ``plan`` function plus one ``PLANNERS.add`` line below (or an
entry point in the group ``rho_bench.planners``: a callable returning ``{name: PlannerKind}``).

The RHO forms: ``rho`` is Algorithm 2 as printed, initialisation included (``rho_init="random"``, K =
:data:`RHO_INIT_SAMPLES` random initial sub-paths per sub-problem plus the warm start, seeded by the
run's seed; option ``init_samples`` sets K per run); ``rho-warm`` is our warm-start continuation
(``rho_init="warm"``, the numbers ``rho`` had before); ``rho-guided`` aims along a guide route and
warm-starts unless a run sets ``rho_init``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields
from typing import Any

from rho_bench.planners import astar, cg1, cg2, rho, rho_config
from rho_bench.planners.result import PlanResult
from rho_bench.registry import Registry
from rho_bench.worlds.snapshot import World
from solvers import DEFAULT_BACKEND

__all__ = [
    "PLANNERS",
    "PlannerKind",
    "run_planner",
    "planner_memory",
    "parse_planners",
    "check_planner_options",
    "RHO_INIT_SAMPLES",
]

#: The memory a run builds for a planner that reads no crowd (A*): the ground truth, the
#: cheapest world (no training runs); the planner never looks at it.
NO_MEMORY = "truth"
#: K of ``rho`` (random initial sub-paths per sub-problem) when a run sets no ``init_samples``. 4 is
#: also what the rule of ``case2-fidelity-dev.toml`` chose for ``rho`` on PPUM, its own memory; that
#: rule chose α and the horizon per memory too, and ``case2-fidelity.toml`` passes those values as run
#: options, while the defaults of :class:`RHOConfig` (α 0.3, d_l 5 m) stay the library's.
RHO_INIT_SAMPLES: int = 4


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
    takes_seed : bool
        Whether ``plan`` takes ``seed=`` (the run's seed, for the planner's own random choices).
    check_options : callable, optional
        ``check_options(options)`` raises ValueError naming a bad option before anything runs.
    """

    name: str
    plan: Callable[..., PlanResult]
    memory: str | None
    takes_backend: bool
    description: str
    takes_seed: bool = False
    check_options: Callable[[Mapping[str, Any]], None] | None = None


#: Every planner, built-ins first.
PLANNERS: Registry[PlannerKind] = Registry("planner", "rho_bench.planners")


_RHO_FIELDS = frozenset(f.name for f in fields(rho_config.RHOConfig))


def _rho_config(options: Mapping[str, Any]) -> rho_config.RHOConfig:
    """The :class:`~rho_bench.planners.rho_config.RHOConfig` of ``options`` (its fields; the rest is for the
    back-end); ValueError naming a bad field."""
    return rho_config.RHOConfig(**{k: v for k, v in options.items() if k in _RHO_FIELDS})


def _fixed(planner: str, key: str, value: Any, options: Mapping[str, Any]) -> dict[str, Any]:
    """``options`` with ``key = value``; a run that sets ``key`` to anything else is a ValueError (a
    value RHOConfig rejects gets RHOConfig's message)."""
    if key in options and options[key] != value:
        _rho_config({key: options[key]})
        raise ValueError(f"{key}: {planner} always plans with {key}={value!r}, got {options[key]!r}")
    return {**options, key: value}


def _plan_rho(world: World, backend: str = DEFAULT_BACKEND, seed: int = 0, **options: Any) -> PlanResult:
    """RHO; ``options`` that are :class:`~rho_bench.planners.rho_config.RHOConfig` fields configure the
    planner, the others go to the back-end; ``seed`` seeds the random initial sub-paths."""
    config = _rho_config(options)
    planner = rho.RHOPlanner(backend, config, **{k: v for k, v in options.items() if k not in _RHO_FIELDS})
    return planner.plan(world, seed)


def _rho_paper_options(options: Mapping[str, Any]) -> dict[str, Any]:
    return {"init_samples": RHO_INIT_SAMPLES, **_fixed("rho", "rho_init", "random", options)}


def _plan_rho_paper(
    world: World, backend: str = DEFAULT_BACKEND, seed: int = 0, **options: Any
) -> PlanResult:
    """RHO as printed: K random initial sub-paths plus the warm start per sub-problem (``rho_init="random"``,
    K = ``init_samples``, default :data:`RHO_INIT_SAMPLES`)."""
    return _plan_rho(world, backend, seed, **_rho_paper_options(options))


def _plan_rho_warm(world: World, backend: str = DEFAULT_BACKEND, seed: int = 0, **options: Any) -> PlanResult:
    """RHO warm-started from the shifted previous sub-path (``rho_init="warm"``; ours)."""
    return _plan_rho(world, backend, seed, **_fixed("rho-warm", "rho_init", "warm", options))


def _guided_options(options: Mapping[str, Any]) -> dict[str, Any]:
    if options.get("guide", "route") != "route":
        raise ValueError(f"guide: rho-guided always plans with guide='route', got {options['guide']!r}")
    return {**options, "guide": "route"}


def _plan_rho_guided(
    world: World, backend: str = DEFAULT_BACKEND, seed: int = 0, **options: Any
) -> PlanResult:
    """RHO whose sub-problems aim at a carrot on a congestion-aware guide route (``guide="route"``)."""
    return _plan_rho(world, backend, seed, **_guided_options(options))


def _check_rho(adapt: Callable[[Mapping[str, Any]], dict[str, Any]]) -> Callable[[Mapping[str, Any]], None]:
    def check(options: Mapping[str, Any]) -> None:
        _rho_config(adapt(options))

    return check


PLANNERS.add(
    "rho",
    PlannerKind(
        "rho", _plan_rho_paper, "ppum", True,
        "receding-horizon optimisation (paper; Algorithm 2's random initial waypoints)",
        takes_seed=True, check_options=_check_rho(_rho_paper_options),
    ),
)  # fmt: skip
PLANNERS.add(
    "rho-warm",
    PlannerKind(
        "rho-warm", _plan_rho_warm, "ppum", True,
        "RHO warm-started from the shifted previous sub-path (ours, not the paper's)",
        takes_seed=True, check_options=_check_rho(lambda o: _fixed("rho-warm", "rho_init", "warm", o)),
    ),
)  # fmt: skip
PLANNERS.add(
    "rho-guided",
    PlannerKind(
        "rho-guided", _plan_rho_guided, "ppum", True,
        "RHO aiming along a guide route (ours, not the paper's)",
        takes_seed=True, check_options=_check_rho(_guided_options),
    ),
)  # fmt: skip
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


def run_planner(
    name: str, world: World, backend: str | None = None, seed: int | None = None, **options: Any
) -> PlanResult:
    """Plan with planner ``name`` on ``world``.

    Parameters
    ----------
    name : str
        A :data:`PLANNERS` name.
    world : World
    backend : str, optional
        Solver back-end, for planners that take one (ignored by the others).
    seed : int, optional
        The run's seed, for planners with random choices (``takes_seed``; ignored by the others);
        None: the planner's default (0).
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
    if kind.takes_seed and seed is not None:
        options["seed"] = seed
    try:
        return kind.plan(world, **options)
    except TypeError as exc:
        if "unexpected keyword argument" in str(exc):
            raise ValueError(f"options: planner {name!r} {str(exc).split('() ', 1)[-1]}") from None
        raise


def check_planner_options(name: str, options: Mapping[str, Any]) -> None:
    """Check a run's planner options before anything runs (the planner's ``check_options``).

    Raises
    ------
    ValueError
        On an unknown planner, ``seed`` given as an option, or an option value the planner rejects
        (the message names the option).
    """
    kind = PLANNERS.get(name)
    if "seed" in options:
        raise ValueError("options: 'seed' is the run's seed (seed = ...), not a planner option")
    if kind.check_options is not None:
        kind.check_options(options)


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
