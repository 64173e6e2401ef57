"""Case 2's gathering crowd: seeded, placed per layout, congested; ``case2-roaming`` is the old room."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from rho_bench.worlds.crowd_sim import simulate
from rho_bench.worlds.geometry import gathering_spots, scenario_obstacles
from rho_bench.worlds.scenario import load_scenario, parse_scenario
from rho_bench.worlds.truth import truth_function

ROOT = Path(__file__).resolve().parents[1]
OLD_CASE2 = Path(__file__).parent / "reference" / "case2_before_gatherings.toml"


def _case2(crowd: int = 30):
    return load_scenario("case2").with_crowd(crowd)


@pytest.mark.slow  # simulates a crowd with JuPedSim
def test_same_seed_same_crowd():
    scn = _case2(30)
    a = simulate(scn, 3, duration=4.0)
    b = simulate(scn, 3, duration=4.0)
    pd.testing.assert_frame_equal(a, b)
    c = simulate(scn, 4, duration=4.0, layout_seed=3)
    assert not np.allclose(a[["x", "y"]].to_numpy()[:30], c[["x", "y"]].to_numpy()[:30])


def test_gathering_places_differ_between_seeds_and_belong_to_the_layout():
    scn = _case2()
    spots = [gathering_spots(scn, s) for s in range(6)]
    for s in spots:
        assert 3 <= s.centres.shape[0] <= 6
        assert s.weights.sum() == pytest.approx(1.0)
    for i in range(len(spots)):
        for j in range(i + 1, len(spots)):
            a, b = spots[i].centres, spots[j].centres
            assert a.shape != b.shape or not np.allclose(a, b)
    # a training run (other run seed, same layout) gathers at the test's places
    same = gathering_spots(scn, 1234, layout_seed=2)
    np.testing.assert_array_equal(same.centres, spots[2].centres)
    # spots are clear of the obstacles, and of the robot's start and goal
    g = scn.roam.gather
    for s in range(6):
        obs = scenario_obstacles(scn, s)
        assert np.all(obs.distance_to_points(spots[s].centres) >= g.clearance - 1e-9)
        for p in (scn.robot.start, scn.robot.goal):
            assert np.all(np.linalg.norm(spots[s].centres - np.asarray(p), axis=1) >= g.keep_clear)


def test_places_run_draws_spots_from_the_run_seed():
    data = tomllib.loads((ROOT / "rho_bench/worlds/scenarios/case2.toml").read_text())
    data["roam"]["gather"]["places"] = "run"
    scn = parse_scenario(data)
    a = gathering_spots(scn, 1, layout_seed=0)
    b = gathering_spots(scn, 2, layout_seed=0)
    assert a.centres.shape != b.centres.shape or not np.allclose(a.centres, b.centres)


@pytest.mark.parametrize(
    ("key", "value", "named"),
    [
        ("bogus", 1, "roam.gather.bogus"),
        ("places", "anywhere", "roam.gather.places"),
        ("spots_max", 1, "roam.gather.spots_max"),
        ("radius", -1.0, "roam.gather.radius"),
        ("dwell_mean", "long", "roam.gather.dwell_mean"),
    ],
)
def test_gather_keys_are_validated(key, value, named):
    data = tomllib.loads((ROOT / "rho_bench/worlds/scenarios/case2.toml").read_text())
    data["roam"]["gather"][key] = value
    with pytest.raises(ValueError, match=named.replace(".", r"\.")):
        parse_scenario(data)


def test_points_and_gather_are_exclusive():
    data = tomllib.loads((ROOT / "rho_bench/worlds/scenarios/case2.toml").read_text())
    data["roam"]["points"] = [[3.0, 10.0], [17.0, 10.0]]
    with pytest.raises(ValueError, match=r"roam\.points"):
        parse_scenario(data)


def test_case2_roaming_is_the_old_room():
    old = tomllib.loads(OLD_CASE2.read_text())
    new = tomllib.loads((ROOT / "rho_bench/worlds/scenarios/case2-roaming.toml").read_text())
    assert new.pop("name") == "case2-roaming" and old.pop("name") == "case2"
    assert new == old
    a = parse_scenario(tomllib.loads(OLD_CASE2.read_text()))
    b = load_scenario("case2-roaming")
    assert b.replace(name="case2", source=a.source) == a


@pytest.mark.slow  # simulates a crowd with JuPedSim
def test_a_congested_patch_forms():
    """60 people, 20 s: some spot holds >= 1.5 people/m² over several m² (σ = 0.5 m truth)."""
    scn = _case2(60)
    df = simulate(scn, 0, duration=20.0)
    truth = truth_function(df, scn.make_grid())
    v = truth(20.0).values
    assert np.sum(v >= 1.5) * scn.grid.cell**2 >= 3.0
    # and it sits at a gathering spot
    spots = gathering_spots(scn, 0)
    iy, ix = np.unravel_index(np.argmax(v), v.shape)
    peak = np.array([(ix + 0.5) * scn.grid.cell, (iy + 0.5) * scn.grid.cell])
    assert np.min(np.linalg.norm(spots.centres - peak, axis=1)) < 2.5
