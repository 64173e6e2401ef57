"""The receding-horizon planner: full plans on Case-2-like maps, statuses, bad input."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import solvers
from formulations import Obstacles, is_path_clear
from memory.grid import DensityMap
from rho_bench.evaluation.metrics import weighted_length
from rho_bench.planners import PlanResult, RHOConfig, RHOPlanner, plan_rho
from rho_bench.worlds import World
from rho_bench.worlds.random_map import random_world

#: One representative solver per back-end family (each family is a dependency: it must load).
FAMILY_REPRESENTATIVES = ("qp-daqp", "casadi-ipopt", "cvxpy-clarabel")
N_MAPS = 30


@pytest.mark.parametrize("name", FAMILY_REPRESENTATIVES)
def test_family_reaches_goal_on_30_maps(name):
    assert name in solvers.available(), f"{name} did not load: {solvers.load_errors()}"
    planner = RHOPlanner(name)
    reached = 0
    failures = []
    for seed in range(N_MAPS):
        world = random_world(seed)
        r = planner.plan(world)
        assert isinstance(r, PlanResult) and r.backend == name
        assert len(r.iterations) >= 1
        if r.status == "reached":
            # 'reached' means: ends at the goal and the exact check passes on the whole path
            assert np.allclose(r.path[0], world.start) and np.allclose(r.path[-1], world.goal)
            assert is_path_clear(r.path, world.obstacles, world.d_safe)
            reached += 1
        else:
            failures.append((seed, r.status, r.message))
    assert reached >= 0.95 * N_MAPS, failures


def test_plan_is_deterministic_and_avoids_the_crowd():
    w = random_world(3)
    a = plan_rho(w, "qp-daqp")
    b = plan_rho(w, "qp-daqp")
    assert a.success and np.array_equal(a.path, b.path)
    blind = plan_rho(w, "qp-daqp", RHOConfig(alpha=0.0))
    assert blind.success
    # weighting the crowd trades length for less exposure
    assert (
        weighted_length(a.path, w.density, 1.0) - a.length_m
        < weighted_length(blind.path, w.density, 1.0) - blind.length_m
    )


def test_one_planner_plans_the_same_world_twice_alike():
    """The multipliers a back-end carries from solve to solve are forgotten when a plan starts."""
    for name in ("qp-daqp", "casadi-sqp"):
        p = RHOPlanner(name)
        w = random_world(2)
        a = p.plan(w)
        p.plan(random_world(4))  # another plan in between changes nothing either
        b = p.plan(w)
        assert a.status == b.status == "reached"
        assert np.array_equal(a.path, b.path), name


def test_iteration_records_and_timings():
    r = plan_rho(random_world(5), "qp-daqp")
    assert r.success
    d = [it.d_e2g for it in r.iterations]
    assert d[-1] <= RHOConfig().d_s and d[0] > d[-1]
    assert all(it.solve_time_s > 0 and it.iterations >= 1 for it in r.iterations)
    assert r.plan_time_s >= sum(it.solve_time_s for it in r.iterations)
    steps = np.linalg.norm(np.diff(r.path, axis=0), axis=1)
    assert np.all(steps <= RHOConfig().d_I + 1e-6)


def test_compiles_once_per_shape():
    p = RHOPlanner("qp-daqp")
    r1 = p.plan(random_world(1))
    r2 = p.plan(random_world(2))
    assert len(p._compiled) == 1 and r2.build_time_s == 0.0 and r1.success and r2.success


def test_walls_are_obstacles():
    w = random_world(0, n_obstacles=0)
    wall = Obstacles(segments=[[3.0, 4.0, 7.0, 4.0]])  # across the straight line to the goal
    ww = World(wall, w.density, w.start, w.goal, d_safe=0.3)
    r = plan_rho(ww, "qp-daqp")
    assert r.success
    assert is_path_clear(r.path, wall, 0.3)
    assert r.length_m > 25.5 + 0.5  # the straight line is 25.46 m: it went round


def test_stalls_in_a_trap():
    w = random_world(0, n_obstacles=0)
    # a cup around the start, open away from the goal: greedy progress is impossible
    cup = Obstacles(segments=[[0.2, 2.5, 2.5, 2.5], [2.5, 2.5, 2.5, 0.2]])
    r = plan_rho(World(cup, w.density, w.start, w.goal, d_safe=0.3), "qp-daqp", RHOConfig(max_iterations=60))
    assert r.status == "stalled" and not r.success
    assert r.message


class _Raising:
    name = "raising"

    def compile(self, sp):
        class C:
            name = "raising"
            subproblem = sp
            build_time_s = 0.0

            def solve(self, params, warm_start=None):
                raise RuntimeError("boom inside the solver")

        return C()


def test_backend_exception_becomes_solver_error():
    r = RHOPlanner(_Raising()).plan(random_world(0))
    assert r.status == "solver_error" and "boom inside the solver" in r.message


def test_failed_subproblem_becomes_infeasible(monkeypatch):
    compiled_solve = solvers.get("qp-daqp").compile

    class Failing:
        name = "failing"

        def compile(self, sp):
            c = compiled_solve(sp)
            real = c.solve

            def solve(params, warm_start=None):
                s = real(params, warm_start)
                return dataclasses.replace(s, status="infeasible")

            c.solve = solve
            return c

    r = RHOPlanner(Failing(), RHOConfig(fallback=False)).plan(random_world(0))
    assert r.status == "infeasible" and "sub-problem infeasible" in r.message
    # the safeguard steps along exactly feasible points instead, and says so
    r = RHOPlanner(Failing()).plan(random_world(0))
    assert r.iterations and all(i.fallback in ("tail", "guess") for i in r.iterations)
    assert "fell back" in r.message
    if r.status == "reached":
        assert is_path_clear(r.path, random_world(0).obstacles, random_world(0).d_safe)


# ---- bad input ----------------------------------------------------------------------------------
def test_n_below_two_is_rejected():
    with pytest.raises(ValueError, match="n: "):
        RHOConfig(n=1)


@pytest.mark.parametrize("name", ["d_I", "d_l", "d_r", "d_s"])
def test_non_positive_bound_is_rejected(name):
    with pytest.raises(ValueError, match=name):
        RHOConfig(**{name: 0.0})
    with pytest.raises(ValueError, match=name):
        RHOConfig(**{name: -1.0})


def test_negative_alpha_is_rejected():
    with pytest.raises(ValueError, match="alpha"):
        RHOConfig(alpha=-0.1)


def test_unknown_config_key_is_named():
    with pytest.raises(ValueError, match="'d_x'"):
        RHOConfig.from_dict({"d_x": 1.0})


def test_nan_in_density_is_rejected():
    w = random_world(0)
    bad = w.density.values.copy()
    bad[10, 10] = np.nan
    d = DensityMap(w.density.grid, np.zeros(w.density.grid.shape))
    object.__setattr__(d, "values", bad)
    with pytest.raises(ValueError, match="density"):
        plan_rho(w.with_density(d), "qp-daqp")


def test_start_inside_obstacle_is_named():
    w = random_world(0)
    c = w.obstacles.circles[4]
    with pytest.raises(ValueError, match="start: .*inside obstacle 4"):
        World(w.obstacles, w.density, c[:2], w.goal, d_safe=0.3)


def test_goal_outside_map_is_named():
    w = random_world(0)
    with pytest.raises(ValueError, match="goal: .*outside the map"):
        World(w.obstacles, w.density, w.start, (25.0, 5.0), d_safe=0.3)


def test_unknown_backend_lists_known():
    with pytest.raises(ValueError, match="known back-ends"):
        RHOPlanner("no-such-backend")
