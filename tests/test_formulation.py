"""The sub-problem formulation: values, gradients, exact judge, validation, the fast field."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from formulations import CONSTRAINT_GROUPS, Params, Shape, SubProblem, expressions
from formulations.field import SplineField
from formulations.obstacles import point_segment_distance
from memory.grid import DensityMap, Grid

GRID = Grid((0.0, 0.0), 0.25, (40, 40))  # 10 m × 10 m


def _density(seed: int = 0) -> DensityMap:
    rng = np.random.default_rng(seed)
    C = GRID.centers()
    v = np.zeros(GRID.shape)
    for _ in range(3):
        c = rng.uniform(2, 8, 2)
        v += np.exp(-((C[..., 0] - c[0]) ** 2 + (C[..., 1] - c[1]) ** 2) / 2.0)
    return DensityMap(GRID, v / v.max())


def _params(n: int = 6, **kw) -> Params:
    base = dict(
        start=[1.0, 1.0],
        goal=[9.0, 8.0],
        d_e2g=10.0,
        alpha=0.5,
        d_I=0.6,
        d_l=3.0,
        d_r=1.0,
        d_safe=0.2,
        circles=[[4.0, 3.5, 0.6], [6.0, 6.0, 0.8], [2.5, 5.0, 0.4]],
        density=_density(),
        n=n,
    )
    base.update(kw)
    return Params(**base)


SP = SubProblem(Shape(6, 3, GRID))


def _fd(f, x, h=1e-6):
    cols = []
    for e in np.eye(x.size):
        cols.append((np.asarray(f(x + h * e)) - np.asarray(f(x - h * e))) / (2 * h))
    return np.stack(cols, axis=-1)


@pytest.mark.parametrize("seed", range(5))
def test_cost_gradient_matches_finite_differences(seed):
    p = _params()
    x = SP.initial_guess(p) + np.random.default_rng(seed).normal(0, 0.2, SP.nx)
    g = SP.cost_grad(x, p)
    fd = _fd(lambda z: SP.cost(z, p), x)
    np.testing.assert_allclose(g, fd, atol=1e-6)


@pytest.mark.parametrize("seed", range(5))
def test_constraint_jacobians_match_finite_differences(seed):
    p = _params()
    x = SP.initial_guess(p) + np.random.default_rng(seed).normal(0, 0.3, SP.nx)
    J = SP.constraint_jacobians(x, p)
    vals = SP.constraint_values(x, p)
    assert tuple(vals) == CONSTRAINT_GROUPS
    for name in CONSTRAINT_GROUPS:
        fd = _fd(lambda z, name=name: SP.constraint_values(z, p)[name], x)
        assert J[name].shape == (SP.constraint_sizes()[name], SP.nx) == fd.shape
        np.testing.assert_allclose(J[name], fd, atol=1e-5, err_msg=name)


def test_cost_is_eq31():
    p = _params()
    x = SP.initial_guess(p)
    W = SP.waypoints(x, p)
    direct = np.linalg.norm(W - p.goal, axis=1).sum() + p.alpha * p.d_e2g * p.density.value(W).sum()
    assert SP.cost(x, p) == pytest.approx(direct, abs=SP.n * expressions.GOAL_EPS)


def test_violation_is_exact_segment_clearance():
    p = _params(circles=[[5.0, 1.0, 0.5], [9.0, 9.0, 0.1], [9.0, 1.0, 0.1]], d_I=7.0, d_l=11.0)
    # wp_2 and later waypoints are 1.5 m clear of the first circle, but segment 1 runs through it
    x = np.array([[7.0, 1.0], [7.0, 2.0], [7.0, 3.0], [7.0, 4.0], [7.0, 5.0]]).reshape(-1)
    pts = SP.constraint_values(x, p)["point"]
    assert np.all(pts <= 0)  # every waypoint clear
    assert SP.violation(x, p) == pytest.approx(0.5 + 0.2)  # centre on the segment: R = r + d_safe
    assert not SP.is_feasible(x, p)
    seg = SP.constraint_values(x, p)["segment"].reshape(SP.n - 1, SP.m)
    assert seg[0, 0] == pytest.approx(0.7**2)


def test_step_and_length_bounds_shrink_near_goal():
    p = _params(d_e2g=0.8)
    assert p.near_goal and p.step_max == pytest.approx(0.6 / 6) and p.length_max == 0.8
    far = _params(d_e2g=5.0)
    assert far.step_max == 0.6 and far.length_max == 3.0
    x = SP.initial_guess(far)
    assert SP.is_feasible(x, far) and not SP.is_feasible(x, p)
    assert SP.violations(x, p)["step"].max() == pytest.approx(0.6 - 0.1, abs=1e-6)


@pytest.mark.parametrize("seed", range(20))
def test_initial_guess_is_feasible(seed):
    rng = np.random.default_rng(seed)
    circles = np.c_[rng.uniform(1.5, 9, (3, 2)), rng.uniform(0.3, 1.0, 3)]
    start = np.array([0.5, 0.5])
    p = _params(circles=circles, start=start, goal=rng.uniform(5, 9.5, 2))
    if np.any(np.linalg.norm(circles[:, :2] - start, axis=1) < circles[:, 2] + p.d_safe):
        pytest.skip("start drawn inside an obstacle")
    x = SP.initial_guess(p)
    assert SP.is_feasible(x, p), SP.violations(x, p)


def test_initial_guess_goes_around_an_obstacle_in_the_way():
    p = _params(start=[1.0, 5.0], goal=[9.0, 5.0], circles=[[2.5, 5.0, 0.5], [9, 9, 0.1], [9, 1, 0.1]])
    x = SP.initial_guess(p)
    W = SP.waypoints(x, p)
    assert SP.is_feasible(x, p)
    assert W[-1, 0] > 3.0  # got past the obstacle, not stuck in front of it


def test_expressions_over_ops_equal_subproblem():
    p = _params()
    x = SP.initial_guess(p) + 0.1
    X, Y = expressions.split_waypoints(x, p.start)
    assert np.allclose(np.stack([X, Y], 1), SP.waypoints(x, p))
    c = p.circles
    seg = expressions.segment_clearance_constraint(X, Y, c[:, 0], c[:, 1], p.clearance, SP.m)
    assert np.allclose(seg.reshape(-1), SP.constraint_values(x, p)["segment"])


# ---- validation ------------------------------------------------------------------------------
def test_shape_rejects_n_below_two():
    with pytest.raises(ValueError, match="n: "):
        Shape(1, 3, GRID)


@pytest.mark.parametrize("name", ["d_I", "d_l", "d_r"])
def test_non_positive_bound_is_named(name):
    with pytest.raises(ValueError, match=name):
        SP.validate(_params(**{name: 0.0}))


def test_bad_obstacle_is_named():
    with pytest.raises(ValueError, match="obstacle 1"):
        SP.validate(_params(circles=[[4, 4, 0.5], [5, 5, -0.1], [1, 9, 0.2]]))
    with pytest.raises(ValueError, match="circles"):
        SP.validate(_params(circles=[[4, 4, 0.5]]))


def test_nan_in_density_is_named():
    p = _params()
    bad = p.density.values.copy()
    bad[3, 4] = np.nan
    d = DensityMap(GRID, np.zeros(GRID.shape))
    object.__setattr__(d, "values", bad)  # bypass DensityMap's own check, as a corrupt memory would
    with pytest.raises(ValueError, match="density"):
        SP.validate(dataclasses.replace(p, density=d))
    with pytest.raises(ValueError, match="values"):
        DensityMap(GRID, bad)


def test_density_on_other_grid_is_rejected():
    other = DensityMap(Grid((0, 0), 0.5, (20, 20)), np.zeros((20, 20)))
    with pytest.raises(ValueError, match="density: grid"):
        SP.validate(_params(density=other))


def test_params_n_must_match_shape():
    with pytest.raises(ValueError, match="n: params"):
        SP.validate(_params(n=7))


# ---- the fast field ----------------------------------------------------------------------------
def test_spline_field_equals_density_map():
    d = _density(3)
    f = SplineField.of(d)
    assert SplineField.of(d) is f
    pts = np.random.default_rng(0).uniform(-1, 11, (500, 2))  # inside and outside the clamp box
    v, g, H = f.derivatives(pts)
    v0, g0, H0 = d.derivatives(pts)
    np.testing.assert_allclose(v, d.value(pts), atol=1e-12)
    np.testing.assert_allclose(g, d.gradient(pts), atol=1e-11)
    np.testing.assert_allclose(H, H0, atol=1e-9)
    np.testing.assert_allclose(f.value_gradient(pts)[1], g0, atol=1e-11)


def test_density_hessian_matches_finite_differences():
    d = _density(1)
    p = np.random.default_rng(1).uniform(2, 8, (20, 2))
    h = 1e-5
    _, _, H = d.derivatives(p)
    for a in range(2):
        e = np.zeros(2)
        e[a] = h
        fd = (d.gradient(p + e) - d.gradient(p - e)) / (2 * h)
        np.testing.assert_allclose(H[:, :, a], fd, atol=1e-4)


def test_violation_is_exactly_the_largest_entry_of_violations():
    """``violation`` computes the groups' maxima without building them: the same float."""
    from rho_bench.worlds.random_map import random_world

    rng = np.random.default_rng(0)
    density = random_world(0).density
    for trial in range(300):
        m = int(rng.integers(0, 12))
        c = np.column_stack([rng.uniform(0, 20, (m, 2)), rng.uniform(0.1, 1, m)])
        p = Params(
            start=rng.uniform(1, 19, 2),
            goal=rng.uniform(1, 19, 2),
            d_e2g=float(rng.uniform(0.5, 20)),
            alpha=0.3,
            d_I=0.5,
            d_l=4.5,
            d_r=1.0,
            d_safe=0.1,
            circles=c,
            density=density,
            n=10,
            bounds=None if trial % 3 == 0 else np.array([0.0, 20.0, 0.0, 20.0]),
        )
        sp = SubProblem(Shape(10, m, density.grid))
        x = rng.uniform(-1, 21, 18)
        if trial % 7 == 0:
            x[2:4] = x[0:2]  # a zero-length segment
        groups = sp.violations(x, p)
        # the clearance group is point_segment_distance's numbers, written out by coordinates
        W = sp.waypoints(x, p)
        dist = point_segment_distance(c[None, :, :2], W[:-1, None, :], W[1:, None, :])
        assert np.array_equal(groups["clearance"], p.clearance[None, :] - dist)
        largest = max(max(float(np.max(a)) if a.size else -np.inf for a in groups.values()), 0.0)
        assert sp.violation(x, p) == largest
        assert sp.evaluate(x, p) == (sp.cost(x, p), largest)
        # judged against a subset of the circles (the CVXPY family's local check), even none
        sub = dataclasses.replace(p, circles=c[: trial % 3])
        groups = sp.violations(x, sub)
        largest = max(max(float(np.max(a)) if a.size else -np.inf for a in groups.values()), 0.0)
        assert sp.evaluate(x, sub) == (sp.cost(x, sub), largest)
