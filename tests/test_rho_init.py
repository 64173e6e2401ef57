"""RHO's initialisation: Algorithm 2's random initial waypoints (``rho``) beside the warm start
(``rho-warm``).

Determinism from the run seed, the warm start among every sub-problem's candidates, the winner being the
lowest-cost exactly feasible candidate (judged here independently of the planner), K = 1, the sampling
rule's guarantees, the row's columns, and bad input through the library, the registry and the CLI.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

import solvers
from formulations.subproblem import Params, Shape, SubProblem
from rho_bench.cli import main
from rho_bench.experiments.rows import plan_columns
from rho_bench.planners.random_starts import clear_reach, random_subpaths
from rho_bench.planners.registry import RHO_INIT_SAMPLES, run_planner
from rho_bench.planners.rho import RHOConfig, RHOPlanner
from rho_bench.worlds.random_map import random_world

K = 2  # small, to keep the plans fast


class _Recorder:
    """A back-end wrapper that records every solve: ``(params, warm_start, solution)`` in call order.

    ``tamper(call_index_in_subproblem, params, solution) -> solution`` may replace what the planner sees.
    """

    def __init__(self, name: str = "qp-daqp", tamper=None) -> None:
        self.inner = solvers.get(name)
        self.name = self.inner.name
        self.calls: list[tuple[Params, np.ndarray | None, object]] = []
        self.tamper = tamper

    def compile(self, sp: SubProblem):
        rec = self

        class Compiled:
            def __init__(self, c) -> None:
                self.c = c
                self.subproblem = c.subproblem

            def reset(self) -> None:
                self.c.reset()

            def solve(self, params, warm_start=None):
                sol = self.c.solve(params, warm_start)
                k = sum(1 for p, _, _ in rec.calls if p is params)
                if rec.tamper is not None:
                    sol = rec.tamper(k, params, sol)
                rec.calls.append((params, None if warm_start is None else np.array(warm_start), sol))
                return sol

        return Compiled(self.inner.compile(sp))

    def by_subproblem(self) -> list[list[tuple[Params, np.ndarray | None, object]]]:
        """The calls grouped by sub-problem (one Params object per sub-problem), in order."""
        groups: list[list] = []
        for call in self.calls:
            if groups and groups[-1][0][0] is call[0]:
                groups[-1].append(call)
            else:
                groups.append([call])
        return groups


def _random(k: int = K, **kw) -> RHOConfig:
    return RHOConfig(rho_init="random", init_samples=k, **kw)


# ---- determinism -----------------------------------------------------------------------------------
def test_same_seed_same_path_and_the_seed_matters():
    w = random_world(0)
    a = RHOPlanner("qp-daqp", _random(max_iterations=25)).plan(w, seed=7)
    b = RHOPlanner("qp-daqp", _random(max_iterations=25)).plan(w, seed=7)
    assert a.n_iterations == 25 and np.array_equal(a.path, b.path)
    assert [i.chosen for i in a.iterations] == [i.chosen for i in b.iterations]
    # another seed draws other initial sub-paths (its path may or may not differ)
    r7, r8 = _Recorder(), _Recorder()
    RHOPlanner(r7, _random(max_iterations=2)).plan(w, seed=7)
    RHOPlanner(r8, _random(max_iterations=2)).plan(w, seed=8)
    first7, first8 = r7.calls[0][1], r8.calls[0][1]
    assert first7 is not None and first8 is not None and not np.allclose(first7, first8)


def test_registry_threads_the_run_seed():
    w = random_world(1)
    a = run_planner("rho", w, "qp-daqp", seed=3, init_samples=1, max_iterations=20)
    b = run_planner("rho", w, "qp-daqp", seed=3, init_samples=1, max_iterations=20)
    assert a.planner == "rho" and a.rho_init == "random" and a.init_samples == 1
    assert np.array_equal(a.path, b.path)


# ---- candidates and the winner ---------------------------------------------------------------------
def test_every_candidate_set_holds_the_warm_start_and_the_winner_is_the_best_feasible():
    rec = _Recorder()
    planner = RHOPlanner(rec, _random())
    r = planner.plan(random_world(0), seed=0)
    assert r.status == "reached"
    groups = rec.by_subproblem()
    assert len(groups) == r.n_iterations
    prev_w = None
    for c, (group, it) in enumerate(zip(groups, r.iterations, strict=True)):
        assert it.fallback == "" and it.candidates == it.solves == len(group) == K + 1
        params = group[0][0]
        sp = SubProblem(Shape(params.n, params.circles.shape[0], params.density.grid))
        # K random starts, each exactly feasible, then the warm start last
        for _, x, _ in group[:-1]:
            assert x is not None and sp.is_feasible(x, params)
        warm = group[-1][1]
        if c == 0:
            assert warm is None  # rho-warm's first sub-problem: the formulation's initial guess
        elif warm is not None:  # else a restart or near the goal: the initial guess, as rho-warm
            assert np.array_equal(warm[:-2], prev_w[2:].reshape(-1))  # the shifted previous winner
        # the winner, judged here: lowest eq. 31 cost among exactly feasible solutions, warm first on a tie
        order = [group[-1], *group[:-1]]
        judged = []
        for _, _, sol in order:
            x = sol.waypoints[1:].reshape(-1)
            ok = sol.status in ("optimal", "feasible") and sp.is_feasible(x, params)
            judged.append(sp.cost(x, params) if ok else np.inf)
        best = int(np.argmin(judged))
        assert np.isfinite(judged[best]) and it.chosen == best
        prev_w = order[best][2].waypoints
        if c + 1 < r.n_iterations:
            assert np.array_equal(r.path[c + 1], prev_w[1])  # wp_2 of the winner is committed
    assert any(it.chosen >= 1 for it in r.iterations), "a random start never won on this map"
    assert r.subproblem_solves == (K + 1) * r.n_iterations


def test_a_cheaper_but_infeasible_candidate_never_wins():
    """A back-end reporting a point through an obstacle as feasible and cheap: the exact check rejects it."""
    w = random_world(0)

    def lie(k, params, sol):
        if k != 0:
            return sol
        W = sol.waypoints.copy()
        W[1:] = params.goal  # at the goal at once: far cheaper, far longer than a step
        return dataclasses.replace(sol, waypoints=W, cost=0.0, status="optimal", feasible=True)

    r = RHOPlanner(_Recorder(tamper=lie), _random(max_iterations=15)).plan(w, seed=0)
    assert r.n_iterations >= 1 and all(it.chosen != 1 for it in r.iterations)
    steps = np.linalg.norm(np.diff(r.path, axis=0), axis=1)
    assert steps.max() <= RHOConfig().d_I + 1e-6


def test_k_one_works():
    w = random_world(2)
    r = RHOPlanner("qp-daqp", _random(1)).plan(w, seed=0)
    assert r.status == "reached" and r.init_samples == 1
    assert all(it.candidates == 2 for it in r.iterations if not it.fallback)
    assert r.subproblem_solves >= 2 * r.n_iterations


def test_warm_is_one_solve_per_subproblem_and_labelled():
    r = run_planner("rho-warm", random_world(2), "qp-daqp", seed=5)
    assert r.planner == "rho-warm" and r.rho_init == "warm" and r.init_samples == 0
    assert all(it.candidates == 1 and it.chosen == 0 for it in r.iterations if not it.fallback)
    # the seed changes nothing without random starts
    assert np.array_equal(r.path, run_planner("rho-warm", random_world(2), "qp-daqp", seed=6).path)


def test_row_columns():
    r = run_planner("rho", random_world(2), "qp-daqp", seed=0, init_samples=1)
    cols = plan_columns(r)
    assert cols["rho_init"] == "random" and cols["init_samples"] == 1
    assert cols["subproblem_solves"] == sum(it.solves for it in r.iterations) >= 2 * cols["iterations"]
    grid = plan_columns(run_planner("astar", random_world(2)))
    assert grid["rho_init"] is None and grid["init_samples"] is None and grid["subproblem_solves"] is None


def test_registry_default_k():
    assert RHO_INIT_SAMPLES == 4
    r = run_planner("rho", random_world(0), "qp-daqp", seed=0, max_iterations=2)
    assert r.init_samples == RHO_INIT_SAMPLES and r.iterations[0].candidates == RHO_INIT_SAMPLES + 1


# ---- the sampling rule -------------------------------------------------------------------------------
def _params(start, circles, d_e2g=20.0, bounds=(0.0, 20.0, 0.0, 20.0)) -> tuple[SubProblem, Params]:
    w = random_world(0)
    c = np.asarray(circles, dtype=float).reshape(-1, 3)
    p = Params(start=start, goal=(19.0, 19.0), d_e2g=d_e2g, alpha=0.3, d_I=0.5, d_l=5.0, d_r=1.0,
               d_safe=0.3, circles=c, density=w.density, n=10, bounds=bounds)  # fmt: skip
    return SubProblem(Shape(10, c.shape[0], w.density.grid)), p


def test_samples_are_feasible_straight_and_within_the_bounds():
    sp, p = _params((5.0, 5.0), [[6.0, 5.0, 0.4], [5.0, 3.0, 0.5], [3.5, 6.5, 0.3]])
    xs = random_subpaths(sp, p, 32, np.random.default_rng(0))
    assert len(xs) == 32
    for x in xs:
        W = sp.waypoints(x, p)
        steps = np.linalg.norm(np.diff(W, axis=0), axis=1)
        assert sp.is_feasible(x, p)
        assert steps.max() <= p.step_max + 1e-12 and steps.sum() <= p.length_max + 1e-12
        assert np.allclose(steps, steps[0])  # equal steps along one heading
    headings = [np.arctan2(*(x[:2] - p.start)[::-1]) for x in xs]
    assert np.ptp(headings) > np.pi  # all around, not only towards the goal
    again = random_subpaths(sp, p, 32, np.random.default_rng(0))
    assert all(np.array_equal(a, b) for a, b in zip(xs, again, strict=True))


def test_near_the_goal_the_shrunk_bounds_hold():
    sp, p = _params((18.6, 18.6), [], d_e2g=0.6)
    for x in random_subpaths(sp, p, 8, np.random.default_rng(1)):
        steps = np.linalg.norm(np.diff(sp.waypoints(x, p), axis=0), axis=1)
        assert steps.max() <= p.d_I / p.n + 1e-12 and steps.sum() <= 0.6 + 1e-12


def test_clear_reach_meets_the_inflated_circle_and_the_map_edge():
    sp, p = _params((5.0, 5.0), [[8.0, 5.0, 0.7]])
    r = clear_reach(p, np.array([1.0, 0.0]))
    assert r == pytest.approx(3.0 - 0.7 - 0.3 - 1e-6, abs=1e-9)
    assert clear_reach(p, np.array([0.0, -1.0])) == pytest.approx(5.0)  # the map's lower edge
    assert clear_reach(p, np.array([-1.0, 0.0])) == pytest.approx(5.0)


def test_a_boxed_in_start_gives_no_samples():
    # eight circles whose inflated discs touch wp_1 all round: every heading is blocked at once
    ang = np.deg2rad(np.arange(0, 360, 45))
    ring = np.stack([5.0 + 0.35 * np.cos(ang), 5.0 + 0.35 * np.sin(ang), np.full(8, 0.05)], axis=1)
    sp, p = _params((5.0, 5.0), ring)
    for a in np.linspace(0, 2 * np.pi, 13):
        assert clear_reach(p, np.array([np.cos(a), np.sin(a)])) == 0.0
    assert random_subpaths(sp, p, 3, np.random.default_rng(0), tries=4) == []


# ---- bad input -------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "kw, name",
    [
        ({"rho_init": "bogus"}, "rho_init"),
        ({"rho_init": None}, "rho_init"),
        ({"init_samples": 0}, "init_samples"),
        ({"init_samples": -3}, "init_samples"),
        ({"init_samples": 2.5}, "init_samples"),
        ({"init_samples": True}, "init_samples"),
        ({"init_samples": "4"}, "init_samples"),
        ({"alpha": float("nan")}, "alpha"),
        ({"alpha": float("inf")}, "alpha"),
    ],
)
def test_bad_config_names_the_argument(kw, name):
    with pytest.raises(ValueError, match=f"^{name}: "):
        RHOConfig(**kw)


def test_bad_seed_and_contradicting_registry_options():
    w = random_world(0)
    with pytest.raises(ValueError, match="^seed: "):
        RHOPlanner("qp-daqp", _random()).plan(w, seed=-1)
    with pytest.raises(ValueError, match="^rho_init: rho always plans with rho_init='random'"):
        run_planner("rho", w, "qp-daqp", rho_init="warm")
    with pytest.raises(ValueError, match="^rho_init: rho-warm always"):
        run_planner("rho-warm", w, "qp-daqp", rho_init="random")
    with pytest.raises(ValueError, match="^rho_init: must be one of"):
        run_planner("rho", w, "qp-daqp", rho_init="bogus")


@pytest.mark.parametrize(
    "option, name",
    [
        ("rho_init=bogus", "rho_init"),
        ("init_samples=0", "init_samples"),
        ("init_samples=2.5", "init_samples"),
        ("alpha=nan", "alpha"),
        ("alpha=inf", "alpha"),
        ("no_equals_sign", "--option"),
        ("seed=3", "seed"),
        ("duration=5", "--option"),
    ],
)
def test_cli_plan_bad_option_is_one_line_exit_2(option, name, capsys):
    assert main(["plan", "--option", option]) == 2
    err = capsys.readouterr().err.strip()
    assert name in err and "\n" not in err and "Traceback" not in err


def test_cli_run_bad_option_stops_before_anything_runs(tmp_path, capsys):
    toml = tmp_path / "bad.toml"
    toml.write_text(
        '[[runs]]\ntask = "random-map"\nscenario = "random"\nplanner = "rho"\nbackend = "qp-daqp"\n'
        "seeds = [0]\noptions = { init_samples = 0 }\n"
    )
    out = tmp_path / "store"
    assert main(["run", str(toml), "--out", str(out), "--no-progress", "--executor", "serial"]) == 2
    err = capsys.readouterr().err.strip()
    assert "init_samples" in err and "\n" not in err
    assert not any(out.rglob("*.parquet"))


def test_cli_plan_option_sets_k(capsys):
    assert main(["plan", "--seed", "2", "--option", "init_samples=1", "--json"]) == 0
    row = json.loads(capsys.readouterr().out)
    assert row["planner"] == "rho" and row["rho_init"] == "random" and row["init_samples"] == 1
    assert row["subproblem_solves"] >= 2 * row["iterations"]
    assert json.loads(row["run_key"].split("options=", 1)[1]) == {"closed_loop": False, "init_samples": 1}
