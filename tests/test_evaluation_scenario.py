"""Scoring plans the same way for every planner: score_plan, parse_planners, plot_paths."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from formulations.obstacles import Obstacles
from memory.grid import DensityMap, Grid
from rho_bench.evaluation.closed_loop import ClosedLoopConfig, CrowdReplay
from rho_bench.evaluation.scoring import REJECTED, Scoring, score_plan
from rho_bench.evaluation.travel_time import TravelTimeModel
from rho_bench.experiments.snapshots import snapshot_of_world
from rho_bench.planners import astar, cg1
from rho_bench.planners.registry import parse_planners
from rho_bench.planners.result import PlanResult
from rho_bench.report.plots import plot_paths
from rho_bench.worlds import World

GRID = Grid.from_bounds(0, 20, 0, 20, 0.2)


def test_parse_planners():
    assert parse_planners(None) == ["rho"]
    assert parse_planners(["astar,cg1", "cg2", "astar"]) == ["astar", "cg1", "cg2"]
    assert parse_planners("RHO, cg2") == ["rho", "cg2"]
    with pytest.raises(ValueError, match="planner"):
        parse_planners(["dijkstra"])
    with pytest.raises(ValueError, match="planner"):
        parse_planners([","])


def _blob(t: float) -> DensityMap:
    xy = GRID.centers()
    v = 2.5 * np.exp(-np.sum((xy - [10.0, 10.0]) ** 2, axis=-1) / (2 * 1.2**2))
    return DensityMap(GRID, v, t)


def _scoring(obs: Obstacles) -> Scoring:
    crowd = pd.DataFrame(
        [(k * 0.5, i, 10.0 + 0.3 * i, 10.0, 0.0, 0.0) for k in range(200) for i in range(3)],
        columns=["t", "id", "x", "y", "vx", "vy"],
    )
    return Scoring(
        truth=_blob,
        t0=0.0,
        obstacles=obs,
        d_safe=0.5,
        yardstick="weidmann",
        travel=TravelTimeModel(v0=1.0),
        crowd=CrowdReplay(crowd),
        closed_loop=ClosedLoopConfig(v0=1.0),
        time_step=0.5,
    )


def test_score_plan_and_plot(tmp_path):
    obs = Obstacles([[6.0, 12.0, 0.8], [14.0, 7.0, 0.6]])
    world = World(obs, _blob(0.0), (1.0, 1.0), (19.0, 19.0), 0.5, 0.0)
    scoring = _scoring(obs)
    rows, paths = {}, {}
    for planner in (astar, cg1):
        res = planner.plan(world)
        row = score_plan(res, world, scoring)
        rows[planner.NAME], paths[planner.NAME] = row, res.path
        assert row["success"] and row["status"] == "reached"
        assert row["yardstick"] == "weidmann"
        assert row["min_clearance_m"] >= 0.5 - 1e-6
        assert row["travel_time_s"] >= row["free_time_s"] - 1e-9
        assert row["free_time_s"] == pytest.approx(res.length_m)
        assert row["closed_loop_status"] in ("reached", "timeout", "collision")
        assert (row["closed_loop_time_s"] is not None) == (row["closed_loop_status"] != "timeout")
    # A* crosses the blob on the diagonal, CG1 goes around it: the estimate sees the difference.
    assert rows["astar"]["travel_time_s"] > rows["astar"]["free_time_s"] + 0.5
    assert rows["cg1"]["density_integral"] < rows["astar"]["density_integral"]
    snap = snapshot_of_world("t", world, {"truth": _blob(0.0)})
    out = plot_paths(tmp_path / "fig.png", snap, paths, title="test")
    assert out.stat().st_size > 5000
    with pytest.raises(ValueError, match="--plot"):
        plot_paths(tmp_path / "no" / "fig.png", snap, paths)


def test_a_reached_path_through_an_obstacle_is_rejected():
    """The status rule: a planner's ``reached`` stands only if the exact check agrees."""
    obs = Obstacles([[10.0, 10.0, 1.0]])
    world = World(obs, _blob(0.0), (1.0, 1.0), (19.0, 19.0), 0.5, 0.0)
    straight = np.array([[1.0, 1.0], [19.0, 19.0]])
    res = PlanResult(planner="fake", status="reached", path=straight, plan_time_s=0.0)
    row = score_plan(res, world, _scoring(obs), closed_loop=False)
    assert row["status"] == "infeasible" and row["message"] == REJECTED and not row["success"]
    assert json.dumps(row)  # JSON-ready
