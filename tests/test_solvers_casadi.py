"""CasADi back-ends: exact density reproduction, numpy/CasADi cost agreement, solves, warm start."""

import casadi as ca
import numpy as np
import pytest

from formulations import CONSTRAINT_GROUPS, Params, Shape, SubProblem
from memory import DensityMap, Grid
from solvers.casadi.backend import backends, map_status
from solvers.casadi.density import CasadiDensity
from solvers.casadi.nlp import CasadiNLP


def _points(sd, rng, k=60):
    """Random points inside and outside the clamp box, plus its corners and edges."""
    inside = rng.uniform(sd.lower, sd.upper, size=(k, 2))
    outside = rng.uniform(sd.lower - 2.0, sd.upper + 2.0, size=(k, 2))
    lo, hi = sd.lower, sd.upper
    special = np.array([lo, hi, [lo[0], hi[1]], [hi[0], lo[1]], [lo[0] - 1, 0.5 * (lo[1] + hi[1])]])
    return np.concatenate([inside, outside, special])


@pytest.mark.parametrize(
    ("mode", "shape"),
    [("gather", (4, 4)), ("gather", (7, 11)), ("gather", (60, 50)), ("bspline", (4, 4)), ("bspline", (9, 6))],
)
def test_density_values_and_gradients_match_numpy(mode, shape):
    rng = np.random.default_rng(sum(shape))
    g = Grid((-3.0, 1.5), 0.4, shape)
    dm = DensityMap(g, rng.random(shape) * 3.0)
    # casadi.bspline builds one node per point: fewer points keep its graph small
    pts = _points(dm.spline_data(), rng, k=60 if mode == "gather" else 15)
    cd = CasadiDensity(g, mode)
    v, grad = cd.evaluate(dm, pts)
    np.testing.assert_allclose(v, dm.value(pts), rtol=0, atol=1e-9)
    np.testing.assert_allclose(grad, dm.gradient(pts), rtol=0, atol=1e-9)
    # a second map on the same compiled evaluator (coefficients are a parameter, knots are not)
    dm2 = dm.with_values(rng.random(shape))
    v2, grad2 = cd.evaluate(dm2, pts)
    np.testing.assert_allclose(v2, dm2.value(pts), rtol=0, atol=1e-9)
    np.testing.assert_allclose(grad2, dm2.gradient(pts), rtol=0, atol=1e-9)


def test_density_rejects_a_map_on_another_grid():
    cd = CasadiDensity(Grid((0.0, 0.0), 1.0, (6, 6)))
    other = DensityMap(Grid((0.0, 0.0), 0.5, (6, 6)), np.ones((6, 6)))
    with pytest.raises(ValueError, match="density"):
        cd.coefficients(other)
    with pytest.raises(ValueError, match="mode"):
        CasadiDensity(Grid((0.0, 0.0), 1.0, (6, 6)), mode="linear")


# ---- the NLP: numpy and CasADi evaluate the same expressions ----------------------------------
def _scenario(seed, n=8, m=6, cell=0.4, near_goal=False):
    """A seeded sub-problem on a 20 m map: shape, params and an obstacle-free start."""
    rng = np.random.default_rng(seed)
    g = Grid((0.0, 0.0), cell, (int(20 / cell), int(20 / cell)))
    xs, ys = g.x_centers, g.y_centers
    v = np.zeros(g.shape)
    for _ in range(3):
        cx, cy, s = rng.uniform(4, 16), rng.uniform(4, 16), rng.uniform(1.2, 2.5)
        v += np.exp(-((ys[:, None] - cy) ** 2 + (xs[None, :] - cx) ** 2) / (2 * s * s))
    dm = DensityMap(g, v).scaled_to_max()
    start = rng.uniform(2, 18, 2)
    goal = start + (0.7 if near_goal else 8.0) * np.array([np.cos(a := rng.uniform(0, 2 * np.pi)), np.sin(a)])
    circles = []
    while len(circles) < m:
        c = np.append(rng.uniform(start - 5, start + 5), rng.uniform(0.3, 0.8))
        if np.hypot(*(c[:2] - start)) > c[2] + 0.3 + 0.2 and np.hypot(*(c[:2] - goal)) > c[2] + 0.3 + 0.2:
            circles.append(c)
    sp = SubProblem(Shape(n, m, g))
    params = Params(
        start=start,
        goal=goal,
        d_e2g=float(np.hypot(*(goal - start))),
        alpha=0.5,
        d_I=0.5,
        d_l=3.5,
        d_r=1.0,
        d_safe=0.3,
        circles=np.array(circles),
        density=dm,
        n=n,
    )
    return sp, params


