"""Every registered back-end on seeded sub-problems; the registry and its entry points."""

from __future__ import annotations

import importlib.metadata
import os
import subprocess
import sys
import types
from pathlib import Path

import numpy as np
import pytest
from reference_check import cap_findings, case_id, load_cases, mismatches
from test_solvers_cases import CASES, STRUGGLING, make_case, subproblem

import solvers
import solvers.qp.sqp as qp_sqp
from solvers import registry
from solvers.contract import SubSolution

BACKENDS = solvers.available()
_ROOT = str(Path(__file__).resolve().parents[1])
_ENV = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in (_ROOT, os.environ.get("PYTHONPATH")) if p)}
_SP = subproblem()
_PARAMS = {seed: make_case(seed, convex) for seed, convex in CASES}
_RESULTS: dict[str, dict[int, SubSolution]] = {}


def _solve_all(name: str) -> dict[int, SubSolution]:
    if name not in _RESULTS:
        compiled = solvers.get(name).compile(_SP)
        _RESULTS[name] = {seed: compiled.solve(p) for seed, p in _PARAMS.items()}
    return _RESULTS[name]


def test_every_family_registered():
    assert not solvers.load_errors(), solvers.load_errors()
    for prefix in registry.BUILTIN:
        assert any(n.startswith(prefix) for n in BACKENDS), (prefix, BACKENDS)
    for name in ("qp-daqp", "casadi-ipopt", "casadi-sqp", "cvxpy-clarabel"):
        assert name in BACKENDS
    for name in qp_sqp.EXCLUDED:
        assert f"qp-{name}" not in BACKENDS
    # every solver the owner named is in the race (they are all installed by pyproject.toml)
    named = ("osqp", "proxqp", "highs", "qpalm")
    for name in [f"{family}-{s}" for family in ("qp", "cvxpy") for s in named]:
        assert name in BACKENDS, (name, solvers.excluded().get(name))


def test_excluded_backends_say_why():
    excluded = solvers.excluded()
    assert not set(excluded) & set(BACKENDS)
    assert {"cvxpy-scipy", "cvxpy-ecos_bb"} <= set(excluded)
    assert all(isinstance(why, str) and why for why in excluded.values())
    out = subprocess.run(
        [sys.executable, "-m", "rho_bench.cli", "list", "--json"], capture_output=True, text=True, check=True
    )
    import json

    listed = json.loads(out.stdout)
    assert listed["excluded_backends"] == excluded and listed["backends"] == BACKENDS


@pytest.mark.parametrize("name", BACKENDS)
def test_backend_feasible_or_honest(name):
    results = _solve_all(name)
    ok = 0
    for seed, sol in results.items():
        assert sol.x.shape == (_SP.nx,)
        assert sol.status in solvers.SUB_STATUSES
        if sol.status in ("optimal", "feasible"):
            # a success claim must pass the exact check at 1e-6 m
            assert _SP.is_feasible(sol.x, _PARAMS[seed], tol=1e-6), (name, seed, sol.violation)
            ok += 1
        assert sol.solve_time_s >= 0 and sol.iterations >= 0
        assert np.allclose(sol.waypoints[0], _PARAMS[seed].start)
    # an honest back-end that never succeeds would pass the loop above: demand real work
    if name not in STRUGGLING:  # (a struggling one is still held to the honesty checks above)
        assert ok >= 0.9 * len(results), f"{name}: only {ok}/{len(results)} sub-problems solved"


def test_convex_like_cases_agree_within_one_percent():
    costs: dict[int, dict[str, float]] = {}
    for name in BACKENDS:
        for seed, sol in _solve_all(name).items():
            if CASES[seed][1] and sol.success:
                costs.setdefault(seed, {})[name] = sol.cost
    assert len(costs) >= 10
    for seed, by in costs.items():
        best = min(by.values())
        worst = max(by, key=by.get)
        assert (by[worst] - best) / best <= 0.01, (seed, worst, by[worst], best)


def test_warm_start_from_the_solution_is_no_worse():
    c = solvers.get("qp-daqp").compile(_SP)
    p = _PARAMS[1]
    cold = c.solve(p)
    warm = c.solve(p, cold.x)
    assert warm.success and warm.cost <= cold.cost + 1e-6
    assert warm.iterations <= cold.iterations


def test_bad_params_raise_value_error_not_a_status():
    c = solvers.get("qp-daqp").compile(_SP)
    p = make_case(0, True)
    p.d_I = -1.0
    with pytest.raises(ValueError, match="d_I"):
        c.solve(p)


def test_solver_exception_becomes_error_status(monkeypatch):
    def boom(*a, **k):
        raise RuntimeError("solver exploded")

    monkeypatch.setattr(qp_sqp.qpsolvers, "solve_problem", boom)
    sol = solvers.get("qp-quadprog").compile(_SP).solve(_PARAMS[0])
    assert sol.status == "solver_error" and "solver exploded" in sol.message
    assert not sol.success


QP_DAQP_REFERENCE = [c for c in load_cases() if c["world"] == "random" and c["backend"] == "qp-daqp"]


@pytest.mark.parametrize("case", QP_DAQP_REFERENCE, ids=case_id)
@pytest.mark.parametrize("name", [n for n in ("qp-qpalm",) if n in BACKENDS])
def test_qpalm_plans_hold_to_the_qp_daqp_references(name, case):
    """QPALM's tolerance was chosen so (``SOLVER_DEFAULTS``' rule): its plans on the stored qp-daqp
    maps hold to those references by the cross-CPU rule, ending every sub-problem on its own test."""
    from rho_bench.planners.registry import run_planner
    from rho_bench.worlds.random_map import random_world

    world = random_world(case["seed"])
    r = run_planner(case["planner"], world, name, **case.get("options", {}))
    assert mismatches(r, case, world) == []
    assert cap_findings(r) == []


