"""Scenario schema: the dataclasses a scenario file is loaded into, each checking its own values.

A scenario describes one crowd world: its geometry (walkable area, walls, circular obstacles, or
random circular obstacles drawn from a seed), the gates people enter and leave by, the crowd flows
(groups released every ``interval`` s, group size and speed drawn from normal distributions), an
optional roaming population (a constant crowd circulating between points, or gathering and lingering
at spots drawn per seed, Case 2), the attractors
that create anomalies, the density grid, the robot and its sensor, and the evaluation window.

Each section's ``_check`` validates its values once the TOML table is converted
(:func:`rho_bench.worlds.scenario.parse_scenario` converts the types and rejects unknown or missing
keys): a value out of range raises a :class:`ValueError` naming the key path
(``flows[1].speed_mean``) and what is allowed.

Units: metres, seconds, radians unless a key ends in ``_deg`` (degrees).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from memory.grid import Grid

__all__ = [
    "GATHER_PLACES",
    "MAX_DURATION_S",
    "PROTOCOLS",
    "Attractor",
    "Evaluation",
    "Flow",
    "Gate",
    "Gather",
    "Geometry",
    "GridSpec",
    "RandomObstacles",
    "Robot",
    "Roam",
    "Scenario",
    "SensorSpec",
]

#: Case 1 observation protocols (``evaluation.protocol``): the robot's sensor, the paper's feed (PUM
#: the exact anomalous coordinates, PPUM noisy ones), or our symmetric variant of it (both noisy).
PROTOCOLS: tuple[str, ...] = ("robot", "paper", "paper-symmetric")

#: Longest simulated time a scenario may ask for (s): two hours (the city of Case 3.2 is one).
MAX_DURATION_S: float = 7_200.0

INF = math.inf


# ---------------------------------------------------------------------------------------------
# value checks (the key path and what is allowed, in one ValueError)
# ---------------------------------------------------------------------------------------------
def _fail(path: str, msg: str) -> None:
    raise ValueError(f"{path}: {msg}")


def _pos(path: str, v: float, strict: bool = True) -> None:
    if not math.isfinite(v):
        _fail(path, f"must be finite, got {v}")
    if strict and not v > 0:
        _fail(path, f"must be > 0, got {v}")
    if not strict and not v >= 0:
        _fail(path, f"must be >= 0, got {v}")


def _prob(path: str, v: float) -> None:
    if not 0.0 <= v <= 1.0:
        _fail(path, f"must be a probability in [0, 1], got {v}")


def _rect(path: str, r: tuple[float, float, float, float]) -> None:
    if not (r[1] > r[0] and r[3] > r[2]):
        _fail(path, f"expected [xmin, xmax, ymin, ymax] with xmax > xmin and ymax > ymin, got {list(r)}")


# ---------------------------------------------------------------------------------------------
# sections
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class RandomObstacles:
    """Circular obstacles drawn at random from a seed (Case 2).

    ``count`` circles with radii uniform in ``[radius_min, radius_max]`` (m), centres uniform in
    ``region`` (``[xmin, xmax, ymin, ymax]``, m), kept ``gap`` (m) apart from each other and
    ``keep_clear`` (m) away from the robot's start and goal and from every gate.
    """

    count: int
    radius_min: float
    radius_max: float
    region: tuple[float, float, float, float]
    gap: float = 1.0
    keep_clear: float = 1.5

    def _check(self, path: str) -> None:
        if self.count < 0:
            _fail(f"{path}.count", f"must be >= 0, got {self.count}")
        _pos(f"{path}.radius_min", self.radius_min)
        if self.radius_max < self.radius_min:
            _fail(f"{path}.radius_max", f"must be >= radius_min ({self.radius_min}), got {self.radius_max}")
        _rect(f"{path}.region", self.region)
        _pos(f"{path}.gap", self.gap, strict=False)
        _pos(f"{path}.keep_clear", self.keep_clear, strict=False)


@dataclass(frozen=True)
class Geometry:
    """Static geometry.

    Give the walkable area either as ``rectangle = [xmin, xmax, ymin, ymax]`` or as ``polygon =
    [[x, y], ...]`` (m). ``walls`` are segments ``[x1, y1, x2, y2]`` (m), cut out of the walkable
    area as strips ``wall_thickness`` (m) wide for the simulation and used as zero-thickness
    segments by the planners and the sensor. ``obstacles`` are circles ``[x, y, r]`` (m).
    """

    rectangle: tuple[float, float, float, float] | None = None
    polygon: tuple[tuple[float, float], ...] | None = None
    walls: tuple[tuple[float, float, float, float], ...] = ()
    wall_thickness: float = 0.2
    obstacles: tuple[tuple[float, float, float], ...] = ()
    random_obstacles: RandomObstacles | None = None

    def _check(self, path: str) -> None:
        if (self.rectangle is None) == (self.polygon is None):
            _fail(f"{path}.rectangle", "give exactly one of 'rectangle' or 'polygon' for the walkable area")
        if self.rectangle is not None:
            _rect(f"{path}.rectangle", self.rectangle)
        if self.polygon is not None and len(self.polygon) < 3:
            _fail(f"{path}.polygon", f"needs at least 3 vertices, got {len(self.polygon)}")
        _pos(f"{path}.wall_thickness", self.wall_thickness)
        for i, o in enumerate(self.obstacles):
            _pos(f"{path}.obstacles[{i}][2]", o[2])
        for i, w in enumerate(self.walls):
            if w[0] == w[2] and w[1] == w[3]:
                _fail(f"{path}.walls[{i}]", "a wall segment needs two distinct end points")

    @property
    def outline(self) -> NDArray[np.float64]:
        """Vertices (m) of the walkable area's outline, shape ``(k, 2)``."""
        if self.rectangle is not None:
            x0, x1, y0, y1 = self.rectangle
            return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)
        return np.asarray(self.polygon, dtype=float)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """Bounding box ``(xmin, xmax, ymin, ymax)`` (m) of the walkable area."""
        o = self.outline
        return (float(o[:, 0].min()), float(o[:, 0].max()), float(o[:, 1].min()), float(o[:, 1].max()))


@dataclass(frozen=True)
class Gate:
    """An entry/exit gate: the rectangle ``rect = [xmin, xmax, ymin, ymax]`` (m) inside the walkable
    area where people appear (entry) or leave the simulation (exit)."""

    name: str
    rect: tuple[float, float, float, float]

    def _check(self, path: str) -> None:
        if not self.name:
            _fail(f"{path}.name", "must be a non-empty string")
        _rect(f"{path}.rect", self.rect)


@dataclass(frozen=True)
class Flow:
    """Groups walking from ``entry`` to ``exit`` (gate names), through optional ``via`` points.

    A group is released every ``interval`` s from ``start`` (s) until ``stop`` (s); its size is
    ``round(N(group_size_mean, group_size_sd))`` clipped to >= 1, its speed ``N(speed_mean,
    speed_sd)`` (m/s) clipped to [0.3, 2.5]; members get an individual ``N(0, speed_jitter)`` on top.
    """

    entry: str
    exit: str
    interval: float
    group_size_mean: float
    group_size_sd: float
    speed_mean: float
    speed_sd: float
    start: float = 0.0
    stop: float = INF
    speed_jitter: float = 0.05
    via: tuple[tuple[float, float], ...] = ()

    def _check(self, path: str) -> None:
        _pos(f"{path}.interval", self.interval)
        _pos(f"{path}.group_size_mean", self.group_size_mean)
        _pos(f"{path}.group_size_sd", self.group_size_sd, strict=False)
        if not 0.3 <= self.speed_mean <= 2.5:
            _fail(f"{path}.speed_mean", f"must be a walking speed in [0.3, 2.5] m/s, got {self.speed_mean}")
        _pos(f"{path}.speed_sd", self.speed_sd, strict=False)
        _pos(f"{path}.speed_jitter", self.speed_jitter, strict=False)
        _pos(f"{path}.start", self.start, strict=False)
        if not self.stop > self.start:
            _fail(f"{path}.stop", f"must be > start ({self.start}), got {self.stop}")


