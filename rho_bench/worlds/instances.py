"""Planning instances (Case 2, Case 3): one simulated world, its memory at planning time, its truth.

:func:`make_instance` simulates the evaluated run of a scenario (seed ``seed``; obstacle layout
from the same seed), builds the chosen memory, lets it observe through the robot's sensor from
``evaluation.observe_at`` to ``min(observe_at + observe_for, t_plan)`` (a scenario with
``evaluation.protocol = "paper"`` or ``"paper-symmetric"`` is fed the anomalous pedestrians instead,
:func:`~rho_bench.worlds.feeds.feed_anomalous`: under ``paper`` a PUM gets their exact positions,
any other memory noisy ones), and wraps everything in an
:class:`Instance`. All planners of one instance share its ``world`` (the same memory estimate —
the paper's Case 2: "all the planning algorithms utilized the same memory information").

Memories (``memory=``):

- ``"ppum"`` (default): PPUM, normalized BPA, on an OLM fitted on regular runs of the same layout
  (:func:`~rho_bench.worlds.olm_fitting.fit_olm`); ``world.density`` is ``estimate(t_plan)``, the
  mass of "crowded" per cell. Any other name of :data:`~rho_bench.memory_lineup.MEMORIES` too.
  The OLM's model is ``olm=`` (:data:`~rho_bench.memory_lineup.OLMS`; default ``fremen``).
- ``"truth"``: no memory; ``world.density`` is the ground truth at ``t_plan`` in people/m² (a
  perfect-knowledge upper bound, and much cheaper: no training runs).
"""

from __future__ import annotations

import copy
import math
import weakref
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from formulations.obstacles import Obstacles
from memory import OfflineOnly
from memory.grid import DensityMap, Grid
from rho_bench.memory_lineup import DEFAULT_OLM, MEMORIES, OLMS, build_memories
from rho_bench.worlds.feeds import PAPER_PROTOCOLS, feed_anomalous, feed_sensor, scan_times
from rho_bench.worlds.geometry import scenario_obstacles
from rho_bench.worlds.olm_fitting import fit_olm, simulate_cached
from rho_bench.worlds.scenario import Scenario, load_scenario
from rho_bench.worlds.sensor import Sensor
from rho_bench.worlds.snapshot import World
from rho_bench.worlds.trajectories import SampleIndex, check_table
from rho_bench.worlds.truth import DEFAULT_SIGMA, truth_function

__all__ = [
    "Instance",
    "make_instance",
    "clear_feeds",
    "regular_scenario",
    "random_endpoints",
    "corridor_endpoints",
]


@dataclass(frozen=True, eq=False)
class Instance:
    """One planning instance.

    Attributes
    ----------
    scenario : Scenario
        The scenario (crowd size and N_a already applied).
    seed : int
        Seed of the evaluated run and of the obstacle layout.
    world : World
        What every planner gets: obstacles, ``density`` (the memory's estimate at ``t_plan``),
        start, goal, ``d_safe = robot.d_safe``, ``t = t_plan``, bounds = the grid's.
    trajectories : pandas.DataFrame
        The evaluated run's table (``t, id, x, y, vx, vy``), ``0 … duration`` s.
    truth : callable
        ``truth(t) -> DensityMap`` in people/m² (Gaussian σ = 0.5 m kernel, nearest sample in time;
        beyond the table's end the last sample is used).
    obstacles : Obstacles
    start, goal : ndarray, shape (2,)
        Robot start and goal (m).
    t_plan : float
        Planning time (s).
    memory_name : str
    memory : object or None
        The memory after its observations (``None`` for ``"truth"``); ``memory.estimate(t)`` may be
        queried at later t (e.g. Case 3 re-planning).
    grid : Grid
    robot_speed : float
        Nominal speed (m/s) for travel-time estimates.
    recorded : object or None
        A recorded scene's extra row information
        (:class:`rho_bench.evaluation.recorded_worlds.RecordedInfo`); ``None`` for a simulated one.
    """

    scenario: Scenario
    seed: int
    world: World
    trajectories: pd.DataFrame
    truth: Callable[[float], DensityMap]
    obstacles: Obstacles
    start: NDArray[np.float64]
    goal: NDArray[np.float64]
    t_plan: float
    memory_name: str
    memory: object | None
    grid: Grid
    robot_speed: float
    recorded: object | None = None


