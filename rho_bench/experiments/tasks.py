"""The task registry: what one run of an experiment does, the one road from a run spec to a scored row.

``rho-bench plan``, ``rho-bench run``, ``rho-bench memory-eval`` and the benchmarks all call
:func:`execute` on a :class:`~rho_bench.experiments.spec.RunSpec`; it looks the spec's task up in
:data:`TASKS` and returns the run's columns. Built-in tasks:

- ``plan`` — plan on a simulated scenario instance (Case 2, Case 3) or a recorded scene
  (``recorded:<dataset>/<scene>``, :mod:`rho_bench.evaluation.recorded_worlds`) and score the path;
- ``random-map`` — plan on the built-in random 20 m × 20 m map (static crowd field) and score it;
- ``memory-eval`` — score the crowd memories against ground truth (Case 1, the recorded ATC crowd);
- ``real-olm`` — score the OLMs alone on long real recordings (scenario ``atc-hours``: fitted on ATC
  09:00–15:00, scored per hour on 17:00–20:00; ``edinburgh-days``: fitted on two Edinburgh days,
  scored on the third; :mod:`rho_bench.evaluation.real_olms`).

A task is ``run(spec) -> dict`` returning its measured columns (see
:data:`rho_bench.experiments.store.COLUMNS`) with ``status`` set (a
:data:`rho_bench.planners.result.STATUSES` value for plans, ``"ok"`` for evaluations) and, under
``"_snapshot"``, the :class:`~rho_bench.experiments.snapshots.MapSnapshot` figures draw. It may raise:
:func:`execute` turns an exception into an ``error`` row with the message, and the runner turns a run
past ``spec.time_limit_s`` into a ``timeout`` row. Plug-ins add tasks through the entry-point group
``rho_bench.tasks`` (a callable returning ``{name: TaskKind}``); an experiment file can name only a
registered task, never an import path.

**Memory rule.** A plan run plans on ``spec.memory`` when the spec names one (the paper's Case 2:
every planner on the same memory), else on the planner's own memory
(:func:`rho_bench.planners.registry.planner_memory`: RHO + PPUM, CG1 + OLM, CG2 + PUM, A* on none);
the row's ``memory`` column is the memory used.

Options a spec may carry (``options = {...}`` in an experiment block), all others go to the planner:

- ``closed_loop`` (bool, default True): also run the ORCA closed loop of a successful path;
- ``duration`` (float, s): simulated time of the scenario (its default otherwise);
- ``yardstick`` (str, default ``weidmann``): the travel-time model (``rho-bench list``);
- ``olm`` (str, default ``fremen``): the off-line memory's model (``rho-bench list``, ``olms``:
  ``fremen``, ``whyte``, ``mean``), for memory evaluations and for the memory a plan plans on;
- memory evaluations: ``train_runs`` (int), ``memories`` (comma-separated names), and for ``real-atc``
  ``fit_hours`` ("13,14"), ``eval_hour`` (15), ``minutes`` (20.0); for ``recorded:<dataset>/<scene>``
  ``fit_fraction`` (0.6), ``minutes`` (default: the whole evaluated part), ``fremen_order`` (2).

The spec's ``seed`` is also the planner's seed (``run_planner(..., seed=spec.seed)``): it seeds the
random initial sub-paths of ``rho`` (``rho_init="random"``), so a run is deterministic; the world of a
seed is built from that seed too, and the planner mixes a stream tag into it
(``rho_bench.planners.rho.SEED_STREAM``) so its draws are not the world's.

Per-process caches keep the last few instances, so the runs of one instance (every planner and
back-end on one seed) that land on the same worker build it once (see :func:`affinity_key`).
"""

from __future__ import annotations

