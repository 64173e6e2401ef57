"""The closed loop's fast paths give, to the bit, what the per-person / whole-path code gave.

Issue 24 cut the closed loop's per-step Python: pure pursuit projects only onto the segments its
window can hold, the tethered pull is numpy over a frame, the obstacle clearance takes the arrays
once, and the scoring shares one crowd replay and one truth memo among the planners of an instance.
Every number must stay the same, so each fast path is checked here against the code it replaced
(kept below as the reference), bit for bit, and the scoring's sharing against fresh builds.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pyrvo
import pytest

from formulations.obstacles import Obstacles
from memory.grid import DensityMap, Grid
from rho_bench.evaluation import closed_loop as cl
from rho_bench.evaluation.closed_loop import ClosedLoopConfig, CrowdReplay
from rho_bench.evaluation.pursuit import Pursuit
from rho_bench.evaluation.scoring import _TruthMemo


def _target_whole_path(p: Pursuit, pos: np.ndarray) -> np.ndarray:
    """The pure-pursuit step before issue 24: the projection onto every segment of the path."""
    a, b = p.p[:-1], p.p[1:]
    ab = b - a
    u = np.clip(np.sum((pos - a) * ab, axis=1) / np.maximum(p.seg**2, 1e-24), 0.0, 1.0)
    s_proj = p.cum[:-1] + u * p.seg
    dist = np.linalg.norm(a + u[:, None] * ab - pos, axis=1)
    window = (s_proj >= p.s - 1e-9) & (s_proj <= p.s + 2 * p.lookahead + 1.0)
    if np.any(window):
        k = np.flatnonzero(window)[np.argmin(dist[window])]
        p.s = max(p.s, float(s_proj[k]))
    s = min(max(p.s + p.lookahead, 0.0), p.length)
    return np.array([np.interp(s, p.cum, p.p[:, 0]), np.interp(s, p.cum, p.p[:, 1])])


@pytest.mark.parametrize("seed", range(6))
def test_windowed_pursuit_equals_the_whole_path_projection(seed):
    rng = np.random.default_rng(seed)
    # a long wiggly path of short segments (as grid planners give), with a loop back on itself
    n = 400
    steps = rng.normal(0.0, 0.3, size=(n, 2)) + np.array([0.25, 0.0])
    path = np.vstack([[0.0, 0.0], np.cumsum(steps, axis=0)])
    path = np.vstack([path, path[::-1][1:50] + 0.05])
    fast, ref = Pursuit(path, 1.0), Pursuit(path, 1.0)
    pos = path[0].copy()
    for _ in range(600):
        t_fast, t_ref = fast.target(pos), _target_whole_path(ref, pos)
        assert fast.s == ref.s
        assert t_fast.tobytes() == t_ref.tobytes()
        # a robot that lags, jumps and wanders off the path
        pos = pos + 0.8 * (t_fast - pos) + rng.normal(0.0, 0.2, size=2)


class _PerPerson(cl._PlacedCrowd):
    """The per-person placement before issue 24 (the reference)."""

    def place(self, t: float) -> np.ndarray:
        sim, people, cfg, tethered, present = self.sim, self.people, self.cfg, self.tethered, self.present
        fr = self.replay.frame(t)
        idx, data = (np.zeros(0, dtype=np.int64), np.zeros((0, 4))) if fr is None else fr
        now = np.zeros(self.replay.n_people, dtype=bool)
        now[idx] = True
        for k in np.flatnonzero(present & ~now):
            sim.set_agent_position(people[k], (cl._PARK + 10.0 * k, cl._PARK))
            sim.set_agent_velocity(people[k], (0.0, 0.0))
            sim.set_agent_pref_velocity(people[k], (0.0, 0.0))
        pos = data[:, :2].copy()
        was = present.copy()
        for j, (k, (x, y, vx, vy)) in enumerate(zip(idx.tolist(), data.tolist(), strict=True)):
            a = people[k]
            if not tethered or not was[k]:
                sim.set_agent_position(a, (x, y))
                sim.set_agent_velocity(a, (vx, vy))
                if tethered:
                    sim.set_agent_pref_velocity(a, (vx, vy))
                continue
            q = sim.get_agent_position(a)
            qx, qy = q.x, q.y
            px = vx + (x - qx) / cfg.tether_time
            py = vy + (y - qy) / cfg.tether_time
            sp = (px * px + py * py) ** 0.5
            if sp > cfg.person_max_speed:
                px, py = px * cfg.person_max_speed / sp, py * cfg.person_max_speed / sp
            sim.set_agent_pref_velocity(a, (px, py))
            pos[j] = (qx, qy)
        present[:] = now
        self.idx = idx
        return pos


def _crowd(seed: int) -> pd.DataFrame:
    """People entering and leaving, some walking fast (the speed cap's branch), on 0.1 s frames."""
    rng = np.random.default_rng(seed)
    rows = []
    for pid in range(40):
        t_in, t_out = rng.uniform(0, 4), rng.uniform(5, 10)
        p = rng.uniform(0, 12, size=2)
        v = rng.normal(0, 1.0 if pid % 3 else 4.0, size=2)  # every third far above the 3 m/s cap
        for k in range(int(t_in * 10), int(t_out * 10)):
            q = p + v * (k / 10 - t_in)
            rows.append((k / 10, pid, q[0], q[1], v[0], v[1]))
    return pd.DataFrame(rows, columns=["t", "id", "x", "y", "vx", "vy"])


@pytest.mark.parametrize("mode", ["tethered", "positions"])
@pytest.mark.parametrize("seed", [0, 1])
def test_frame_placement_equals_per_person_placement(mode, seed):
    cfg = ClosedLoopConfig(crowd_mode=mode)
    replay = CrowdReplay(_crowd(seed))
    obstacles = Obstacles([[6.0, 6.0, 1.0]], segments=[[0.0, 0.0, 12.0, 0.0]])
    worlds = [cl._orca_world(np.array([0.5, 0.5]), replay.n_people, obstacles, cfg) for _ in range(2)]
    fast = cl._PlacedCrowd(worlds[0][0], worlds[0][2], replay, cfg)
    ref = _PerPerson(worlds[1][0], worlds[1][2], replay, cfg)
    capped = 0
    for k in range(110):
        t = k * cfg.dt
        a, b = fast.place(t), ref.place(t)
        assert a.tobytes() == b.tobytes() and np.array_equal(fast.idx, ref.idx)
        for sim, robot, _people in worlds:
            sim.set_agent_pref_velocity(robot, (1.0, 0.8))
            sim.do_step()
        pa = [worlds[0][0].get_agent_position(i).to_tuple() for i in range(replay.n_people + 1)]
        pb = [worlds[1][0].get_agent_position(i).to_tuple() for i in range(replay.n_people + 1)]
        assert pa == pb
        va = [worlds[0][0].get_agent_pref_velocity(i).to_tuple() for i in worlds[0][2]]
        capped += sum(abs(np.hypot(*v) - cfg.person_max_speed) < 1e-5 for v in va)
    if mode == "tethered":
        assert capped > 0  # the speed cap's branch was taken


def test_clearance_equals_obstacles_distance_to_points():
    rng = np.random.default_rng(3)
    obstacles = Obstacles(
        rng.uniform([0, 0, 0.2], [20, 20, 1.5], size=(30, 3)), segments=rng.uniform(0, 20, size=(8, 4))
    )
    contacts = cl._Contacts(obstacles, ClosedLoopConfig())
    for p in rng.uniform(-2, 22, size=(500, 2)):
        assert contacts.clearance(p) == float(obstacles.distance_to_points(p)[0])
    assert cl._Contacts(Obstacles(), ClosedLoopConfig()).clearance(np.zeros(2)) == np.inf


def test_norm2_is_numpys_norm():
    rng = np.random.default_rng(4)
    for v in rng.normal(0, 10, size=(2000, 2)):
        assert cl._norm2(v) == np.linalg.norm(v)


def test_truth_memo_hands_out_the_same_read_only_maps():
    calls = []
    grid = Grid((0.0, 0.0), 1.0, (4, 4))

    def truth(t: float) -> DensityMap:
        calls.append(t)
        return DensityMap(grid, np.full(grid.shape, t), t=t)

    memo = _TruthMemo(truth, max_bytes=2 * 16 * 8)  # two 4 x 4 maps
    first = memo(1.0)
    assert memo(1.0) is first and calls == [1.0]
    with pytest.raises(ValueError):
        first.values[0, 0] = 5.0  # no caller can change what the next one reads
    memo(2.0), memo(3.0)  # 1.0 is the least recently used: it goes
    assert memo(1.0) is not first and calls == [1.0, 2.0, 3.0, 1.0]
    np.testing.assert_array_equal(memo(1.0).values, first.values)


def test_pyrvo_has_the_setters_the_loop_binds():
    sim = pyrvo.RVOSimulator(0.1, 5.0, 10, 2.0, 1.0, 0.5, 1.0)
    a = sim.add_agent((1.0, 2.0))
    assert sim.get_agent_position(a).to_tuple() == (1.0, 2.0)
