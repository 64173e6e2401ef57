"""Case 3 (paper Section IV-C): the corridor over 20 minutes and the city, their scenarios, the
checkable city plan, the incremental memory feed and Tables III/IV from a tiny synthetic store."""

from __future__ import annotations

import dataclasses
import json
import math
from importlib import resources

import numpy as np
import pandas as pd
import pytest

from rho_bench.cli import main
from rho_bench.evaluation.crowd_stats import density_statistics
from rho_bench.experiments.runner import make_row
from rho_bench.experiments.spec import RunSpec
from rho_bench.experiments.store import ResultStore, read_results
from rho_bench.report.tables import case3_crowd_met, table_iii, table_iv
from rho_bench.worlds import instances
from rho_bench.worlds.crowd_sim import attracted_at, attractor_schedule, simulate
from rho_bench.worlds.scenario import load_scenario, parse_scenario

ENV = {"host": "h", "cpu": "Test CPU", "python": "3.11.0", "versions": "{}"}


def _text(name: str) -> str:
    return (resources.files("rho_bench.worlds") / "scenarios" / f"{name}.toml").read_text()


@pytest.mark.parametrize(
    ("name", "good", "bad"),
    [
        ("case3-city", "anomaly_event_duration = 180.0", "anomaly_event_durations = 180.0"),
        ("case3-city", "spot_radius = 2.0", "spot_radios = 2.0"),
        ("case3-corridor", "off = 600.0", "of = 600.0"),
    ],
)
def test_case3_scenario_keys_are_validated(name, good, bad):
    import tomllib

    text = _text(name)
    assert good in text
    with pytest.raises(ValueError, match=bad.split(" ")[0]):
        parse_scenario(tomllib.loads(text.replace(good, bad, 1)), f"{name}.toml")


def test_case3_scenarios_as_documented():
    city = load_scenario("case3-city")
    assert city.duration == 3600.0  # the paper's 60 min
    assert all(a.anomaly for a in city.attractors)  # so regular runs ignore N_a (one OLM for all)
    for name in ("case3-city", "case3-city-sparse"):
        assert all(a.anomaly for a in load_scenario(name).attractors)


def test_city_anomalies_stand_on_the_start_goal_line_in_streets_within_the_patrols_reach():
    # the placement rule of case3-city.toml (ours, issue 23): on the straight start-goal segment, at
    # the middle of each walkable piece a flow crosses; every one within sensor range of the patrol
    from shapely.geometry import LineString, Point

    from rho_bench.worlds.geometry import scenario_obstacles

    city = load_scenario("case3-city")
    start, goal = np.asarray(city.robot.start), np.asarray(city.robot.goal)
    obstacles = scenario_obstacles(city, 0)
    patrol = LineString(city.sensor.path)
    for a in city.attractors:
        p = np.asarray(a.position)
        u = np.dot(p - start, goal - start) / np.dot(goal - start, goal - start)
        assert 0 < u < 1 and np.linalg.norm(start + u * (goal - start) - p) < 0.01, a.name
        assert obstacles.distance_to_points(p)[0] > 1.9, a.name  # in a street, 2 m or more from the walls
        assert patrol.distance(Point(p)) < city.sensor.range - 4.0, a.name
    # the paper's placement (the crossings) is 7 m or more off the line
    for a in load_scenario("case3-city-sparse").attractors:
        p = np.asarray(a.position)
        d = abs(np.cross(goal - start, p - start)) / np.linalg.norm(goal - start)
        assert d > 7.0, a.name


#: Case 2's mean density on the straight start-goal line at its smallest crowd (30 people),
#: people/m²: the committed sweep's ``room_line_mean`` (reports/results.csv, 570 rows) was 0.069;
#: the city's anomalies must put at least that on the city's line (issue 23).
CASE2_LINE_MEAN_CROWD_30 = 0.069


