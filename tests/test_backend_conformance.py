"""What every registered back-end promises (parametrised over ``solvers.available()``).

A new back-end, built-in or from the ``rho_bench.backends`` entry-point group, inherits these
checks by being registered: honest statuses on seeded sub-problems (a success claim passes the
exact 1e-6 m check; cost and violation are the formulation's), the cost within 1 % of the best
back-end on convex-like cases, determinism of one compiled object, ``ValueError`` for bad input,
``solver_error`` for a solver that raises (inside a built-in or template back-end; for any
back-end, a plan whose solves raise ends ``solver_error``), no silent success when the solver reports an error
(e.g. refused data), strict frozen options, and start == goal solved.
"""

from __future__ import annotations

import ctypes
import dataclasses
import re
from dataclasses import replace

import numpy as np
import pytest
from test_solvers_cases import STRUGGLING, make_case, plan_case, subproblem

import solvers
from formulations import Params
from solvers.contract import SubSolution
from solvers.family_kit import BackendBase, CompiledBase

BACKENDS = solvers.available()
SP = subproblem()
#: Convex-like: obstacles kept off the way (make_case's convex=True) and no density (α = 0).
CONVEX = {seed: replace(make_case(seed, True), alpha=0.0) for seed in (0, 2)}
#: General: obstacles anywhere, α = 0.3; seed 3 has the near-goal bounds.
GENERAL = {seed: make_case(seed, False) for seed in (1, 3)}
CASES = {**{("convex", s): p for s, p in CONVEX.items()}, **{("general", s): p for s, p in GENERAL.items()}}
_COMPILED: dict[str, object] = {}
_RESULTS: dict[str, dict[tuple[str, int], SubSolution]] = {}


def compiled(name: str):
    """One compiled object per back-end for the whole module (compiling is the slow part)."""
    if name not in _COMPILED:
        _COMPILED[name] = solvers.get(name).compile(SP)
    return _COMPILED[name]


def results(name: str) -> dict[tuple[str, int], SubSolution]:
    if name not in _RESULTS:
        c = compiled(name)
        _RESULTS[name] = {key: c.solve(p) for key, p in CASES.items()}
    return _RESULTS[name]


def test_some_backend_of_every_family_is_registered():
    assert not solvers.load_errors(), solvers.load_errors()
    for prefix in ("qp-", "casadi-", "cvxpy-"):
        assert any(n.startswith(prefix) for n in BACKENDS), prefix


@pytest.mark.parametrize("name", BACKENDS)
def test_feasible_point_or_honest_status(name):
    ok = 0
    for key, sol in results(name).items():
        p = CASES[key]
        assert sol.status in solvers.SUB_STATUSES, (key, sol.status)
        assert sol.x.shape == (SP.nx,) and sol.waypoints.shape == (SP.n, 2)
        assert np.array_equal(sol.waypoints[0], p.start)
        assert sol.iterations >= 0 and sol.solve_time_s >= 0 and sol.build_time_s >= 0
        if np.isfinite(sol.x).all():
            # cost and violation of the returned point are the formulation's
            cost, viol = SP.evaluate(sol.x, p)
            assert sol.cost == cost and sol.violation == viol, key
            assert sol.feasible == (viol <= 1e-6)
        if sol.status in ("optimal", "feasible"):
            assert SP.is_feasible(sol.x, p, tol=1e-6), (key, sol.status, sol.violation)
            ok += 1
        elif sol.status in ("max_iterations", "timeout"):
            assert not sol.feasible, (key, sol.status)  # a cap at a feasible point is "feasible"
        assert sol.success == (sol.status in ("optimal", "feasible") and sol.feasible)
    if name not in STRUGGLING:
        assert ok >= len(CASES) - 1, f"{name}: only {ok}/{len(CASES)} sub-problems solved"


@pytest.mark.parametrize("name", [n for n in STRUGGLING if n in BACKENDS])
def test_struggling_backends_fail_honestly(name):
    """A struggling back-end's failures are statuses of failure with the solver's reason."""
    for s in results(name).values():
        if not s.success:
            assert s.status in ("solver_error", "infeasible", "max_iterations", "timeout"), s.status
            assert s.message, "a failure says why"


