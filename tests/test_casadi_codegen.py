"""CasADi's NLP functions as compiled C (``compiled`` option of ``casadi-*``): same plans, cached, honest.

The compiled plans are held to the stored reference plans of ``tests/test_one_road.py`` (made by
the interpreted form) by the same cross-CPU rule (``tests/reference_check.py``). The random maps
share one shape, so the session compiles one set of libraries (into the session's cache folder) and
every later test loads them.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from conftest import ENV_CASADI_CODEGEN
from reference_check import cap_findings, load_cases, mismatches
from test_solvers_cases import make_case, subproblem

import solvers
from rho_bench.experiments.rows import plan_columns
from rho_bench.planners.rho import RHOPlanner
from rho_bench.worlds.random_map import random_world
from solvers.casadi import codegen as cg
from solvers.casadi.hessian_clip import numpy_lapack

COMPILER, WHY = cg.find_compiler()
needs_cc = pytest.mark.skipif(COMPILER is None, reason=WHY or "no C compiler")
REFERENCE = [c for c in load_cases() if c["world"] == "random" and str(c["backend"]).startswith("casadi-")]
_PLANNERS: dict[str, RHOPlanner] = {}


def planner(name: str) -> RHOPlanner:
    """One compiled-form planner per back-end for the module (the libraries load once)."""
    if name not in _PLANNERS:
        _PLANNERS[name] = RHOPlanner(name, compiled=True)
    return _PLANNERS[name]


def test_env_variable_name_agrees_with_conftest():
    assert cg.ENV_CODEGEN == ENV_CASADI_CODEGEN


@needs_cc
@pytest.mark.parametrize("case", REFERENCE, ids=lambda c: f"{c['backend']}-{c['seed']}")
def test_compiled_plans_match_the_interpreted_reference(case):
    world = random_world(case["seed"])
    r = planner(case["backend"]).plan(world)
    assert r.backend_form.startswith("C ("), r.backend_form
    assert plan_columns(r)["backend_form"] == r.backend_form
    assert mismatches(r, case, world) == []
    assert cap_findings(r) == []


@needs_cc
def test_a_second_compile_loads_the_cached_libraries(world_cache_dir):
    sp = subproblem()  # the random maps' shape
    first = solvers.get("casadi-sqp", compiled=True).compile(sp)
    again = solvers.get("casadi-ipopt", compiled=True).compile(sp)  # one library set for both routes
    assert "built" not in again.form and "5 cached" in again.form, again.form
    libs = list((world_cache_dir / cg.CACHE_SUBDIR).glob("*.so"))
    assert len(libs) >= 5 and not list((world_cache_dir / cg.CACHE_SUBDIR).glob(".*"))  # no leftovers
    p = make_case(1, False)
    a, b = first.solve(p), solvers.get("casadi-sqp", compiled=False).compile(sp).solve(p)
    assert a.status == b.status and np.abs(a.x - b.x).max() <= 1e-6


def _tiny() -> ca.Function:
    x = ca.SX.sym("x", 2)
    return ca.Function("rho_test_tiny", [x], [ca.sin(x[0]) * x[1] ** 2])


@needs_cc
def test_a_corrupt_library_is_rebuilt(tmp_path):
    (f,), rep = cg.compile_functions([_tiny()], COMPILER, folder=tmp_path / "a")
    assert rep.built == 1 and rep.cached == 0
    (lib,) = (tmp_path / "a").glob("*.so")
    # the same entry, corrupt, in another folder (a loaded library is never overwritten in place)
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / lib.name).write_bytes(b"not a shared library")
    (g,), rep = cg.compile_functions([_tiny()], COMPILER, folder=tmp_path / "b")
    assert rep.built == 1 and rep.cached == 0, "the corrupt entry was rebuilt"
    assert float(g([0.5, 2.0])) == pytest.approx(np.sin(0.5) * 4.0, abs=1e-15)
    (h,), rep = cg.compile_functions([_tiny()], COMPILER, folder=tmp_path / "b")
    assert rep.built == 0 and rep.cached == 1
    assert float(h([0.5, 2.0])) == float(f([0.5, 2.0]))


@needs_cc
def test_a_compiler_that_fails_is_an_error_the_backend_falls_back_from(tmp_path):
    bad = cg.Compiler("/bin/false", "false")
    with pytest.raises(RuntimeError, match="C compile failed"):
        cg.compile_functions([_tiny()], bad, folder=tmp_path)


def test_without_a_compiler_the_interpreted_form_runs_and_says_why(monkeypatch):
    monkeypatch.setenv("CC", "/nonexistent/cc")
    compiled = solvers.get("casadi-sqp", compiled=True).compile(subproblem())
    assert compiled.form.startswith("interpreted (no C compiler"), compiled.form
    sol = compiled.solve(make_case(0, True))
    assert sol.success


def test_the_automatic_choice_follows_the_environment(monkeypatch):
    monkeypatch.setenv(cg.ENV_CODEGEN, "off")
    assert not cg.codegen_enabled_by_env()
    c = solvers.get("casadi-ipopt").compile(subproblem())
    assert c.form == f"interpreted (${cg.ENV_CODEGEN} is off)"
    off = solvers.get("casadi-ipopt", compiled=False).compile(subproblem())
    assert off.form == "interpreted (option compiled=False)"
    monkeypatch.delenv(cg.ENV_CODEGEN)
    assert cg.codegen_enabled_by_env()


@pytest.mark.parametrize(
    ("options", "error"),
    [
        ({"compiled": "yes"}, TypeError),
        ({"compile_flags": "-O1"}, TypeError),
        ({"compile_flags": [1]}, TypeError),
    ],
)
def test_codegen_options_are_checked(options, error):
    with pytest.raises(error, match=next(iter(options))):
        solvers.get("casadi-sqp", **options)


def test_cache_folder_follows_the_project_conventions(monkeypatch, tmp_path):
    monkeypatch.setenv("RHO_BENCH_CACHE", str(tmp_path))
    assert cg.cache_dir() == tmp_path / cg.CACHE_SUBDIR
    monkeypatch.delenv("RHO_BENCH_CACHE")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cg.cache_dir() == tmp_path / "xdg" / "rho-bench" / cg.CACHE_SUBDIR
    monkeypatch.setenv("RHO_BENCH_NO_CACHE", "1")
    assert cg.cache_dir() != tmp_path / "xdg" / "rho-bench" / cg.CACHE_SUBDIR and cg.cache_dir().is_dir()


# ---- casadi-sqp's eigen-clip as compiled C (convexify="clip") --------------------------------
needs_lapack = pytest.mark.skipif(
    numpy_lapack()[0] is None, reason=numpy_lapack()[1] or "numpy's LAPACK not found"
)


@needs_cc
@needs_lapack
def test_the_c_eigen_clip_equals_the_numpy_callback_bit_for_bit():
    """The compiled Hessian (C clip over numpy's own dpotrf/dsyevd/dgemm) against the numpy
    callback's at random points and multipliers (where the exact Hessian must be clipped; the
    plans below also run the branch where it is kept)."""
    sp = subproblem()
    c_form = solvers.get("casadi-sqp", compiled=True).compile(sp)
    numpy_form = solvers.get("casadi-sqp", compiled=True, convexify="callback").compile(sp)
    assert c_form.nlp.clip_form == "C" and "eigen-clip: C" in c_form.form
    assert numpy_form.nlp.clip_form == "numpy callback"
    h_c = c_form.nlp.derivatives["sqpmethod"]["hess_lag"]
    h_np = numpy_form.nlp.derivatives["sqpmethod"]["hess_lag"]
    rng = np.random.default_rng(5)
    params = make_case(1, False)
    p = c_form.nlp.p_value(params)
    assert np.array_equal(p, numpy_form.nlp.p_value(params))
    x0 = sp.initial_guess(params)
    for k in range(40):
        x = x0 + rng.normal(0.0, 0.3, x0.shape)
        lam_g = rng.exponential(10.0 ** rng.uniform(-3, 2), c_form.nlp.ng) * (rng.random(c_form.nlp.ng) < 0.3)
        a = np.asarray(h_c(x, p, 1.0, lam_g))
        b = np.asarray(h_np(x, p, 1.0, lam_g))
        assert np.array_equal(a, b), f"case {k}: max |difference| {np.abs(a - b).max():.3g}"
        assert np.linalg.eigvalsh(a).min() >= 0.99e-6  # the floor, up to the round-off of V Λ Vᵀ
    assert numpy_form.nlp._clip.n_clipped == 40  # the eigen-decomposition branch (plans: both)


@needs_cc
@needs_lapack
@pytest.mark.parametrize("seed", [0, 4])
def test_c_clip_plans_equal_the_callback_plans_bit_for_bit(seed):
    """Whole random-map plans (seed 4: 422 QPs, one sub-problem of 129 iterations): the same
    path to the last bit, the same statuses and QP counts."""
    world = random_world(seed)
    a = planner("casadi-sqp").plan(world)
    numpy_form = RHOPlanner("casadi-sqp", compiled=True, convexify="callback")
    b = numpy_form.plan(world)
    assert "eigen-clip: C" in a.backend_form and "eigen-clip" not in b.backend_form
    clips = [c.nlp._clip for c in numpy_form._compiled.values()]
    assert sum(c.n_pd for c in clips) > 0 and sum(c.n_clipped for c in clips) > 0  # both branches
    assert a.status == b.status and a.inner_iterations == b.inner_iterations
    assert np.array_equal(np.asarray(a.path), np.asarray(b.path))
