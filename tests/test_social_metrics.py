"""Social-navigation metrics: encounters in Hall's zones, zone times, path efficiency and irregularity."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from memory.grid import DensityMap, Grid
from rho_bench.evaluation.closed_loop import CrowdReplay
from rho_bench.evaluation.social import (
    ZONES,
    encounters,
    encounters_at_samples,
    open_loop_trajectory,
    path_efficiency,
    path_irregularity,
    timed_path,
    zone_columns,
)
from rho_bench.evaluation.travel_time import TravelTimeModel, travel_time

INTIMATE, PERSONAL = ZONES["intimate"], ZONES["personal"]


def _robot_line(x0=0.0, x1=10.0, t0=0.0, speed=1.0, y=0.0):
    """A robot driving along y = const from x0 to x1 at ``speed`` m/s, two samples only."""
    return np.array([[t0, x0, y], [t0 + abs(x1 - x0) / speed, x1, y]])


def _standing(pid, x, y, t_from, t_to, step=0.5):
    ts = np.arange(t_from, t_to + 1e-9, step)
    return pd.DataFrame({"t": ts, "id": pid, "x": x, "y": y})


def _chord(r, offset):
    """Time (s) at 1 m/s relative speed inside a circle of radius r passed at a lateral offset."""
    return 2.0 * math.sqrt(r * r - offset * offset)


def test_standing_person_at_one_metre_is_personal_not_intimate():
    people = _standing(1, 5.0, 1.0, 0.0, 10.0)
    e = encounters(_robot_line(), people)
    assert e.radii == (INTIMATE, PERSONAL)
    assert e.at(INTIMATE) == (0, 0.0)
    n, s = e.at(PERSONAL)
    assert n == 1
    assert s == pytest.approx(2 * math.sqrt(1.2**2 - 1.0**2), abs=1e-9)  # 1.3266 s, exact
    assert e.min_distance_m == pytest.approx(1.0, abs=1e-12)
    cols = zone_columns(e, "social")
    assert cols["social_personal_people"] == 1 and cols["social_intimate_people"] == 0
    assert cols["social_personal_s"] == pytest.approx(1.3266499, abs=1e-6)


def test_a_person_passing_between_samples_is_not_skipped():
    # Head-on at 0.3 m offset, 2 m/s relative speed; both sampled only at t = 0 and t = 10 s.
    robot = _robot_line()
    people = pd.DataFrame({"t": [0.0, 10.0], "id": [4, 4], "x": [10.0, 0.0], "y": [0.3, 0.3]})
    e = encounters(robot, people)
    assert e.min_distance_m == pytest.approx(0.3, abs=1e-12)
    assert e.at(INTIMATE)[0] == 1 and e.at(PERSONAL)[0] == 1
    assert e.at(INTIMATE)[1] == pytest.approx(_chord(INTIMATE, 0.3) / 2.0, abs=1e-9)
    assert e.at(PERSONAL)[1] == pytest.approx(_chord(PERSONAL, 0.3) / 2.0, abs=1e-9)


def test_two_people_are_distinct_and_overlapping_zone_time_is_not_doubled():
    robot = _robot_line()
    apart = pd.concat([_standing(1, 3.0, 1.0, 0, 10), _standing(2, 7.0, -0.5, 0, 10)])
    e = encounters(robot, apart)
    assert e.at(PERSONAL)[0] == 2 and e.at(INTIMATE)[0] == 0  # 0.5 m is outside 0.45 m
    assert e.at(PERSONAL)[1] == pytest.approx(_chord(PERSONAL, 1.0) + _chord(PERSONAL, 0.5), abs=1e-9)
    # Either side of the robot at the same x: two people, but the time is that of one chord.
    both = pd.concat([_standing(1, 5.0, 1.0, 0, 10), _standing(2, 5.0, -1.0, 0, 10)])
    e = encounters(robot, both)
    assert e.at(PERSONAL) == (2, pytest.approx(_chord(PERSONAL, 1.0), abs=1e-9))


def test_one_person_entering_twice_is_counted_once():
    robot = np.array([[0.0, 0.0, 0.0], [10.0, 10.0, 0.0], [20.0, 0.0, 0.0]])  # there and back
    e = encounters(robot, _standing(9, 5.0, 1.0, 0.0, 20.0))
    assert e.at(PERSONAL) == (1, pytest.approx(2 * _chord(PERSONAL, 1.0), abs=1e-9))


def test_a_person_who_appears_after_the_robot_passed_is_not_met():
    e = encounters(_robot_line(), _standing(3, 5.0, 0.1, 20.0, 30.0))
    assert e.people == (0, 0) and e.time_s == (0.0, 0.0) and math.isinf(e.min_distance_m)
    # ... and one who leaves before the robot comes near (last sample at t = 3 s, robot at x = 3 m)
    e = encounters(_robot_line(), _standing(3, 5.0, 0.1, 0.0, 3.0))
    assert e.at(PERSONAL)[0] == 0
    assert e.min_distance_m == pytest.approx(math.hypot(2.0, 0.1), abs=1e-9)


def test_a_gap_in_a_track_is_not_bridged():
    # Person 1 stands next to the robot's line before t = 3 and after t = 7 s; the table has
    # samples in between (person 2, far away), so the gap is a gap and the robot (x = 5 at t = 5)
    # meets nobody.
    people = pd.concat(
        [
            _standing(1, 5.0, 0.2, 0.0, 3.0),
            _standing(1, 5.0, 0.2, 7.0, 10.0),
            _standing(2, 50.0, 50.0, 0.0, 10.0),
        ]
    )
    e = encounters(_robot_line(), people)
    assert e.at(PERSONAL)[0] == 0
    # Without the other samples the table's rule interpolates between its consecutive samples.
    e = encounters(_robot_line(), people[people["id"] == 1])
    assert e.at(INTIMATE)[0] == 1


def test_empty_crowd_gives_zeros_and_inf():
    for people in (None, pd.DataFrame({"t": [], "id": [], "x": [], "y": []}), CrowdReplay(None)):
        e = encounters(_robot_line(), people)
        assert e.people == (0, 0) and e.time_s == (0.0, 0.0)
        assert math.isinf(e.min_distance_m)
    e = encounters_at_samples(_robot_line(), [], [], np.zeros((0, 2)))
    assert e.people == (0, 0) and math.isinf(e.min_distance_m)


def test_table_and_replay_agree_and_bad_input_is_named():
    people = pd.concat([_standing(1, 3.0, 0.8, 0, 10, 0.1), _standing(2, 6.0, -0.3, 2, 8, 0.1)])
    a = encounters(_robot_line(), people)
    from rho_bench.worlds.trajectories import add_velocities

    b = encounters(_robot_line(), CrowdReplay(add_velocities(people)))
    assert a == b
    with pytest.raises(ValueError, match="strictly increasing"):
        encounters(np.array([[0.0, 0, 0], [0.0, 1, 0]]), people)
    with pytest.raises(ValueError, match="radii"):
        encounters(_robot_line(), people, radii=(0.0,))


def test_l_shaped_path_irregularity_and_efficiency():
    L = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [1.0, 1.0]])  # a repeated point is ignored
    assert path_irregularity(L) == pytest.approx(math.pi / 2, abs=1e-12)
    assert path_efficiency(L) == pytest.approx(1 / math.sqrt(2), abs=1e-12)
    zigzag = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [2.0, 1.0]])
    assert path_irregularity(zigzag) == pytest.approx(math.pi, abs=1e-12)
    assert path_efficiency(zigzag) == pytest.approx(math.sqrt(5) / 3, abs=1e-12)
    straight = np.array([[0.0, 0.0], [2.0, 1.0], [4.0, 2.0]])
    assert path_irregularity(straight) == pytest.approx(0.0, abs=1e-7)
    assert path_efficiency(straight) == pytest.approx(1.0)
    assert math.isnan(path_efficiency([[1.0, 1.0]]))


def test_open_loop_timing_follows_the_travel_time_speeds():
    grid = Grid.from_bounds(0, 20, 0, 20, 0.5)
    crowd = np.zeros(grid.shape)
    crowd[:, 20:] = 1.0  # 1 person/m² for x >= 10 m
    dm = DensityMap(grid, crowd, 0.0)
    model = TravelTimeModel(v0=1.0)
    path = np.array([[2.0, 5.0], [10.0, 5.0], [18.0, 5.0]])
    tt = travel_time(path, lambda t: dm, 3.0, model)
    traj = open_loop_trajectory(path, tt, 3.0)
    assert traj[0].tolist() == [3.0, 2.0, 5.0]
    assert traj[-1, 0] == pytest.approx(3.0 + tt.total_s) and traj[-1, 1:].tolist() == [18.0, 5.0]
    at_corner = traj[np.flatnonzero(np.isclose(traj[:, 1], 10.0))[0], 0]
    assert at_corner == pytest.approx(3.0 + 8.0)  # free speed before the crowd
    v1 = float(model.speed(1.0))
    assert traj[-1, 0] - at_corner == pytest.approx(8.0 / v1)  # Weidmann speed inside it
    assert traj[-1, 0] - at_corner > 8.0 + 1.0
    point = travel_time([[1.0, 2.0]], lambda t: dm, 0.0)
    assert open_loop_trajectory([[1.0, 2.0]], point, 0.0).shape == (1, 3)


def test_open_loop_trajectory_drops_pieces_that_take_no_time():
    """At a recording's clock (t0 ~ 1e9 s) a 1 nm piece takes less time than a double resolves."""
    grid = Grid.from_bounds(0, 20, 0, 20, 0.5)
    dm = DensityMap(grid, np.zeros(grid.shape), 0.0)
    path = np.array([[2.0, 5.0], [10.0, 5.0], [10.0 + 1e-9, 5.0], [18.0, 5.0]])
    tt = travel_time(path, lambda t: dm, 1.0e9, TravelTimeModel(v0=1.0))
    traj = open_loop_trajectory(path, tt, 1.0e9)
    assert np.all(np.diff(traj[:, 0]) > 0)
    assert traj[-1, 1:].tolist() == [18.0, 5.0]
    assert traj[-1, 0] == pytest.approx(1.0e9 + 16.0, abs=1e-5)
    e = encounters(
        traj, pd.DataFrame({"t": [1.0e9, 1.0e9 + 20.0], "id": [1, 1], "x": [10.0, 10.0], "y": [5.5, 5.5]})
    )
    assert e.at(1.2)[0] == 1 and e.at(0.45)[0] == 0