@pytest.mark.slow  # simulates two half-hour crowds with JuPedSim
def test_city_line_density_at_n_a_20_reaches_case2s_and_exceeds_n_a_0():
    # the first two path samples (15 and 30 min); the events are drawn over the whole hour either way
    lines = {}
    for n_a in (0, 20):
        inst = instances.make_instance(
            "case3-city", 0, memory="truth", n_anomaly_events=n_a, t_plan=900.0, duration=1860.0
        )
        lines[n_a] = np.mean([density_statistics(inst, t)["line_mean"] for t in (900.0, 1800.0)])
    assert lines[20] > CASE2_LINE_MEAN_CROWD_30, lines
    assert lines[20] > 3.0 * lines[0], lines
    corridor = load_scenario("case3-corridor")
    (a,) = corridor.attractors
    assert a.off == 600.0 and corridor.duration >= 1200.0 + 60.0


@pytest.mark.slow  # simulates a crowd with JuPedSim
def test_corridor_anomaly_on_then_removed_at_10_min():
    scn = load_scenario("case3-corridor")
    sched = attractor_schedule(scn, 0, anomaly=True)
    assert [(s.on, s.off) for s in sched] == [(30.0, 600.0)]
    assert attractor_schedule(scn, 0, anomaly=False) == []  # the OLM's regular runs have none
    df = simulate(scn, 0, duration=660.0)
    held_before = [attracted_at(df, t).size for t in np.arange(300.0, 600.0, 30.0)]
    held_after = [attracted_at(df, t).size for t in np.arange(600.0, 660.0, 10.0)]
    assert min(held_before) > 0 and max(held_after) == 0
    # the tail effect: people released at 600 s are still in the corridor's middle a little later
    centre = np.asarray(a := scn.attractors[0].position)
    rows = df[np.isclose(df["t"], 610.0)]
    near = np.hypot(rows["x"] - centre[0], rows["y"] - centre[1]) < scn.attractors[0].radius
    assert a == (15.0, 3.0) and int(near.sum()) > 0


@pytest.mark.slow  # simulates a crowd with JuPedSim
def test_city_flows_cross_the_start_goal_line_on_seed_0():
    # a shortened run (16 min): the sweep's first path sample is at 15 min
    inst = instances.make_instance("case3-city", 0, memory="truth", t_plan=900.0, duration=960.0)
    lines = [density_statistics(inst, float(t))["line_mean"] for t in range(300, 901, 60)]
    assert max(lines) > 0.01, lines


def _segment_distance(p, q, a, b) -> float:
    """Distance (m) between segments pq and ab, plain numpy (0 when they cross)."""

    def cross(o, u, v):
        return (u[0] - o[0]) * (v[1] - o[1]) - (u[1] - o[1]) * (v[0] - o[0])

    d1, d2, d3, d4 = cross(a, b, p), cross(a, b, q), cross(p, q, a), cross(p, q, b)
    if d1 * d2 < 0 and d3 * d4 < 0:
        return 0.0

    def point_seg(x, s0, s1):
        d = s1 - s0
        u = np.clip(np.dot(x - s0, d) / max(np.dot(d, d), 1e-300), 0.0, 1.0)
        return float(np.linalg.norm(x - (s0 + u * d)))

    return min(point_seg(p, a, b), point_seg(q, a, b), point_seg(a, p, q), point_seg(b, p, q))


@pytest.mark.slow  # simulates a crowd with JuPedSim
def test_city_plan_json_lists_every_wall_and_the_path_clears_them(capsys):
    args = ["plan", "--scenario", "case3-city", "--planner", "astar", "--duration", "300"]
    args += ["--t-plan", "60", "--no-closed-loop", "--json"]
    main(args)
    out = json.loads(capsys.readouterr().out)
    walls = np.asarray(out["walls"], dtype=float)
    expected = np.asarray(load_scenario("case3-city").geometry.walls, dtype=float)
    assert walls.shape == (24, 4)
    np.testing.assert_array_equal(np.sort(walls, axis=0), np.sort(expected, axis=0))
    assert out["obstacles"] == [] and out["status"] == "reached"
    path = np.asarray(out["path"], dtype=float)
    assert np.allclose(path[0], out["start"]) and np.allclose(path[-1], out["goal"])
    clearance = min(
        _segment_distance(path[i], path[i + 1], w[:2], w[2:]) for i in range(len(path) - 1) for w in walls
    )
    assert clearance >= out["d_safe"] - 1e-6, clearance
    # the check can fail: the straight start-goal segment runs through the building blocks
    start, goal = np.asarray(out["start"]), np.asarray(out["goal"])
    assert min(_segment_distance(start, goal, w[:2], w[2:]) for w in walls) == 0.0
    xmin, xmax, ymin, ymax = out["bounds"]
    assert np.all((path[:, 0] >= xmin) & (path[:, 0] <= xmax) & (path[:, 1] >= ymin) & (path[:, 1] <= ymax))


