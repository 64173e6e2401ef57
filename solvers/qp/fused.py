"""Sequential-QP family internal: the fused DAQP step's kernels called through one C struct.

:meth:`solvers.qp.kernels.CKernels.point`, ``prepare`` and ``after`` hand the C kernels 16, 50 and
30 arguments per call; ``ctypes`` converts each one (~0.4 µs), so a QP of the fused DAQP path paid
~30 µs for argument passing alone, about as much as DAQP's own solve of a small QP. A
:class:`FusedContext` keeps those arguments in one ``ctypes`` structure (``qp_ctx_t`` in
``kernels.c``): the buffers' addresses once per shape, the sub-problem's goal, circles, bounds and
scalars once per solve (:meth:`FusedContext.begin`), and only the iterate, its geometry slot, the
carried multipliers, the trust radius and the violation per QP. The C entry points
(``qp_ctx_point``, ``qp_ctx_prepare``, ``qp_ctx_after``) call the same kernels with the same
numbers, so the results are bit-identical to the argument-list calls (``tests/test_qp_kernels.py``).
"""

from __future__ import annotations

import ctypes

import numpy as np
from numpy.typing import NDArray

from formulations.field import SplineField

__all__ = ["FusedContext"]

_D, _P, _I = ctypes.c_double, ctypes.c_void_p, ctypes.c_int
_SCALARS = ("beta", "goal_eps", "ridge", "S", "L", "kappa", "reach", "reach_extra", "rho", "V", "mu")
_SCALARS += ("scale", "row_tol")
_POINTERS = ("cph", "sph", "c_e", "sp", "goal", "O", "R", "lo", "hi", "W", "lam", "x", "lamd")
_POINTERS += ("g", "B", "G", "h", "ss", "ee", "counts", "Nx", "Ny", "nd", "lb", "ub", "H", "f")
_POINTERS += ("bu", "bl", "sense", "z", "lam_new", "out")
_INTS = ("k", "m", "ne", "nv", "use_len", "need_model", "slot", "out_slot", "exitflag", "rows")
_INTS += ("n_step", "i_len")


class _Ctx(ctypes.Structure):
    """``qp_ctx_t`` of ``kernels.c`` (same field order)."""

    _fields_ = (
        [(name, _D) for name in _SCALARS]
        + [(name, _P) for name in _POINTERS]
        + [(name, _P * 2) for name in ("D", "ell", "E", "dist", "fc", "Wn")]
        + [(name, _I) for name in _INTS]
    )


def _bind_library(lib: ctypes.CDLL) -> None:
    if getattr(lib, "_rho_ctx_bound", False):
        return
    lib.qp_ctx_point.restype = _D
    lib.qp_ctx_prepare.restype = _I
    lib.qp_ctx_after.restype = _I
    for name in ("qp_ctx_point", "qp_ctx_prepare", "qp_ctx_after"):
        getattr(lib, name).argtypes = [_P]
    lib._rho_ctx_bound = True