def test_timed_path_checks_its_times():
    tp = timed_path([[0.0, 0.0], [1.0, 0.0]], [2.0, 3.0])
    assert tp.tolist() == [[2.0, 0.0, 0.0], [3.0, 1.0, 0.0]]
    with pytest.raises(ValueError, match="one per waypoint"):
        timed_path([[0.0, 0.0], [1.0, 0.0]], [2.0])


def test_exact_zone_time_agrees_with_fine_sampling_of_the_tables_rule():
    # A random moving crowd sampled at 0.5 s with tracks starting and ending at random frames;
    # reference: positions_at(..., "linear") every 10 ms (an independent reading of the same rule).
    from rho_bench.worlds.trajectories import positions_at

    rng = np.random.default_rng(3)
    frames = np.arange(0.0, 12.01, 0.5)
    rows = []
    for pid in range(12):
        a, b = sorted(rng.integers(0, frames.size, size=2))
        p0 = rng.uniform([0, -3], [10, 3])
        v = rng.normal(0, 0.8, size=2)
        for t in frames[a : b + 1]:
            rows.append((t, pid, *(p0 + v * t)))
    people = pd.DataFrame(rows, columns=["t", "id", "x", "y"])
    robot = np.array([[1.0, 0.0, 0.0], [6.0, 5.0, 0.5], [11.0, 10.0, 0.0]])
    e = encounters(robot, people)
    ts = np.arange(1.0, 11.0, 0.01) + 0.005
    rx, ry = np.interp(ts, robot[:, 0], robot[:, 1]), np.interp(ts, robot[:, 0], robot[:, 2])
    dmin = np.array(
        [
            np.min(np.hypot(*(positions_at(people, t, "linear") - [x, y]).T), initial=np.inf)
            for t, x, y in zip(ts, rx, ry, strict=True)
        ]
    )
    assert e.at(PERSONAL)[1] > 0.5  # the crowd does meet the robot
    for r in (INTIMATE, PERSONAL):
        assert e.at(r)[1] == pytest.approx(0.01 * np.count_nonzero(dmin < r), abs=0.05)
    assert e.min_distance_m <= dmin.min() + 1e-12
    assert e.min_distance_m == pytest.approx(dmin.min(), abs=0.03)


