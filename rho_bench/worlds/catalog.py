"""The scenario registry: every world a run can be set in, by name.

Three kinds of scenario:

- ``simulated`` — a TOML scenario file (the built-ins in ``rho_bench/worlds/scenarios/``: Case 1,
  Case 2, Case 3), simulated with JuPedSim (:func:`rho_bench.worlds.scenario.load_scenario`); a path
  to a user's ``.toml`` file works wherever a name does;
- ``random-map`` — ``random``: the built-in random 20 m × 20 m map with a static crowd field
  (:func:`rho_bench.worlds.random_map.random_world`);
- ``recorded`` — ``real-atc``: the recorded ATC crowd (``RHO_BENCH_DATA``, see the README); and
  ``recorded:<dataset>/<scene>``, a pattern rule rather than a registered name: ``<dataset>`` a folder
  of the data folder (``eth_ucy``, ``edinburgh_forum``, ``atc_20121024``) and ``<scene>`` a file stem
  in it (``recorded:eth_ucy/biwi_hotel``), any file of the folder's format, shipped or dropped in by a
  user (:data:`rho_bench.worlds.datasets.RECORDED_DATASETS`). :func:`scenario_kind` validates such a
  name (unknown folder or missing file → ``ValueError`` saying what to put where);
  :func:`all_scenarios` adds the scenes found in the data folder to the registered ones (what
  ``rho-bench list`` shows).

Plug-ins add scenarios through the entry-point group ``rho_bench.scenarios`` (a callable returning
``{name: ScenarioKind}``).
"""

from __future__ import annotations

from dataclasses import dataclass

from rho_bench.registry import Registry
from rho_bench.worlds.datasets import recorded_scenes, scene_path
from rho_bench.worlds.scenario import list_scenarios

__all__ = [
    "SCENARIOS",
    "SCENARIO_KINDS",
    "RECORDED_PREFIX",
    "ScenarioKind",
    "scenario_kind",
    "parse_recorded",
    "recorded_scenarios",
    "all_scenarios",
]

#: Prefix of a recorded-scene scenario name, ``recorded:<dataset>/<scene>``.
RECORDED_PREFIX = "recorded:"

#: The kinds of scenario (module docstring).
SCENARIO_KINDS: tuple[str, ...] = ("simulated", "random-map", "recorded")


@dataclass(frozen=True)
class ScenarioKind:
    """One registered scenario: its name, kind (:data:`SCENARIO_KINDS`) and a one-line description."""

    name: str
    kind: str
    description: str


#: Every registered scenario, built-in TOML files first.
SCENARIOS: Registry[ScenarioKind] = Registry("scenario", "rho_bench.scenarios")

for _name in list_scenarios():
    SCENARIOS.add(_name, ScenarioKind(_name, "simulated", f"built-in scenario file {_name}.toml"))
SCENARIOS.add("random", ScenarioKind("random", "random-map", "random 20 m x 20 m map, static crowd field"))
SCENARIOS.add("real-atc", ScenarioKind("real-atc", "recorded", "the recorded ATC crowd (RHO_BENCH_DATA)"))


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
        name = f"{RECORDED_PREFIX}{dataset}/{scene}"
        out[name] = ScenarioKind(name, "recorded", f"recorded scene {dataset}/{scene} (data folder)")
    return out


def all_scenarios() -> dict[str, ScenarioKind]:
    """The registered scenarios, then the recorded scenes found in the data folder."""
    return {**SCENARIOS.entries(), **recorded_scenarios()}


def scenario_kind(name: str) -> str:
    """The kind of scenario ``name``: a registered name, ``recorded`` for ``recorded:<dataset>/<scene>``
    (validated by :func:`parse_recorded`), or ``simulated`` for a ``.toml`` path.

    Raises
    ------
    ValueError
        If ``name`` is neither registered, nor a valid recorded scene, nor a path ending in ``.toml``.
    """
    if str(name).startswith(RECORDED_PREFIX):
        parse_recorded(name)
        return "recorded"
    if name in SCENARIOS:
        return SCENARIOS.get(name).kind
    if str(name).endswith(".toml"):
        return "simulated"
    SCENARIOS.get(name)  # raises, naming the known scenarios
    raise AssertionError("unreachable")