#: Where the gathering spots of a ``[roam.gather]`` crowd come from (see :class:`Gather`).
GATHER_PLACES: tuple[str, ...] = ("layout", "run")


@dataclass(frozen=True)
class Gather:
    """Groups that gather and linger at spots drawn per seed (the Case 2 crowd).

    Each run has ``k`` gathering spots (a queue, a chat, a stall), ``k`` uniform in ``[spots_min,
    spots_max]``, their centres uniform in the walkable area (inside ``region``, default the room),
    at least ``clearance`` (m) from every obstacle and wall, ``spacing`` (m) from each other and
    ``keep_clear`` (m) from the robot's start and goal; each has a popularity weight drawn from a
    symmetric Dirichlet distribution of concentration ``popularity`` (small: a few spots draw most
    people). ``places`` says which seed draws them: ``"layout"`` (default) the obstacle layout's
    seed, so the spots belong to the room and the OLM's training runs of one layout share them;
    ``"run"`` the run's seed, so every run gathers elsewhere.

    People walk (at the roam speed) to a standing point drawn uniformly within ``radius`` (m) of a
    spot chosen by popularity, stop when they reach it or when the group around it blocks them
    (within ``radius + 1.5`` m of the centre and slower than 0.2 m/s), stay ``max(dwell_min,
    N(dwell_mean, dwell_sd))`` s, then walk to another spot. How tightly a group packs is left to
    the simulator. Who goes where, the standing points and the dwell times come from the run seed.
    """

    spots_min: int = 3
    spots_max: int = 6
    radius: float = 0.8
    spacing: float = 3.0
    clearance: float = 0.8
    keep_clear: float = 2.0
    popularity: float = 1.0
    dwell_mean: float = 40.0
    dwell_sd: float = 20.0
    dwell_min: float = 5.0
    places: str = "layout"
    region: tuple[float, float, float, float] | None = None

    def _check(self, path: str) -> None:
        if self.spots_min < 1:
            _fail(f"{path}.spots_min", f"must be >= 1, got {self.spots_min}")
        if self.spots_max < self.spots_min:
            _fail(f"{path}.spots_max", f"must be >= spots_min ({self.spots_min}), got {self.spots_max}")
        _pos(f"{path}.radius", self.radius)
        _pos(f"{path}.spacing", self.spacing, strict=False)
        _pos(f"{path}.clearance", self.clearance, strict=False)
        _pos(f"{path}.keep_clear", self.keep_clear, strict=False)
        _pos(f"{path}.popularity", self.popularity)
        _pos(f"{path}.dwell_mean", self.dwell_mean)
        _pos(f"{path}.dwell_sd", self.dwell_sd, strict=False)
        _pos(f"{path}.dwell_min", self.dwell_min)
        if self.places not in GATHER_PLACES:
            _fail(f"{path}.places", f"must be one of {list(GATHER_PLACES)}, got {self.places!r}")
        if self.region is not None:
            _rect(f"{path}.region", self.region)


@dataclass(frozen=True)
class Roam:
    """A constant crowd of ``count`` people placed at random at t = 0 (Case 2).

    Without ``gather`` they circulate between ``points`` (m), each next point drawn at random among
    the others. With a ``[roam.gather]`` table (:class:`Gather`) they gather and linger at spots
    drawn per seed instead, and ``points`` must be left out. ``count_choices`` lists the values
    ``--crowd`` accepts.
    """

    count: int
    points: tuple[tuple[float, float], ...] = ()
    count_choices: tuple[int, ...] = ()
    speed_mean: float = 1.2
    speed_sd: float = 0.15
    reach: float = 1.0
    gather: Gather | None = None

    def _check(self, path: str) -> None:
        if self.count < 1:
            _fail(f"{path}.count", f"must be >= 1, got {self.count}")
        if self.gather is None and len(self.points) < 2:
            n = len(self.points)
            _fail(f"{path}.points", f"needs at least 2 points (or a [roam.gather] table), got {n}")
        if self.gather is not None and self.points:
            _fail(f"{path}.points", "give either points or a [roam.gather] table, not both")
        if self.count_choices and self.count not in self.count_choices:
            _fail(
                f"{path}.count", f"must be one of count_choices {list(self.count_choices)}, got {self.count}"
            )
        if not 0.3 <= self.speed_mean <= 2.5:
            _fail(f"{path}.speed_mean", f"must be a walking speed in [0.3, 2.5] m/s, got {self.speed_mean}")
        _pos(f"{path}.speed_sd", self.speed_sd, strict=False)
        _pos(f"{path}.reach", self.reach)


