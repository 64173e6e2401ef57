"""Scenario plug-ins: a scenario registered through the ``rho_bench.scenarios`` entry point loads and
runs (an experiment file names it, the runner plans on it and scores memories on it; ``rho-bench
plan`` and ``rho-bench list`` see it), and every task takes a scenario by its kind, not its name."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from rho_bench.cli import main
from rho_bench.experiments import load_experiment, read_results, run_experiment
from rho_bench.experiments.config import validate_specs
from rho_bench.experiments.scenarios import SCENARIO_KINDS, SCENARIOS, ScenarioKind, scenario_entry
from rho_bench.experiments.spec import RunSpec
from rho_bench.experiments.tasks import TASKS, execute
from rho_bench.worlds.scenario import list_scenarios

ROOT = Path(__file__).resolve().parent.parent

#: The plug-in's own scenario file: a 10 m x 10 m room with 8 people roaming (seconds to simulate).
ROOM = """
name = "h21-room"
description = "a plug-in's 10 m x 10 m room with a small roaming crowd"
duration = 20.0
sim_dt = 0.1
sample_dt = 0.5

[geometry]
rectangle = [0.0, 10.0, 0.0, 10.0]

[roam]
count = 8
points = [[2.0, 5.0], [8.0, 5.0], [5.0, 2.0], [5.0, 8.0]]
speed_mean = 1.2
speed_sd = 0.15
reach = 1.0

[grid]
cell = 0.5

[robot]
start = [1.0, 1.0]
goal = [9.0, 9.0]
radius = 0.3
d_safe = 0.5
speed = 1.0

[sensor]
pose = [1.0, 1.0, 45.0]
range = 8.0
fov_deg = 360.0
noise_sd = 0.1
miss_prob = 0.05
false_positive_rate = 0.2
rate = 2.0

[evaluation]
observe_at = 5.0
observe_for = 5.0
window = 10.0
step = 1.0
train_runs = 1
train_bin = 2.0
t_plan = 5.0
"""

#: The plug-in module: one line per scenario, as the README's "Extending" table says.
PLUGIN = """
from pathlib import Path

from rho_bench.experiments.scenarios import ScenarioKind, simulated
from rho_bench.worlds.random_map import random_world


def _world(seed):
    return random_world(seed + 7)


def scenarios():
    here = Path(__file__).with_name("h21-room.toml")
    return {
        "h21-room": simulated("h21-room", "a plug-in's small room", source=here),
        "h21-map": ScenarioKind("h21-map", "random-map", "a plug-in's map", world=_world),
    }
"""

EXPERIMENT = """
name = "h21"
seeds = [0]
time_limit_s = 300
[[runs]]
task = "plan"
scenario = "h21-room"
memory = "truth"
planner = "astar"
options = { closed_loop = false }
[[runs]]
task = "random-map"
scenario = "h21-map"
planner = "astar"
[[runs]]
task = "memory-eval"
scenario = "h21-room"
options = { memories = "olm,ppum" }
"""


@pytest.fixture
def plugin(tmp_path, monkeypatch):
    """Install the plug-in distribution ``h21plug`` (module ``h21_scenarios`` with its TOML file,
    entry-point group ``rho_bench.scenarios``) here and in worker children."""
    d = tmp_path / "mods"
    d.mkdir()
    (d / "h21_scenarios.py").write_text(PLUGIN)
    (d / "h21-room.toml").write_text(ROOM)
    info = d / "h21plug-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: h21plug\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[rho_bench.scenarios]\nh21 = h21_scenarios:scenarios\n")
    monkeypatch.syspath_prepend(str(d))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(d), str(ROOT)]))
    SCENARIOS.refresh()
    yield d
    SCENARIOS.refresh()


def test_plugin_scenarios_are_registered_and_listed(plugin, capsys):
    assert SCENARIOS.load_errors() == {}
    assert scenario_entry("h21-room").kind == "simulated"
    assert scenario_entry("h21-map").kind == "random-map"
    assert SCENARIOS.names()[-2:] == ["h21-room", "h21-map"]  # after the built-ins
    assert main(["list", "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)["scenarios"]
    assert {"h21-room", "h21-map"} <= set(listed)


def test_plugin_scenarios_load_and_run_through_an_experiment(plugin, tmp_path):
    exp = tmp_path / "h21.toml"
    exp.write_text(EXPERIMENT)
    specs = load_experiment(exp).expand()
    validate_specs(specs)
    s = run_experiment(exp, out=tmp_path / "out", executor="serial", progress=False)
    assert (s.total, s.done) == (3, 3)
    df = read_results(tmp_path / "out").set_index("task")
    assert df.loc["plan", "status"] == "reached"
    assert df.loc["plan", "scenario"] == "h21-room"
    path = json.loads(df.loc["plan", "path"])
    # the plug-in's file: its start and goal
    assert path[0] == pytest.approx([1.0, 1.0]) and path[-1] == pytest.approx([9.0, 9.0])
    assert df.loc["random-map", "status"] == "reached"
    assert df.loc["memory-eval", "status"] == "ok"
    assert df.loc["memory-eval", "rmse_olm"] > 0 and df.loc["memory-eval", "rmse_ppum"] > 0


def test_plugin_map_is_its_own_world_not_the_builtin_one(plugin):
    def plan(scenario):
        spec = RunSpec("t", "random-map", scenario, None, None, None, None, "astar", None, 0, 60.0)
        return execute(spec, catch=False)

    assert plan("h21-map")["path"] != plan("random")["path"]  # random_world(7), not random_world(0)


def test_plan_command_plans_on_a_plugin_scenario(plugin, capsys):
    argv = ["plan", "--scenario", "h21-room", "--planner", "astar", "--memory", "truth", "--no-closed-loop"]
    assert main([*argv, "--json"]) == 0
    row = json.loads(capsys.readouterr().out)
    assert row["scenario"] == "h21-room" and row["status"] == "reached"


def test_a_task_takes_a_scenario_by_its_kind(plugin):
    def spec(task, scenario, planner="astar"):
        return RunSpec("t", task, scenario, None, None, None, None, planner, None, 0, 60.0)

    with pytest.raises(ValueError, match=r"scenario: 'h21-map' \(run .*\) is not one of .*h21-room"):
        validate_specs([spec("plan", "h21-map")])
    with pytest.raises(ValueError, match=r"scenario: 'h21-room' \(run .*\) is not one of random, h21-map"):
        validate_specs([spec("random-map", "h21-room")])
    with pytest.raises(ValueError, match=r"scenario: 'h21-map' \(run .*\) is not one of .*real-atc"):
        validate_specs([spec("memory-eval", "h21-map", None)])
    with pytest.raises(ValueError, match=r"scenario: 'h21-room' \(run .*\) is not one of atc-hours, edin"):
        validate_specs([spec("real-olm", "h21-room", None)])


def test_every_builtin_task_declares_kinds_that_exist():
    for name in ("plan", "random-map", "memory-eval", "real-olm"):
        kinds = TASKS.get(name).scenario_kinds
        assert kinds and set(kinds) <= set(SCENARIO_KINDS)


def test_every_shipped_scenario_file_has_its_registry_line():
    simulated = {n for n, k in SCENARIOS.entries().items() if k.kind == "simulated"}
    assert set(list_scenarios()) <= simulated


def test_a_scenario_of_an_unknown_kind_is_one_clear_line():
    with pytest.raises(ValueError, match=r"scenario: 'x' has kind 'simulted'; kinds are simulated, "):
        ScenarioKind("x", "simulted", "typo")
