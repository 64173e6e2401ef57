"""``rho-guided`` (RHO aiming along a guide route), the map bounds box, and sub-problems given only
the circles within reach."""

from __future__ import annotations

import numpy as np
import pytest

from formulations import Obstacles, is_path_clear
from formulations.obstacles import outside_bounds
from memory.grid import DensityMap, Grid
from rho_bench.planners import RHOConfig
from rho_bench.planners.guide import GuideRoute
from rho_bench.planners.registry import PLANNERS, run_planner
from rho_bench.worlds import World
from rho_bench.worlds.random_map import random_world

BACKENDS = ("qp-daqp", "casadi-sqp", "cvxpy-clarabel")


def _blob_world(sigma: float = 1.5, peak: float = 3.0) -> World:
    """A 20 m room with one crowd patch straddling the straight start–goal line."""
    grid = Grid.from_bounds(0.0, 20.0, 0.0, 20.0, 0.1)
    X, Y = np.meshgrid(grid.x_centers, grid.y_centers)
    rho = peak * np.exp(-((X - 10.0) ** 2 + (Y - 10.2) ** 2) / (2 * sigma**2))
    return World(Obstacles(), DensityMap(grid, rho), np.array([2.0, 10.0]), np.array([18.0, 10.0]), 0.3)


def _mean_along(path: np.ndarray, dens: DensityMap) -> float:
    pairs = zip(path[:-1], path[1:], strict=True)
    pts = np.concatenate([np.linspace(a, b, 20, endpoint=False) for a, b in pairs])
    return float(dens.value(pts).mean())


def test_rho_guided_is_registered_with_ppum():
    kind = PLANNERS.get("rho-guided")
    assert kind.takes_backend and kind.memory == "ppum"


@pytest.mark.parametrize("backend", BACKENDS)
def test_guided_goes_around_a_patch_the_paper_form_walks_into(backend):
    w = _blob_world()
    pure = run_planner("rho", w, backend)
    guided = run_planner("rho-guided", w, backend)
    assert guided.status == "reached" and guided.planner == "rho-guided"
    assert is_path_clear(guided.path, w.obstacles, w.d_safe)
    # the patch peaks at 3 /m² on the line; the route around it keeps far below the paper form's path
    assert _mean_along(guided.path, w.density) < 0.5 * _mean_along(pure.path, w.density)
    assert _mean_along(guided.path, w.density) < 0.3


def test_guide_route_carrot_is_visible_and_advances():
    walls = Obstacles(segments=[[10.0, 0.0, 10.0, 15.0]])  # a wall with a gap at the top
    grid = Grid.from_bounds(0.0, 20.0, 0.0, 20.0, 0.1)
    w = World(walls, DensityMap(grid, np.zeros(grid.shape)), np.array([5.0, 5.0]), np.array([15.0, 5.0]), 0.3)
    r = run_planner("rho-guided", w, "qp-daqp")
    assert r.status == "reached"
    assert is_path_clear(r.path, w.obstacles, w.d_safe)
    assert r.path[:, 1].max() > 15.0  # it went round the wall's end
    route = GuideRoute.of(np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]]))
    assert route.length == pytest.approx(20.0)
    q = route.carrot(np.array([1.0, 0.0]), World(Obstacles(), DensityMap(grid, np.zeros(grid.shape)),
                                                 np.array([1.0, 1.0]), np.array([2.0, 2.0]), 0.3), 4.0)
    assert q == pytest.approx([5.0, 0.0])
    assert route.progress == pytest.approx(1.0)
    with pytest.raises(ValueError, match="guide route"):
        GuideRoute.of(np.array([[0.0, 0.0]]))


@pytest.mark.parametrize("backend", BACKENDS + ("casadi-ipopt",))
def test_paths_stay_inside_the_map_from_a_border_start(backend):
    w = random_world(4)
    w = World(w.obstacles, w.density, np.array([0.0, 0.0]), np.array([20.0, 3.0]), w.d_safe)
    r = run_planner("rho", w, backend)
    assert r.status == "reached", r.message
    assert outside_bounds(r.path, w.bounds) <= 1e-6


def test_sub_problems_get_only_the_circles_in_reach():
    w = random_world(1, n_obstacles=40, radius=(0.2, 0.4))
    full = run_planner("rho", w, "qp-daqp", max_circles=1000)
    local = run_planner("rho", w, "qp-daqp", max_circles=8)
    assert full.status == local.status == "reached"
    assert full.path.shape == local.path.shape and np.abs(full.path - local.path).max() <= 1e-6


@pytest.mark.parametrize(
    "key, value, match",
    [("guide", "homotopy", "guide"), ("guide_beta", -1.0, "guide_beta"), ("max_circles", 0, "max_circles"),
     ("guide_lookahead", 0.0, "guide_lookahead")],
)
def test_guide_options_are_validated(key, value, match):
    with pytest.raises(ValueError, match=match):
        RHOConfig(**{key: value})
    with pytest.raises(ValueError, match="guide"):
        run_planner("rho-guided", _blob_world(), "qp-daqp", guide="none")
