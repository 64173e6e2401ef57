"""Worlds, the lowest floor of :mod:`rho_bench` with a world in it: scenarios, crowd simulation, the
robot's sensor, ground truth, the OLM fitted on a world's regular runs (:mod:`~rho_bench.worlds.
olm_fitting`), what a world feeds its memories (:mod:`~rho_bench.worlds.feeds`), recorded crowds, and
the snapshot every planner gets.

No registry lives here: the memories and OLM kinds are named one floor below, in
:mod:`rho_bench.memory_lineup`, which knows no world, and the scenario registry, whose entries build
worlds and their evaluations, is :data:`rho_bench.experiments.scenarios.SCENARIOS`. This floor
imports nothing above it (planners, evaluation, experiments, report, commands).
"""

import rho_bench.worlds._check_jupedsim  # noqa: F401  (first: a missing simulator is one clear line)
from rho_bench.worlds.crowd_sim import ActiveInterval, attractor_schedule, simulate
from rho_bench.worlds.datasets import data_dir, load_atc, load_atc_hours, load_edinburgh, load_eth_ucy
from rho_bench.worlds.geometry import obstacle_circles, scenario_obstacles, walkable_polygon
from rho_bench.worlds.instances import Instance, corridor_endpoints, make_instance
from rho_bench.worlds.random_map import random_world
from rho_bench.worlds.scenario import Scenario, list_scenarios, load_scenario, parse_scenario
from rho_bench.worlds.sensor import Sensor, line_of_sight
from rho_bench.worlds.snapshot import World
from rho_bench.worlds.trajectories import COLUMNS, add_velocities, positions_at
from rho_bench.worlds.truth import count_series, density_from_points, normalized, truth_function

__all__ = [
    "COLUMNS",
    "ActiveInterval",
    "Instance",
    "Scenario",
    "Sensor",
    "World",
    "add_velocities",
    "attractor_schedule",
    "corridor_endpoints",
    "count_series",
    "data_dir",
    "density_from_points",
    "line_of_sight",
    "list_scenarios",
    "load_atc",
    "load_atc_hours",
    "load_edinburgh",
    "load_eth_ucy",
    "load_scenario",
    "make_instance",
    "normalized",
    "obstacle_circles",
    "parse_scenario",
    "positions_at",
    "random_world",
    "scenario_obstacles",
    "simulate",
    "truth_function",
    "walkable_polygon",
]