def test_qp_options_are_validated():
    with pytest.raises(ValueError, match="max_iter"):
        solvers.get("qp-daqp", max_iter=0)
    with pytest.raises(ValueError, match="solver"):
        qp_sqp.QPBackend("no-such-solver")


# ---- registry ------------------------------------------------------------------------------
def test_unknown_name_lists_known_ones():
    with pytest.raises(ValueError, match="known back-ends: .*qp-daqp"):
        solvers.get("qp-nonexistent")


def test_get_passes_options_to_the_factory():
    b = solvers.get("qp-daqp", max_iter=3)
    assert b.name == "qp-daqp" and b.options.max_iter == 3


class _EP:
    """The part of importlib.metadata.EntryPoint the registry uses."""

    def __init__(self, name: str, value: str):
        self.name, self.value = name, value

    def load(self):
        mod, _, attr = self.value.partition(":")
        return getattr(__import__(mod, fromlist=[attr]), attr)


@pytest.fixture
def plugin(monkeypatch):
    """A fake third-party distribution with one working and one broken entry point."""
    mod = types.ModuleType("rho_fake_plugin")

    class Wrapped:
        name = "plugin-quadprog"

        def __init__(self, **options):
            self.inner = qp_sqp.QPBackend("quadprog", **options)

        def compile(self, sp):
            c = self.inner.compile(sp)
            c.name = self.name
            return c

    mod.backends = lambda: {"plugin-quadprog": Wrapped}
    mod.broken = lambda: 1 / 0
    monkeypatch.setitem(sys.modules, "rho_fake_plugin", mod)
    real = importlib.metadata.entry_points

    def fake(**kw):
        if kw.get("group") == registry.ENTRY_POINT_GROUP:
            return [_EP("good", "rho_fake_plugin:backends"), _EP("bad", "rho_fake_plugin:broken")]
        return real(**kw)

    monkeypatch.setattr(importlib.metadata, "entry_points", fake)
    solvers.refresh()
    yield
    solvers.refresh()


def test_entry_point_backend_is_registered_and_works(plugin):
    assert "plugin-quadprog" in solvers.available()
    assert "qp-daqp" in solvers.available()  # built-ins still there
    errors = solvers.load_errors()
    assert any("bad" in k for k in errors) and any("ZeroDivisionError" in v for v in errors.values())
    sol = solvers.get("plugin-quadprog").compile(_SP).solve(_PARAMS[0])
    assert sol.success


def test_broken_builtin_family_is_a_load_error(monkeypatch):
    monkeypatch.setattr(
        registry, "BUILTIN", {"qp-": "solvers.qp.sqp", "nope-": "solvers.no_such_family", "json-": "json"}
    )
    solvers.refresh()
    try:
        names = solvers.available()
        assert "qp-daqp" in names
        errs = solvers.load_errors()
        assert "ModuleNotFoundError" in errs["solvers.no_such_family"]  # built-ins are shipped: recorded
        assert "json" in errs and "backends" in errs["json"]  # present but not a family: recorded
        with pytest.raises(ValueError, match="unknown back-end"):
            solvers.get("nope-x")
    finally:
        monkeypatch.undo()
        solvers.refresh()


def test_get_imports_only_the_family_asked_for():
    code = (
        "import sys, solvers; solvers.get('qp-daqp'); "
        "mods = ('casadi', 'cvxpy', 'solvers.casadi', 'solvers.cvxpy', 'solvers.cvxpy.scp'); "
        "print(sorted(m for m in mods if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=_ENV)
    assert out.stdout.strip() == "[]", out.stdout + out.stderr


#: The modules at ``solvers/`` top level, which every family may import: the contract, the template
#: kit, the registry, plug-in loading, the cache folder rule, the C compiler.
COMMON = (
    "solvers.contract",
    "solvers.family_kit",
    "solvers.registry",
    "solvers.plugins",
    "solvers.cache_location",
    "solvers.c_compiler",
)
FAMILIES = ("qp", "casadi", "cvxpy")


def _solvers_imports(path: Path) -> list[str]:
    """The ``solvers...`` modules a source file imports (``from solvers.x import y`` gives ``solvers.x``)."""
    import ast

    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            out.append(node.module)
    return [m for m in out if m == "solvers" or m.startswith("solvers.")]


def test_families_are_sub_packages_importing_only_their_own_and_common():
    """Every back-end module lives in its family's sub-package and imports only that sub-package and
    :data:`COMMON`; the shared modules import no family (the registry names them as strings)."""
    pkg = Path(solvers.__file__).parent
    assert {p.parent.name for p in pkg.glob("*/__init__.py")} == set(FAMILIES)
    assert {f"solvers.{p.stem}" for p in pkg.glob("*.py") if p.stem != "__init__"} == set(COMMON)
    assert {m.split(".")[1] for m in registry.BUILTIN.values()} == set(FAMILIES)
    for family in FAMILIES:
        own = f"solvers.{family}"
        for path in (pkg / family).glob("*.py"):
            for mod in _solvers_imports(path):
                assert mod in COMMON or mod == own or mod.startswith(own + "."), (path.name, mod)
    for path in pkg.glob("*.py"):
        for mod in _solvers_imports(path):
            assert mod in COMMON, (path.name, mod)


def test_has_imports_only_the_owning_family():
    assert solvers.has("qp-daqp") and not solvers.has("qp-no-such-solver") and not solvers.has("nope")
    code = (
        "import sys, solvers; assert solvers.has('qp-daqp'); "
        "print(sorted(m for m in ('casadi', 'cvxpy') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout
