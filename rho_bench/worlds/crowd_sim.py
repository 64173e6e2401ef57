"""Crowd simulation of a :class:`~rho_bench.worlds.scenario.Scenario` with JuPedSim.

Operational model: JuPedSim's collision-free speed model (``CollisionFreeSpeedModel``, default
parameters) on the walkable polygon of :func:`~rho_bench.worlds.geometry.walkable_polygon`, step
``scenario.sim_dt``.

- **Flows**: a group is released every ``interval`` s; its members appear at random free spots of
  the entry gate (a person who finds no free spot waits for the next control step) and follow a
  journey ``via`` waypoints to the exit gate's exit stage, where JuPedSim removes them.
- **Roaming crowd** (Case 2 roaming): ``count`` people placed at random at t = 0, walking between the roam
  points; from each point the next is chosen among the others by JuPedSim's round-robin transition.
- **Gathering crowd** (Case 2, ``[roam.gather]``): ``count`` people placed at random at t = 0; the
  gathering spots come from :func:`~rho_bench.worlds.geometry.gathering_spots` (seeded by the layout
  or the run, ``gather.places``), each with 24 standing points drawn uniformly within ``radius`` of
  its centre. Everyone walks to a standing point of a spot drawn by popularity (never the spot they
  just left), stops (desired speed 0) on reaching it — or, blocked by the group, once within
  ``radius + 1.5`` m of the centre and slower than 0.2 m/s over a control step — and lingers
  ``max(dwell_min, N(dwell_mean, dwell_sd))`` s (the first stay is that times a uniform fraction, so
  the crowd does not leave in step), then walks on. Someone who has not arrived after 60 s picks
  another spot. Attractors do not act on gathering people.
- **Attractors**: every control step (≤ 0.25 s), a person within ``radius`` of an active attractor
  who has not been considered for it yet is drawn in with probability ``probability``; they switch
  to a journey to a spot drawn within ``spot_radius`` of the attractor, stop there (desired speed 0)
  for ``N(dwell_mean, dwell_sd)`` s (≥ 1 s), then continue their own journey (flows: to their exit;
  roamers: their round). When an attractor switches off, everyone it holds walks on at once.

**Who the attractors drew in.** ``attrs["attracted"]`` lists every attraction episode of the run as
``[id, attractor, t_drawn, t_released]`` (person id of the table, attractor index, s, s): from the
control step the person was drawn in until the one they were let go (the run's end if still held).
These people are the anomaly (they deviate from the regular pattern); see
:func:`attracted_at`. Recording them draws no random number, so the table is unchanged.

Randomness: group sizes, speeds, spawn spots, attraction draws, dwell times, gathering choices and
anomaly events come from ``numpy.random.default_rng([seed, k])`` streams; JuPedSim itself is
deterministic, so the same seed gives bit-identical tables.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import jupedsim as jps
import numpy as np
import pandas as pd
import shapely
from shapely.prepared import prep

from rho_bench.worlds.geometry import gathering_spots, random_free_point, walkable_polygon
from rho_bench.worlds.scenario import Attractor, Scenario
from rho_bench.worlds.trajectories import add_velocities

__all__ = ["simulate", "attractor_schedule", "attracted_at", "ActiveInterval"]

_SPOTS_PER_ATTRACTOR = 16
_STANDS_PER_SPOT = 24
_GATHER_BLOCKED_M = 1.5  # a blocked walker stops within radius + this of the spot centre (m)
_GATHER_SLOW_MS = 0.2  # ... when slower than this over a control step (m/s)
_GATHER_GIVE_UP_S = 60.0  # a walker who has not arrived by then picks another spot (s)
_MIN_SPEED, _MAX_SPEED = 0.3, 2.5


@dataclass(frozen=True)
class ActiveInterval:
    """An attractor switched on over ``[on, off)`` (s)."""

    attractor: int
    on: float
    off: float


def attractor_schedule(scenario: Scenario, seed: int, anomaly: bool = True) -> list[ActiveInterval]:
    """When each attractor is on, for one run.

    With ``anomaly=False`` (a regular run) attractors marked ``anomaly = true`` are left out. If
    ``scenario.n_anomaly_events >= 0``, the anomaly attractors' own ``on``/``off`` are replaced by
    that many random events (attractor drawn uniformly, start uniform in ``[0, duration -
    anomaly_event_duration]``) from ``default_rng([seed, 3])``.
    """
    out: list[ActiveInterval] = []
    for i, a in enumerate(scenario.attractors):
        if a.anomaly and (not anomaly or scenario.n_anomaly_events >= 0):
            continue
        out.append(ActiveInterval(i, a.on, a.off))
    if anomaly and scenario.n_anomaly_events > 0:
        idx = [i for i, a in enumerate(scenario.attractors) if a.anomaly]
        if idx:
            rng = np.random.default_rng([int(seed), 3])
            span = max(scenario.duration - scenario.anomaly_event_duration, 0.0)
            for _ in range(scenario.n_anomaly_events):
                i = idx[int(rng.integers(len(idx)))]
                on = float(rng.uniform(0.0, span))
                out.append(ActiveInterval(i, on, on + scenario.anomaly_event_duration))
    return out


@dataclass
class _Person:
    speed: float
    cont_journey: int
    cont_stage: int
    exit_gate: str | None = None
    considered: set = field(default_factory=set)
    holder: int | None = None  # attractor index holding or drawing this person
    spot: np.ndarray | None = None
    drawn_at: float = 0.0
    release_at: float | None = None  # set once the person has arrived and stopped


@dataclass
class _Gatherer:
    speed: float
    spot: int
    target: np.ndarray
    left_at: float
    last_pos: np.ndarray
    release_at: float | None = None  # set once the person has arrived and stopped
    first: bool = True


def simulate(
    scenario: Scenario,
    seed: int,
    duration: float | None = None,
    anomaly: bool = True,
    sample_dt: float | None = None,
    layout_seed: int | None = None,
) -> pd.DataFrame:
    """Simulate one run and return its trajectory table.

    Parameters
    ----------
    scenario : Scenario
    seed : int
        Seed of the crowd (releases, sizes, speeds, spots, attraction, dwell, anomaly events).
    duration : float, optional
        Simulated time (s); default ``scenario.duration``.
    anomaly : bool
        False for a regular run: attractors marked ``anomaly`` stay off. Regular runs (other seeds)
        are the OLM's training history; an evaluated run is never used for training.
    sample_dt : float, optional
        Sampling interval (s) of the table; default ``scenario.sample_dt``. Rounded to a whole
        number of control steps.
    layout_seed : int, optional
        Seed of the random obstacles (Case 2); default ``seed``. Regular runs of one test share the
        test's layout and vary ``seed``.

    Returns
    -------
    pandas.DataFrame
        Columns ``t`` (s), ``id`` (1, 2, … in order of first appearance), ``x``, ``y`` (m),
        ``vx``, ``vy`` (m/s, finite differences per id), rows sorted by ``t, id``; sample times
        ``0, sample_dt, …`` up to ``duration``. ``attrs`` holds ``scenario``, ``seed``, ``anomaly``,
        ``schedule`` (a list of :class:`ActiveInterval`) and ``sim_dt``, the JuPedSim step used (s):
        ``scenario.sim_dt``, halved up to :data:`SIM_DT_HALVINGS` times if JuPedSim reported a
        model constraint violation.
    """
    dt = scenario.sim_dt
    for attempt in range(SIM_DT_HALVINGS + 1):
        try:
            df = _simulate(scenario, seed, duration, anomaly, sample_dt, layout_seed, dt)
        except RuntimeError as exc:
            # JuPedSim stops when two agents come a hair closer than the model allows (seen at
            # 0.39998 m for 0.4 m on Case 3.2 with dt 0.1 s): the same run is simulated again with
            # half the time step, a fixed rule, so the same seed still gives the same table
            if "Model constraint violation" not in str(exc) or attempt == SIM_DT_HALVINGS:
                raise
            dt /= 2.0
            continue
        df.attrs["sim_dt"] = dt
        return df
    raise AssertionError("unreachable")  # pragma: no cover


#: How many times :func:`simulate` halves ``sim_dt`` after a JuPedSim model constraint violation.
SIM_DT_HALVINGS: int = 2


def _simulate(
    scenario: Scenario,
    seed: int,
    duration: float | None,
    anomaly: bool,
    sample_dt: float | None,
    layout_seed: int | None,
    dt: float,
) -> pd.DataFrame:
    """:func:`simulate` at JuPedSim time step ``dt`` (s)."""
    T = float(scenario.duration if duration is None else duration)
    if not T > 0:
        raise ValueError(f"duration: must be > 0 s, got {duration}")
    sdt = float(scenario.sample_dt if sample_dt is None else sample_dt)
    if not sdt > 0:
        raise ValueError(f"sample_dt: must be > 0 s, got {sample_dt}")
    n_ctrl = max(1, math.ceil(sdt / 0.25 - 1e-9))  # control steps per sample
    iters = max(1, round(sdt / n_ctrl / dt))  # JuPedSim iterations per control step
    ctrl_dt = iters * dt
    sdt = ctrl_dt * n_ctrl
    lseed = int(seed if layout_seed is None else layout_seed)

    poly = walkable_polygon(scenario, lseed)
    r_agent = scenario.agent_radius
    free = prep(poly.buffer(-(r_agent + 0.05)))
    sim = jps.Simulation(model=jps.CollisionFreeSpeedModel(), geometry=poly, dt=dt)

    rng_rel = np.random.default_rng([int(seed), 1])  # releases: sizes, speeds
    rng_pos = np.random.default_rng([int(seed), 2])  # spawn spots
    rng_att = np.random.default_rng([int(seed), 4])  # attraction, spots, dwell
    rng_gat = np.random.default_rng([int(seed), 5])  # gathering: standing points, choices, dwell
    schedule = attractor_schedule(scenario, seed, anomaly)

    # ---- stages and journeys ---------------------------------------------------------------
    exit_stage: dict[str, int] = {}
    exit_journey: dict[str, int] = {}
    for name in sorted({f.exit for f in scenario.flows}):
        x0, x1, y0, y1 = scenario.gate(name).rect
        st = sim.add_exit_stage([(x0, y0), (x1, y0), (x1, y1), (x0, y1)])
        exit_stage[name] = st
        exit_journey[name] = sim.add_journey(jps.JourneyDescription([st]))
    flow_journey: list[tuple[int, int]] = []
    for f in scenario.flows:
        stages = [sim.add_waypoint_stage(tuple(p), 1.0) for p in f.via] + [exit_stage[f.exit]]
        jd = jps.JourneyDescription(stages)
        for a, b in zip(stages[:-1], stages[1:], strict=True):
            jd.set_transition_for_stage(a, jps.Transition.create_fixed_transition(b))
        flow_journey.append((sim.add_journey(jd), stages[0]))
    roam_journey, roam_stages = -1, []
    gather = scenario.roam.gather if scenario.roam is not None else None
    stands: list[list[tuple[np.ndarray, int, int]]] = []  # per spot: (point, journey, stage)
    if gather is not None:
        gspots = gathering_spots(scenario, seed, lseed)
        for c in gspots.centres:
            lst = []
            for _ in range(_STANDS_PER_SPOT):
                for _try in range(50):
                    rr = gather.radius * math.sqrt(rng_gat.uniform())
                    th = rng_gat.uniform(0, 2 * math.pi)
                    q = c + rr * np.array([math.cos(th), math.sin(th)])
                    if free.contains(shapely.Point(q)):
                        st = sim.add_waypoint_stage(tuple(q), 0.3)
                        lst.append((q, sim.add_journey(jps.JourneyDescription([st])), st))
                        break
            if not lst:  # the centre itself is clear of obstacles by construction
                st = sim.add_waypoint_stage(tuple(c), 0.3)
                lst.append((c, sim.add_journey(jps.JourneyDescription([st])), st))
            stands.append(lst)
    elif scenario.roam is not None:
        roam_stages = [sim.add_waypoint_stage(tuple(p), scenario.roam.reach) for p in scenario.roam.points]
        jd = jps.JourneyDescription(roam_stages)
        for s in roam_stages:
            others = [(o, 1) for o in roam_stages if o != s]
            jd.set_transition_for_stage(s, jps.Transition.create_round_robin_transition(others))
        roam_journey = sim.add_journey(jd)
    # attractor spots: a few fixed waiting spots per attractor, each its own one-stage journey
    spots: list[list[tuple[np.ndarray, int, int]]] = []
    for a in scenario.attractors:
        lst = []
        c = np.asarray(a.position, dtype=float)
        for _ in range(_SPOTS_PER_ATTRACTOR):
            p = None
            for _try in range(50):
                rr = a.spot_radius * math.sqrt(rng_att.uniform())
                th = rng_att.uniform(0, 2 * math.pi)
                q = c + rr * np.array([math.cos(th), math.sin(th)])
                if free.contains(shapely.Point(q)):
                    p = q
                    break
            if p is None:
                continue
            st = sim.add_waypoint_stage(tuple(p), 0.3)
            lst.append((p, sim.add_journey(jps.JourneyDescription([st])), st))
        spots.append(lst)

    # ---- releases --------------------------------------------------------------------------
    pending: list[tuple[float, int, float]] = []  # (release time, flow index, speed)
    for k, f in enumerate(scenario.flows):
        t = f.start
        while t < min(f.stop, T):
            n = max(1, round(rng_rel.normal(f.group_size_mean, f.group_size_sd)))
            v = float(np.clip(rng_rel.normal(f.speed_mean, f.speed_sd), _MIN_SPEED, _MAX_SPEED))
            for _ in range(n):
                vi = float(np.clip(v + rng_rel.normal(0.0, f.speed_jitter), _MIN_SPEED, _MAX_SPEED))
                pending.append((t, k, vi))
            t += f.interval
    pending.sort(key=lambda e: e[0])

    people: dict[int, _Person] = {}
    gatherers: dict[int, _Gatherer] = {}

    def pick_spot(current: int | None) -> int:
        w = gspots.weights.copy()
        if current is not None and w.size > 1:
            w[current] = 0.0
            w = w / w.sum() if w.sum() > 0 else np.full(w.size, 1.0 / w.size)
        return int(rng_gat.choice(w.size, p=w))

    def pick_stand(spot: int) -> tuple[np.ndarray, int, int]:
        return stands[spot][int(rng_gat.integers(len(stands[spot])))]

    def current_positions() -> np.ndarray:
        pts = [a.position for a in sim.agents()]
        return np.asarray(pts, dtype=float).reshape(-1, 2)

    if scenario.roam is not None:
        rm = scenario.roam
        placed = np.zeros((0, 2))
        xmin, ymin, xmax, ymax = poly.bounds
        for i in range(rm.count):
            p = random_free_point(
                rng_pos, (xmin, xmax, ymin, ymax), free, placed, 2 * r_agent + 0.1, tries=500
            )
            if p is None:
                raise ValueError(f"roam.count: could not place {rm.count} people in the walkable area")
            placed = np.vstack([placed, p])
            v = float(np.clip(rng_rel.normal(rm.speed_mean, rm.speed_sd), _MIN_SPEED, _MAX_SPEED))
            if gather is not None:
                k = pick_spot(None)
                q, journey, stage = pick_stand(k)
            else:
                journey, stage = roam_journey, roam_stages[int(rng_rel.integers(len(roam_stages)))]
            aid = sim.add_agent(
                jps.CollisionFreeSpeedModelAgentParameters(
                    position=(float(p[0]), float(p[1])),
                    journey_id=journey,
                    stage_id=stage,
                    desired_speed=v,
                    radius=r_agent,
                )
            )
            if gather is not None:
                gatherers[aid] = _Gatherer(v, k, q, 0.0, np.asarray(p, dtype=float))
            else:
                people[aid] = _Person(v, roam_journey, stage)
            del i

    def release(t: float) -> None:
        nonlocal pending
        due = [e for e in pending if e[0] <= t + 1e-9]
        if not due:
            return
        others = current_positions()
        keep = [e for e in pending if e[0] > t + 1e-9]
        for e in due:
            _, k, v = e
            f = scenario.flows[k]
            p = random_free_point(rng_pos, scenario.gate(f.entry).rect, free, others, 2 * r_agent + 0.15)
            if p is None:
                keep.append(e)  # gate crowded: try again next control step
                continue
            j, s = flow_journey[k]
            aid = sim.add_agent(
                jps.CollisionFreeSpeedModelAgentParameters(
                    position=(float(p[0]), float(p[1])),
                    journey_id=j,
                    stage_id=s,
                    desired_speed=v,
                    radius=r_agent,
                )
            )
            people[aid] = _Person(v, exit_journey[f.exit], exit_stage[f.exit], exit_gate=f.exit)
            others = np.vstack([others, p])
        keep.sort(key=lambda e: e[0])
        pending = keep

    def active(i: int, t: float) -> bool:
        return any(iv.attractor == i and iv.on <= t < iv.off for iv in schedule)

    episodes: list[list[float]] = []  # [jupedsim id, attractor, t_drawn, t_released]
    open_episode: dict[int, int] = {}  # jupedsim id -> index in episodes

    def let_go(aid: int, person: _Person, t: float) -> None:
        k = open_episode.pop(aid, None)
        if k is not None:
            episodes[k][3] = t
        agent = sim.agent(aid)
        agent.model.desired_speed = person.speed
        sim.switch_agent_journey(aid, person.cont_journey, person.cont_stage)
        person.holder = None
        person.spot = None
        person.release_at = None

    def send(aid: int, g: _Gatherer, t: float) -> None:
        g.spot = pick_spot(g.spot)
        q, journey, stage = pick_stand(g.spot)
        g.target, g.left_at, g.release_at = q, t, None
        sim.agent(aid).model.desired_speed = g.speed
        sim.switch_agent_journey(aid, journey, stage)

    def control_gather(t: float) -> None:
        assert gather is not None
        for a in sim.agents():
            g = gatherers.get(a.id)
            if g is None:
                continue
            pos = np.asarray(a.position, dtype=float)
            step = float(np.linalg.norm(pos - g.last_pos))
            g.last_pos = pos
            if g.release_at is None:
                centre = gspots.centres[g.spot]
                arrived = np.linalg.norm(pos - g.target) < 0.5
                blocked = (
                    np.linalg.norm(pos - centre) < gather.radius + _GATHER_BLOCKED_M
                    and step < _GATHER_SLOW_MS * ctrl_dt
                    and t - g.left_at > 1.0
                )
                if arrived or blocked:
                    a.model.desired_speed = 0.0
                    dwell = max(gather.dwell_min, float(rng_gat.normal(gather.dwell_mean, gather.dwell_sd)))
                    if g.first:
                        dwell *= float(rng_gat.uniform())
                        g.first = False
                    g.release_at = t + dwell
                elif t - g.left_at > _GATHER_GIVE_UP_S:
                    send(a.id, g, t)
            elif t >= g.release_at:
                send(a.id, g, t)

    def control(t: float) -> None:
        release(t)
        if gather is not None:
            control_gather(t)
        if not scenario.attractors:
            return
        alive = {a.id: a for a in sim.agents()}
        for aid in [a for a in people if a not in alive]:
            del people[aid]
        on = [i for i in range(len(scenario.attractors)) if active(i, t) and spots[i]]
        for aid, person in people.items():
            pos = np.asarray(alive[aid].position)
            if person.holder is not None:
                i = person.holder
                if i not in on:
                    let_go(aid, person, t)
                elif person.release_at is None:
                    a: Attractor = scenario.attractors[i]
                    near_spot = np.linalg.norm(pos - person.spot) < 0.6
                    stuck = (
                        t - person.drawn_at > 20.0 and np.linalg.norm(pos - a.position) < a.spot_radius + 1.0
                    )
                    if near_spot or stuck:
                        alive[aid].model.desired_speed = 0.0
                        dwell = max(1.0, float(rng_att.normal(a.dwell_mean, a.dwell_sd)))
                        person.release_at = t + dwell
                elif t >= person.release_at:
                    let_go(aid, person, t)
                continue
            for i in on:
                if i in person.considered:
                    continue
                a = scenario.attractors[i]
                if np.linalg.norm(pos - a.position) > a.radius:
                    continue
                person.considered.add(i)
                if rng_att.uniform() < a.probability:
                    p, j, s = spots[i][int(rng_att.integers(len(spots[i])))]
                    sim.switch_agent_journey(aid, j, s)
                    person.holder = i
                    person.spot = p
                    person.drawn_at = t
                    open_episode[aid] = len(episodes)
                    episodes.append([aid, i, t, T])
                    break

    # ---- run -------------------------------------------------------------------------------
    rows_t, rows_id, rows_x, rows_y = [], [], [], []

    def record(t: float) -> None:
        for a in sim.agents():
            x, y = a.position
            rows_t.append(t)
            rows_id.append(a.id)
            rows_x.append(x)
            rows_y.append(y)

    n_samples = int(math.floor(T / sdt + 1e-9))
    control(0.0)
    record(0.0)
    for k in range(1, n_samples + 1):
        for c in range(n_ctrl):
            sim.iterate(iters)
            t = (k - 1) * sdt + (c + 1) * ctrl_dt
            if c < n_ctrl - 1:
                control(t)
        t = k * sdt
        control(t)
        record(round(t, 9))
    df = pd.DataFrame(
        {
            "t": np.asarray(rows_t, dtype=float),
            "id": np.asarray(rows_id, dtype=np.int64),
            "x": np.asarray(rows_x, dtype=float),
            "y": np.asarray(rows_y, dtype=float),
        }
    )
    # JuPedSim's agent ids count across all simulations of a process: number people 1, 2, … in
    # order of first appearance, so a run's table depends on its seed only
    codes, uniques = pd.factorize(df["id"])
    df["id"] = (codes + 1).astype(np.int64)
    new_id = {int(u): k + 1 for k, u in enumerate(uniques)}
    attracted = [
        [new_id[int(e[0])], int(e[1]), float(e[2]), float(e[3])] for e in episodes if int(e[0]) in new_id
    ]
    df = add_velocities(df)
    df.attrs.update(
        {
            "scenario": scenario.name,
            "seed": int(seed),
            "anomaly": bool(anomaly),
            "schedule": schedule,
            "attracted": attracted,
        }
    )
    return df


def attracted_at(trajectories: pd.DataFrame, t: float) -> np.ndarray:
    """Ids of the people an attractor holds at time ``t`` (s): ``t_drawn <= t < t_released``.

    Reads ``trajectories.attrs["attracted"]`` (see the module docstring); a table without it (a
    recorded crowd, a run without attractors) holds nobody. Returns an int64 array, sorted.
    """
    eps = trajectories.attrs.get("attracted") or []
    ids = {int(e[0]) for e in eps if float(e[2]) <= t < float(e[3])}
    return np.array(sorted(ids), dtype=np.int64)