@dataclass(frozen=True)
class Attractor:
    """A point that draws people in (an anomaly).

    While active (``on`` <= t < ``off``, s), each pedestrian who comes within ``radius`` (m) of
    ``position`` is drawn in with probability ``probability`` (decided once per person), walks to a
    spot within ``spot_radius`` (m) of it and stays ``N(dwell_mean, dwell_sd)`` s (>= 1 s) before
    walking on to its exit. When the attractor switches off, everyone it holds walks on.

    An attractor with ``anomaly = true`` is left out of regular runs (``simulate(...,
    anomaly=False)``). A scenario's ``n_anomaly_events`` (Case 3.2) replaces the attractors' own
    ``on``/``off`` times by random events.
    """

    position: tuple[float, float]
    radius: float
    dwell_mean: float
    dwell_sd: float = 0.0
    on: float = 0.0
    off: float = INF
    probability: float = 1.0
    spot_radius: float = 1.5
    anomaly: bool = True
    name: str = ""

    def _check(self, path: str) -> None:
        _pos(f"{path}.radius", self.radius)
        _pos(f"{path}.dwell_mean", self.dwell_mean)
        _pos(f"{path}.dwell_sd", self.dwell_sd, strict=False)
        _pos(f"{path}.on", self.on, strict=False)
        if not self.off > self.on:
            _fail(f"{path}.off", f"must be > on ({self.on}), got {self.off}")
        _prob(f"{path}.probability", self.probability)
        _pos(f"{path}.spot_radius", self.spot_radius)


@dataclass(frozen=True)
class GridSpec:
    """The density grid: square cells of side ``cell`` (m) over ``bounds`` (default: the walkable
    area's bounding box)."""

    cell: float
    bounds: tuple[float, float, float, float] | None = None

    def _check(self, path: str) -> None:
        _pos(f"{path}.cell", self.cell)
        if self.bounds is not None:
            _rect(f"{path}.bounds", self.bounds)


@dataclass(frozen=True)
class Robot:
    """The robot: ``start``, ``goal`` (m), body ``radius`` (m), clearance ``d_safe`` (m) every path
    keeps from obstacles, nominal ``speed`` (m/s)."""

    start: tuple[float, float]
    goal: tuple[float, float]
    radius: float = 0.3
    d_safe: float = 0.5
    speed: float = 1.0

    def _check(self, path: str) -> None:
        _pos(f"{path}.radius", self.radius)
        _pos(f"{path}.d_safe", self.d_safe, strict=False)
        _pos(f"{path}.speed", self.speed)