def _head_on():
    """A person walking head-on along the robot's line at 1.5 m/s, sampled every 0.1 s."""
    rows = [(k * 0.1, 1, 12.0 - 1.5 * k * 0.1, 1.0, -1.5, 0.0) for k in range(150)]
    return pd.DataFrame(rows, columns=["t", "id", "x", "y", "vx", "vy"])


def test_closed_loop_meets_people_where_the_loop_placed_them():
    from formulations.obstacles import Obstacles
    from rho_bench.evaluation.closed_loop import ClosedLoopConfig, run_closed_loop

    table = _head_on()
    path = np.array([[1.0, 1.0], [12.0, 1.0]])
    for mode in ("tethered", "positions"):
        run = run_closed_loop(path, Obstacles(), table, config=ClosedLoopConfig(crowd_mode=mode))
        pp = run.people_placed
        assert pp.shape[1] == 4 and pp.shape[0] > 10
        t = run.trajectory[pp[:, 0].astype(int), 0]
        x_table = 12.0 - 1.5 * np.round(t / 0.1) * 0.1
        off_table = np.max(np.hypot(pp[:, 2] - x_table, pp[:, 3] - 1.0))
        met = encounters_at_samples(run.trajectory, pp[:, 0], pp[:, 1], pp[:, 2:])
        # the exact closest approach is at most the loop's own sampled one (gap + both radii)
        gap_centres = run.min_person_gap_m + 0.3 + 0.25
        assert gap_centres - 0.05 <= met.min_distance_m <= gap_centres + 1e-9
        on_table = encounters(run.trajectory, table)
        if mode == "positions":  # strict replay: placed exactly where the table has them
            assert off_table < 1e-9
            assert met.min_distance_m == pytest.approx(on_table.min_distance_m, abs=0.05)
        else:  # tethered: the person gave way, so the table would report a closer encounter
            assert off_table > 0.2
            assert on_table.min_distance_m < met.min_distance_m - 0.1
        assert met.at(PERSONAL)[0] == 1