@pytest.mark.parametrize(("mode", "window_m"), [("gather", 6.0), ("gather", None), ("bspline", None)])
def test_numpy_cost_and_constraints_equal_casadi_evaluation(mode, window_m):
    """Issue 3: numpy cost equals CasADi's evaluation of the same point to 1e-9 (and constraints),
    with the coefficient window, the whole grid, and casadi.bspline."""
    sp, params = _scenario(3)
    nlp = CasadiNLP(sp, density_mode=mode, reach=window_m)
    assert (nlp.window is not None) == (window_m is not None)
    pr = nlp.problem
    f = ca.Function("f", [pr["x"], pr["p"]], [pr["f"], pr["g"]])
    rng = np.random.default_rng(4)
    for _ in range(5):
        # waypoints inside the box start ± length_max, where the window is exact
        x = np.concatenate([params.start + rng.uniform(-3.4, 3.4, 2) for _ in range(sp.n - 1)])
        fv, gv = f(x, nlp.p_value(params))
        assert abs(float(fv) - sp.cost(x, params)) <= 1e-9 * max(1.0, abs(sp.cost(x, params)))
        g_np = np.concatenate([sp.constraint_values(x, params)[k] for k in CONSTRAINT_GROUPS])
        np.testing.assert_allclose(np.asarray(gv).ravel(), g_np, rtol=1e-12, atol=1e-9)


def test_hand_built_derivatives_match_numpy():
    sp, params = _scenario(5)
    nlp = CasadiNLP(sp, reach=6.0)
    d = nlp.derivatives["ipopt"]
    rng = np.random.default_rng(6)
    p = nlp.p_value(params)
    for _ in range(5):
        x = np.concatenate([params.start + rng.uniform(-3.4, 3.4, 2) for _ in range(sp.n - 1)])
        _, grad = d["grad_f"](x, p)
        np.testing.assert_allclose(np.asarray(grad).ravel(), sp.cost_grad(x, params), rtol=1e-9, atol=1e-9)
        _, jac = d["jac_g"](x, p)
        jn = sp.constraint_jacobians(x, params)
        J_np = np.vstack([jn[k] for k in CONSTRAINT_GROUPS])
        np.testing.assert_allclose(np.asarray(ca.densify(jac)), J_np, rtol=1e-9, atol=1e-8)


# ---- solving --------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def compiled():
    """Both back-ends compiled once for the shape of :func:`_scenario`."""
    sp, _ = _scenario(0)
    return {name: factory().compile(sp) for name, factory in backends().items()}


def test_backends_are_listed():
    assert set(backends()) == {"casadi-ipopt", "casadi-sqp"}
    assert map_status("Solve_Succeeded", True) == ("optimal", False)
    assert map_status("Maximum_Iterations_Exceeded", False) == ("max_iterations", True)
    assert map_status("Maximum_WallTime_Exceeded", False) == ("timeout", True)
    assert map_status("Maximum_CpuTime_Exceeded", False) == ("timeout", True)
    assert map_status("Infeasible_Problem_Detected", False) == ("infeasible", False)
    assert map_status("Invalid_Number_Detected", False) == ("solver_error", False)


@pytest.mark.parametrize("seed", range(4))
def test_backends_solve_feasibly_and_agree(compiled, seed):
    sp, params = _scenario(seed)
    costs = {}
    for name, comp in compiled.items():
        sol = comp.solve(params)
        assert sol.success, (name, sol.status, sol.message, sol.violation)
        assert sp.is_feasible(sol.x, params)
        # the solver's own objective is the numpy cost of the point it returned
        assert abs(comp.last_objective - sol.cost) <= 1e-9 * max(1.0, abs(sol.cost))
        assert sol.iterations > 0 and sol.solve_time_s > 0 and comp.build_time_s > 0
        costs[name] = sol.cost
    lo, hi = min(costs.values()), max(costs.values())
    assert hi - lo <= 0.01 * lo, costs