def make_instance(
    scenario: Scenario | str,
    seed: int,
    crowd: int | None = None,
    t_plan: float | None = None,
    memory: str = "ppum",
    n_anomaly_events: int | None = None,
    duration: float | None = None,
    start: tuple[float, float] | None = None,
    goal: tuple[float, float] | None = None,
    sigma: float = DEFAULT_SIGMA,
    olm: str = DEFAULT_OLM,
) -> Instance:
    """Build a planning instance of ``scenario`` for test ``seed``.

    Parameters
    ----------
    scenario : Scenario or str
        A scenario or a built-in name (``rho_bench/worlds/scenarios/``: ``case2``, ``case3-city``, …).
    seed : int
        Evaluated run and obstacle layout (Case 2: one seed per test).
    crowd : int, optional
        Case 2 crowd size (one of the scenario's ``roam.count_choices``: 30, 60, 100).
    t_plan : float, optional
        Planning time (s); default ``scenario.evaluation.t_plan``. Must lie within the run.
    memory : str
        A :data:`rho_bench.memory_lineup.MEMORIES` name (see the module docstring). Default ``"ppum"``.
    n_anomaly_events : int, optional
        Case 3.2's N_a (random anomaly events in the run).
    duration : float, optional
        Simulated time (s); default ``scenario.duration``. The training runs have the same length.
    start, goal : tuple, optional
        Override the scenario's robot start and goal (m) (Case 3.1 draws them per path).
    sigma : float
        Ground-truth kernel σ (m).
    olm : str
        The off-line memory's model (:data:`rho_bench.memory_lineup.OLMS`), default ``fremen``.

    Raises
    ------
    ValueError
        Unknown memory, bad crowd / N_a, ``t_plan`` outside the run, start or goal inside an obstacle.
    """
    scn = load_scenario(scenario) if isinstance(scenario, str) else scenario
    scn = scn.with_crowd(crowd).with_anomaly_events(n_anomaly_events)
    MEMORIES.get(memory)  # ValueError naming the memory and the known ones
    OLMS.get(olm)  # ValueError "olm: unknown ..."
    T = float(scn.duration if duration is None else duration)
    tp = float(scn.evaluation.t_plan if t_plan is None else t_plan)
    if not 0 <= tp <= T:
        raise ValueError(f"t_plan: must lie in [0, duration = {T}] s, got {tp}")
    seed = int(seed)
    grid = scn.make_grid()
    obstacles = scenario_obstacles(scn, seed)
    df = simulate_cached(scn, seed, T, True, seed)
    index = _index_of(df)
    truth = truth_function(df, grid, sigma=sigma, index=index)
    mem = None
    if memory == "truth":
        density = truth(tp)
    else:
        mem, density = _observed_memory(scn, seed, T, olm, memory, tp, df, grid, obstacles, index)
    s = np.asarray(scn.robot.start if start is None else start, dtype=float)
    g = np.asarray(scn.robot.goal if goal is None else goal, dtype=float)
    world = World(obstacles, density, s, g, d_safe=scn.robot.d_safe, t=tp, bounds=grid.bounds)
    return Instance(
        scenario=scn,
        seed=seed,
        world=world,
        trajectories=df,
        truth=truth,
        obstacles=obstacles,
        start=world.start,
        goal=world.goal,
        t_plan=tp,
        memory_name=memory,
        memory=mem,
        grid=grid,
        robot_speed=scn.robot.speed,
    )


#: The sample index of each simulated table an instance was built on, by the table's ``id`` (with a
#: weak reference to the table, so a new table at a recycled id is not mistaken for it): the runs of
#: one world (every memory, every planning time) read the same memoised table
#: (:func:`~rho_bench.worlds.olm_fitting.simulate_cached`, never modified), so it is checked and
#: indexed once instead of once per instance and per feed (each pass deep-copies the table's attrs).
_INDEXES: dict[int, tuple[weakref.ref, SampleIndex]] = {}
_MAX_INDEXES = 8


def _index_of(df: pd.DataFrame) -> SampleIndex:
    """The checked table's :class:`SampleIndex`, built once per table (see :data:`_INDEXES`)."""
    hit = _INDEXES.get(id(df))
    if hit is not None and hit[0]() is df:
        return hit[1]
    check_table(df)
    index = SampleIndex(df)
    _INDEXES.pop(id(df), None)
    _INDEXES[id(df)] = (weakref.ref(df), index)
    while len(_INDEXES) > _MAX_INDEXES:
        _INDEXES.pop(next(iter(_INDEXES)))
    return index


def regular_scenario(scn: Scenario) -> Scenario:
    """The scenario whose regular runs (anomaly attractors off) train the OLM.

    A regular run ignores ``n_anomaly_events`` (it only replaces the on/off of anomaly attractors,
    which a regular run leaves out), so every N_a of Case 3.2 shares one set of training runs and
    one fitted OLM, on disk and in memory.
    """
    return scn if scn.n_anomaly_events == -1 else scn.replace(n_anomaly_events=-1)


@dataclass
class _Feed:
    """A memory fed by the robot's sensor up to ``t_fed`` (s), with the random stream it used."""

    memory: object
    t_fed: float
    rng: np.random.Generator
    #: what was handed out per planning time (s): (the memory's copy, its estimate); a second block
    #: of the same experiment (another yardstick) asks for the same times again
    done: dict[float, tuple[object, DensityMap]] = field(default_factory=dict)


#: Memories being fed, per (scenario, seed, duration, olm, memory): the runs of one instance
#: (Case 3: a path every minute, three path samples) arrive in increasing planning time on one
#: worker, so each continues the last feed instead of replaying the sensor from ``observe_at``.
#: Replaying and continuing give the same memory: the scans and the random stream are the same.
_FEEDS: dict[tuple, _Feed] = {}
_MAX_FEEDS = 4


