"""The scenario registry: every world a run can be set in, by name.

Three kinds of scenario:

- ``simulated`` — a TOML scenario file (the built-ins in ``rho_bench/worlds/scenarios/``: Case 1,
  Case 2, Case 3), simulated with JuPedSim (:func:`rho_bench.worlds.scenario.load_scenario`); a path
  to a user's ``.toml`` file works wherever a name does;
- ``random-map`` — ``random``: the built-in random 20 m × 20 m map with a static crowd field
  (:func:`rho_bench.worlds.random_map.random_world`);
- ``recorded`` — ``real-atc``: the recorded ATC crowd (``RHO_BENCH_DATA``, see the README).

Plug-ins add scenarios through the entry-point group ``rho_bench.scenarios`` (a callable returning
``{name: ScenarioKind}``).
"""

from __future__ import annotations

from dataclasses import dataclass

from rho_bench.registry import Registry
from rho_bench.worlds.scenario import list_scenarios

__all__ = ["SCENARIOS", "SCENARIO_KINDS", "ScenarioKind", "scenario_kind"]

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


def scenario_kind(name: str) -> str:
    """The kind of scenario ``name``: a registered name, or ``simulated`` for a ``.toml`` path.

    Raises
    ------
    ValueError
        If ``name`` is neither registered nor a path ending in ``.toml``.
    """
    if name in SCENARIOS:
        return SCENARIOS.get(name).kind
    if str(name).endswith(".toml"):
        return "simulated"
    SCENARIOS.get(name)  # raises, naming the known scenarios
    raise AssertionError("unreachable")
