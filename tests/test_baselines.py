"""Grid baselines A*, CG1, CG2: optimality against a plain Dijkstra, exact clearance, behaviour."""

from __future__ import annotations

import heapq

import numpy as np
import pytest

from formulations.obstacles import Obstacles, is_path_clear, path_clearance
from memory.grid import DensityMap, Grid
from rho_bench.planners import astar, cg1, cg2
from rho_bench.planners.grid_search import build_grid_problem, grid_shortest_path
from rho_bench.planners.result import STATUSES
from rho_bench.worlds import World

SQ2 = np.sqrt(2.0)


def dijkstra_reference(costs: np.ndarray, start, goal, cell: float) -> float:
    """Plain heap Dijkstra on the 8-connected grid, move cost d·(c_a + c_b)/2, inf = blocked."""
    ny, nx = costs.shape
    dist = np.full(costs.shape, np.inf)
    dist[start] = 0.0
    heap = [(0.0, start)]
    while heap:
        d, (r, c) = heapq.heappop(heap)
        if d > dist[r, c]:
            continue
        if (r, c) == goal:
            return d
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                if dr == dc == 0:
                    continue
                rr, cc = r + dr, c + dc
                if 0 <= rr < ny and 0 <= cc < nx and np.isfinite(costs[rr, cc]):
                    step = cell * (SQ2 if dr and dc else 1.0)
                    nd = d + step * (costs[r, c] + costs[rr, cc]) / 2
                    if nd < dist[rr, cc]:
                        dist[rr, cc] = nd
                        heapq.heappush(heap, (nd, (rr, cc)))
    return float("inf")


def path_cost(costs: np.ndarray, cells, cell: float) -> float:
    total = 0.0
    for (r0, c0), (r1, c1) in zip(cells[:-1], cells[1:], strict=True):
        assert max(abs(r1 - r0), abs(c1 - c0)) == 1, "moves must be 8-connected"
        step = cell * (SQ2 if (r1 != r0 and c1 != c0) else 1.0)
        total += step * (costs[r0, c0] + costs[r1, c1]) / 2
    return total


@pytest.mark.parametrize("seed", range(12))
def test_grid_search_matches_dijkstra_reference(seed):
    rng = np.random.default_rng(seed)
    ny, nx = rng.integers(4, 13, size=2)
    costs = 1.0 + rng.uniform(0, 5, size=(ny, nx))
    costs[rng.uniform(size=(ny, nx)) < 0.25] = np.inf
    start, goal = (0, 0), (int(ny) - 1, int(nx) - 1)
    costs[start] = costs[goal] = 1.0
    cell = float(rng.uniform(0.1, 2.0))
    ref = dijkstra_reference(costs, start, goal, cell)
    cells, cost, _ = grid_shortest_path(costs, start, goal, cell)
    if np.isinf(ref):
        assert cells == [] and np.isinf(cost)
    else:
        assert cost == pytest.approx(ref, rel=1e-9)
        assert cells[0] == start and cells[-1] == goal
        assert path_cost(costs, cells, cell) == pytest.approx(ref, rel=1e-9)
        assert all(np.isfinite(costs[c]) for c in cells)


def test_grid_search_rejects_blocked_start():
    costs = np.ones((4, 4))
    costs[0, 0] = np.inf
    with pytest.raises(ValueError, match="start"):
        grid_shortest_path(costs, (0, 0), (3, 3))


def _world(circles=(), segments=(), density=None, start=(1.0, 1.0), goal=(19.0, 19.0), d_safe=0.3):
    grid = Grid.from_bounds(0, 20, 0, 20, 0.1)
    values = grid.zeros() if density is None else density(grid.centers())
    return World(Obstacles(circles, segments), DensityMap(grid, values, 0.0), start, goal, d_safe)


def _random_world(seed: int, walls: bool) -> World:
    rng = np.random.default_rng(seed)
    circles = np.c_[rng.uniform(3, 17, (15, 2)), rng.uniform(0.3, 1.2, 15)]
    segments = [[6.0, 14.0, 10.0, 15.5], [12.0, 4.0, 15.0, 7.0]] if walls else []
    centres = rng.uniform(4, 16, (3, 2))

    def blob(xy):
        return sum(np.exp(-np.sum((xy - c) ** 2, axis=-1) / 2.0) for c in centres)

    return _world(circles, segments, blob, d_safe=0.3)


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("planner", [astar, cg1, cg2])
def test_every_baseline_path_is_exactly_clear(seed, planner):
    try:
        world = _random_world(seed, walls=seed % 2 == 1)
    except ValueError:  # start or goal inside an obstacle for this seed
        pytest.skip("seed puts the start or goal inside an obstacle")
    res = planner.plan(world)
    assert res.status in STATUSES
    assert res.planner == planner.NAME
    if res.status == "reached":
        assert np.allclose(res.path[0], world.start) and np.allclose(res.path[-1], world.goal)
        assert is_path_clear(res.path, world.obstacles, world.d_safe)
        assert path_clearance(res.path, world.obstacles).min() >= world.d_safe - 1e-9
    raw = planner.plan(world, smooth=False)
    assert raw.status == res.status
    if raw.status == "reached":
        assert is_path_clear(raw.path, world.obstacles, world.d_safe)
        if planner is astar:  # shortcutting a shortest grid path never lengthens it
            assert res.length_m <= raw.length_m + 1e-9


