"""``rho-bench plan`` with baselines and scenarios."""

from __future__ import annotations

import json

import numpy as np
import pytest

from formulations.obstacles import Obstacles, is_path_clear
from rho_bench.cli import main


def test_plan_baselines_on_the_random_map_json(capsys, tmp_path):
    fig = tmp_path / "paths.png"
    rc = main(
        ["plan", "--seed", "1", "--planner", "astar,cg1", "--planner", "cg2", "--json", "--plot", str(fig)]
    )
    out = json.loads(capsys.readouterr().out)
    assert rc == 0
    assert [o["planner"] for o in out] == ["astar", "cg1", "cg2"]
    plain = {"status", "path", "start", "goal", "obstacles", "walls", "d_safe", "path_length_m"}
    extra = {"travel_time_s", "travel_time_static_s", "closed_loop_time_s", "min_clearance_m"}
    for o in out:
        assert plain | extra <= set(o)
        assert o["status"] == "reached" and o["success"]
        assert o["closed_loop_time_s"] is None  # the random map has no crowd to drive through
        assert o["travel_time_s"] >= o["path_length_m"] - 1e-3  # v0 = 1 m/s
        obs = Obstacles(np.asarray(o["obstacles"]).reshape(-1, 3))
        assert is_path_clear(np.asarray(o["path"]), obs, o["d_safe"])
        assert o["min_clearance_m"] >= o["d_safe"] - 1e-6
    assert fig.stat().st_size > 5000


def test_unknown_planner_is_one_clear_error(capsys):
    assert main(["plan", "--planner", "dijkstra"]) == 2
    assert "planner" in capsys.readouterr().err


@pytest.mark.slow
def test_plan_on_a_scenario_text(capsys):
    rc = main(
        ["plan", "--scenario", "case2", "--crowd", "30", "--seed", "2", "--planner", "astar,cg2"]
        + ["--t-plan", "10", "--duration", "40"]
    )
    text = capsys.readouterr().out
    assert rc in (0, 1)
    assert "case2, crowd 30, seed 2" in text
    lines = [ln for ln in text.splitlines() if ln.startswith(("astar", "cg2"))]
    assert len(lines) == 2
    assert "pum" in lines[1]