@dataclass(frozen=True)
class SensorSpec:
    """The robot's people sensor.

    ``range`` (m), full opening angle ``fov_deg`` (degrees, (0, 360]), Gaussian position noise
    ``noise_sd`` (m), per-person ``miss_prob``, ``false_positive_rate`` (expected spurious
    detections per scan, Poisson, uniform over the visible area), ``rate`` (scans per s). The sensor
    sits at ``pose = [x, y, heading_deg]`` or, if ``path`` is given, moves along that polyline
    (m) at ``path_speed`` (m/s), heading along the path, starting at ``path_start`` (s).
    """

    range: float
    fov_deg: float = 360.0
    noise_sd: float = 0.1
    miss_prob: float = 0.05
    false_positive_rate: float = 0.0
    rate: float = 2.0
    pose: tuple[float, float, float] | None = None
    path: tuple[tuple[float, float], ...] | None = None
    path_speed: float = 1.0
    path_start: float = 0.0

    def _check(self, path: str) -> None:
        _pos(f"{path}.range", self.range)
        if not 0 < self.fov_deg <= 360:
            _fail(f"{path}.fov_deg", f"must be in (0, 360] degrees, got {self.fov_deg}")
        _pos(f"{path}.noise_sd", self.noise_sd, strict=False)
        _prob(f"{path}.miss_prob", self.miss_prob)
        _pos(f"{path}.false_positive_rate", self.false_positive_rate, strict=False)
        _pos(f"{path}.rate", self.rate)
        if (self.pose is None) == (self.path is None):
            _fail(f"{path}.pose", "give exactly one of 'pose' [x, y, heading_deg] or 'path' [[x, y], ...]")
        if self.path is not None and len(self.path) < 1:
            _fail(f"{path}.path", "needs at least one point")
        _pos(f"{path}.path_speed", self.path_speed)

    @property
    def fov(self) -> float:
        """Full opening angle (rad)."""
        return math.radians(self.fov_deg)


@dataclass(frozen=True)
class Evaluation:
    """Timing of an evaluated run (s).

    ``observe_at``: when the robot first observes the anomaly (its sensor starts feeding the memory;
    the memories are scored from then on). ``observe_for``: how long (s) the sensor then feeds the
    memory (the paper's Case 1 observes the anomaly once; later it goes unseen). ``window``: length
    of the scored interval (the paper's 80 s). ``step``: spacing of the scored instants.
    ``train_runs``: number of regular runs (anomaly off, other seeds) whose counts fit the OLM;
    ``train_bin``: their counting interval.
    ``t_plan``: default planning time for planning instances.
    ``protocol``: what the memories are fed (Case 1), one of :data:`PROTOCOLS`: ``"robot"`` (the
    default) — the scenario's ``[sensor]`` (field of view, occlusion, noise, misses, false positives)
    observes everyone; ``"paper"`` — the paper's Section IV-A: the tracking result is the positions of
    the anomalous pedestrians (those an attractor holds), exact for PUM and with white noise of
    ``sensor.noise_sd`` for PPUM (see :func:`rho_bench.worlds.feeds.feed_anomalous`), at
    ``sensor.rate`` Hz over the same ``[observe_at, observe_at + observe_for]``;
    ``"paper-symmetric"`` — ours: the same, but every memory gets the noisy positions.
    """

    observe_at: float = 0.0
    observe_for: float = 2.0
    window: float = 80.0
    step: float = 1.0
    train_runs: int = 4
    train_bin: float = 2.0
    t_plan: float = 0.0
    protocol: str = "robot"

    def _check(self, path: str) -> None:
        if self.protocol not in PROTOCOLS:
            _fail(f"{path}.protocol", f"must be one of {', '.join(PROTOCOLS)}, got {self.protocol!r}")
        _pos(f"{path}.observe_at", self.observe_at, strict=False)
        _pos(f"{path}.window", self.window)
        _pos(f"{path}.step", self.step)
        _pos(f"{path}.observe_for", self.observe_for, strict=False)
        if self.train_runs < 1:
            _fail(f"{path}.train_runs", f"must be >= 1, got {self.train_runs}")
        _pos(f"{path}.train_bin", self.train_bin)
        _pos(f"{path}.t_plan", self.t_plan, strict=False)


