"""Travel-time estimator, T_s and path metrics."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from formulations.obstacles import Obstacles
from memory.grid import DensityMap, Grid
from rho_bench.evaluation import metrics
from rho_bench.evaluation.travel_time import (
    WEIDMANN_GAMMA,
    WEIDMANN_RHO_MAX,
    TravelTimeModel,
    corridor_density,
    cut_path,
    time_saving,
    travel_time,
    travel_time_static,
)

GRID = Grid.from_bounds(0, 20, 0, 20, 0.1)
ZERO = DensityMap(GRID, GRID.zeros(), 0.0)


COARSE = Grid.from_bounds(0, 20, 0, 20, 0.25)


def blob(centre, peak=2.0, sigma=0.7, t=0.0, grid=GRID) -> DensityMap:
    xy = grid.centers()
    v = peak * np.exp(-np.sum((xy - np.asarray(centre)) ** 2, axis=-1) / (2 * sigma**2))
    return DensityMap(grid, v, t)


def test_weidmann_speed():
    m = TravelTimeModel(v0=1.2)
    assert m.speed(0.0) == pytest.approx(1.2)
    expected = 1.2 * (1 - np.exp(-WEIDMANN_GAMMA * (1 / 1.0 - 1 / WEIDMANN_RHO_MAX)))
    assert m.speed(1.0) == pytest.approx(expected)
    rho = np.linspace(0, 8, 200)
    v = m.speed(rho)
    assert np.all(np.diff(v) <= 1e-12)
    assert np.all(v[rho >= WEIDMANN_RHO_MAX] == m.v_min)
    assert np.all(v >= m.v_min)
    with pytest.raises(ValueError, match="rho"):
        m.speed(-0.1)
    with pytest.raises(ValueError, match="v_min"):
        TravelTimeModel(v0=0.5, v_min=1.0)
    with pytest.raises(ValueError, match="gamma"):
        TravelTimeModel(gamma=0.0)


def test_cut_path_pieces():
    path = np.array([[1.0, 1.0], [4.5, 1.0], [4.5, 1.0], [4.5, 1.3], [8.0, 5.0]])
    a, b = cut_path(path, 1.0)
    ell = np.linalg.norm(b - a, axis=1)
    assert np.all(ell <= 1.0 + 1e-12) and np.all(ell > 0)
    assert ell.sum() == pytest.approx(metrics.path_length(path))
    np.testing.assert_allclose(a[1:], b[:-1], atol=1e-12)
    np.testing.assert_allclose(a[0], path[0])
    np.testing.assert_allclose(b[-1], path[-1])


def test_corridor_density_uniform_and_outside():
    uni = DensityMap(GRID, np.full(GRID.shape, 0.8), 0.0)
    a, b = cut_path(np.array([[2.0, 2.0], [15.0, 9.0]]), 1.0)
    np.testing.assert_allclose(corridor_density(a, b, uni), 0.8)
    # Along the map's edge, half the corridor is off the map where there are no people.
    a, b = cut_path(np.array([[2.0, 0.0], [10.0, 0.0]]), 1.0)
    np.testing.assert_allclose(corridor_density(a, b, uni), 0.4)


def test_empty_crowd_gives_length_over_v0():
    path = np.array([[1.0, 1.0], [7.0, 3.0], [7.5, 12.0], [19.0, 19.0]])
    model = TravelTimeModel(v0=0.8)
    length = metrics.path_length(path)
    tt = travel_time(path, lambda t: ZERO, 0.0, model)
    assert tt.total_s == pytest.approx(length / 0.8)
    assert tt.free_s == pytest.approx(length / 0.8)
    assert travel_time_static(path, ZERO, model).total_s == pytest.approx(length / 0.8)


def test_people_on_the_path_slow_the_robot():
    path = np.array([[2.0, 10.0], [18.0, 10.0]])
    free = 16.0
    assert travel_time_static(path, blob((10, 10))).total_s > free + 1.0
    assert travel_time_static(path, blob((10, 16))).total_s == pytest.approx(free, rel=1e-6)


def test_space_time_reads_the_crowd_when_the_robot_gets_there():
    # Robot at 1 m/s along y = 10 from x = 2 reaches x = 10 at t = 8 s.
    path = np.array([[2.0, 10.0], [18.0, 10.0]])

    def truth_passing(t):  # the blob sits at x = 10 only during t in [7, 9]
        return blob((10, 10), t=t) if 7.0 <= t <= 9.0 else ZERO.with_values(GRID.zeros(), t)

    def truth_elsewhere(t):  # the same blob at x = 16 during t in [7, 9]: gone by t = 14
        return blob((16, 10), t=t) if 7.0 <= t <= 9.0 else ZERO.with_values(GRID.zeros(), t)

    assert travel_time(path, truth_passing, 0.0).total_s > 17.0
    assert travel_time(path, truth_elsewhere, 0.0).total_s == pytest.approx(16.0)
    # Departing 10 s later misses the blob.
    assert travel_time(path, truth_passing, 10.0).total_s == pytest.approx(16.0)
    # Rounding arrival times to 0.5 s changes little here.
    assert travel_time(path, truth_passing, 0.0, time_step=0.5).total_s == pytest.approx(
        travel_time(path, truth_passing, 0.0).total_s, rel=0.1
    )


points = st.tuples(st.floats(0.5, 19.5), st.floats(0.5, 19.5))


@settings(max_examples=20, deadline=None)
@given(
    path=st.lists(points, min_size=2, max_size=5),
    base=st.lists(st.tuples(points, st.floats(0.0, 3.0)), max_size=3),
    added=st.lists(st.tuples(points, st.floats(0.01, 4.0)), min_size=1, max_size=3),
    on_path=st.floats(0.0, 1.0),
)
def test_adding_people_never_shortens_the_travel_time(path, base, added, on_path):
    p = np.asarray(path)
    # One added blob is put on the path itself, at a fraction of its first segment.
    added = [*added, (tuple(p[0] + on_path * (p[1] - p[0])), 2.0)]

    def field(blobs, t):
        v = COARSE.zeros()
        for c, peak in blobs:
            v = v + blob(c, peak, grid=COARSE).values
        return DensityMap(COARSE, v, t)

    def truth_base(t):
        return field([(c, peak * (1 + 0.5 * np.sin(t))) for c, peak in base], t)

    def truth_more(t):
        return field([(c, peak * (1 + 0.5 * np.sin(t))) for c, peak in base] + added, t)

    t_base = travel_time(p, truth_base, 0.0, time_step=0.5).total_s
    t_more = travel_time(p, truth_more, 0.0, time_step=0.5).total_s
    assert t_more >= t_base - 1e-9
    s_base = travel_time_static(p, truth_base(0.0)).total_s
    s_more = travel_time_static(p, truth_more(0.0)).total_s
    assert s_more >= s_base - 1e-9
    if metrics.path_length(p) > 0.5:
        assert s_more > s_base  # the blob put on the path always counts


def test_time_saving_as_defined():
    assert time_saving(100.0, 80.0) == pytest.approx(0.2)
    assert time_saving(100.0, 120.0) == pytest.approx(-0.2)
    np.testing.assert_allclose(time_saving([118.52, 212.22], [88.28, 111.59]), [0.2551, 0.4742], atol=1e-4)
    with pytest.raises(ValueError, match="t_ben"):
        time_saving(0.0, 1.0)
    with pytest.raises(ValueError, match="t_rho"):
        time_saving(1.0, float("nan"))


def test_path_metrics():
    path = np.array([[1.0, 1.0], [5.0, 1.0], [5.0, 4.0]])
    obs = Obstacles([[3.0, 3.0, 1.0]])
    assert metrics.path_length(path) == pytest.approx(7.0)
    assert metrics.max_turn_angle(path) == pytest.approx(90.0)
    assert metrics.max_turn_angle(path[:2]) == 0.0
    assert metrics.min_clearance(path, obs) == pytest.approx(1.0)
    goal = path[-1]
    d = np.linalg.norm(metrics.resample(path, 0.5) - goal, axis=1)
    assert metrics.eq31_cost(path, goal, ZERO) == pytest.approx(d.sum())
    uni = DensityMap(GRID, np.full(GRID.shape, 0.5), 0.0)
    assert metrics.eq31_cost(path, goal, uni, alpha=2.0) == pytest.approx(3 * d.sum())
    assert metrics.density_integral(path, uni) == pytest.approx(3.5)
    m = metrics.path_metrics(path, status="reached", goal=goal, obstacles=obs, d_safe=0.3, density=uni)
    assert m["success"] is True and m["min_clearance_m"] == pytest.approx(1.0)
    assert not metrics.is_success(path, "reached", goal, obs, d_safe=1.5)
    assert not metrics.is_success(path, "stalled", goal, obs, d_safe=0.3)
    assert not metrics.is_success(path[:2], "reached", goal, obs, d_safe=0.3)
    with pytest.raises(ValueError, match="path"):
        metrics.path_length(np.zeros((3, 3)))
