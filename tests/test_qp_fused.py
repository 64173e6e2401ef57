"""The fused DAQP step's struct-passing kernel calls (:mod:`solvers.qp.fused`) against the
argument-list calls of :class:`solvers.qp.kernels.CKernels`: the same kernels on the same numbers,
so every output must be bit-identical (not merely close)."""

from __future__ import annotations

import numpy as np
import pytest
from test_qp_kernels import LIB, _state, needs_c

from formulations.field import SplineField
from solvers.qp import kernels as qk
from solvers.qp.fused import FusedContext
from solvers.qp.sqp import _daqp_solve_function, _polygon_edges

DAQP = _daqp_solve_function()


def _kernels(k: int, m: int) -> tuple[qk.CKernels, qk.CKernels]:
    phi, c_e = _polygon_edges((4.0, 20.0, 60.0, 120.0))
    cph, sph = np.cos(phi), np.sin(phi)
    return qk.CKernels(LIB, k, m, cph, sph, c_e, "C"), qk.CKernels(LIB, k, m, cph, sph, c_e, "C")


@needs_c
@pytest.mark.skipif(DAQP is None, reason="daqp is not installed")
@pytest.mark.parametrize("m", [0, 1, 16])
def test_struct_calls_are_bit_identical_to_argument_calls(m: int):
    rng = np.random.default_rng(700 + m)
    k = 9
    old, new = _kernels(k, m)
    ctx = FusedContext(new)
    steps = 0
    for trial in range(30):
        density, W, O, R, goal, lam = _state(rng, k, m)
        field_ = SplineField.of(density)
        S, L = 0.5, (3.0 if trial % 2 else 10.0)
        beta, ridge, kappa, extra, mu, row_tol = 2.5 * (trial % 3), 1e-4, 1e-6, 1e-3, 100.0, 5e-7
        use_len = bool(trial % 2)
        nv = 2 * k + (k if use_len else 0) + 1
        lo = np.full(2 * k, -np.inf) if trial % 4 == 0 else np.full(2 * k, -1.0)
        hi = np.full(2 * k, np.inf) if trial % 4 == 0 else np.full(2 * k, 25.0)
        ctx.begin(goal, O, R, S, L, beta, field_, ridge, kappa, extra, use_len, nv, lo, hi, mu, S, row_tol,
                  qk._GOAL_EPS)  # fmt: skip
        slot = trial % 2
        a = old.point(W, slot, O, R, S, L, goal, beta, density, field_)
        b = ctx.point(W.copy(), slot)
        for x, y in zip(a, b, strict=True):
            if x is None:
                assert y is None
            else:
                np.testing.assert_array_equal(y, x)
        D, ell, E, dist, V, _ = a
        reach, rho = float(rng.uniform(0.1, 1.5)), float(rng.uniform(0.05, 0.5))
        qa = old.prepare(True, W, D, ell, E, dist, goal, beta, field_, lam, ridge, O, R, S, L, kappa,
                         reach, extra, use_len, nv, lo, hi, rho, V, mu, S)  # fmt: skip
        qb = ctx.prepare(True, W, slot, lam, reach, rho, V)
        for x, y in zip(qa, qb, strict=True):
            np.testing.assert_array_equal(y, x)
        x, _, exitflag, info = DAQP(*(np.array(v) for v in qa), primal_tol=1e-10)
        ra = old.after(exitflag, x, info["lam"], S, row_tol, R, dist, V, mu, W, 1 - slot)
        rb = ctx.after(exitflag, x, info["lam"], 1 - slot)
        assert (ra is None) == (rb is None)
        if ra is None:
            continue
        steps += 1
        for x, y in zip(ra, rb, strict=True):
            if x is None:
                assert y is None
            else:
                np.testing.assert_array_equal(np.asarray(y), np.asarray(x))
    assert steps >= 10  # most QPs gave a usable step, so the after() outputs were compared


@needs_c
def test_context_refuses_another_circle_count():
    old, new = _kernels(9, 4)
    ctx = FusedContext(new)
    density, W, O, R, goal, lam = _state(np.random.default_rng(1), 9, 3)
    with pytest.raises(ValueError, match="built for 4 circles, got 3"):
        ctx.begin(goal, O, R, 0.5, 3.0, 0.0, SplineField.of(density), 1e-4, 1e-6, 1e-3, False, 19,
                  np.full(18, -np.inf), np.full(18, np.inf), 100.0, 0.5, 5e-7, qk._GOAL_EPS)  # fmt: skip