def test_window_grows_when_the_length_bound_does(compiled):
    sp, params = _scenario(4)
    comp = backends()["casadi-sqp"](window_m=2.0).compile(sp)
    small = comp.solve(params)  # length_max 3.5 m > 2 m: rebuilt with a larger window
    assert small.success and "rebuilt" in small.message and comp.nlp.reach >= 3.5
    full = backends()["casadi-sqp"](window_m=None).compile(sp).solve(params)
    assert abs(small.cost - full.cost) <= 1e-6 * full.cost


def test_near_goal_subproblem_is_solved(compiled):
    sp, params = _scenario(7, near_goal=True)
    assert params.near_goal
    for name, comp in compiled.items():
        sol = comp.solve(params, warm_start=sp.initial_guess(params))
        assert sol.success, (name, sol.status, sol.message)


@pytest.mark.parametrize("name", ["casadi-ipopt", "casadi-sqp"])
def test_warm_start_reduces_iterations(name):
    """Receding-horizon re-solves (start moved to wp_2, previous path shifted by one waypoint) need
    fewer iterations warm (primal + shifted multipliers) than cold from the initial guess, summed
    over 3 seeded problems × 3 steps. (Single steps can go the other way.)"""
    warm_iters = cold_iters = 0
    sp, _ = _scenario(0)  # every seed has the same shape
    warm_c = backends()[name]().compile(sp)
    cold_c = backends()[name]().compile(sp)
    for seed in range(3):
        sp, params = _scenario(seed)
        sol = warm_c.solve(params)  # cold (no warm start): resets the stored multipliers
        assert sol.success
        for _ in range(3):
            nxt = Params(**{**vars(params), "start": sol.waypoints[1].copy()})
            shifted = np.concatenate([sol.x[2:], sol.x[-2:]])
            w = warm_c.solve(nxt, warm_start=shifted)
            c = cold_c.solve(nxt)
            assert w.success and c.success
            assert abs(w.cost - c.cost) <= 0.01 * c.cost
            warm_iters += w.iterations
            cold_iters += c.iterations
            sol, params = w, nxt
    assert warm_iters < cold_iters, (warm_iters, cold_iters)


def test_solver_exception_becomes_error_status(compiled):
    sp, params = _scenario(2)
    comp = backends()["casadi-ipopt"]().compile(sp)

    def boom(**_):
        raise RuntimeError("simulated solver crash")

    comp._cold = boom
    sol = comp.solve(params)
    assert sol.status == "solver_error" and not sol.success
    assert "simulated solver crash" in sol.message


def test_bad_params_raise_value_error(compiled):
    sp, params = _scenario(0)
    other = DensityMap(Grid((0.0, 0.0), 0.5, (40, 40)), np.ones((40, 40)))
    with pytest.raises(ValueError, match="density"):
        compiled["casadi-ipopt"].solve(Params(**{**vars(params), "density": other}))


@pytest.mark.parametrize("convexify", ["eigen-clip", "regularize"])
def test_casadi_own_convexification_is_a_variant_that_never_crashes(convexify):
    """``convexify`` other than ``"callback"``: sqpmethod's own ``convexify_strategy`` on the
    unclipped exact Hessian (no Python callback in the graph). Each solve either ends at the
    callback's optimum or reports a failure status with its message (CasADi 3.8.2's eigen-clip
    aborts on some sub-problems, see ``CasadiOptions.convexify``); it never raises."""
    solved = 0
    for seed in range(4):
        sp, params = _scenario(seed)
        own = backends()["casadi-sqp"](convexify=convexify, fallback=False).compile(sp)
        assert own.nlp._hessian_clip is False
        sol = own.solve(params)
        ref = backends()["casadi-sqp"](fallback=False).compile(sp).solve(params)
        assert ref.success
        if sol.success:
            assert sp.is_feasible(sol.x, params)
            assert abs(sol.cost - ref.cost) <= 0.02 * ref.cost
            solved += 1
        else:
            assert sol.status in ("solver_error", "max_iterations", "infeasible") and sol.message
    assert solved >= 2


def test_convexify_is_checked_and_sqp_only():
    with pytest.raises(ValueError, match="convexify"):
        backends()["casadi-sqp"](convexify="clip-harder")
    with pytest.raises(ValueError, match="do not apply"):
        backends()["casadi-ipopt"](convexify="eigen-clip")
