"""Recorded scenes as planning worlds: ``recorded:<dataset>/<scene>`` for the ``plan`` task.

A recorded scene builds an :class:`~rho_bench.worlds.instances.Instance` like a simulated scenario
does, so every planner, the scoring (:mod:`rho_bench.evaluation.scoring`) and the closed loop run on
it unchanged; the truth is the recorded people themselves. Choices (all ours where the issue leaves
them open):

- **Recording**: the scene's file (:func:`rho_bench.worlds.datasets.load_scene`), checked (NaN
  positions, a person twice at one time stamp → one line naming the cause), resampled per person to
  :data:`RECORDED_DT` = 0.5 s (:func:`rho_bench.evaluation.real_crowds.resample`).
- **Place, fit part and planning window** (the OLM sees other data of the same place only):

  - ATC ``atc_20121024/atc-1024-H_{test,train}``: the hour H, **complete** (``_train`` + ``_test``;
    the ``_test`` file alone holds a random 10 % of the people, so an hour without its ``_train``
    file is refused, never scaled: planning happens only where the truth is everyone, 13–15 h on
    the shipped data). The OLM is fitted on the complete hours before H (hour 13 has none and is
    refused). Clock: s since 00:00 JST of 24 Oct 2012 (Unix seconds would leave float64 steps of
    2·10⁻⁷ s, coarser than a planner's shortest pieces). Map:
    :data:`~rho_bench.evaluation.real_crowds.ATC_BOUNDS`, 1 m cells, and the static obstacles of
    the occupancy image when it is in the data folder
    (:func:`rho_bench.worlds.atc_map.atc_obstacle_circles`); bounds only without it.
  - Edinburgh ``edinburgh_forum/tracks.<day>``: the tracker repeats a few frames with two
    positions of one person (140 of 76,260 samples on 24 Aug); those are merged to their mean
    position (every other recording refuses a duplicate ``(id, t)``). The OLM is fitted on every
    other day file of the folder (leave one day out; the files carry no clock, so each day's time
    runs from its first frame, the fit days are laid on consecutive days of one axis and the
    planned day on the next); the whole day is the planning window.
  - ETH/UCY and generic ``t,id,x,y`` CSVs: the first 60 % of the recording's span fit the OLM, the
    rest is the planning window.
  - Grid: ATC's above; otherwise :func:`~rho_bench.evaluation.real_crowds.recorded_grid` of the
    scene's (and fit days') samples. The map is the grid's rectangle (bounds; no walls).
- **OLM**: ``olm`` (``fremen`` of order 2, ``whyte``, ``mean``) on people per cell spread by the
  truth's kernel (σ = 0.5 m) in 60 s bins (ETH/UCY, generic: ``fit span / 30`` clipped to [5, 60] s),
  each bin the mean over the samples every 5 s (every ``bin / 5`` s in shorter bins); every OLM
  kind of a place is fitted on the same counts.
- **Start, goal, t0** (:func:`draw_endpoints`): a recorded person of the planning window, drawn with
  ``default_rng([seed, 22])`` among those whose first and last samples are at least
  :func:`min_separation` apart, both clear of the obstacles by ``d_safe``, whose first sample comes
  at least :data:`OBSERVE_FOR_S` after the recording starts (the memory's observation) and whose
  drive the recording covers: ``t0 + 3·|goal − start|/v0 + 20 s`` (the closed loop's time-out) is
  before its end. The robot starts where and when that person entered and goes where they left.
  If no person's drive is covered, the latest-ending candidate is used and the row's
  ``recorded_covered`` is false with ``recorded_ends_after_s`` saying where the recording ran out.
  Candidates are tried in the drawn order; the first whose start no other recorded person is within
  :data:`START_CLEAR_M` = 1.2 m of at t0 is taken (a person entering in a group would otherwise put
  the robot inside a companion).
- **Crowd window**: the instance's table (truth, sensor, closed loop) runs from 11 s before t0 to
  :data:`HORIZON_FACTOR` × the straight-line time + 60 s after it.
- **Working memory**: the robot's sensor at the start (Case 2's: 8 m range, 360°, σ = 0.1 m, miss 5 %,
  0.2 false positives, 2 scans/s; heading to the goal), occluded by the obstacles and the map's
  sides, watches the recorded people for Case 2's :data:`OBSERVE_FOR_S` = 10 s before ``t0``.
- **Robot**: Case 2's (radius 0.3 m, d_safe 0.5 m, 1 m/s).

Reading and fitting live in :mod:`rho_bench.evaluation.recorded_places`. Caching: the resampled
recording and each fitted OLM are stored in the disk cache
(:mod:`rho_bench.worlds.disk_cache`, kinds ``rec`` and ``recolm``, keyed by the files' names, sizes
and modification times and this module's code) and kept per process.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from rho_bench.evaluation.recorded_places import (
    RECORDED_DT,
    RECORDED_FIT_FRACTION,
    ROBOT,
    RecordedPlace,
    RecordingError,
    recorded_place,
)
from rho_bench.memory_lineup import DEFAULT_OLM, MEMORIES, OLMS, build_memories
from rho_bench.worlds.feeds import feed_sensor, scan_times
from rho_bench.worlds.instances import Instance
from rho_bench.worlds.scenario import SensorSpec
from rho_bench.worlds.scenario_schema import Evaluation, Geometry, GridSpec, Robot, Scenario
from rho_bench.worlds.sensor import Sensor
from rho_bench.worlds.snapshot import World
from rho_bench.worlds.truth import DEFAULT_SIGMA, truth_function

__all__ = [
    "RECORDED_DT",
    "RECORDED_FIT_FRACTION",
    "OBSERVE_FOR_S",
    "HORIZON_FACTOR",
    "START_CLEAR_M",
    "RecordedPlace",
    "RecordedInfo",
    "recorded_place",
    "min_separation",
    "draw_endpoints",
    "recorded_instance",
    "map_columns",
    "strict_replay_columns",
]


#: Seconds the robot's sensor watches before t0 (Case 2: ``observe_for = 10``).
OBSERVE_FOR_S = 10.0
#: The instance's crowd table ends ``HORIZON_FACTOR · |goal − start| / v0 + 60 s`` after t0: the
#: closed loop's time-out (``3 · length / v0 + 20 s``) of any path up to twice the straight line (a
#: longer drive that outlasts it is flagged ``crowd_ended``); the closed loop's ORCA world holds
#: only the people of that window.
HORIZON_FACTOR = 6.0
#: Nobody else may stand this close (m) to the drawn start at t0 (the personal zone; ours).
START_CLEAR_M = 1.2
#: Case 2's sensor (its pose is set per instance: the start, heading to the goal).
SENSOR = dict(range=8.0, fov_deg=360.0, noise_sd=0.1, miss_prob=0.05, false_positive_rate=0.2, rate=2.0)


@dataclass(frozen=True)
class RecordedInfo:
    """What a recorded instance adds to its row (:func:`map_columns` and the ``recorded_*`` columns)."""

    place: str
    fit_note: str
    t0: float
    person_id: int
    covered: bool
    ends_after_s: float
    bounds: tuple[float, float, float, float]
    circles: tuple[tuple[float, float, float], ...]


# ---- endpoints -----------------------------------------------------------------------------------
def min_separation(bounds: tuple[float, float, float, float]) -> float:
    """L (m): start and goal at least ``min(8, 0.4 × the map's diagonal)`` apart (ours)."""
    x0, x1, y0, y1 = bounds
    return float(min(8.0, 0.4 * math.hypot(x1 - x0, y1 - y0)))


def draw_endpoints(place: RecordedPlace, seed: int) -> tuple[np.ndarray, np.ndarray, float, RecordedInfo]:
    """Start, goal (m), t0 (s) and the row's info for ``seed`` (the module docstring's rule).

    Raises
    ------
    ValueError
        If no recorded person of the planning window qualifies (too few trajectories).
    """
    d = place.table
    t_lo, t_hi = place.window
    t_rec0 = float(d["t"].min())
    g = d.sort_values(["id", "t"], kind="stable").groupby("id", sort=True)
    first, last = g.first(), g.last()
    s = first[["x", "y"]].to_numpy(float)
    e = last[["x", "y"]].to_numpy(float)
    t0 = first["t"].to_numpy(float)
    dist = np.linalg.norm(e - s, axis=1)
    L = min_separation(place.bounds)
    ok = (dist >= L) & (t0 >= t_lo) & (t0 - OBSERVE_FOR_S >= t_rec0)
    dsafe = ROBOT.d_safe
    if place.obstacles.n_circles and ok.any():
        ok &= place.obstacles.distance_to_points(s) >= dsafe
        ok &= place.obstacles.distance_to_points(e) >= dsafe
    x0, x1, y0, y1 = place.bounds
    inside = (s[:, 0] >= x0) & (s[:, 0] <= x1) & (s[:, 1] >= y0) & (s[:, 1] <= y1)
    ok &= inside & (e[:, 0] >= x0) & (e[:, 0] <= x1) & (e[:, 1] >= y0) & (e[:, 1] <= y1)
    idx = np.flatnonzero(ok)
    if idx.size == 0:
        raise RecordingError(
            f"{place.name}: too few trajectories for a start and goal: no recorded person of the planning "
            f"window [{t_lo:.0f}, {t_hi:.0f}] s walked {L:.1f} m or more between entering and leaving "
            f"(of {len(first)} people)"
        )
    need = t0 + 3.0 * dist / ROBOT.speed + 20.0
    rng = np.random.default_rng([int(seed), 22])
    covered = idx[need[idx] <= t_hi]
    pool = rng.permutation(covered) if covered.size else idx[np.argsort(need[idx], kind="stable")]
    times = d["t"].to_numpy(float)
    k = -1
    for j in pool[:200]:  # the first in the drawn order whose start nobody else stands near at t0
        at = d[(np.abs(times - t0[j]) < 0.5 * RECORDED_DT) & (d["id"].to_numpy() != first.index[j])]
        gap = np.linalg.norm(at[["x", "y"]].to_numpy(float) - s[j], axis=1)
        if not (gap < START_CLEAR_M).any():
            k = int(j)
            break
    if k < 0:
        raise RecordingError(
            f"{place.name}: too few trajectories for a start and goal: every candidate's start has another "
            f"person within {START_CLEAR_M} m at its entry"
        )
    info = RecordedInfo(
        place=place.name,
        fit_note=place.fit_note,
        t0=float(t0[k]),
        person_id=int(first.index[k]),
        covered=bool(need[k] <= t_hi),
        ends_after_s=float(t_hi - t0[k]),
        bounds=tuple(float(v) for v in place.bounds),
        circles=tuple(tuple(round(float(v), 4) for v in c) for c in place.obstacles.circles),
    )
    return s[k].copy(), e[k].copy(), float(t0[k]), info


# ---- the instance --------------------------------------------------------------------------------
def recorded_instance(
    dataset: str,
    scene: str,
    seed: int,
    memory: str = "ppum",
    olm: str = DEFAULT_OLM,
    t_plan: float | None = None,
) -> Instance:
    """The planning instance of ``recorded:<dataset>/<scene>`` for ``seed`` (module docstring).

    ``t_plan`` (s, the recording's clock) overrides the drawn person's entry time (start and goal
    stay that person's).

    Raises
    ------
    ValueError
        As :func:`recorded_place` and :func:`draw_endpoints`; an unknown memory or OLM.
    """
    MEMORIES.get(memory)
    OLMS.get(olm)
    place = recorded_place(dataset, scene)
    start, goal, t0, info = draw_endpoints(place, int(seed))
    if t_plan is not None:
        t0 = float(t_plan)
        if not place.window[0] <= t0 <= place.window[1]:
            raise RecordingError(f"t_plan: must lie in the planning window {place.window} s, got {t0}")
    grid = place.grid
    horizon = t0 + HORIZON_FACTOR * float(np.linalg.norm(goal - start)) / ROBOT.speed + 60.0
    tt, ids = place.table["t"], place.table["id"]
    table = place.table[(tt >= t0 - OBSERVE_FOR_S - 1.0) & (tt <= horizon) & (ids != info.person_id)]
    table = table.reset_index(drop=True)
    truth = truth_function(table, grid, sigma=DEFAULT_SIGMA)
    heading = math.degrees(math.atan2(goal[1] - start[1], goal[0] - start[0]))
    spec = SensorSpec(pose=(float(start[0]), float(start[1]), heading), **SENSOR)
    mem = None
    if memory == "truth":
        density = truth(t0)
    else:
        mem = build_memories(place.olm(olm), [memory], person_sigma=DEFAULT_SIGMA)[memory]
        sensor = Sensor(spec, place.occluders)
        scans = scan_times(sensor, t0 - OBSERVE_FOR_S, t0)
        if hasattr(mem, "observe"):
            feed_sensor([mem], sensor, table, grid, scans, np.random.default_rng([int(seed), 11]))
        density = mem.estimate(t0)
    world = World(place.obstacles, density, start, goal, d_safe=ROBOT.d_safe, t=t0, bounds=place.bounds)
    circles = tuple(tuple(float(v) for v in c) for c in place.obstacles.circles)
    scn = Scenario(
        name=place.name,
        geometry=Geometry(rectangle=place.bounds, obstacles=circles),
        grid=GridSpec(cell=float(grid.cell), bounds=place.bounds),
        robot=Robot(tuple(start), tuple(goal), ROBOT.radius, ROBOT.d_safe, ROBOT.speed),
        sensor=spec,
        duration=float(place.window[1] - float(place.table["t"].min())),
        description=f"recorded scene; OLM fitted on {place.fit_note}",
        evaluation=Evaluation(observe_at=t0 - OBSERVE_FOR_S, observe_for=OBSERVE_FOR_S, t_plan=t0),
        sample_dt=RECORDED_DT,
        source=place.name,
    )
    return Instance(
        scenario=scn,
        seed=int(seed),
        world=world,
        trajectories=table,
        truth=truth,
        obstacles=place.obstacles,
        start=world.start,
        goal=world.goal,
        t_plan=t0,
        memory_name=memory,
        memory=mem,
        grid=grid,
        robot_speed=ROBOT.speed,
        recorded=info,
    )


def map_columns(info: RecordedInfo) -> dict[str, Any]:
    """The row columns of a recorded instance (the map itself is in the row's ``bounds``,
    ``obstacles``, ``walls`` as for every plan).

    ``recorded_t0_s`` (s, the recording's clock: the planning and departure time), ``recorded_fit``
    (what the OLM was fitted on), ``recorded_person`` (the id whose entry and exit gave start, goal
    and t0), ``recorded_covered`` (the recording outlasts the drive's time-out),
    ``recorded_ends_after_s`` (s from t0 to the end of the recording).
    """
    return {
        "recorded_t0_s": info.t0,
        "recorded_fit": info.fit_note,
        "recorded_person": info.person_id,
        "recorded_covered": info.covered,
        "recorded_ends_after_s": info.ends_after_s,
    }


def strict_replay_columns(result: Any, scored: dict[str, Any], scoring: Any) -> dict[str, Any]:
    """The closed loop as a **strict replay** (``crowd_mode = "positions"``: the recorded people never
    see the robot), beside the tethered one of :func:`~rho_bench.evaluation.scoring.score_plan`.

    Columns (only for a plan the scoring accepted, ``scored["success"]``): ``replay_status``
    (``reached``, ``collision``, ``timeout``), ``replay_success`` (arrived without any collision),
    ``replay_time_s`` (s, None unless arrived), ``replay_collisions``, ``replay_min_person_gap_m``
    (m), ``replay_time_stalled_s`` (s), ``replay_crowd_ended`` (the recording ended during the drive),
    and the encounters of the driven trajectory with the recorded people where the loop placed them
    (:func:`rho_bench.evaluation.social.encounters_at_samples`, as ``closed_loop_*`` of
    ``score_plan``): ``replay_intimate_people``, ``replay_intimate_s``, ``replay_personal_people``,
    ``replay_personal_s`` (< 0.45 m and < 1.2 m, centre to centre), ``replay_min_distance_m`` (m).
    """
    from dataclasses import replace

    from rho_bench.evaluation.closed_loop import run_closed_loop
    from rho_bench.evaluation.social import encounters_at_samples, zone_columns

    if not scored.get("success") or scoring.crowd is None:
        return {}
    cfg = replace(scoring.closed_loop, crowd_mode="positions")
    run = run_closed_loop(result.path, scoring.obstacles, scoring.crowd, scoring.t0, cfg)
    cl = run.to_dict()
    arrived = cl.get("status") in ("reached", "collision")
    placed = run.people_placed  # as score_plan's closed loop: the people where the loop placed them
    enc = encounters_at_samples(run.trajectory, placed[:, 0], placed[:, 1], placed[:, 2:])
    return {
        **zone_columns(enc, "replay"),
        "replay_min_distance_m": float(enc.min_distance_m) if np.isfinite(enc.min_distance_m) else None,
        "replay_status": cl.get("status"),
        "replay_success": bool(run.success),
        "replay_time_s": cl.get("arrival_time_s") if arrived else None,
        "replay_collisions": cl.get("collisions"),
        "replay_min_person_gap_m": cl.get("min_person_gap_m"),
        "replay_time_stalled_s": cl.get("time_stalled_s"),
        "replay_crowd_ended": cl.get("crowd_ended"),
    }
