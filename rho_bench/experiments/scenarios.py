"""The scenario registry: every world a run can be set in, by name, and how to build it.

A :class:`ScenarioKind` carries its own builders; a task (:mod:`rho_bench.experiments.tasks`) declares
the kinds it accepts and calls the builder it needs, never a scenario's name. Four kinds:

- ``simulated`` — a TOML scenario file simulated with JuPedSim
  (:func:`rho_bench.worlds.scenario.load_scenario`): builds planning instances (task ``plan``) and
  memory evaluations (task ``memory-eval``). The built-ins are the files in
  ``rho_bench/worlds/scenarios/``, one :func:`simulated` line each below; a path to a user's
  ``.toml`` file works wherever a name does;
- ``random-map`` — ``random``: the built-in random 20 m × 20 m map with a static crowd field
  (:func:`rho_bench.worlds.random_map.random_world`; task ``random-map``);
- ``recorded`` — a recorded crowd whose memories are scored (task ``memory-eval``) and, for
  ``recorded:<dataset>/<scene>``, planned in (task ``plan``: the scene builds an instance whose truth
  is the recorded people, :mod:`rho_bench.evaluation.recorded_worlds`): ``real-atc``
  (the ATC hours, ``RHO_BENCH_DATA``, see the README) and ``recorded:<dataset>/<scene>``, a pattern
  rule rather than a registered name: ``<dataset>`` a folder of the data folder (``eth_ucy``,
  ``edinburgh_forum``, ``atc_20121024``) and ``<scene>`` a file stem in it, any file of the folder's
  format, shipped or dropped in by a user (:data:`rho_bench.worlds.datasets.RECORDED_DATASETS`).
  :func:`scenario_entry` validates such a name (unknown folder or missing file → ``ValueError``
  saying what to put where); :func:`all_scenarios` adds the scenes found in the data folder to the
  registered ones (what ``rho-bench list`` shows);
- ``long-recording`` — hours or days of a real recording on which the OLMs alone are scored (task
  ``real-olm``; :mod:`rho_bench.evaluation.real_olms`).

Plug-ins add scenarios through the entry-point group ``rho_bench.scenarios`` (a callable returning
``{name: ScenarioKind}``); a plug-in's own TOML file is one line,
``simulated("my-room", "...", source=Path(__file__).with_name("my-room.toml"))``.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rho_bench.evaluation.memory_errors import MemoryErrors, memory_errors
from rho_bench.evaluation.real_crowds import evaluate_real_atc_errors, evaluate_recorded_errors
from rho_bench.evaluation.real_olms import OLMScores, atc_hours, edinburgh_days
from rho_bench.evaluation.recorded_worlds import recorded_instance
from rho_bench.registry import Registry
from rho_bench.worlds.datasets import recorded_scenes, scene_path
from rho_bench.worlds.instances import Instance, corridor_endpoints, make_instance
from rho_bench.worlds.random_map import random_world
from rho_bench.worlds.scenario import Scenario, load_scenario
from rho_bench.worlds.snapshot import World

__all__ = [
    "SCENARIOS",
    "SCENARIO_KINDS",
    "RECORDED_PREFIX",
    "RANDOM_MAP",
    "ScenarioKind",
    "simulated",
    "recorded_scene",
    "scenario_entry",
    "scenario_kind",
    "parse_recorded",
    "recorded_scenarios",
    "all_scenarios",
]

#: Prefix of a recorded-scene scenario name, ``recorded:<dataset>/<scene>``.
RECORDED_PREFIX = "recorded:"

#: The built-in random map, the world ``rho-bench plan`` plans on without ``--scenario``.
RANDOM_MAP = "random"

#: The kinds of scenario (module docstring).
SCENARIO_KINDS: tuple[str, ...] = ("simulated", "random-map", "recorded", "long-recording")

#: ``endpoints(seed, t_plan, bounds) -> (start, goal)``: the robot's start and goal (m) of one instance.
Endpoints = Callable[[int, float, tuple[float, float, float, float]], tuple[Any, Any]]
#: ``memory_errors(seed, common, options) -> MemoryErrors``: ``common`` holds ``memories`` / ``olm``
#: keywords when the spec sets them, ``options`` the spec's options (the builder reads its own).
MemoryErrorsBuilder = Callable[[int, dict[str, Any], dict[str, Any]], MemoryErrors]


@dataclass(frozen=True)
class ScenarioKind:
    """One registered scenario: what it is and the builders of what tasks make of it.

    Attributes
    ----------
    name : str
    kind : str
        One of :data:`SCENARIO_KINDS`; a task accepts a scenario by its kind.
    description : str
        One line (``rho-bench list``).
    load : callable, optional
        ``load() -> Scenario``: the scenario file (``simulated``).
    endpoints : callable, optional
        ``endpoints(seed, t_plan, bounds) -> (start, goal)`` (m) drawn per instance instead of the
        file's robot start and goal (Case 3.1's corridor edges); ``None`` keeps the file's.
    world : callable, optional
        ``world(seed) -> World``: a static world (``random-map``).
    memory_errors : callable, optional
        ``memory_errors(seed, common, options) -> MemoryErrors`` (task ``memory-eval``).
    memory_options : tuple of str
        The spec options ``memory_errors`` reads besides ``memories`` and ``olm``.
    olm_scores : callable, optional
        ``olm_scores(olms) -> OLMScores`` (``long-recording``, task ``real-olm``).
    build_instance : callable, optional
        ``build_instance(seed, memory=, olm=, t_plan=) -> Instance``: a planning instance of a
        scenario that is not a scenario file (a recorded scene).
    """

    name: str
    kind: str
    description: str
    load: Callable[[], Scenario] | None = None
    endpoints: Endpoints | None = None
    world: Callable[[int], World] | None = None
    memory_errors: MemoryErrorsBuilder | None = None
    memory_options: tuple[str, ...] = ()
    olm_scores: Callable[[tuple[str, ...]], OLMScores] | None = None
    build_instance: Callable[..., Instance] | None = None

    def __post_init__(self) -> None:
        if self.kind not in SCENARIO_KINDS:
            raise ValueError(
                f"scenario: {self.name!r} has kind {self.kind!r}; kinds are {', '.join(SCENARIO_KINDS)}"
            )

    @property
    def recorded(self) -> bool:
        """Whether the crowd is recorded data (not simulated, not a static map)."""
        return self.kind in ("recorded", "long-recording")

    @property
    def protocol(self) -> str | None:
        """How a simulated scenario's memories are fed (``evaluation.protocol``); ``None`` otherwise."""
        return None if self.load is None else self.load().evaluation.protocol

    def instance(
        self,
        seed: int,
        *,
        crowd: int | None = None,
        t_plan: float | None = None,
        memory: str = "ppum",
        n_a: int | None = None,
        duration: float | None = None,
        olm: str | None = None,
    ) -> Instance:
        """The planning instance of ``seed`` (:func:`rho_bench.worlds.instances.make_instance`).

        Raises
        ------
        ValueError
            If the scenario is not simulated, or as :func:`~rho_bench.worlds.instances.make_instance`.
        """
        if self.build_instance is not None:
            for key, value in (("crowd", crowd), ("n_a", n_a), ("duration", duration)):
                if value is not None:
                    raise ValueError(f"{key}: applies to simulated scenarios, not {self.name!r}")
            kw_olm: dict[str, Any] = {} if olm is None else {"olm": olm}
            return self.build_instance(seed, memory=memory, t_plan=t_plan, **kw_olm)
        if self.load is None:
            raise ValueError(
                f"scenario: {self.name!r} is {self.kind} and builds no planning instance; a planning "
                "instance needs a simulated scenario or a recorded scene recorded:<dataset>/<scene>"
            )
        scn = self.load()
        start = goal = None
        if self.endpoints is not None:
            tp = float(scn.evaluation.t_plan if t_plan is None else t_plan)
            start, goal = self.endpoints(seed, tp, scn.make_grid().bounds)
        kw: dict[str, Any] = {} if olm is None else {"olm": olm}
        return make_instance(
            scn,
            seed,
            crowd=crowd,
            t_plan=t_plan,
            memory=memory,
            n_anomaly_events=n_a,
            duration=duration,
            start=start,
            goal=goal,
            **kw,
        )