import functools
import json
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from rho_bench.evaluation.crowd_stats import density_statistics
from rho_bench.evaluation.memory_errors import MemoryErrors
from rho_bench.evaluation.real_olms import OLM_NAMES
from rho_bench.evaluation.recorded_worlds import map_columns, strict_replay_columns
from rho_bench.evaluation.scoring import score_plan, scoring_for_instance, scoring_for_static
from rho_bench.evaluation.yardsticks import DEFAULT_YARDSTICK, ROBOT_CROWD_V0, YARDSTICKS
from rho_bench.experiments.rows import SNAPSHOT_KEY, clean_row, plan_columns
from rho_bench.experiments.scenarios import SCENARIOS, ScenarioKind, scenario_entry
from rho_bench.experiments.snapshots import snapshot_id, snapshot_of_maps, snapshot_of_world
from rho_bench.experiments.spec import RunSpec
from rho_bench.memory_lineup import DEFAULT_OLM, OLMS
from rho_bench.planners.registry import PLANNERS, planner_memory, run_planner
from rho_bench.registry import Registry
from rho_bench.worlds.instances import Instance

__all__ = [
    "TASKS",
    "TaskKind",
    "RunTimeout",
    "RunFunction",
    "RESERVED_OPTIONS",
    "affinity_key",
    "resolve_task",
    "execute",
    "instance_for",
    "run_plan",
    "run_random_map",
    "run_memory_eval",
    "run_real_olm",
    "scenario_of",
]

RunFunction = Callable[[RunSpec], dict[str, Any]]

#: The scenario kinds each built-in task accepts (:data:`rho_bench.experiments.scenarios.SCENARIO_KINDS`).
PLAN_KINDS: tuple[str, ...] = ("simulated", "recorded")
RANDOM_MAP_KINDS: tuple[str, ...] = ("random-map",)
MEMORY_EVAL_KINDS: tuple[str, ...] = ("simulated", "recorded")
REAL_OLM_KINDS: tuple[str, ...] = ("long-recording",)

#: Options the tasks read themselves (the module docstring); the others go to the planner.
RESERVED_OPTIONS: frozenset[str] = frozenset(
    {
        "closed_loop",
        "duration",
        "yardstick",
        "olm",
        "train_runs",
        "memories",
        "fit_hours",
        "eval_hour",
        "minutes",
        "olms",
    }
)


@dataclass(frozen=True)
class TaskKind:
    """One registered task.

    Attributes
    ----------
    name : str
    run : callable
        ``run(spec) -> dict`` (the module docstring).
    plans : bool
        Whether a run needs a planner (``spec.planner``).
    description : str
    scenario_kinds : tuple of str
        The scenario kinds (:data:`rho_bench.experiments.scenarios.SCENARIO_KINDS`) a run accepts,
        checked before anything runs; ``()`` (a plug-in's default): the task checks its own scenario.
    """

    name: str
    run: RunFunction
    plans: bool
    description: str
    scenario_kinds: tuple[str, ...] = ()


class RunTimeout(BaseException):
    """Raised into a run by the serial executor's alarm at its time limit; :func:`execute` lets it pass."""


def affinity_key(spec: RunSpec) -> tuple[Any, ...]:
    """Runs with the same key share a simulated run (and usually an instance) in a worker's cache."""
    return (spec.task, spec.scenario, spec.crowd, spec.n_a, spec.seed)


def resolve_task(task: str) -> RunFunction:
    """The run function of a registered task.

    Raises
    ------
    ValueError
        If ``task`` is not registered (the message lists the registered tasks).
    """
    return TASKS.get(task).run


def scenario_of(spec: RunSpec, kinds: tuple[str, ...]) -> ScenarioKind:
    """The scenario entry of ``spec``, checked to be of one of ``kinds``.

    Raises
    ------
    ValueError
        If the spec names no scenario, an unknown one, or one of another kind (the message lists the
        registered scenarios of ``kinds``).
    """
    names = [n for n, k in SCENARIOS.entries().items() if k.kind in kinds]
    if not spec.scenario:
        raise ValueError(f"scenario: run {spec.key} needs one of {', '.join(names)}")
    entry = scenario_entry(spec.scenario)
    if entry.kind not in kinds:
        raise ValueError(f"scenario: {spec.scenario!r} (run {spec.key}) is not one of {', '.join(names)}")
    return entry