def test_score_plan_social_columns():
    from formulations.obstacles import Obstacles
    from rho_bench.evaluation.closed_loop import ClosedLoopConfig
    from rho_bench.evaluation.scoring import Scoring, score_plan
    from rho_bench.planners.result import PlanResult
    from rho_bench.worlds import World

    grid = Grid.from_bounds(0, 20, 0, 20, 0.2)
    xy = grid.centers()
    blob = np.exp(-np.sum((xy - [10.0, 10.0]) ** 2, axis=-1) / (2 * 1.2**2)) * 2.5
    truth = DensityMap(grid, blob, 0.0)
    # three people standing at (10, 10), (10.3, 10), (10.6, 10): 0, 0.21 and 0.42 m off the diagonal
    crowd = pd.DataFrame(
        [(k * 0.5, i, 10.0 + 0.3 * i, 10.0) for k in range(200) for i in range(3)],
        columns=["t", "id", "x", "y"],
    )
    model = TravelTimeModel(v0=1.0)
    scoring = Scoring(
        truth=lambda t: truth,
        t0=0.0,
        obstacles=Obstacles(),
        d_safe=0.5,
        yardstick="weidmann",
        travel=model,
        crowd=CrowdReplay(crowd.assign(vx=0.0, vy=0.0)),
        closed_loop=ClosedLoopConfig(v0=1.0),
        time_step=0.5,
    )
    world = World(Obstacles(), truth, (1.0, 1.0), (19.0, 19.0), 0.5, 0.0)
    path = np.array([[1.0, 1.0], [19.0, 19.0]])
    plan = PlanResult(planner="straight", status="reached", path=path, plan_time_s=0.0)
    row = score_plan(plan, world, scoring)
    assert row["path_efficiency"] == pytest.approx(1.0) and row["path_irregularity_rad"] == pytest.approx(0.0)
    assert row["social_min_distance_m"] == pytest.approx(0.0, abs=1e-9)
    assert row["social_intimate_people"] == 3 and row["social_personal_people"] == 3
    # Intimate zone: the union of the three chords along the diagonal, driven at the pieces' speeds.
    s0 = 9.0 * math.sqrt(2.0)
    offsets = [(0.0, 0.0), (0.3 / math.sqrt(2), 0.3 / math.sqrt(2)), (0.6 / math.sqrt(2), 0.6 / math.sqrt(2))]
    lo = min(s0 + a - math.sqrt(0.45**2 - h**2) for a, h in offsets)
    hi = max(s0 + a + math.sqrt(0.45**2 - h**2) for a, h in offsets)
    tt = travel_time(path, lambda t: truth, 0.0, model, time_step=0.5)
    ends = np.cumsum(tt.lengths)
    starts = ends - tt.lengths
    expected = float(np.sum(np.clip(np.minimum(ends, hi) - np.maximum(starts, lo), 0, None) / tt.speeds))
    assert hi - lo == pytest.approx(1.0586, abs=1e-3)
    assert row["social_intimate_s"] == pytest.approx(expected, rel=1e-9)
    assert row["social_intimate_s"] > (hi - lo) / model.v0  # slowed by the crowd
    # The closed loop ran and is scored against the people where it placed them.
    clean = row["closed_loop_status"] == "reached" and row["closed_loop_collisions"] == 0
    assert row["closed_loop_success"] == clean
    for zone in ("intimate", "personal"):
        assert isinstance(row[f"closed_loop_{zone}_people"], int) and row[f"closed_loop_{zone}_s"] >= 0.0
    assert row["closed_loop_personal_people"] >= 1
    # No crowd: geometry only.
    L = np.array([[1.0, 1.0], [19.0, 1.0], [19.0, 19.0]])
    bare = Scoring(**{**scoring.__dict__, "crowd": None})
    row = score_plan(PlanResult(planner="L", status="reached", path=L, plan_time_s=0.0), world, bare)
    assert row["path_irregularity_rad"] == pytest.approx(math.pi / 2)
    assert row["path_efficiency"] == pytest.approx(1 / math.sqrt(2))
    assert not any(k.startswith("social_") or k.startswith("closed_loop_s") for k in row)
