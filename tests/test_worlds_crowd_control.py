"""The crowd control's distances at once (:func:`rho_bench.worlds.crowd_run._row_norms`) decide as the
per-person loop did: the same comparisons, hence the same simulated table, bit for bit.

``_LoopRun`` is the control as it was before (one ``np.linalg.norm`` per person and comparison, the
agents listed again for every part and for the sample record), kept here as the reference.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from rho_bench.worlds import crowd_run, crowd_sim, load_scenario
from rho_bench.worlds.crowd_run import CrowdRun, _row_norms


class _LoopRun(CrowdRun):
    """The per-person control of the commit before the vectorised one (the reference)."""

    def _control_gather_loop(self, t: float) -> None:
        gather = self.gather
        for a in self.sim.agents():
            g = self.gatherers.get(a.id)
            if g is None:
                continue
            pos = np.asarray(a.position, dtype=float)
            step = float(np.linalg.norm(pos - g.last_pos))
            g.last_pos = pos
            if g.release_at is None:
                centre = self.gspots.centres[g.spot]
                arrived = np.linalg.norm(pos - g.target) < 0.5
                blocked = (
                    np.linalg.norm(pos - centre) < gather.radius + crowd_run._GATHER_BLOCKED_M
                    and step < crowd_run._GATHER_SLOW_MS * self.ctrl_dt
                    and t - g.left_at > 1.0
                )
                if arrived or blocked:
                    a.model.desired_speed = 0.0
                    draw = float(self.rng_gat.normal(gather.dwell_mean, gather.dwell_sd))
                    dwell = max(gather.dwell_min, draw)
                    if g.first:
                        dwell *= float(self.rng_gat.uniform())
                        g.first = False
                    g.release_at = t + dwell
                elif t - g.left_at > crowd_run._GATHER_GIVE_UP_S:
                    self._send(a.id, g, t)
            elif t >= g.release_at:
                self._send(a.id, g, t)

    def _draw_in_loop(self, aid, person, pos, on, t) -> None:
        for i in on:
            if i in person.considered:
                continue
            a = self.scenario.attractors[i]
            if np.linalg.norm(pos - a.position) > a.radius:
                continue
            person.considered.add(i)
            if self.rng_att.uniform() < a.probability:
                p, j, s = self.spots[i][int(self.rng_att.integers(len(self.spots[i])))]
                self.sim.switch_agent_journey(aid, j, s)
                person.holder, person.spot, person.drawn_at = i, p, t
                self.open_episode[aid] = len(self.episodes)
                self.episodes.append([aid, i, t, self.T])
                break

    def control(self, t: float) -> None:
        self._release(t)
        if self.gather is not None:
            self._control_gather_loop(t)
        if self.scenario.attractors:
            alive = {a.id: a for a in self.sim.agents()}
            for aid in [a for a in self.people if a not in alive]:
                del self.people[aid]
            on = [i for i in range(len(self.scenario.attractors)) if self._active(i, t) and self.spots[i]]
            for aid, person in self.people.items():
                pos = np.asarray(alive[aid].position)
                if person.holder is not None:
                    self._hold(aid, person, alive[aid], pos, on, t)
                else:
                    self._draw_in_loop(aid, person, pos, on, t)
        self._now = ([a.id for a in self.sim.agents()], np.asarray([a.position for a in self.sim.agents()]))


def _simulate_with(cls, scenario, seed: int, duration: float, anomaly: bool) -> pd.DataFrame:
    T, sdt, dt = duration, scenario.sample_dt, scenario.sim_dt
    n_ctrl = max(1, math.ceil(sdt / 0.25 - 1e-9))
    iters = max(1, round(sdt / n_ctrl / dt))
    ctrl_dt = iters * dt
    sdt = ctrl_dt * n_ctrl
    run = cls(scenario, seed, crowd_sim.attractor_schedule(scenario, seed, anomaly), seed, dt, T, ctrl_dt)
    rows = run.run(int(math.floor(T / sdt + 1e-9)), n_ctrl, iters, sdt)
    return crowd_sim._table(rows, run.episodes, scenario, seed, anomaly, run.schedule)


@pytest.mark.slow  # simulates crowds with JuPedSim
@pytest.mark.parametrize(
    ("name", "crowd", "n_a", "duration"),
    [("case2", 60, None, 40.0), ("case3-corridor", None, None, 150.0), ("case3-city", None, 20, 200.0)],
)
def test_vectorised_control_gives_the_per_person_table(name, crowd, n_a, duration):
    scn = load_scenario(name).with_crowd(crowd).with_anomaly_events(n_a)
    new = _simulate_with(CrowdRun, scn, 3, duration, True)
    old = _simulate_with(_LoopRun, scn, 3, duration, True)
    assert len(new) > 0
    pd.testing.assert_frame_equal(new, old, check_exact=True)
    assert new.attrs["attracted"] == old.attrs["attracted"]


def test_row_norms_decide_as_one_vector_norms_at_the_threshold():
    rng = np.random.default_rng(0)
    d = rng.normal(size=(20000, 2)) * rng.choice([1e-3, 1.0, 30.0], size=(20000, 1))
    thr = 0.5
    # vectors whose norm lies on the threshold within a few ulps, either side
    ang = rng.uniform(0, 2 * np.pi, 5000)
    r = thr + rng.integers(-4, 5, 5000) * np.spacing(thr)
    d = np.vstack([d, np.column_stack([r * np.cos(ang), r * np.sin(ang)])])
    one = np.array([np.linalg.norm(v) for v in d])
    got = _row_norms(d, thr)
    np.testing.assert_array_equal(got < thr, one < thr)
    np.testing.assert_array_equal(got > thr, one > thr)
    near = np.abs(one - thr) <= 1e-9
    np.testing.assert_array_equal(got[near], one[near])  # recomputed the one-vector way
    np.testing.assert_allclose(got, one, rtol=1e-15, atol=0)
    # a matrix with one threshold per column (the attractors' radii)
    radii = np.array([0.5, 2.0])
    m = np.stack([d[:100], d[100:200]], axis=1)
    got2 = _row_norms(m, radii[None, :])
    one2 = np.array([[np.linalg.norm(v) for v in row] for row in m])
    np.testing.assert_array_equal(got2 > radii, one2 > radii)