def execute(spec: RunSpec, catch: bool = True) -> dict[str, Any]:
    """Run one spec in this process and return its partial row.

    With ``catch`` (the runner's way) it never raises (except interrupts): an exception becomes an
    ``error`` row. ``catch=False`` (the ``plan`` command's way) lets it through, so bad input ends
    the command with one line naming it.

    Returns
    -------
    dict
        The task's columns, or ``{"status": "error", "message": ...}`` if it raised or returned
        something that is not a dict with a ``status``.
    """
    if not catch:
        return clean_row(resolve_task(spec.task)(spec))
    try:
        out = resolve_task(spec.task)(spec)
        if not isinstance(out, dict) or not isinstance(out.get("status"), str):
            return {"status": "error", "message": f"task {spec.task!r} returned no dict with a 'status'"}
        return clean_row(out)
    except (KeyboardInterrupt, SystemExit, RunTimeout):
        raise
    except BaseException as exc:  # isolation: every failure becomes a row
        tb = traceback.extract_tb(exc.__traceback__)
        where = f" at {tb[-1].filename.rsplit('/', 1)[-1]}:{tb[-1].lineno}" if tb else ""
        return {"status": "error", "message": f"{type(exc).__name__}: {exc}{where}"[:2000]}


# ----------------------------------------------------------------------------------------------------
# plans
# ----------------------------------------------------------------------------------------------------


@functools.lru_cache(maxsize=6)
def _instance(
    scenario: str,
    seed: int,
    crowd: int | None,
    t_plan: float | None,
    memory: str,
    n_a: int | None,
    duration: float | None,
    olm: str = DEFAULT_OLM,
) -> tuple[Instance, float]:
    t0 = time.perf_counter()
    inst = scenario_entry(scenario).instance(
        seed, crowd=crowd, t_plan=t_plan, memory=memory, n_a=n_a, duration=duration, olm=olm
    )
    return inst, time.perf_counter() - t0


def _olm_of(opts: dict[str, Any]) -> str:
    """The ``olm`` option (default ``fremen``), checked against :data:`~rho_bench.memory_lineup.OLMS`."""
    olm = str(opts.get("olm", DEFAULT_OLM))
    OLMS.get(olm)  # ValueError "olm: unknown ..." naming the known kinds
    return olm


def _options(spec: RunSpec) -> tuple[dict[str, Any], dict[str, Any]]:
    """(task options, planner options) of a spec."""
    opts = spec.options_dict()
    task = {k: v for k, v in opts.items() if k in RESERVED_OPTIONS}
    planner = {k: v for k, v in opts.items() if k not in RESERVED_OPTIONS}
    y = task.get("yardstick", DEFAULT_YARDSTICK)
    YARDSTICKS.get(str(y))  # ValueError naming the yardstick and the known ones
    return task, planner


def _planner_of(spec: RunSpec) -> str:
    if not spec.planner:
        raise ValueError(f"planner: run {spec.key!r} needs one of {', '.join(PLANNERS.names())}")
    PLANNERS.get(spec.planner)
    return spec.planner


def instance_for(spec: RunSpec) -> tuple[Instance, float]:
    """The scenario instance of a ``plan`` spec and the time (s) it took to build (0 when cached)."""
    if not spec.scenario:
        raise ValueError(f"scenario: run {spec.key!r} needs one")
    opts = spec.options_dict()
    duration = opts.get("duration")
    olm = _olm_of(opts)
    hits = _instance.cache_info().hits
    inst, took = _instance(
        spec.scenario,
        int(spec.seed),
        spec.crowd,
        spec.t_plan_s,
        planner_memory(_planner_of(spec), spec.memory),
        spec.n_a,
        None if duration is None else float(duration),
        olm,
    )
    return inst, (0.0 if _instance.cache_info().hits > hits else took)