def _number(options: dict[str, Any], key: str, cast: type) -> Any:
    try:
        return cast(options[key])
    except (TypeError, ValueError):
        raise ValueError(f"{key}: expected a number, got {options[key]!r}") from None


def _simulated_errors(
    load: Callable[[], Scenario], seed: int, common: dict[str, Any], options: dict[str, Any]
) -> MemoryErrors:
    kw = dict(common)
    if "train_runs" in options:
        kw["train_runs"] = int(options["train_runs"])
    return memory_errors(load(), seed, **kw)


def simulated(
    name: str, description: str, source: str | Path | None = None, endpoints: Endpoints | None = None
) -> ScenarioKind:
    """A ``simulated`` scenario: the TOML file ``source`` (default: the built-in file ``name``).

    Parameters
    ----------
    name : str
        The registered name.
    description : str
    source : str or Path, optional
        A ``.toml`` path (a plug-in's own file); default the built-in file
        ``rho_bench/worlds/scenarios/<name>.toml``.
    endpoints : callable, optional
        See :class:`ScenarioKind`.
    """
    load = functools.partial(load_scenario, name if source is None else source)
    return ScenarioKind(
        name,
        "simulated",
        description,
        load=load,
        endpoints=endpoints,
        memory_errors=functools.partial(_simulated_errors, load),
        memory_options=("train_runs",),
    )


