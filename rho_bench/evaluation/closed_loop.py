"""Closed-loop check (beyond the paper): a robot with ORCA follows a global path through the crowd.

The robot is an ORCA agent (RVO2 through PyPI ``pyrvo``) whose preferred velocity comes from pure
pursuit on the global path: the target is the point ``lookahead`` m of arc length ahead of the
robot's projection on the path (the projection only moves forward), and the preferred speed is the
nominal ``v0`` (slowing down onto the goal in the last step). ORCA turns it into a collision-avoiding
velocity against the people and the static obstacles (circles as circumscribed ``polygon_sides``-gons,
walls as two-vertex obstacles).

**The crowd is replayed from the trajectory table** (columns ``t, id, x, y, vx, vy`` of the JuPedSim
run; the frame nearest in time), in one of two modes (``crowd_mode``):

- ``"tethered"`` (default): every person is an ORCA agent whose *preferred* velocity is set from the
  table at every step, ``v_table + (p_table − p) / tether_time``: people follow their recorded
  trajectories but give way to the robot (and to each other) as ORCA agents do, and are pulled back
  onto their recorded positions within about ``tether_time`` s.
- ``"positions"`` (strict replay): position and velocity are overwritten from the table at every step,
  so people never react to the robot. ORCA assumes every agent takes half of the avoidance effort,
  which replayed people do not, so contacts are frequent in dense crowds (people walk into the robot).

A person appears at their recorded position when their track starts and is parked far away when it
ends (or when the table ends: ``crowd_ended``). The robot avoids with an ORCA radius of
``robot_radius + avoid_margin``; collisions are measured with the true radii, never assumed away.

Measured: arrival time (s after departure), time stalled (speed below ``stall_fraction · v0``),
minimum surface gap to a person (centre distance minus both radii, m), collisions with people and
obstacles (count of contact onsets), timeout, and where every present person was placed at every
step (``people_placed``: what the robot met, for the social metrics). ``success`` is arrival
**without any collision** — a run that touched anyone or anything is never a success, even if it
reaches the goal afterwards.

**Cost** (issue 24, CPU): a loop is ORCA's own ``do_step`` (≈ 1.3 ms a step with 100 tethered
people), the per-person setters and getters (pyrvo 0.4.3 has no bulk ones) and, with many obstacles,
``process_obstacles`` (≈ 0.28 s for ATC's 125 circles as 16-gons, paid by every loop: a simulator
cannot be reused exactly, since ``clear_agents`` leaves the agent k-d tree's pointers behind and a
stepped simulator's k-d tree order differs from a fresh one's, which can reorder ORCA's tied
neighbours). The per-step Python is kept small and exact: pure pursuit projects only onto the
segments its window can hold, the tethered pull is numpy over a frame, the obstacle clearance takes
the obstacles' arrays once (tests/test_closed_loop_exact.py pins each against the code it replaced).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
import pyrvo
from numpy.typing import ArrayLike, NDArray

from formulations.obstacles import Obstacles, point_segment_distance
from rho_bench.evaluation.pursuit import Pursuit

__all__ = [
    "ClosedLoopConfig",
    "ClosedLoopResult",
    "CLOSED_LOOP_STATUSES",
    "CROWD_MODES",
    "CrowdReplay",
    "run_closed_loop",
]

#: ``reached`` (arrived, no collision), ``collision`` (arrived after a collision), ``timeout``.
CLOSED_LOOP_STATUSES: tuple[str, ...] = ("reached", "collision", "timeout")
#: How the crowd is replayed (module docstring).
CROWD_MODES: tuple[str, ...] = ("tethered", "positions")
_PARK = 1.0e5  # m: where absent people wait, far beyond any neighbour distance


@dataclass(frozen=True)
class ClosedLoopConfig:
    """Settings of the closed-loop run (all overridable).

    Parameters
    ----------
    v0 : float
        Robot's nominal and maximum speed (m/s).
    robot_radius : float
        Robot body radius (m); collisions are measured with it.
    avoid_margin : float
        Extra radius (m) the robot's ORCA avoids people and obstacles with (its ORCA radius is
        ``robot_radius + avoid_margin``), since replayed people do not take their half of the avoidance.
    person_radius : float
        Radius of every person (m).
    dt : float
        Simulation step (s).
    lookahead : float
        Pure-pursuit look-ahead (m of arc length).
    goal_tol : float
        Arrival radius around the goal (m).
    timeout_s : float or None
        Give up after this long (s); default ``3 · length / v0 + 20``.
    neighbor_dist, max_neighbors, time_horizon, time_horizon_obst
        ORCA settings (m, count, s, s).
    person_max_speed : float
        ORCA speed cap of replayed people (m/s); only their table velocity matters.
    stall_fraction : float
        The robot is stalled while slower than ``stall_fraction · v0``.
    polygon_sides : int
        Sides of the polygon that stands for a circular obstacle in ORCA (≥ 3).
    crowd_mode : {"tethered", "positions"}
        How people are replayed (module docstring).
    tether_time : float
        Time constant (s) pulling a tethered person back onto the recorded position.
    """

    v0: float = 1.0
    robot_radius: float = 0.3
    avoid_margin: float = 0.2
    person_radius: float = 0.25
    dt: float = 0.1
    lookahead: float = 1.0
    goal_tol: float = 0.2
    timeout_s: float | None = None
    neighbor_dist: float = 5.0
    max_neighbors: int = 10
    time_horizon: float = 2.0
    time_horizon_obst: float = 1.0
    person_max_speed: float = 3.0
    stall_fraction: float = 0.1
    polygon_sides: int = 16
    crowd_mode: str = "tethered"
    tether_time: float = 1.0

    def __post_init__(self) -> None:
        for name in (
            "v0",
            "robot_radius",
            "person_radius",
            "dt",
            "lookahead",
            "goal_tol",
            "neighbor_dist",
            "time_horizon",
            "time_horizon_obst",
            "person_max_speed",
            "tether_time",
        ):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name}: must be a finite number > 0, got {v}")
        if self.timeout_s is not None and not (np.isfinite(self.timeout_s) and self.timeout_s > 0):
            raise ValueError(f"timeout_s: must be > 0 s or None, got {self.timeout_s}")
        if not (np.isfinite(self.avoid_margin) and self.avoid_margin >= 0):
            raise ValueError(f"avoid_margin: must be a finite length >= 0 m, got {self.avoid_margin}")
        if not (0 <= self.stall_fraction < 1):
            raise ValueError(f"stall_fraction: must be in [0, 1), got {self.stall_fraction}")
        if self.crowd_mode not in CROWD_MODES:
            raise ValueError(f"crowd_mode: must be one of {CROWD_MODES}, got {self.crowd_mode!r}")
        if int(self.max_neighbors) < 1 or int(self.polygon_sides) < 3:
            raise ValueError("max_neighbors must be >= 1 and polygon_sides >= 3")


@dataclass
class ClosedLoopResult:
    """What happened when the robot followed the path.

    Attributes
    ----------
    status : str
        One of :data:`CLOSED_LOOP_STATUSES`.
    arrival_time_s : float
        Time from departure to arrival (s); NaN on timeout.
    time_stalled_s : float
        Time spent slower than ``stall_fraction · v0`` (s).
    min_person_gap_m : float
        Smallest surface gap robot–person (m); negative means overlap; inf if nobody was around.
    person_collisions, obstacle_collisions : int
        Number of contact onsets.
    sim_time_s : float
        Simulated time (s).
    crowd_ended : bool
        The run outlasted the trajectory table (people were absent from then on).
    trajectory : ndarray, shape (K, 3)
        ``t, x, y`` of the robot (s, m, m), departure included.
    people_placed : ndarray, shape (R, 4)
        ``k, agent, x, y``: every person present at step ``k`` (the row of :attr:`trajectory`), their
        agent index in the replay and the position (m) the loop placed them at — in tethered mode
        where ORCA moved them, not their table position. What the robot actually met
        (:func:`rho_bench.evaluation.social.encounters_at_samples` scores it).
    """

    status: str
    arrival_time_s: float
    time_stalled_s: float
    min_person_gap_m: float
    person_collisions: int
    obstacle_collisions: int
    sim_time_s: float
    crowd_ended: bool
    trajectory: NDArray[np.float64] = field(repr=False)
    people_placed: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 4)), repr=False)

    @property
    def collisions(self) -> int:
        """People plus obstacle contact onsets."""
        return self.person_collisions + self.obstacle_collisions

    @property
    def success(self) -> bool:
        """Arrived without a single collision."""
        return self.status == "reached" and self.collisions == 0

    @property
    def timeout(self) -> bool:
        """True if the goal was not reached in time."""
        return self.status == "timeout"

    def to_dict(self) -> dict:
        """JSON-ready summary (trajectory and placed people left out)."""
        return {
            "status": self.status,
            "success": self.success,
            "arrival_time_s": self.arrival_time_s,
            "time_stalled_s": self.time_stalled_s,
            "min_person_gap_m": self.min_person_gap_m,
            "collisions": self.collisions,
            "person_collisions": self.person_collisions,
            "obstacle_collisions": self.obstacle_collisions,
            "timeout": self.timeout,
            "crowd_ended": self.crowd_ended,
        }


class CrowdReplay:
    """A trajectory table indexed by frame, for replay.

    Parameters
    ----------
    table : pandas.DataFrame or None
        Columns ``t`` (s), ``id``, ``x``, ``y`` (m), ``vx``, ``vy`` (m/s). None or empty: no people.
    """

    def __init__(self, table: pd.DataFrame | None) -> None:
        cols = ("t", "id", "x", "y", "vx", "vy")
        if table is None or len(table) == 0:
            self.times = np.zeros(0)
            self.n_people = 0
            return
        missing = [c for c in cols if c not in table.columns]
        if missing:
            raise ValueError(f"table: missing columns {missing}; expected {cols}")
        df = table.sort_values(["t", "id"], kind="stable")
        t = df["t"].to_numpy(float)
        data = df[["x", "y", "vx", "vy"]].to_numpy(float)
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(data))):
            raise ValueError("table: t, x, y, vx, vy must be finite")
        _, agent = np.unique(df["id"].to_numpy(), return_inverse=True)
        self.n_people = int(agent.max()) + 1
        self.times, first = np.unique(t, return_index=True)
        self._bounds = np.append(first, t.size)
        self._agent = agent
        self._data = data
        self.frame_dt = float(np.median(np.diff(self.times))) if self.times.size > 1 else np.inf

    def frame(self, t: float) -> tuple[NDArray[np.int64], NDArray[np.float64]] | None:
        """People present at time ``t`` (s): agent indices ``(P,)`` and ``x, y, vx, vy`` ``(P, 4)``.

        The frame nearest in time; None before the first or more than half a frame after the last.
        """
        if self.times.size == 0:
            return None
        half = 0.5 * (self.frame_dt if np.isfinite(self.frame_dt) else 0.0) + 1e-9
        if t < self.times[0] - half or t > self.times[-1] + half:
            return None
        k = int(np.searchsorted(self.times, t))
        if k == self.times.size or (k > 0 and t - self.times[k - 1] <= self.times[k] - t):
            k -= 1
        lo, hi = self._bounds[k], self._bounds[k + 1]
        return self._agent[lo:hi], self._data[lo:hi]

    def rows_between(
        self, t_lo: float, t_hi: float
    ) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]:
        """The frames covering ``[t_lo, t_hi]`` (s): those inside it and the nearest one on each side.

        Returns
        -------
        times : ndarray, shape (F,)
            Frame times (s), increasing.
        frame : ndarray of int, shape (R,)
            For each person row, its frame (index into ``times``).
        agent : ndarray of int, shape (R,)
            Agent index of each row (one per person of the table).
        xy : ndarray, shape (R, 2)
            Positions (m).
        """
        if self.times.size == 0:
            return np.zeros(0), np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 2))
        lo = max(int(np.searchsorted(self.times, t_lo, side="right")) - 1, 0)
        hi = min(int(np.searchsorted(self.times, t_hi, side="left")), self.times.size - 1)
        a, b = self._bounds[lo], self._bounds[hi + 1]
        frame = np.repeat(np.arange(hi - lo + 1), np.diff(self._bounds[lo : hi + 2]))
        return self.times[lo : hi + 1], frame, self._agent[a:b], self._data[a:b, :2]

    @property
    def end_time(self) -> float:
        """Time of the last frame (s); -inf without people."""
        return float(self.times[-1]) if self.times.size else -np.inf


def _obstacle_polygons(obstacles: Obstacles, sides: int) -> list[list[tuple[float, float]]]:
    polys = []
    ang = 2 * np.pi * np.arange(sides) / sides
    scale = 1.0 / np.cos(np.pi / sides)  # circumscribed: the polygon contains the circle
    for x, y, r in obstacles.circles:
        polys.append([(float(x + r * scale * np.cos(a)), float(y + r * scale * np.sin(a))) for a in ang])
    for x1, y1, x2, y2 in obstacles.segments:
        polys.append([(float(x1), float(y1)), (float(x2), float(y2))])
    return polys


def _orca_world(
    start: NDArray[np.float64], n_people: int, obstacles: Obstacles, cfg: ClosedLoopConfig
) -> tuple[pyrvo.RVOSimulator, int, list[int]]:
    """ORCA's simulator with the robot at ``start`` (m), ``n_people`` parked people and the
    obstacles as polygons: ``(simulator, robot id, people's ids)``."""
    sim = pyrvo.RVOSimulator(
        cfg.dt,
        cfg.neighbor_dist,
        int(cfg.max_neighbors),
        cfg.time_horizon,
        cfg.time_horizon_obst,
        cfg.robot_radius + cfg.avoid_margin,
        cfg.v0,
    )
    robot = sim.add_agent((float(start[0]), float(start[1])))
    tethered = cfg.crowd_mode == "tethered"
    people = []
    for k in range(n_people):
        # Strict replay overwrites people's ORCA result every step, so they need look at no
        # neighbours and (almost) no obstacles; the robot sees them as neighbours either way.
        people.append(
            sim.add_agent(
                (_PARK + 10.0 * k, _PARK),
                cfg.neighbor_dist,
                int(cfg.max_neighbors) if tethered else 0,
                cfg.time_horizon,
                cfg.time_horizon_obst if tethered else 1e-3,
                cfg.person_radius,
                cfg.person_max_speed,
            )
        )
    for poly in _obstacle_polygons(obstacles, int(cfg.polygon_sides)):
        sim.add_obstacle(poly)
    sim.process_obstacles()
    return sim, robot, people


class _PlacedCrowd:
    """The replayed people in ORCA's simulator: present ones placed (strict) or pulled (tethered).

    One frame's people are handled together: the tethered pull ``v + (p_table − p) / tether_time``
    and its speed cap are numpy over the frame (the same IEEE operations, in the same order, as per
    person; the cap's square root is taken per person, as before, for the few whose speed is near
    it), and ORCA's setters and getters are bound once.
    """

    def __init__(
        self, sim: pyrvo.RVOSimulator, people: list[int], replay: CrowdReplay, cfg: ClosedLoopConfig
    ) -> None:
        self.sim, self.people, self.replay, self.cfg = sim, people, replay, cfg
        self.tethered = cfg.crowd_mode == "tethered"
        self.present = np.zeros(replay.n_people, dtype=bool)
        self.idx = np.zeros(0, dtype=np.int64)
        self._ids = np.asarray(people, dtype=np.int64)
        # below it, sqrt and pow(·, 0.5) (either within 1 ulp) both leave the speed under the cap
        self._cap_check = cfg.person_max_speed * (1.0 - 1e-12)

    def place(self, t: float) -> NDArray[np.float64]:
        """Update the people for time ``t``; return the positions (P, 2) of those present (their agent
        indices are left in :attr:`idx`)."""
        sim, cfg, tethered, present = self.sim, self.cfg, self.tethered, self.present
        set_pos, set_vel = sim.set_agent_position, sim.set_agent_velocity
        set_pref = sim.set_agent_pref_velocity
        fr = self.replay.frame(t)
        idx, data = (np.zeros(0, dtype=np.int64), np.zeros((0, 4))) if fr is None else fr
        now = np.zeros(self.replay.n_people, dtype=bool)
        now[idx] = True
        for k in np.flatnonzero(present & ~now).tolist():
            a = self.people[k]
            set_pos(a, (_PARK + 10.0 * k, _PARK))
            set_vel(a, (0.0, 0.0))
            set_pref(a, (0.0, 0.0))
        pos = data[:, :2].copy()
        ids = self._ids[idx]
        pull = present[idx] if tethered else np.zeros(idx.size, dtype=bool)
        fresh = np.flatnonzero(~pull)
        for a, (x, y, vx, vy) in zip(ids[fresh].tolist(), data[fresh].tolist(), strict=True):
            set_pos(a, (x, y))
            set_vel(a, (vx, vy))
            if tethered:
                set_pref(a, (vx, vy))
        js = np.flatnonzero(pull)
        if js.size:
            get_pos = sim.get_agent_position
            pulled = ids[js].tolist()
            q = np.array([get_pos(a).to_tuple() for a in pulled], dtype=float).reshape(-1, 2)
            d = data[js]
            px = d[:, 2] + (d[:, 0] - q[:, 0]) / cfg.tether_time
            py = d[:, 3] + (d[:, 1] - q[:, 1]) / cfg.tether_time
            pxl, pyl = px.tolist(), py.tolist()
            for i in np.flatnonzero(np.sqrt(px * px + py * py) >= self._cap_check).tolist():
                x, y = pxl[i], pyl[i]
                sp = (x * x + y * y) ** 0.5
                if sp > cfg.person_max_speed:
                    pxl[i], pyl[i] = x * cfg.person_max_speed / sp, y * cfg.person_max_speed / sp
            for a, x, y in zip(pulled, pxl, pyl, strict=True):
                set_pref(a, (x, y))
            pos[js] = q
        present[:] = now
        self.idx = idx
        return pos


class _Contacts:
    """The robot's smallest gap to a person and its collisions (counted once per contact).

    The obstacle clearance is :meth:`Obstacles.distance_to_points` of the one point, with the
    obstacles' arrays taken once (the same operations, so the same value).
    """

    def __init__(self, obstacles: Obstacles, cfg: ClosedLoopConfig) -> None:
        self.obstacles, self.cfg = obstacles, cfg
        self.min_gap = np.inf
        self.n_person = self.n_obst = 0
        self.in_person = self.in_obst = False
        c, sg = obstacles.circles, obstacles.segments
        self._cxy = c[:, :2] if obstacles.n_circles else None
        self._cr = c[:, 2] if obstacles.n_circles else None
        self._sa = sg[:, :2] if obstacles.n_segments else None
        self._sb = sg[:, 2:] if obstacles.n_segments else None

    def clearance(self, pos: NDArray) -> float:
        """Signed clearance (m) of the point ``pos`` to the nearest obstacle surface (inf: none)."""
        d = np.inf
        if self._cxy is not None:
            d = min(d, float((np.linalg.norm(pos - self._cxy, axis=1) - self._cr).min()))
        if self._sa is not None:
            d = min(d, float(point_segment_distance(pos, self._sa, self._sb).min()))
        return d

    def update(self, pos: NDArray, crowd_xy: NDArray) -> None:
        """Take the robot at ``pos`` (m) among the people at ``crowd_xy`` (P, 2) (m)."""
        cfg = self.cfg
        g_p = np.inf
        if crowd_xy.shape[0]:
            d = float(np.min(np.linalg.norm(crowd_xy - pos, axis=1)))
            g_p = d - cfg.robot_radius - cfg.person_radius
        g_o = self.clearance(pos) - cfg.robot_radius
        self.min_gap = min(self.min_gap, g_p)
        self.n_person += int(g_p < 0 and not self.in_person)
        self.n_obst += int(g_o < 0 and not self.in_obst)
        self.in_person, self.in_obst = g_p < 0, g_o < 0


def _norm2(v: NDArray[np.float64]) -> float:
    """``np.linalg.norm`` of a 1-D vector (m) without its dispatch: ``sqrt(v · v)``, numpy's own formula."""
    return math.sqrt(v.dot(v))


def _pref_velocity(
    pursuit: Pursuit, pos: NDArray, goal: NDArray, cfg: ClosedLoopConfig
) -> NDArray[np.float64]:
    """The robot's preferred velocity (m/s): ``v0`` towards the pure-pursuit target, or the last
    step onto the goal."""
    target = pursuit.target(pos)
    to_goal = goal - pos
    if _norm2(goal - target) < 1e-9 and _norm2(to_goal) < cfg.v0 * cfg.dt:
        return to_goal / cfg.dt
    d = target - pos
    nd = _norm2(d)
    return cfg.v0 * d / nd if nd > 1e-12 else np.zeros(2)


def _placed_rows(met: list[tuple[int, NDArray[np.int64], NDArray[np.float64]]]) -> NDArray[np.float64]:
    """``(R, 4)`` rows ``k, agent, x, y`` of the people placed at each step (``(k, agents, xy)``)."""
    if not met:
        return np.zeros((0, 4))
    ks = np.repeat([m[0] for m in met], [m[2].shape[0] for m in met])
    return np.column_stack([ks, np.concatenate([m[1] for m in met]), np.vstack([m[2] for m in met])])


def run_closed_loop(
    path: ArrayLike,
    obstacles: Obstacles,
    crowd: pd.DataFrame | CrowdReplay | None,
    t0: float = 0.0,
    config: ClosedLoopConfig | None = None,
) -> ClosedLoopResult:
    """Drive the robot along ``path`` with ORCA through the replayed crowd.

    Parameters
    ----------
    path : array_like, shape (N, 2)
        The global path (m); the robot starts at ``path[0]`` and must reach ``path[-1]``.
    obstacles : Obstacles
        Static obstacles (physical sizes).
    crowd : DataFrame, CrowdReplay or None
        Trajectory table (``t, id, x, y, vx, vy``) in the same clock as ``t0``; None = no people.
    t0 : float
        Departure time (s).
    config : ClosedLoopConfig, optional

    Returns
    -------
    ClosedLoopResult
    """
    cfg = ClosedLoopConfig() if config is None else config
    p = np.asarray(path, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2 or p.shape[0] < 1 or not np.all(np.isfinite(p)):
        raise ValueError(f"path: expected a finite (N, 2) array with N >= 1, got shape {p.shape}")
    if not np.isfinite(t0):
        raise ValueError(f"t0: must be finite seconds, got {t0}")
    replay = crowd if isinstance(crowd, CrowdReplay) else CrowdReplay(crowd)
    pursuit = Pursuit(p, cfg.lookahead)
    goal = p[-1]
    timeout = cfg.timeout_s if cfg.timeout_s is not None else 3.0 * pursuit.length / cfg.v0 + 20.0
    sim, robot, people = _orca_world(p[0], replay.n_people, obstacles, cfg)
    placed = _PlacedCrowd(sim, people, replay, cfg)
    contacts = _Contacts(obstacles, cfg)

    pos = p[0].copy()
    t = float(t0)
    traj = [(t, pos[0], pos[1])]
    stalled = 0.0
    crowd_ended = False
    arrived = np.linalg.norm(pos - goal) <= cfg.goal_tol
    met: list[tuple[int, NDArray[np.int64], NDArray[np.float64]]] = []

    def meet(k: int, pos: NDArray[np.float64], crowd_xy: NDArray[np.float64]) -> None:
        """The robot at ``pos`` (m), trajectory row ``k``, among the placed people ``crowd_xy``."""
        contacts.update(pos, crowd_xy)
        if crowd_xy.shape[0]:
            met.append((k, placed.idx, crowd_xy))

    meet(0, pos, placed.place(t))
    n_steps = int(np.ceil(timeout / cfg.dt - 1e-9))
    for _ in range(n_steps):
        if arrived:
            break
        pref = _pref_velocity(pursuit, pos, goal, cfg)
        sim.set_agent_pref_velocity(robot, (float(pref[0]), float(pref[1])))
        sim.do_step()
        t += cfg.dt
        new = np.array(sim.get_agent_position(robot).to_tuple(), dtype=float)
        speed = _norm2(new - pos) / cfg.dt
        pos = new
        if speed < cfg.stall_fraction * cfg.v0:
            stalled += cfg.dt
        if replay.n_people and t > replay.end_time + 0.5 * replay.frame_dt:
            crowd_ended = True
        meet(len(traj), pos, placed.place(t))
        traj.append((t, pos[0], pos[1]))
        arrived = _norm2(pos - goal) <= cfg.goal_tol
    n_person, n_obst = contacts.n_person, contacts.n_obst
    if arrived:
        status = "reached" if n_person + n_obst == 0 else "collision"
        arrival = t - t0
    else:
        status, arrival = "timeout", float("nan")
    return ClosedLoopResult(
        status=status,
        arrival_time_s=float(arrival),
        time_stalled_s=float(stalled),
        min_person_gap_m=float(contacts.min_gap),
        person_collisions=int(n_person),
        obstacle_collisions=int(n_obst),
        sim_time_s=float(t - t0),
        crowd_ended=crowd_ended,
        trajectory=np.asarray(traj, dtype=float),
        people_placed=_placed_rows(met),
    )
