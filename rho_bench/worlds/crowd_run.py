"""One crowd run's JuPedSim simulation and the control that steers it (:class:`CrowdRun`).

What the run simulates (flows, the roaming or gathering crowd, the attractors) and how its random
numbers are drawn is described in :mod:`rho_bench.worlds.crowd_sim`, whose
:func:`~rho_bench.worlds.crowd_sim.simulate` builds a :class:`CrowdRun`, runs it and turns its
sampled rows into the trajectory table. Positions in m, times in s, speeds in m/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import jupedsim as jps
import numpy as np
import shapely
from shapely.prepared import prep

from rho_bench.worlds.geometry import gathering_spots, random_free_point, walkable_polygon
from rho_bench.worlds.scenario import Attractor, Scenario

__all__ = ["ActiveInterval", "CrowdRun"]


_SPOTS_PER_ATTRACTOR = 16
_STANDS_PER_SPOT = 24
_GATHER_BLOCKED_M = 1.5  # a blocked walker stops within radius + this of the spot centre (m)
_GATHER_SLOW_MS = 0.2  # ... when slower than this over a control step (m/s)
_GATHER_GIVE_UP_S = 60.0  # a walker who has not arrived by then picks another spot (s)
_MIN_SPEED, _MAX_SPEED = 0.3, 2.5


def _row_norms(d: np.ndarray, threshold: float | np.ndarray) -> np.ndarray:
    """Euclidean norms of the 2-vectors ``d[..., :]`` (m, ``(..., 2)``), as ``np.linalg.norm`` of each alone.

    All at once (``sqrt(dx² + dy²)``) a norm may differ from the one-vector ``np.linalg.norm`` (a
    BLAS dot product, fused multiply-add on some CPUs) in its last bit; the norms are only compared
    with ``threshold`` (m, broadcast against ``d[..., 0]``), so those within 1e-9 m of it are
    recomputed the one-vector way and every comparison decides as the per-person loop did.
    """
    out = np.sqrt(d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1])
    for idx in zip(*np.nonzero(np.abs(out - threshold) <= 1e-9), strict=True):
        out[idx] = float(np.linalg.norm(d[idx]))
    return out


@dataclass(frozen=True)
class ActiveInterval:
    """An attractor switched on over ``[on, off)`` (s)."""

    attractor: int
    on: float
    off: float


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


_Stand = tuple[np.ndarray, int, int]  # a standing or waiting point (m), its one-stage journey, its stage


class CrowdRun:
    """One run's JuPedSim simulation and the control that steers it every control step.

    Built in the order the run draws its random numbers and JuPedSim numbers its stages and
    journeys (exits, flows, gathering stands or the roam round, attractor spots, releases, the
    roaming or gathering crowd at t = 0), which fixes the table of a seed.

    Parameters
    ----------
    scenario : Scenario
    seed : int
        Seed of the crowd.
    schedule : list of ActiveInterval
        When each attractor is on (:func:`~rho_bench.worlds.crowd_sim.attractor_schedule`).
    lseed : int
        Seed of the layout (random obstacles, gathering spots).
    dt : float
        JuPedSim time step (s).
    T : float
        Simulated time (s).
    ctrl_dt : float
        Control step (s), a whole number of ``dt``.
    """

    def __init__(
        self,
        scenario: Scenario,
        seed: int,
        schedule: list[ActiveInterval],
        lseed: int,
        dt: float,
        T: float,
        ctrl_dt: float,
    ) -> None:
        self.scenario = scenario
        self.T, self.ctrl_dt = T, ctrl_dt
        self.poly = walkable_polygon(scenario, lseed)
        self.r_agent = scenario.agent_radius
        self.free = prep(self.poly.buffer(-(self.r_agent + 0.05)))
        self.sim = jps.Simulation(model=jps.CollisionFreeSpeedModel(), geometry=self.poly, dt=dt)

        self.rng_rel = np.random.default_rng([int(seed), 1])  # releases: sizes, speeds
        self.rng_pos = np.random.default_rng([int(seed), 2])  # spawn spots
        self.rng_att = np.random.default_rng([int(seed), 4])  # attraction, spots, dwell
        self.rng_gat = np.random.default_rng([int(seed), 5])  # gathering: standing points, choices, dwell
        self.schedule = schedule

        self._add_flow_journeys()
        self.roam_journey, self.roam_stages = -1, []
        self.gather = scenario.roam.gather if scenario.roam is not None else None
        self.stands: list[list[_Stand]] = []  # per gathering spot
        if self.gather is not None:
            self.gspots = gathering_spots(scenario, seed, lseed)
            self.stands = [self._add_stands(c) for c in self.gspots.centres]
        elif scenario.roam is not None:
            self._add_roam_journey()
        # attractor spots: a few fixed waiting spots per attractor, each its own one-stage journey
        self.spots: list[list[_Stand]] = [self._add_attractor_spots(a) for a in scenario.attractors]

        self.pending = self._releases()  # (release time, flow index, speed), by time
        self._now: tuple[list[int], np.ndarray] = ([], np.zeros((0, 2)))  # the last step's agents, (N, 2) m
        self.people: dict[int, _Person] = {}
        self.gatherers: dict[int, _Gatherer] = {}
        self.episodes: list[list[float]] = []  # [jupedsim id, attractor, t_drawn, t_released]
        self.open_episode: dict[int, int] = {}  # jupedsim id -> index in episodes
        if scenario.roam is not None:
            self._place_roamers()

    # ---- stages and journeys ---------------------------------------------------------------
    def _add_flow_journeys(self) -> None:
        """Exit stages and journeys per exit gate; per flow its journey ``via`` to the exit."""
        sim, scenario = self.sim, self.scenario
        self.exit_stage: dict[str, int] = {}
        self.exit_journey: dict[str, int] = {}
        for name in sorted({f.exit for f in scenario.flows}):
            x0, x1, y0, y1 = scenario.gate(name).rect
            st = sim.add_exit_stage([(x0, y0), (x1, y0), (x1, y1), (x0, y1)])
            self.exit_stage[name] = st
            self.exit_journey[name] = sim.add_journey(jps.JourneyDescription([st]))
        self.flow_journey: list[tuple[int, int]] = []
        for f in scenario.flows:
            stages = [sim.add_waypoint_stage(tuple(p), 1.0) for p in f.via] + [self.exit_stage[f.exit]]
            jd = jps.JourneyDescription(stages)
            for a, b in zip(stages[:-1], stages[1:], strict=True):
                jd.set_transition_for_stage(a, jps.Transition.create_fixed_transition(b))
            self.flow_journey.append((sim.add_journey(jd), stages[0]))

    def _add_roam_journey(self) -> None:
        """The roam points as one journey with round-robin transitions to the other points."""
        roam = self.scenario.roam
        self.roam_stages = [self.sim.add_waypoint_stage(tuple(p), roam.reach) for p in roam.points]
        jd = jps.JourneyDescription(self.roam_stages)
        for s in self.roam_stages:
            others = [(o, 1) for o in self.roam_stages if o != s]
            jd.set_transition_for_stage(s, jps.Transition.create_round_robin_transition(others))
        self.roam_journey = self.sim.add_journey(jd)

    def _free_point_near(self, c: np.ndarray, radius: float, rng: np.random.Generator) -> np.ndarray | None:
        """A point drawn uniformly within ``radius`` (m) of ``c`` in the free area (50 tries), or None."""
        for _try in range(50):
            rr = radius * math.sqrt(rng.uniform())
            th = rng.uniform(0, 2 * math.pi)
            q = c + rr * np.array([math.cos(th), math.sin(th)])
            if shapely.contains_xy(self.free.context, q[0], q[1]):
                return q
        return None

    def _stand(self, q: np.ndarray) -> _Stand:
        """``q`` as a one-stage journey (waypoint reached within 0.3 m)."""
        st = self.sim.add_waypoint_stage(tuple(q), 0.3)
        return q, self.sim.add_journey(jps.JourneyDescription([st])), st

    def _add_stands(self, c: np.ndarray) -> list[_Stand]:
        """The standing points of the gathering spot centred at ``c``."""
        lst = []
        for _ in range(_STANDS_PER_SPOT):
            q = self._free_point_near(c, self.gather.radius, self.rng_gat)
            if q is not None:
                lst.append(self._stand(q))
        if not lst:  # the centre itself is clear of obstacles by construction
            lst.append(self._stand(c))
        return lst

    def _add_attractor_spots(self, a: Attractor) -> list[_Stand]:
        """The waiting spots of attractor ``a`` (those of its draws that fall in the free area)."""
        lst = []
        c = np.asarray(a.position, dtype=float)
        for _ in range(_SPOTS_PER_ATTRACTOR):
            p = self._free_point_near(c, a.spot_radius, self.rng_att)
            if p is not None:
                lst.append(self._stand(p))
        return lst

    # ---- people ------------------------------------------------------------------------------
    def _releases(self) -> list[tuple[float, int, float]]:
        """Every flow member's (release time, flow index, speed) up to ``T``, sorted by time."""
        rng = self.rng_rel
        pending: list[tuple[float, int, float]] = []
        for k, f in enumerate(self.scenario.flows):
            t = f.start
            while t < min(f.stop, self.T):
                n = max(1, round(rng.normal(f.group_size_mean, f.group_size_sd)))
                v = float(np.clip(rng.normal(f.speed_mean, f.speed_sd), _MIN_SPEED, _MAX_SPEED))
                for _ in range(n):
                    vi = float(np.clip(v + rng.normal(0.0, f.speed_jitter), _MIN_SPEED, _MAX_SPEED))
                    pending.append((t, k, vi))
                t += f.interval
        pending.sort(key=lambda e: e[0])
        return pending

    def _pick_spot(self, current: int | None) -> int:
        """A gathering spot drawn by popularity, never ``current``."""
        w = self.gspots.weights.copy()
        if current is not None and w.size > 1:
            w[current] = 0.0
            w = w / w.sum() if w.sum() > 0 else np.full(w.size, 1.0 / w.size)
        return int(self.rng_gat.choice(w.size, p=w))

    def _pick_stand(self, spot: int) -> _Stand:
        return self.stands[spot][int(self.rng_gat.integers(len(self.stands[spot])))]

    def _current_positions(self) -> np.ndarray:
        pts = [a.position for a in self.sim.agents()]
        return np.asarray(pts, dtype=float).reshape(-1, 2)

    def _add_agent(self, p: np.ndarray, journey: int, stage: int, v: float) -> int:
        return self.sim.add_agent(
            jps.CollisionFreeSpeedModelAgentParameters(
                position=(float(p[0]), float(p[1])),
                journey_id=journey,
                stage_id=stage,
                desired_speed=v,
                radius=self.r_agent,
            )
        )

    def _place_roamers(self) -> None:
        """The roaming or gathering crowd at random free spots at t = 0."""
        rm, gather = self.scenario.roam, self.gather
        placed = np.zeros((0, 2))
        xmin, ymin, xmax, ymax = self.poly.bounds
        for _ in range(rm.count):
            p = random_free_point(
                self.rng_pos, (xmin, xmax, ymin, ymax), self.free, placed, 2 * self.r_agent + 0.1, tries=500
            )
            if p is None:
                raise ValueError(f"roam.count: could not place {rm.count} people in the walkable area")
            placed = np.vstack([placed, p])
            v = float(np.clip(self.rng_rel.normal(rm.speed_mean, rm.speed_sd), _MIN_SPEED, _MAX_SPEED))
            if gather is not None:
                k = self._pick_spot(None)
                q, journey, stage = self._pick_stand(k)
            else:
                journey = self.roam_journey
                stage = self.roam_stages[int(self.rng_rel.integers(len(self.roam_stages)))]
            aid = self._add_agent(p, journey, stage, v)
            if gather is not None:
                self.gatherers[aid] = _Gatherer(v, k, q, 0.0, np.asarray(p, dtype=float))
            else:
                self.people[aid] = _Person(v, self.roam_journey, stage)

    def _release(self, t: float) -> None:
        """Let in the flow members due by ``t`` (s) at free spots of their entry gates."""
        due = [e for e in self.pending if e[0] <= t + 1e-9]
        if not due:
            return
        others = self._current_positions()
        keep = [e for e in self.pending if e[0] > t + 1e-9]
        for e in due:
            _, k, v = e
            f = self.scenario.flows[k]
            p = random_free_point(
                self.rng_pos, self.scenario.gate(f.entry).rect, self.free, others, 2 * self.r_agent + 0.15
            )
            if p is None:
                keep.append(e)  # gate crowded: try again next control step
                continue
            j, s = self.flow_journey[k]
            aid = self._add_agent(p, j, s, v)
            exit_j, exit_s = self.exit_journey[f.exit], self.exit_stage[f.exit]
            self.people[aid] = _Person(v, exit_j, exit_s, exit_gate=f.exit)
            others = np.vstack([others, p])
        keep.sort(key=lambda e: e[0])
        self.pending = keep

    # ---- control -----------------------------------------------------------------------------
    def _active(self, i: int, t: float) -> bool:
        return any(iv.attractor == i and iv.on <= t < iv.off for iv in self.schedule)

    def _let_go(self, aid: int, person: _Person, t: float) -> None:
        """Close the person's attraction episode and send them on their own journey."""
        k = self.open_episode.pop(aid, None)
        if k is not None:
            self.episodes[k][3] = t
        agent = self.sim.agent(aid)
        agent.model.desired_speed = person.speed
        self.sim.switch_agent_journey(aid, person.cont_journey, person.cont_stage)
        person.holder = None
        person.spot = None
        person.release_at = None

    def _send(self, aid: int, g: _Gatherer, t: float) -> None:
        """Send a gatherer to a standing point of another spot."""
        g.spot = self._pick_spot(g.spot)
        q, journey, stage = self._pick_stand(g.spot)
        g.target, g.left_at, g.release_at = q, t, None
        self.sim.agent(aid).model.desired_speed = g.speed
        self.sim.switch_agent_journey(aid, journey, stage)

    def _control_gather(self, t: float, agents: list, ids: list[int], xy: np.ndarray) -> None:
        """Stop gatherers who arrived (or are blocked near the spot); send on who lingered or gave up.

        The three distances of every gatherer are computed at once (:func:`_row_norms`) from the
        state at the start of the step (a gatherer's decision reads only its own state); the
        decisions and their random draws then follow in JuPedSim's agent order, as one loop.
        """
        gather = self.gather
        assert gather is not None
        todo = [(k, g) for k, aid in enumerate(ids) if (g := self.gatherers.get(aid)) is not None]
        if not todo:
            return
        pos = xy[[k for k, _ in todo]]
        step = _row_norms(pos - np.array([g.last_pos for _, g in todo]), _GATHER_SLOW_MS * self.ctrl_dt)
        arrived = _row_norms(pos - np.array([g.target for _, g in todo]), 0.5) < 0.5
        near_r = gather.radius + _GATHER_BLOCKED_M
        centres = np.asarray(self.gspots.centres, dtype=float)[[g.spot for _, g in todo]]
        near = _row_norms(pos - centres, near_r) < near_r
        slow = step < _GATHER_SLOW_MS * self.ctrl_dt
        for i, (k, g) in enumerate(todo):
            a = agents[k]
            g.last_pos = pos[i]
            if g.release_at is None:
                blocked = near[i] and slow[i] and t - g.left_at > 1.0
                if arrived[i] or blocked:
                    a.model.desired_speed = 0.0
                    dwell = max(
                        gather.dwell_min, float(self.rng_gat.normal(gather.dwell_mean, gather.dwell_sd))
                    )
                    if g.first:
                        dwell *= float(self.rng_gat.uniform())
                        g.first = False
                    g.release_at = t + dwell
                elif t - g.left_at > _GATHER_GIVE_UP_S:
                    self._send(a.id, g, t)
            elif t >= g.release_at:
                self._send(a.id, g, t)

    def _hold(self, aid: int, person: _Person, agent, pos: np.ndarray, on: list[int], t: float) -> None:
        """A person an attractor holds: let go (attractor off, dwell over) or stop at the spot."""
        i = person.holder
        if i not in on:
            self._let_go(aid, person, t)
        elif person.release_at is None:
            a: Attractor = self.scenario.attractors[i]
            near_spot = np.linalg.norm(pos - person.spot) < 0.6
            stuck = t - person.drawn_at > 20.0 and np.linalg.norm(pos - a.position) < a.spot_radius + 1.0
            if near_spot or stuck:
                agent.model.desired_speed = 0.0
                dwell = max(1.0, float(self.rng_att.normal(a.dwell_mean, a.dwell_sd)))
                person.release_at = t + dwell
        elif t >= person.release_at:
            self._let_go(aid, person, t)

    def _draw_in(
        self, aid: int, person: _Person, dist: np.ndarray, on: list[int], t: float
    ) -> None:
        """Consider a free person for each active attractor within reach, once; draw in at most one.

        ``dist[j]`` is the person's distance (m) to attractor ``on[j]``."""
        for j, i in enumerate(on):
            if i in person.considered:
                continue
            a = self.scenario.attractors[i]
            if dist[j] > a.radius:
                continue
            person.considered.add(i)
            if self.rng_att.uniform() < a.probability:
                p, jr, s = self.spots[i][int(self.rng_att.integers(len(self.spots[i])))]
                self.sim.switch_agent_journey(aid, jr, s)
                person.holder = i
                person.spot = p
                person.drawn_at = t
                self.open_episode[aid] = len(self.episodes)
                self.episodes.append([aid, i, t, self.T])
                break

    def control(self, t: float) -> None:
        """One control step at time ``t`` (s): releases, gatherers, attractors.

        The agents are listed once per step (after the releases); the free people's distances to
        the active attractors are computed at once (:func:`_row_norms`), and a free person out of
        reach of every active attractor is skipped (the per-person step would do nothing). The
        people are then visited in the order of ``self.people``, as are their random draws.
        """
        self._release(t)
        agents = list(self.sim.agents())
        ids = [a.id for a in agents]
        xy = np.array([a.position for a in agents], dtype=float).reshape(-1, 2)
        self._now = (ids, xy)  # what the sample recorded after this step holds (nothing moves between)
        if self.gather is not None:
            self._control_gather(t, agents, ids, xy)
        if not self.scenario.attractors:
            return
        alive = {aid: k for k, aid in enumerate(ids)}
        for aid in [a for a in self.people if a not in alive]:
            del self.people[aid]
        on = [i for i in range(len(self.scenario.attractors)) if self._active(i, t) and self.spots[i]]
        if not self.people:
            return
        items = list(self.people.items())
        pos = xy[[alive[aid] for aid, _ in items]]
        if on:
            att = self.scenario.attractors
            centres = np.array([att[i].position for i in on], dtype=float).reshape(-1, 2)
            radii = np.array([att[i].radius for i in on], dtype=float)
            dist = _row_norms(pos[:, None, :] - centres[None, :, :], radii[None, :])
            reach = (dist <= radii[None, :]).any(axis=1)
        else:
            dist = np.zeros((len(items), 0))
            reach = np.zeros(len(items), dtype=bool)
        for k, (aid, person) in enumerate(items):
            if person.holder is not None:
                self._hold(aid, person, agents[alive[aid]], pos[k], on, t)
            elif reach[k]:
                self._draw_in(aid, person, dist[k], on, t)

    # ---- run -------------------------------------------------------------------------------
    def run(self, n_samples: int, n_ctrl: int, iters: int, sdt: float) -> tuple[list, list, list, list]:
        """Simulate ``n_samples`` samples of ``n_ctrl`` control steps of ``iters`` JuPedSim
        iterations; returns the columns ``t`` (s), JuPedSim id, ``x``, ``y`` (m) of every sample."""
        rows: tuple[list, list, list, list] = ([], [], [], [])

        def record(t: float) -> None:  # the agents and positions the control step just listed
            ids, xy = self._now
            rows[0].extend([t] * len(ids))
            rows[1].extend(ids)
            rows[2].extend(xy[:, 0].tolist())
            rows[3].extend(xy[:, 1].tolist())

        self.control(0.0)
        record(0.0)
        for k in range(1, n_samples + 1):
            for c in range(n_ctrl):
                self.sim.iterate(iters)
                t = (k - 1) * sdt + (c + 1) * self.ctrl_dt
                if c < n_ctrl - 1:
                    self.control(t)
            t = k * sdt
            self.control(t)
            record(round(t, 9))
        return rows