def run_plan(spec: RunSpec) -> dict[str, Any]:
    """Plan on the spec's scenario instance (built or reused) and score the path.

    Needs ``spec.scenario`` and ``spec.planner`` (``spec.backend`` for RHO); uses ``spec.memory``,
    ``spec.crowd``, ``spec.n_a``, ``spec.t_plan_s`` when set.
    """
    planner = _planner_of(spec)
    task_opts, planner_opts = _options(spec)
    inst, t_inst = instance_for(spec)
    result = run_planner(planner, inst.world, spec.backend, seed=int(spec.seed), **planner_opts)
    t_eval = time.perf_counter()
    scoring = scoring_for_instance(inst, str(task_opts.get("yardstick", DEFAULT_YARDSTICK)))
    out = plan_columns(result)
    closed_loop = bool(task_opts.get("closed_loop", True))
    out.update(score_plan(result, inst.world, scoring, closed_loop=closed_loop))
    if inst.recorded is not None:  # a recorded scene: its map, its draw, the strict replay beside
        out.update(map_columns(inst.recorded))
        if closed_loop:
            out.update(strict_replay_columns(result, out, scoring))
    # how crowded the room is at planning time (the same for every planner of the instance)
    out.update({f"room_{k}": v for k, v in density_statistics(inst).items()})
    out.update(
        memory=inst.memory_name,
        backend=result.backend,
        instance_time_s=t_inst,
        evaluation_time_s=time.perf_counter() - t_eval,
    )
    # the scenario's content is part of the id: a file changed under the same name gets its own map
    olm_part = () if _olm_of(task_opts) == DEFAULT_OLM else (_olm_of(task_opts),)  # default ids unchanged
    sid = snapshot_id(
        repr(inst.scenario), spec.crowd, spec.n_a, inst.t_plan, spec.seed, inst.memory_name, *olm_part
    )
    # "arrival": the crowd when a robot at the calibrated free speed would arrive along the straight line
    t_arrival = inst.t_plan + float(np.linalg.norm(inst.world.goal - inst.world.start)) / ROBOT_CROWD_V0
    out[SNAPSHOT_KEY] = snapshot_of_world(
        sid,
        inst.world,
        {
            "estimate": inst.world.density,
            "truth": scoring.truth(inst.t_plan),
            "arrival": scoring.truth(t_arrival),
        },
    )
    return out


def run_random_map(spec: RunSpec) -> dict[str, Any]:
    """Plan on the static world of the spec's ``random-map`` scenario (``random``:
    :func:`rho_bench.worlds.random_map.random_world`, seed ``spec.seed``) and score the path.

    The crowd field of a random map is static (people/m²): it is the planner's map and the truth at
    every time, so the space–time and static travel times agree and there is no closed loop.
    """
    planner = _planner_of(spec)
    task_opts, planner_opts = _options(spec)
    entry = scenario_of(spec, RANDOM_MAP_KINDS)
    world = entry.world(int(spec.seed))
    result = run_planner(planner, world, spec.backend, seed=int(spec.seed), **planner_opts)
    scoring = scoring_for_static(world, str(task_opts.get("yardstick", DEFAULT_YARDSTICK)))
    out = plan_columns(result)
    out.update(score_plan(result, world, scoring, closed_loop=False))
    out.update(memory="map", backend=result.backend)
    out[SNAPSHOT_KEY] = snapshot_of_world(
        snapshot_id(entry.name, spec.seed), world, {"estimate": world.density, "truth": world.density}
    )
    return out


# ----------------------------------------------------------------------------------------------------
# memory evaluations
# ----------------------------------------------------------------------------------------------------


def _memory_errors(spec: RunSpec, entry: ScenarioKind) -> MemoryErrors:
    opts = spec.options_dict()
    names = tuple(s.strip() for s in str(opts["memories"]).split(",")) if "memories" in opts else None
    common: dict[str, Any] = {"memories": names} if names else {}
    if "olm" in opts:
        common["olm"] = _olm_of(opts)
    if entry.memory_errors is None:
        raise ValueError(f"scenario: {entry.name!r} ({entry.kind}) builds no memory evaluation")
    return entry.memory_errors(int(spec.seed), common, opts)