def clear_feeds() -> None:
    """Forget the memories being fed in this process (the next instance replays the sensor and
    fits, or loads, its OLM again)."""
    _FEEDS.clear()


def _observed_memory(
    scn: Scenario,
    seed: int,
    T: float,
    olm: str,
    memory: str,
    tp: float,
    df: pd.DataFrame,
    grid: Grid,
    obstacles: Obstacles,
    index: SampleIndex | None = None,
) -> tuple[object, DensityMap]:
    """The memory after its observations up to ``tp`` (a copy the caller owns) and its estimate.

    ``index``: the sample index of ``df`` (:func:`_index_of`), built here if not given."""
    ev = scn.evaluation
    t1 = min(ev.observe_at + ev.observe_for, tp)
    key = (scn, seed, T, olm, memory)
    feed = _FEEDS.get(key)
    if feed is not None and tp in feed.done:
        mem, density = feed.done[tp]
        return copy.deepcopy(mem), density
    if feed is None or feed.t_fed > t1:
        offline = fit_olm(regular_scenario(scn), seed, grid, duration=T, layout_seed=seed, olm=olm)
        feed = _Feed(build_memories(offline, [memory])[memory], -math.inf, np.random.default_rng([seed, 11]))
    _FEEDS.pop(key, None)
    _FEEDS[key] = feed
    while len(_FEEDS) > _MAX_FEEDS:
        _FEEDS.pop(next(iter(_FEEDS)))
    if t1 >= ev.observe_at and not isinstance(feed.memory, OfflineOnly):  # the OLM learns nothing on line
        sensor = Sensor(scn.sensor, obstacles)
        scans = scan_times(sensor, ev.observe_at, t1)
        scans = scans[scans > feed.t_fed]
        if scans.size:
            if ev.protocol in PAPER_PROTOCOLS:  # the paper's Case 1 feed: the anomalous pedestrians
                noise = scn.sensor.noise_sd
                feed_anomalous([feed.memory], df, grid, scans, feed.rng, noise, protocol=ev.protocol)
            else:
                feed_sensor([feed.memory], sensor, df, grid, scans, feed.rng, index=index)
            feed.t_fed = float(scans[-1])
    out = copy.deepcopy(feed.memory), feed.memory.estimate(tp)
    feed.done[tp] = out
    return copy.deepcopy(out[0]), out[1]


def random_endpoints(
    scenario: Scenario | str, rng: np.random.Generator, seed: int = 0
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """A random start and goal at two different gates (Case 3.1: "randomly generated from the edges
    of the corridor").

    Two distinct gates are drawn uniformly; each point is uniform inside its gate's rectangle shrunk
    by the robot's ``d_safe`` (m) and redrawn (up to 100 times) until it clears every obstacle by
    ``d_safe``. ``seed`` selects the obstacle layout (random obstacles only).

    Raises
    ------
    ValueError
        If the scenario has fewer than two gates, or no clear point is found.
    """
    scn = load_scenario(scenario) if isinstance(scenario, str) else scenario
    if len(scn.gates) < 2:
        raise ValueError(f"scenario: {scn.name!r} has {len(scn.gates)} gate(s); random endpoints need two")
    obstacles = scenario_obstacles(scn, seed)
    d = scn.robot.d_safe
    i, j = rng.choice(len(scn.gates), size=2, replace=False)
    out = []
    for k in (i, j):
        x0, x1, y0, y1 = scn.gates[int(k)].rect
        lo = np.array([min(x0 + d, (x0 + x1) / 2), min(y0 + d, (y0 + y1) / 2)])
        hi = np.array([max(x1 - d, (x0 + x1) / 2), max(y1 - d, (y0 + y1) / 2)])
        for _ in range(100):
            p = rng.uniform(lo, hi)
            if obstacles.distance_to_points(p)[0] >= d:
                out.append(p)
                break
        else:
            raise ValueError(
                f"gates: no point clear of the obstacles by d_safe in gate {scn.gates[int(k)].name!r}"
            )
    return out[0], out[1]


def corridor_endpoints(
    seed: int, t_plan: float, bounds: tuple[float, float, float, float]
) -> tuple[tuple[float, float], tuple[float, float]]:
    """Case 3.1 start and goal "randomly generated from the edges of the corridor" (paper).

    One end 1 m inside the west edge, the other 1 m inside the east edge, heights uniform 1 m away
    from the long walls, direction drawn at random; seeded by ``(seed, t_plan)``.

    Parameters
    ----------
    seed : int
    t_plan : float
        Planning time (s), rounded to whole seconds for the seed.
    bounds : tuple
        ``(xmin, xmax, ymin, ymax)`` of the corridor (m).
    """
    xmin, xmax, ymin, ymax = bounds
    rng = np.random.default_rng([int(seed), int(round(t_plan)), 31])
    y0, y1 = rng.uniform(ymin + 1.0, ymax - 1.0, size=2)
    a, b = (xmin + 1.0, float(y0)), (xmax - 1.0, float(y1))
    return (a, b) if rng.random() < 0.5 else (b, a)