def _atc_errors(seed: int, common: dict[str, Any], options: dict[str, Any]) -> MemoryErrors:
    kw = dict(common)
    if "fit_hours" in options:
        try:
            kw["fit_hours"] = tuple(int(h) for h in str(options["fit_hours"]).split(","))
        except ValueError:
            got = options["fit_hours"]
            raise ValueError(f"fit_hours: expected comma-separated hours, got {got!r}") from None
    if "eval_hour" in options:
        kw["eval_hour"] = int(options["eval_hour"])
    if "minutes" in options:
        kw["minutes"] = float(options["minutes"])
    return evaluate_real_atc_errors(seed=seed, **kw)


def _scene_errors(
    dataset: str, scene: str, seed: int, common: dict[str, Any], options: dict[str, Any]
) -> MemoryErrors:
    kw = dict(common)
    for key, cast in (("fit_fraction", float), ("minutes", float), ("fremen_order", int)):
        if key in options:
            kw[key] = _number(options, key, cast)
    return evaluate_recorded_errors(dataset, scene, seed=seed, **kw)


def recorded_scene(dataset: str, scene: str) -> ScenarioKind:
    """The ``recorded`` scenario ``recorded:<dataset>/<scene>`` (not checked; see :func:`parse_recorded`)."""
    return ScenarioKind(
        f"{RECORDED_PREFIX}{dataset}/{scene}",
        "recorded",
        f"recorded scene {dataset}/{scene} (data folder)",
        memory_errors=functools.partial(_scene_errors, dataset, scene),
        memory_options=("fit_fraction", "minutes", "fremen_order"),
        build_instance=functools.partial(recorded_instance, dataset, scene),
    )


def _long_recording(name: str, description: str, scores: Callable[..., OLMScores]) -> ScenarioKind:
    return ScenarioKind(name, "long-recording", description, olm_scores=lambda olms: scores(olms=olms))


