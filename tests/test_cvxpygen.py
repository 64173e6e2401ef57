"""``cvxpygen-<solver>``: the CVXPY family's model compiled by cvxpygen gives the CVXPY family's answers.

Building an extension costs tens of seconds; every test here uses the conformance shape
(``test_solvers_cases.SHAPE``), so one build per solver serves the session (the session's cache folder
holds it; ``tests/test_backend_conformance.py`` uses the same entries).
"""

from __future__ import annotations

import numpy as np
import pytest
from test_solvers_cases import make_case, subproblem

import solvers
from solvers.cvxpy import cvxpygen_scp as cpg

pytestmark = pytest.mark.skipif(
    "cvxpygen-ecos" not in solvers.available(),
    reason=solvers.excluded().get("cvxpygen-ecos", "cvxpygen-ecos is not registered"),
)
CASES = [(seed, convex) for seed in range(4) for convex in (True, False)]


def test_same_model_same_solver_same_answer():
    """ECOS through cvxpygen's C and through CVXPY's interface: the same sub-paths to 1e-6 m."""
    sp = subproblem()
    gen = solvers.get("cvxpygen-ecos").compile(sp)
    ref = solvers.get("cvxpy-ecos").compile(sp)
    assert gen.form.startswith("C (cvxpygen"), gen.form
    for seed, convex in CASES:
        p = make_case(seed, convex)
        a, b = gen.solve(p), ref.solve(p)
        assert a.status == b.status, (seed, convex, a.message, b.message)
        assert np.abs(a.x - b.x).max() <= 1e-6, (seed, convex)
        assert a.solver_calls == b.solver_calls


def test_a_second_compile_loads_the_cached_extension(world_cache_dir):
    sp = subproblem()
    solvers.get("cvxpygen-ecos").compile(sp)
    folder = world_cache_dir / cpg.CACHE_SUBDIR
    before = sorted(p.name for p in folder.iterdir())
    again = solvers.get("cvxpygen-ecos", max_iter=10).compile(sp)  # loop options: same extension
    assert sorted(p.name for p in folder.iterdir()) == before
    assert again.solve(make_case(0, True)).success


def test_a_corrupt_entry_does_not_load(tmp_path):
    entry = tmp_path / "rho_cpg_0"
    entry.mkdir()
    (entry / "rho_cpg_0.cpython-311-x86_64-linux-gnu.so").write_bytes(b"not a library")
    assert cpg._load(entry) is None  # build_or_load then removes and rebuilds it
    assert cpg._load(tmp_path / "missing") is None


def test_left_out_solvers_say_why():
    left = solvers.excluded()
    assert "cvxpygen-clarabel" in left and left["cvxpygen-clarabel"]
    with pytest.raises(ValueError, match="CLARABEL"):
        cpg.CpgBackend("CLARABEL")
    with pytest.raises(ValueError, match="unknown cvxpygen solver"):
        cpg.CpgBackend("NOPE")


def test_without_the_toolchain_nothing_is_registered_and_the_reason_is_listed(monkeypatch):
    monkeypatch.setattr(cpg, "_toolchain", lambda: "cvxpygen needs a C compiler")
    assert cpg.backends() == {}
    left = cpg.excluded()
    assert all(left[f"cvxpygen-{s.lower()}"] == "cvxpygen needs a C compiler" for s in cpg.SOLVERS)


def test_an_unknown_solver_setting_is_an_error_naming_it():
    with pytest.raises(ValueError, match="no_such_setting"):
        solvers.get("cvxpygen-ecos", solver_options={"no_such_setting": 1}).compile(subproblem())