@pytest.mark.slow  # simulates a crowd with JuPedSim
def test_incremental_feed_equals_a_replay():
    scn = load_scenario("case3-corridor")
    ev = dataclasses.replace(scn.evaluation, observe_at=20.0, observe_for=200.0, train_runs=1)
    scn = scn.replace(duration=150.0, evaluation=ev)
    instances.clear_feeds()
    replay = instances.make_instance(scn, 3, t_plan=120.0, memory="ppum")
    instances.clear_feeds()
    first = instances.make_instance(scn, 3, t_plan=60.0, memory="ppum")
    cont = instances.make_instance(scn, 3, t_plan=120.0, memory="ppum")
    np.testing.assert_array_equal(replay.world.density.values, cont.world.density.values)
    assert not np.array_equal(first.world.density.values, cont.world.density.values)
    # the instance's memory is its own copy: querying it does not move the feed on
    assert cont.memory is not replay.memory
    np.testing.assert_array_equal(cont.memory.estimate(120.0).values, replay.world.density.values)
    instances.clear_feeds()


# ---------------------------------------------------------------------------------------------------
# Tables III and IV from a tiny synthetic store
# ---------------------------------------------------------------------------------------------------
FRAMEWORKS = (("rho", "qp-daqp"), ("rho-guided", "qp-daqp"), ("cg1", None), ("cg2", None), ("astar", None))
OWN = {"rho": "ppum", "rho-guided": "ppum", "cg1": "olm", "cg2": "pum", "astar": "truth"}
BASE = {"rho": 60.0, "rho-guided": 55.0, "cg1": 80.0, "cg2": 70.0, "astar": 100.0}


def _tt(planner: str, seed: int, t: float, yardstick: str) -> float:
    return BASE[planner] * (2.0 if yardstick == "robot-crowd" else 1.0) + 3.0 * seed + (t % 7.0)


def _store(root) -> ResultStore:
    store = ResultStore(root)
    for yardstick, opts in (("weidmann", ()), ("robot-crowd", (("yardstick", "robot-crowd"),))):
        for planner, backend in FRAMEWORKS:
            for seed in range(3):
                for t in (60.0, 240.0, 360.0, 1200.0):
                    spec = RunSpec(
                        "case3-corridor",
                        "plan",
                        "case3-corridor",
                        None,
                        None,
                        t,
                        None,
                        planner,
                        backend,
                        seed,
                        300.0,
                        opts,
                    )
                    cols = {
                        "status": "reached",
                        "memory": OWN[planner],
                        "yardstick": yardstick,
                        "travel_time_s": _tt(planner, seed, t, yardstick),
                        "free_time_s": 28.0,
                        "density_integral": 0.5,
                        "plan_time_s": 0.1,
                    }
                    store.write(make_row(spec, cols, 0.0, 1.0, ENV))
                for na in (0, 20):
                    for t in (900.0, 1800.0):
                        spec = RunSpec(
                            "case3-city",
                            "plan",
                            "case3-city",
                            None,
                            na,
                            t,
                            None,
                            planner,
                            backend,
                            seed,
                            600.0,
                            opts,
                        )
                        failed = planner == "cg1" and seed == 2 and t == 900.0
                        cols = {
                            "status": "stalled" if failed else "reached",
                            "memory": OWN[planner],
                            "yardstick": yardstick,
                            "travel_time_s": _tt(planner, seed, t, yardstick) + na,
                            "free_time_s": 76.0,
                            "density_integral": 1.0 + na,
                            "plan_time_s": 0.2,
                        }
                        store.write(make_row(spec, cols, 0.0, 1.0, ENV))
    return store


def test_tables_iii_and_iv_from_a_tiny_store(tmp_path):
    df = read_results(_store(tmp_path / "r").root)
    every = table_iii(df)
    t3 = [t for t in every if t.title.startswith("Table III")]
    assert [t.title.split("yardstick ")[1].split(":")[0] for t in t3] == ["robot-crowd", "weidmann"]
    assert [t.title.split(":")[0] for t in every if t.title.startswith("Outcomes")] == [
        "Outcomes, Case 3.1 corridor, the 20 min, yardstick robot-crowd",
        "Outcomes, Case 3.1 corridor, the 20 min, yardstick weidmann",
    ]  # beside each travel-time table, how its runs ended
    w = t3[1].frame
    assert list(w["time (min)"]) == ["5", "10", "20", "all"]
    # travel time of cg1 in the first period (t = 60, 240): per seed mean, then mean ± CI over seeds
    per_seed = np.array([np.mean([_tt("cg1", s, t, "weidmann") for t in (60.0, 240.0)]) for s in range(3)])
    from rho_bench.report.stats import fmt_ci, mean_ci

    m, h, _ = mean_ci(per_seed)
    assert w.loc[0, "cg1+olm (s)"] == fmt_ci(m, h) + " (n=3)"
    assert "cg1 paper (s)" not in w  # the paper's times stand beside the calibrated yardstick only
    assert t3[0].frame.loc[0, "cg1 paper (s)"] == "192.10"
    # T_s of rho vs astar over all 20 min: per pair, per seed mean, mean ± CI over seeds
    ts = [
        np.mean(
            [
                1 - _tt("rho", s, t, "weidmann") / _tt("astar", s, t, "weidmann")
                for t in (60.0, 240.0, 360.0, 1200.0)
            ]
        )
        for s in range(3)
    ]
    m, h, _ = mean_ci(ts)
    assert w.loc[3, "T_s rho vs astar: paired"] == fmt_ci(m, h, 1, 100.0, " %")
    assert "T_s rho-guided vs cg2+pum: paired" in w.columns and w.loc[3, "T_s vs astar paper"] == "68.10 %"
    # the paper's estimator: ratio of the mean times (per seed over the pairs, then over seeds)
    pairs = [(60.0, 240.0, 360.0, 1200.0)] * 3
    tb = np.mean([np.mean([_tt("astar", s, t, "weidmann") for t in pairs[s]]) for s in range(3)])
    tr = np.mean([np.mean([_tt("rho", s, t, "weidmann") for t in pairs[s]]) for s in range(3)])
    assert w.loc[3, "T_s rho vs astar: ratio of means"] == f"{100 * (tb - tr) / tb:.1f} %"

    t4 = [t for t in table_iv(df) if t.title.startswith("Table IV")]
    assert len(t4) == 2 and "3 seeds." in t4[1].note
    f = t4[1].frame
    assert set(f["RHO"]) == {"rho/qp-daqp", "rho-guided/qp-daqp"} and len(f) == 6
    row = f[(f["RHO"] == "rho/qp-daqp") & (f["benchmark"] == "cg1+olm")].iloc[0]
    # seed 2's CG1 failed at 900 s: that seed's T_s is its 1800 s sample alone
    ts = []
    for s in range(3):
        times = (1800.0,) if s == 2 else (900.0, 1800.0)
        ts.append(
            np.mean(
                [1 - (_tt("rho", s, t, "weidmann") + 20) / (_tt("cg1", s, t, "weidmann") + 20) for t in times]
            )
        )
    m, h, n = mean_ci(ts)
    assert row["N_a=20: paired"] == fmt_ci(m, h, 1, 100.0, " %") + " (n=3)"
    assert row["N_a=20: paper"] == "48.77 %"
    assert (f[f["RHO"] == "rho-guided/qp-daqp"]["N_a=0: paper"] == "–").all()

    met = case3_crowd_met(df)
    titles = [t.title for t in met]
    assert any("case3-city, N_a = 20, yardstick weidmann" in t for t in titles)
    city20 = next(t.frame for t in met if "case3-city, N_a = 20, yardstick weidmann" in t.title)
    cg1 = city20[city20["framework"] == "cg1+olm"].iloc[0]
    assert cg1["success %"] == "83.3" and cg1["density met ∫ρ ds (people/m)"].startswith("21.000")
    assert not math.isnan(float(cg1["crowd delay (s)"].split(" ")[0]))
    assert isinstance(pd.DataFrame(met[0].frame), pd.DataFrame)
