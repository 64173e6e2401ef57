"""OSQP refusing a valid warm-start update, and what ``cvxpy-osqp`` does about it (issue 19).

The root cause, at OSQP's own level: after a matrix update (which rescales the stored data) an update
of ``u`` alone is checked against the rescaled stored ``l``; on an equality row the two differ in the
last bit and OSQP refuses data that is valid as given, keeps the old vectors, and its next solve
answers the old problem (:mod:`solvers.cvxpy.osqp_updates`). Then the family: the refusal is recorded on
the sub-problem's solution and the stale answer replaced by a cold solve of the data given.
"""

from __future__ import annotations

import ctypes

import numpy as np
import pytest

osqp = pytest.importorskip("osqp")
sp = pytest.importorskip("scipy.sparse")

from solvers.cvxpy.osqp_updates import RefusalWatch, watch  # noqa: E402

#: Tight tolerances and polishing, so that two solves of one QP agree to round-off.
_OPTS = {"verbose": False, "eps_abs": 1e-9, "eps_rel": 1e-9, "polishing": True, "max_iter": 100_000}


def _fresh(P, q, A, l, u):
    s = osqp.OSQP()
    s.setup(P, q, A, l, u, **_OPTS)
    return s.solve(raise_error=False).x


def _flush_c() -> None:
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass


def test_osqp_refuses_a_valid_update_of_u_and_then_answers_the_old_problem():
    """Small QPs shaped like CVXPY's (equality rows ``l == u == b``, then ``-inf < Gx <= g``) pulled
    against their inequalities: set up, update ``A``, then loosen ``g`` alone (valid data)."""
    rng = np.random.default_rng(0)
    n, meq, mi = 6, 3, 5
    for _ in range(100):
        P = sp.csc_matrix(np.eye(n))
        q = -10.0 * rng.normal(size=n)
        A = sp.csc_matrix(rng.normal(size=(meq + mi, n)))
        b, g = rng.normal(size=meq), rng.uniform(0.5, 1.5, size=mi)
        l, u = np.r_[b, np.full(mi, -np.inf)], np.r_[b, g]
        A2 = A.copy()
        A2.data = A2.data * rng.uniform(0.5, 2.0, size=A2.data.shape)
        u2 = np.r_[b, g + 0.5]
        assert (l <= u2).all()  # the new data are valid as given
        s = osqp.OSQP()
        s.setup(P, q, A, l, u, **_OPTS)
        w = watch(s)
        assert isinstance(w, RefusalWatch) and watch(s) is w  # installed once
        s.solve(raise_error=False)
        s.update(Ax=A2.data)
        s.solve(raise_error=False)
        assert w.take() == []
        s.update(u=u2)
        refused = w.take()
        if not refused:
            continue
        assert refused == ["osqp_update_data_vec: error 1 (data validation)"]
        x = s.solve(raise_error=False).x
        old, new = _fresh(P, q, A2, l, u), _fresh(P, q, A2, l, u2)
        assert np.abs(old - new).max() > 0.1  # the loosened bound matters ...
        np.testing.assert_allclose(x, old, atol=1e-9)  # ... and the solve answered the old one
        return
    pytest.skip(f"osqp {osqp.__version__} refused none of 100 valid updates of u: the bug may be fixed")


def test_cvxpy_osqp_records_each_refusal_and_solves_that_model_cold(capfd):
    """On RHO's first sub-problem of random map 8 OSQP refuses a warm update (osqp 1.1.3): each
    ``ERROR in osqp_update_data_vec`` it prints is one recorded refusal, one more solver call, and
    a success still passes the exact check on the parameters given."""
    import solvers

    if "cvxpy-osqp" not in solvers.available():
        pytest.skip("cvxpy-osqp is not available here")
    from test_solvers_cases import plan_case, subproblem

    SP, PLAN_START = subproblem(), plan_case(8)
    c = solvers.get("cvxpy-osqp").compile(SP)
    _flush_c()
    capfd.readouterr()
    sol = c.solve(PLAN_START)
    _flush_c()
    out, err = capfd.readouterr()
    printed = (out + err).count("osqp_update_data_vec")
    if printed == 0:
        pytest.skip(f"osqp {osqp.__version__} refuses no update on this sub-problem")
    assert sol.refused_updates == printed
    assert "refused the warm-start data update" in sol.message and "osqp_update_data_vec" in sol.message
    assert sol.solver_calls == sol.iterations + sol.refused_updates  # the refused call counts too
    assert sol.success and SP.is_feasible(sol.x, PLAN_START), (sol.status, sol.violation)
    again = c.solve(PLAN_START)  # the same question, the same answer (and the same refusal)
    np.testing.assert_array_equal(again.x, sol.x)
    assert again.refused_updates == sol.refused_updates