def test_random_maps_mostly_solvable():
    statuses = []
    for seed in range(6):
        try:
            statuses.append(astar.plan(_random_world(seed, walls=False)).status)
        except ValueError:
            continue
    assert statuses and statuses.count("reached") >= len(statuses) - 1


def test_cg1_equals_astar_on_an_empty_crowd():
    world = _random_world(2, walls=True).with_density(
        DensityMap(Grid.from_bounds(0, 20, 0, 20, 0.1), np.zeros((200, 200)))
    )
    a, c = astar.plan(world), cg1.plan(world)
    assert a.status == c.status == "reached"
    np.testing.assert_array_equal(a.path, c.path)
    assert cg2.plan(world).path.tolist() == a.path.tolist()


def test_cg1_detours_around_a_dense_blob():
    def blob(xy):
        return 3.0 * np.exp(-np.sum((xy - [10.0, 10.0]) ** 2, axis=-1) / (2 * 0.8**2))

    world = _world(density=blob, start=(2.0, 10.0), goal=(18.0, 10.0))
    a = astar.plan(world)
    c = cg1.plan(world)
    assert a.status == c.status == "reached"
    assert a.length_m == pytest.approx(16.0)
    # The straight line crosses the blob's peak; CG1 keeps away from it at a small extra length.
    d_c = np.min(np.linalg.norm(_dense(c.path) - [10.0, 10.0], axis=1))
    assert d_c > 1.5
    assert 16.0 < c.length_m < 1.15 * 16.0
    # CG1's own cost of its path is lower than the cost of the straight line.
    prob = build_grid_problem(world, beta=cg1.DEFAULT_BETA)
    cost_c = prob.line_costs(c.path[:-1], c.path[1:]).sum()
    cost_a = prob.line_costs(a.path[:-1], a.path[1:]).sum()
    assert cost_c < cost_a


def test_smoothing_never_raises_cg1_cost():
    world = _random_world(4, walls=False)
    prob = build_grid_problem(world, beta=cg1.DEFAULT_BETA)
    raw, smooth = cg1.plan(world, smooth=False), cg1.plan(world)
    assert raw.status == smooth.status == "reached"
    c_raw = prob.line_costs(raw.path[:-1], raw.path[1:]).sum()
    c_smooth = prob.line_costs(smooth.path[:-1], smooth.path[1:]).sum()
    assert c_smooth <= c_raw + 1e-9
    assert smooth.path.shape[0] < raw.path.shape[0]


def _dense(path, step=0.05):
    out = [path[:1]]
    for a, b in zip(path[:-1], path[1:], strict=True):
        k = max(int(np.ceil(np.linalg.norm(b - a) / step)), 1)
        s = np.linspace(0, 1, k + 1)[1:, None]
        out.append(a + s * (b - a))
    return np.vstack(out)


def test_enclosed_goal_gives_no_path():
    ang = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    ring = np.c_[15 + 2.0 * np.cos(ang), 15 + 2.0 * np.sin(ang), np.full(24, 0.5)]
    world = _world(ring, goal=(15.0, 15.0))
    for planner in (astar, cg1, cg2):
        res = planner.plan(world)
        assert res.status == "no_path"
        assert not res.success


def test_wall_blocks_the_straight_line():
    world = _world(segments=[[10.0, 0.0, 10.0, 15.0]], start=(5.0, 5.0), goal=(15.0, 5.0))
    res = astar.plan(world)
    assert res.status == "reached"
    assert res.path[:, 1].max() > 15.0 + world.d_safe - 1e-9
    assert is_path_clear(res.path, world.obstacles, world.d_safe)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"beta": -1.0}, "beta"), ({"cell": 0.0}, "cell"), ({"density_scale": "log"}, "density_scale")],
)
def test_bad_options_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        cg1.plan(_world(), **kwargs)


@pytest.mark.parametrize("d_safe", [0.3, 0.5])
def test_baselines_exactly_clear_on_builtin_random_maps(d_safe):
    from rho_bench.worlds.random_map import random_world

    reached = 0
    for seed in range(5):
        world = random_world(seed, d_safe=d_safe)
        for planner in (astar, cg1, cg2):
            res = planner.plan(world)
            assert res.status in ("reached", "no_path")
            if res.status == "reached":
                reached += 1
                assert is_path_clear(res.path, world.obstacles, world.d_safe)
                assert np.allclose(res.path[[0, -1]], [world.start, world.goal])
    assert reached >= 3 * 5 - 3


def test_occupancy_matches_the_exact_clearance():
    from rho_bench.planners.grid_search import _blocked

    rng = np.random.default_rng(7)
    circles = np.c_[rng.uniform(0, 20, (12, 2)), rng.uniform(0.2, 1.5, 12)]
    segments = [
        [3.0, 3.0, 8.0, 12.0],
        [10.0, 2.0, 10.0, 2.5],
        [15.0, 15.0, 12.0, 17.0],
        [-1.0, 5.0, 21.0, 5.0],
    ]
    obs = Obstacles(circles, segments)
    grid = Grid.from_bounds(0, 20, 0, 20, 0.13)
    for thresh in (0.0, 0.37, 1.1):
        ref = obs.distance_to_points(grid.centers().reshape(-1, 2)).reshape(grid.shape) < thresh
        np.testing.assert_array_equal(_blocked(grid, obs, thresh), ref)