@pytest.mark.parametrize("name", BACKENDS)
def test_convex_like_cost_within_one_percent_of_the_best(name):
    for seed in CONVEX:
        key = ("convex", seed)
        best = min(
            (r[key].cost for r in map(results, BACKENDS) if r[key].success), default=np.nan
        )
        sol = results(name)[key]
        if name in STRUGGLING and not sol.success:
            continue  # its failures are checked by test_struggling_backends_still_struggle
        assert sol.success, (name, key, sol.status, sol.message)
        assert sol.cost <= best * 1.01, (name, key, sol.cost, best)


@pytest.mark.parametrize("name", BACKENDS)
def test_same_question_same_answer(name):
    c = compiled(name)
    a_key, b_key = ("general", 1), ("convex", 0)
    p, other = CASES[a_key], CASES[b_key]
    first = c.solve(p)
    c.solve(other)  # whatever the back-end carries over from this solve must not leak into the next
    again = c.solve(p)
    np.testing.assert_array_equal(again.x, first.x)
    assert again.status == first.status
    # a warm start (as the planner passes it) asked twice
    w1 = c.solve(p, first.x)
    c.solve(other, first.x)
    w2 = c.solve(p, first.x)
    np.testing.assert_array_equal(w2.x, w1.x)


def _c_output(capfd) -> str:
    """What was written to fd 1 and 2 since the last call (C's stdio buffers flushed first)."""
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass
    out, err = capfd.readouterr()
    return out + err


@pytest.mark.parametrize("name", BACKENDS)
def test_a_solver_that_reports_an_error_is_never_a_silent_success(name, capfd):
    """A solver that prints an error while solving has failed at something: OSQP prints ``ERROR in
    osqp_update_data_vec`` when it refuses a warm-start update and keeps the old data, and the solve
    after it answers a question nobody asked. Whatever a solver says on its output (C included),
    the sub-solution must record it (``refused_updates``, or a failure status) and say why, and a
    success must be exactly feasible for the parameters given. RHO's first sub-problem on random
    map 8 is where OSQP 1.1.3 refuses one through CVXPY."""
    c = compiled(name)
    _c_output(capfd)
    for key, p in ((("plan", 8), plan_case(8)), (("general", 1), CASES[("general", 1)])):
        sol = c.solve(p)
        said = re.findall(r"^.*\berror\b.*$", _c_output(capfd), re.IGNORECASE | re.MULTILINE)
        if said:
            assert sol.refused_updates > 0 or not sol.success, (key, said, sol.status)
            assert sol.message, (key, said)
        if sol.success:
            assert SP.is_feasible(sol.x, p, tol=1e-6), (key, sol.status, sol.violation)
        assert sol.refused_updates >= 0 and sol.solver_calls >= sol.refused_updates


@pytest.mark.parametrize("name", BACKENDS)
def test_bad_input_raises_value_error(name):
    c = compiled(name)
    p = CASES[("general", 1)]
    bad = [
        replace(p, circles=p.circles[:-1]),  # n_circles differs from the compiled shape
        replace(p, start=np.zeros(3)),
        replace(p, n=SP.n + 1),
        replace(p, d_I=-1.0),
        replace(p, alpha=float("nan")),
    ]
    for q in bad:
        with pytest.raises(ValueError):
            c.solve(q)
    with pytest.raises(ValueError):
        c.solve("not params")  # type: ignore[arg-type]


def _make_raise(c, monkeypatch) -> None:
    """Patch the solver call underneath ``c`` to raise: per built-in family, else the template's hook
    (:class:`solvers.family_kit.CompiledBase` ``_solve``)."""

    def boom(*args, **kwargs):
        raise RuntimeError("solver exploded")

    name = c.name
    if name.startswith("qp-"):
        import solvers.qp.sqp as family

        monkeypatch.setattr(family.qpsolvers, "solve_problem", boom)
        if getattr(c, "_daqp", None) is not None:  # DAQP is called directly, not through qpsolvers
            monkeypatch.setattr(c, "_daqp", boom)
    elif name.startswith("cvxpy-"):  # the solver call of CVXPY's solving chain
        from cvxpy.reductions.solvers.solving_chain import SolvingChain

        monkeypatch.setattr(SolvingChain, "solve_via_data", boom)
    elif name.startswith("cvxpygen-"):  # the generated module's solve
        monkeypatch.setattr(c, "_cpg_solve", boom)
    elif name.startswith("casadi-"):
        monkeypatch.setattr(c, "_cold", boom)
        monkeypatch.setattr(c, "_warm", boom)
        monkeypatch.setattr(c, "_fallbacks", [(label, boom) for label, _ in c._fallbacks])
    else:
        assert isinstance(c, CompiledBase), name
        monkeypatch.setattr(c, "_solve", boom)