def run_memory_eval(spec: RunSpec) -> dict[str, Any]:
    """Memory errors of the line-up on a simulated (Case 1) or recorded (``real-atc``,
    ``recorded:<dataset>/<scene>``) world.

    Columns: ``rmse_<memory>`` (average RMSE), ``curve_t`` (JSON list of s since the anomaly was
    observed), ``curve_rmse_<memory>`` (JSON lists), ``status = "ok"``; the snapshot holds the truth
    and every memory's normalised map at one instant (paper Fig. 4) when the evaluation kept them.
    """
    entry = scenario_of(spec, MEMORY_EVAL_KINDS)
    errs = _memory_errors(spec, entry)
    out: dict[str, Any] = {"status": "ok"}
    t = np.asarray(errs.times, dtype=float) - float(errs.observe_at)
    out["curve_t"] = json.dumps([round(float(v), 3) for v in t])
    for name, values in errs.errors.items():
        v = np.asarray(values, dtype=float)
        out[f"rmse_{name}"] = float(np.mean(v))
        out[f"curve_rmse_{name}"] = json.dumps([float(f"{x:.6g}") for x in v])
    if errs.maps and entry.load is not None:  # a simulated scenario's maps, on its grid
        grid = entry.load().make_grid()
        olm = _olm_of(spec.options_dict())
        olm_part = () if olm == DEFAULT_OLM else (olm,)  # default ids unchanged
        sid = snapshot_id("memory-eval", spec.scenario, spec.seed, errs.maps_t, *olm_part)
        out[SNAPSHOT_KEY] = snapshot_of_maps(sid, grid, errs.maps, t=float(errs.maps_t or 0.0))
    return out


def run_real_olm(spec: RunSpec) -> dict[str, Any]:
    """The OLMs alone on a long real recording (``spec.scenario`` of kind ``long-recording``).

    Option ``olms`` (comma-separated, default ``fremen,whyte,mean``). Columns: ``rmse_<olm>`` (mean
    over the evaluated units), ``units_json`` (JSON ``{unit: {olm: RMSE, ..., "bins": n,
    "empty_bins": m}}``), ``missing_json`` (JSON list of data files asked for but absent).
    """
    opts = spec.options_dict()
    olms = tuple(s.strip() for s in str(opts.get("olms", ",".join(OLM_NAMES))).split(",") if s.strip())
    entry = scenario_of(spec, REAL_OLM_KINDS)
    if entry.olm_scores is None:
        raise ValueError(f"scenario: {entry.name!r} ({entry.kind}) builds no OLM scores")
    res = entry.olm_scores(olms)
    out: dict[str, Any] = {"status": "ok"}
    for o in olms:
        out[f"rmse_{o}"] = (
            float(np.nanmean([u[o] for u in res.units.values()])) if res.units else float("nan")
        )
    units = {k: {**v, "bins": res.bins[k], "empty_bins": res.empty_bins[k]} for k, v in res.units.items()}
    out["units_json"] = json.dumps(units)
    out["missing_json"] = json.dumps(res.missing)
    return out


#: Every task, built-ins first.
TASKS: Registry[TaskKind] = Registry("task", "rho_bench.tasks")
TASKS.add(
    "plan",
    TaskKind(
        "plan", run_plan, True, "plan on a simulated or recorded scenario instance, score it", PLAN_KINDS
    ),
)
TASKS.add(
    "random-map",
    TaskKind("random-map", run_random_map, True, "plan on the built-in random map", RANDOM_MAP_KINDS),
)
TASKS.add(
    "memory-eval",
    TaskKind("memory-eval", run_memory_eval, False, "score memories against the truth", MEMORY_EVAL_KINDS),
)
TASKS.add(
    "real-olm",
    TaskKind("real-olm", run_real_olm, False, "score the OLMs alone on long real recordings", REAL_OLM_KINDS),
)