#: Every registered scenario, built-in TOML files first (a new file needs its line here).
SCENARIOS: Registry[ScenarioKind] = Registry("scenario", "rho_bench.scenarios")
for _name in (
    "case1-anomaly1",
    "case1-anomaly1-paper",
    "case1-anomaly1-paper-symmetric",
    "case1-anomaly2",
    "case1-anomaly2-paper",
    "case1-anomaly2-paper-symmetric",
    "case2",
    "case2-roaming",
    "case3-city",
    "case3-city-sparse",
):
    SCENARIOS.add(_name, simulated(_name, f"built-in scenario file {_name}.toml"))
SCENARIOS.add(
    "case3-corridor",
    simulated("case3-corridor", "built-in scenario file case3-corridor.toml", endpoints=corridor_endpoints),
)
SCENARIOS.add(
    RANDOM_MAP,
    ScenarioKind(RANDOM_MAP, "random-map", "random 20 m x 20 m map, static crowd field", world=random_world),
)
SCENARIOS.add(
    "real-atc",
    ScenarioKind(
        "real-atc",
        "recorded",
        "the recorded ATC crowd (RHO_BENCH_DATA)",
        memory_errors=_atc_errors,
        memory_options=("fit_hours", "eval_hour", "minutes"),
    ),
)
SCENARIOS.add(
    "atc-hours",
    _long_recording("atc-hours", "ATC: OLMs fitted on 09-15 h, scored per hour 17-20 h", atc_hours),
)
SCENARIOS.add(
    "edinburgh-days",
    _long_recording(
        "edinburgh-days", "Edinburgh Forum: OLMs fitted on two days, scored on the third", edinburgh_days
    ),
)


def parse_recorded(name: str) -> tuple[str, str]:
    """``(dataset, scene)`` of ``recorded:<dataset>/<scene>``, checked against the data folder.

    Raises
    ------
    ValueError
        If ``name`` does not have that form, names an unknown dataset folder, or its file is missing
        (:class:`~rho_bench.worlds.datasets.DataMissing`; the message says what to put where).
    """
    if not str(name).startswith(RECORDED_PREFIX):
        raise ValueError(f"scenario: {name!r} is not of the form {RECORDED_PREFIX}<dataset>/<scene>")
    dataset, sep, scene = str(name)[len(RECORDED_PREFIX) :].partition("/")
    if not sep or not dataset or not scene:
        raise ValueError(
            f"scenario: {name!r} must be {RECORDED_PREFIX}<dataset>/<scene>, "
            f"e.g. {RECORDED_PREFIX}eth_ucy/biwi_hotel"
        )
    scene_path(dataset, scene)  # raises on an unknown folder or a missing file
    return dataset, scene


def recorded_scenarios() -> dict[str, ScenarioKind]:
    """``recorded:<dataset>/<scene>`` → its entry, for every scene file found in the data folder now."""
    out = {}
    for dataset, scene in recorded_scenes():
        entry = recorded_scene(dataset, scene)
        out[entry.name] = entry
    return out


def all_scenarios() -> dict[str, ScenarioKind]:
    """The registered scenarios, then the recorded scenes found in the data folder."""
    return {**SCENARIOS.entries(), **recorded_scenarios()}


def scenario_entry(name: str) -> ScenarioKind:
    """The entry of scenario ``name``: a registered name, a recorded scene
    ``recorded:<dataset>/<scene>`` (validated by :func:`parse_recorded`), or a ``.toml`` path
    (``simulated``).

    Raises
    ------
    ValueError
        If ``name`` is neither registered, nor a valid recorded scene, nor a path ending in ``.toml``.
    """
    name = str(name)
    if name.startswith(RECORDED_PREFIX):
        return recorded_scene(*parse_recorded(name))
    if name in SCENARIOS:
        return SCENARIOS.get(name)
    if name.endswith(".toml"):
        return simulated(name, f"scenario file {name}", source=name)
    return SCENARIOS.get(name)  # raises, naming the known scenarios


def scenario_kind(name: str) -> str:
    """The kind (:data:`SCENARIO_KINDS`) of scenario ``name`` (see :func:`scenario_entry`)."""
    return scenario_entry(name).kind