#: The back-ends whose solver call underneath is known: the built-in families and the template's.
INSIDE_KNOWN = [
    n
    for n in BACKENDS
    if n.startswith(("qp-", "cvxpy-", "cvxpygen-", "casadi-")) or isinstance(solvers.get(n), BackendBase)
]


@pytest.mark.parametrize("name", INSIDE_KNOWN)
def test_a_solver_that_raises_is_solver_error(name, monkeypatch):
    """The solver underneath raising is the sub-solution's ``solver_error``, with the reason."""
    c = solvers.get(name).compile(SP)  # a fresh object: the patch must not touch the shared one
    _make_raise(c, monkeypatch)
    sol = c.solve(CASES[("general", 1)])
    assert sol.status == "solver_error" and not sol.success, (sol.status, sol.message)
    assert "solver exploded" in sol.message


class _RaisingCompiled:
    """A back-end's compiled object whose ``solve`` raises (the rest is the real object's)."""

    def __init__(self, inner) -> None:
        self.inner = inner
        self.subproblem = inner.subproblem
        self.calls = 0

    def solve(self, params, warm_start=None):
        self.calls += 1
        raise RuntimeError("solver exploded")


class _RaisingBackend:
    """The back-end ``inner`` with every compiled object's ``solve`` wrapped to raise."""

    def __init__(self, inner) -> None:
        self.inner = inner
        self.name = inner.name
        self.compiled: list[_RaisingCompiled] = []

    def compile(self, subproblem):
        self.compiled.append(_RaisingCompiled(self.inner.compile(subproblem)))
        return self.compiled[-1]


@pytest.mark.parametrize("name", BACKENDS)
def test_a_backend_that_raises_is_a_solver_error_of_the_plan(name):
    """Any registered back-end (a third-party one included) whose solve raises: the plan ends
    ``solver_error`` naming the back-end and the exception, never a crash."""
    from rho_bench.planners.rho import RHOPlanner
    from rho_bench.worlds.random_map import random_world

    backend = _RaisingBackend(solvers.get(name))
    res = RHOPlanner(backend).plan(random_world(seed=1))
    assert backend.compiled and backend.compiled[0].calls == 1  # the first solve ended the plan
    assert res.status == "solver_error" and not res.success, (res.status, res.message)
    assert f"{name} raised RuntimeError: solver exploded" in res.message, res.message
    assert res.backend == name and res.path.shape == (1, 2)


@pytest.mark.parametrize("name", BACKENDS)
def test_options_are_strict_and_frozen(name):
    with pytest.raises(ValueError, match="no_such_option") as err:
        solvers.get(name, no_such_option=1)
    b = solvers.get(name)
    if isinstance(b, BackendBase):
        allowed = [f.name for f in dataclasses.fields(b.options)]
        assert all(f in str(err.value) for f in allowed)  # the message lists the allowed keys
        assert dataclasses.is_dataclass(b.options) and type(b.options).__dataclass_params__.frozen
        with pytest.raises(dataclasses.FrozenInstanceError):
            b.options.max_iter = 5  # type: ignore[misc]
        with pytest.raises((TypeError, ValueError), match="max_iter"):
            solvers.get(name, max_iter="many")
        with pytest.raises(ValueError, match="max_iter"):
            solvers.get(name, max_iter=0)


@pytest.mark.parametrize("name", BACKENDS)
def test_start_equal_to_goal_is_solved(name):
    c = compiled(name)
    p = CASES[("convex", 0)]
    for d_e2g in (0.0, float(np.linalg.norm(p.goal - p.start))):  # near-goal bounds (length 0), and not
        q = Params(**{**vars(p), "goal": p.start.copy(), "d_e2g": d_e2g})
        sol = c.solve(q)
        assert sol.status in ("optimal", "feasible") and sol.success, (d_e2g, sol.status, sol.message)
        if d_e2g == 0.0:
            np.testing.assert_allclose(sol.waypoints, np.tile(p.start, (SP.n, 1)), atol=1e-9)