class FusedContext:
    """The fused step's kernel calls over the buffers of one :class:`~solvers.qp.kernels.CKernels`.

    Parameters
    ----------
    kern : solvers.qp.kernels.CKernels
        The kernels (their library and buffers; the context writes into the same buffers).
    """

    def __init__(self, kern) -> None:
        self.kern = kern
        lib = kern.lib
        _bind_library(lib)
        self._point_fn, self._prepare_fn = lib.qp_ctx_point, lib.qp_ctx_prepare
        self._after_fn = lib.qp_ctx_after
        c = self._c = _Ctx()
        self._ref = ctypes.addressof(c)
        c.k, c.ne = kern.k, kern.ne
        c.cph, c.sph, c.c_e = kern._cph, kern._sph, kern._ce
        c.sp = ctypes.addressof(kern._spline)
        for name in ("g", "B", "G", "h", "ss", "ee", "counts"):
            setattr(c, name, kern._ptr["_" + name])
        c.Nx, c.Ny, c.nd = kern._Nptr
        c.lb, c.ub, c.H, c.f, c.bu, c.bl, c.sense = kern._fused_ptr
        c.z, c.lam_new = kern._after_ptr
        c.out = kern._out.ctypes.data
        for s, (_, (pD, pl, pE, pd, pf)) in enumerate(kern._slots):
            c.D[s], c.ell[s], c.E[s], c.dist[s], c.fc[s] = pD, pl, pE, pd, pf
        for s in range(2):
            c.Wn[s] = kern._W[s].ctypes.data
        self._views: dict[tuple[int, int], tuple] = {}
        self._W: NDArray | None = None
        # inputs copied into buffers of their own (a copy of a few dozen numbers is cheaper than
        # reading a new array's address through .ctypes): the carried multipliers, DAQP's answer
        self._lam_in = np.empty(kern.k + 1)
        self._x_in = np.empty(kern._H.size)  # ≥ nv
        self._lamd_in = np.empty(kern._bu.size)  # ≥ nv + rows
        c.lam, c.x, c.lamd = (a.ctypes.data for a in (self._lam_in, self._x_in, self._lamd_in))
        self._W_ptr = {id(w): (w, w.ctypes.data) for w in kern._W}  # the kernels' own iterates
        self._W_in = np.empty((kern.k + 1, 2))
        self._W_in_ptr = self._W_in.ctypes.data
        mm = max(kern.m, 1)
        k2 = 2 * kern.k
        self._inputs = (np.empty(2), np.empty((mm, 2)), np.empty(mm), np.empty(k2), np.empty(k2))
        c.goal, c.O, c.R, c.lo, c.hi = (a.ctypes.data for a in self._inputs)

    def begin(
        self, goal: NDArray, O: NDArray, R: NDArray, S: float, L: float, beta: float,
        field_: SplineField, ridge: float, kappa: float, reach_extra: float, use_len: bool, nv: int,
        lo: NDArray, hi: NDArray, mu: float, scale: float, row_tol: float, goal_eps: float,
    ) -> None:  # fmt: skip
        """Set what one solve's QPs share: the goal (2,), circle centres ``O`` (m, 2) and clearances
        ``R`` (m,) (m), step and length bounds ``S``, ``L`` (m), β, the density spline, the ridge,
        ``κ`` (m), the rows' extra reach (m), the length row's use, the variable count, the map box
        ``lo``, ``hi`` (2k,) (m), the penalty μ, DAQP's scale (m) and the row tolerance (m)."""
        kern = self.kern
        m = O.shape[0]
        if m and m != kern.m:
            raise ValueError(f"circles: the kernels were built for {kern.m} circles, got {m}")
        kern._bind(field_)
        c = self._c
        # copied into the context's own buffers (cheaper than reading new arrays' addresses)
        g_, O_, R_, lo_, hi_ = self._inputs
        g_[:] = goal
        lo_[:] = lo
        hi_[:] = hi
        if m:
            O_[:] = O
            R_[:] = R
        c.m = kern.m if m else 0
        c.S, c.L, c.beta, c.ridge, c.kappa, c.reach_extra = S, L, beta, ridge, kappa, reach_extra
        c.use_len, c.nv, c.mu, c.scale, c.row_tol, c.goal_eps = int(use_len), nv, mu, scale, row_tol, goal_eps
        self._W = None

    def _set_W(self, W: NDArray) -> None:
        if W is not self._W:
            hit = self._W_ptr.get(id(W))
            if hit is not None and hit[0] is W:
                self._c.W = hit[1]
            else:  # a first iterate: copied into the context's own buffer
                self._W_in[:] = W
                self._c.W = self._W_in_ptr
            self._W = W  # (an array the solve does not change in place)

    def point(self, W: NDArray, slot: int) -> tuple:
        """:meth:`CKernels.point` at ``W`` (k+1, 2) into buffer ``slot``: ``(D, ell, E, dist, V, f)``."""
        self._set_W(W)
        c = self._c
        c.slot = slot
        V = self._point_fn(self._ref)
        (D, ell, E, dist, f), _ = self.kern._slots[slot]
        m = c.m
        if m == 0:
            return D, ell, None, None, V, float(f[0])
        return D, ell, E, dist, V, float(f[0])

    def prepare(
        self, need_model: bool, W: NDArray, slot: int, lam: NDArray, reach: float, rho: float, V: float
    ) -> tuple:
        """:meth:`CKernels.prepare` at ``W`` whose geometry is in buffer ``slot``: DAQP's
        ``(H, f, G, bu, bl, sense)`` (views of the kernels' buffers, valid until the next call)."""
        self._set_W(W)
        c = self._c
        self._lam_in[:] = lam
        c.need_model, c.slot, c.reach, c.rho, c.V = need_model, slot, reach, rho, V
        rows = self._prepare_fn(self._ref)
        nv = c.nv
        views = self._views.get((nv, rows))
        if views is None:
            kern = self.kern
            n = nv + rows
            views = (
                kern._H[: nv * nv].reshape(nv, nv), kern._f[:nv], kern._G[: rows * nv].reshape(rows, nv),
                kern._bu[:n], kern._bl[:n], kern._sense[:n], kern._z[:nv], self._x_in[:nv],
                self._lamd_in[:n],
            )  # fmt: skip
            self._views[(nv, rows)] = views
        return views[:6]

    def after(self, exitflag: int, x: NDArray, lamd: NDArray, out_slot: int):
        """:meth:`CKernels.after` for the QP of the last :meth:`prepare`, the next iterate into
        buffer ``out_slot``: None, or ``(z, lam_new or None, Wn, sigma, dq, v_model, pred, step_inf)``."""
        c = self._c
        views = self._views[(c.nv, c.rows)]
        views[7][:] = x  # (DAQP's x has nv entries, its multipliers nv + rows)
        views[8][:] = lamd
        c.exitflag, c.out_slot = int(exitflag), out_slot
        code = self._after_fn(self._ref)
        if code < 0:
            return None
        kern = self.kern
        sigma, dq, vm, pred, step_inf = kern._out.tolist()
        z = views[6]
        return z, (kern._lam_new if code == 1 else None), kern._W[out_slot], sigma, dq, vm, pred, step_inf
