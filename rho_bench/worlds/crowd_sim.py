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

**Where Case 3.2's anomalies stand** (ours, issue 23; the paper puts its four attractors "at the cross
points" and says no more). ``case3-city``: an anomaly attractor at the middle of each piece of the
straight start–goal segment that runs through a street a flow uses — (23, 39.5), (47, 30.5),
(61.67, 25.0) m — so what an event holds stands on the robot's routes and on the line the density
statistics read; ``case3-city-sparse``: the paper's crossings, where the crowd met the line at
0.02 people/m² at every N_a. The rule and its measurements are in ``case3-city.toml``.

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

import numpy as np
import pandas as pd

from rho_bench.worlds.crowd_run import ActiveInterval, CrowdRun
from rho_bench.worlds.scenario import Scenario
from rho_bench.worlds.trajectories import add_velocities

__all__ = ["simulate", "attractor_schedule", "attracted_at", "ActiveInterval"]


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
    run = CrowdRun(scenario, seed, attractor_schedule(scenario, seed, anomaly), lseed, dt, T, ctrl_dt)
    rows = run.run(int(math.floor(T / sdt + 1e-9)), n_ctrl, iters, sdt)
    return _table(rows, run.episodes, scenario, seed, anomaly, run.schedule)


def _table(
    rows: tuple[list, list, list, list],
    episodes: list[list[float]],
    scenario: Scenario,
    seed: int,
    anomaly: bool,
    schedule: list[ActiveInterval],
) -> pd.DataFrame:
    """The trajectory table of :func:`simulate` from the sampled rows and the attraction episodes."""
    rows_t, rows_id, rows_x, rows_y = rows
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