@dataclass(frozen=True)
class Scenario:
    """A whole crowd world (see the module docstring). Load with
    :func:`~rho_bench.worlds.scenario.load_scenario`."""

    name: str
    geometry: Geometry
    grid: GridSpec
    robot: Robot
    sensor: SensorSpec
    duration: float
    description: str = ""
    gates: tuple[Gate, ...] = ()
    flows: tuple[Flow, ...] = ()
    roam: Roam | None = None
    attractors: tuple[Attractor, ...] = ()
    evaluation: Evaluation = field(default_factory=Evaluation)
    sim_dt: float = 0.05
    sample_dt: float = 0.5
    agent_radius: float = 0.2
    #: Case 3.2's N_a: if >= 0, the attractors' own on/off times are replaced by this many random
    #: anomaly events per run, each at an attractor drawn at random, starting uniformly in
    #: ``[0, duration - anomaly_event_duration]`` and lasting ``anomaly_event_duration`` s.
    n_anomaly_events: int = -1
    anomaly_event_duration: float = 180.0
    source: str = ""

    def _check(self, path: str) -> None:
        _pos("duration", self.duration)
        if self.duration > MAX_DURATION_S:
            _fail("duration", f"must be <= {MAX_DURATION_S:g} s, got {self.duration}")
        if not 0 < self.sim_dt <= 0.1:
            _fail("sim_dt", f"must be in (0, 0.1] s (JuPedSim step), got {self.sim_dt}")
        _pos("sample_dt", self.sample_dt)
        if self.sample_dt < self.sim_dt:
            _fail("sample_dt", f"must be >= sim_dt ({self.sim_dt}), got {self.sample_dt}")
        _pos("agent_radius", self.agent_radius)
        names = [g.name for g in self.gates]
        if len(set(names)) != len(names):
            _fail("gates", f"gate names must be unique, got {names}")
        for i, f in enumerate(self.flows):
            for key in ("entry", "exit"):
                if getattr(f, key) not in names:
                    _fail(f"flows[{i}].{key}", f"unknown gate {getattr(f, key)!r}; gates: {names}")
        if not self.flows and self.roam is None:
            _fail("flows", "a scenario needs at least one flow or a [roam] crowd")
        if self.n_anomaly_events < -1:
            _fail(
                "n_anomaly_events",
                f"must be -1 (use the attractors' on/off) or >= 0, got {self.n_anomaly_events}",
            )
        if self.n_anomaly_events > 0 and not self.attractors:
            _fail("n_anomaly_events", "anomaly events need at least one [[attractors]] entry")
        _pos("anomaly_event_duration", self.anomaly_event_duration)
        if self.n_anomaly_events > 0 and self.anomaly_event_duration > self.duration:
            _fail(
                "anomaly_event_duration",
                f"must be <= duration ({self.duration}), got {self.anomaly_event_duration}",
            )

    # ---- conveniences ----------------------------------------------------------------------
    @property
    def grid_bounds(self) -> tuple[float, float, float, float]:
        """Bounds (m) of the density grid."""
        return self.grid.bounds if self.grid.bounds is not None else self.geometry.bounds

    def make_grid(self) -> Grid:
        """The scenario's :class:`memory.Grid`."""
        return Grid.from_bounds(*self.grid_bounds, self.grid.cell)

    def gate(self, name: str) -> Gate:
        """The gate called ``name``."""
        for g in self.gates:
            if g.name == name:
                return g
        raise ValueError(f"gate: unknown gate {name!r}; gates: {[g.name for g in self.gates]}")

    def with_crowd(self, crowd: int | None) -> Scenario:
        """The scenario with the roaming crowd's size set to ``crowd`` (one of ``count_choices``)."""
        if crowd is None:
            return self
        if self.roam is None:
            raise ValueError(f"crowd: scenario {self.name!r} has no [roam] crowd whose size could be set")
        if self.roam.count_choices and crowd not in self.roam.count_choices:
            raise ValueError(f"crowd: must be one of {list(self.roam.count_choices)}, got {crowd}")
        if crowd < 1:
            raise ValueError(f"crowd: must be >= 1, got {crowd}")
        return dataclasses.replace(self, roam=dataclasses.replace(self.roam, count=int(crowd)))

    def with_anomaly_events(self, n: int | None) -> Scenario:
        """The scenario with ``n`` random anomaly events per run (Case 3.2's N_a)."""
        if n is None:
            return self
        if n < 0 or (n > 0 and not self.attractors):
            raise ValueError(f"n_anomaly_events: must be >= 0 with at least one attractor, got {n}")
        return dataclasses.replace(self, n_anomaly_events=int(n))

    def replace(self, **changes: Any) -> Scenario:
        """A copy with top-level fields changed (``dataclasses.replace``)."""
        return dataclasses.replace(self, **changes)
