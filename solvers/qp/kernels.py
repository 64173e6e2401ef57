"""Sequential-QP family internal: the per-iteration model of :mod:`solvers.qp.sqp` in C or numpy.

One outer iteration of the sequential QP evaluates the segment geometry, the exact violation and
the cost at the iterate (:meth:`point`), the cost model's gradient and Hessian (:meth:`model`) and
the linearised rows (:meth:`rows`). At this size (≤ 19 variables, a few dozen rows) numpy spends
its time in call overhead, not arithmetic: ~0.35 ms per QP against DAQP's ~0.07 ms. So the three
steps also exist as C (``kernels.c``, beside this file), compiled once by the system
compiler (:func:`solvers.c_compiler.shared_library`, cached in ``<cache>/qp-c`` by a hash of the
source, the compiler and the flags) and called through :mod:`ctypes` on buffers allocated once
per shape. The two forms compute the same formulas in the same order; they can differ in the last
bits where numpy sums pairwise or evaluates ``x³`` with ``pow`` (``tests/test_qp_kernels.py``
holds them to 1e-12 and the reference plans to 1e-6 m).

:func:`make` returns :class:`CKernels` when a compiler works (or a cached library loads) and
:class:`NumpyKernels` otherwise, with the reason in :attr:`form`. ``RHO_BENCH_QP_KERNELS=numpy``
forces the numpy form (the back-end option ``compiled=False`` does the same).
"""

from __future__ import annotations

import ctypes
import os
from functools import lru_cache
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from formulations import expressions as ex
from formulations.field import SplineField
from solvers.c_compiler import load_compiled

__all__ = ["ENV_KERNELS", "FLAGS", "CKernels", "NumpyKernels", "make", "load_library"]

#: Environment variable: ``numpy`` (or ``0``/``off``/``false``/``no``) selects the numpy form.
ENV_KERNELS = "RHO_BENCH_QP_KERNELS"
#: Compiler flags. No ``-ffast-math``: the C must keep IEEE semantics to match numpy.
FLAGS: tuple[str, ...] = ("-O2", "-fno-fast-math", "-ffp-contract=off")
_SOURCE = Path(__file__).with_name("kernels.c")
_OFF = {"numpy", "0", "off", "false", "no"}
_GOAL_EPS = float(ex.GOAL_EPS)
_GOAL_EPS2 = _GOAL_EPS**2


class _Spline(ctypes.Structure):
    _fields_ = [
        ("lower", ctypes.c_void_p),
        ("upper", ctypes.c_void_p),
        ("bx", ctypes.c_void_p),
        ("by", ctypes.c_void_p),
        ("Mx", ctypes.c_void_p),
        ("My", ctypes.c_void_p),
        ("coef", ctypes.c_void_p),
        ("nbx", ctypes.c_int),
        ("nby", ctypes.c_int),
        ("nyc", ctypes.c_int),
    ]


def enabled_by_env() -> bool:
    """False if :data:`ENV_KERNELS` asks for the numpy form."""
    return os.environ.get(ENV_KERNELS, "").strip().lower() not in _OFF


@lru_cache(maxsize=1)
def load_library() -> tuple[ctypes.CDLL | None, str]:
    """The compiled kernels (built on first use, then from the cache) and a description, or None
    and why not (no compiler, or the compile failed)."""
    lib, form = load_compiled(_SOURCE.read_text(), "qp_sqp_kernels", FLAGS, "qp-c")
    if lib is None:
        return None, form
    P, I, D = ctypes.c_void_p, ctypes.c_int, ctypes.c_double
    lib.qp_point.restype = D
    lib.qp_point.argtypes = [I, I, P, P, D, D, P, P, P, D, D, P, P, P, P, P]
    lib.qp_model.restype = None
    lib.qp_model.argtypes = [I, P, P, P, P, D, D, P, P, D, P, P]
    lib.qp_rows.restype = I
    lib.qp_rows.argtypes = [I, I, I, I, I, P, P, P, P, P, P, P, P, P, P, P, D, D, D, D, D]
    lib.qp_rows.argtypes += [P, P, P, P, P, P, P, P]
    lib.qp_prepare.restype = I
    lib.qp_prepare.argtypes = [I, I, I, I, I, I, P, P, P, P, P, P, D, D, P, P, D, P, P, P, P, P]
    lib.qp_prepare.argtypes += [D, D, D, D, D, P, P, D, D, D, D] + [P] * 17
    lib.qp_after.restype = I
    lib.qp_after.argtypes = [I, I, I, I, I, P, P, D, D, P, P, P, P, P, P, P, P, D, D, P, P, I, P, I]
    lib.qp_after.argtypes += [P] * 5
    return lib, form


class NumpyKernels:
    """The model steps in numpy (the reference form; used when no C compiler works).

    Parameters
    ----------
    k : int
        Segments (= free waypoints) of the sub-path.
    m : int
        Obstacle circles of the shape.
    cph, sph, c_e : ndarray, shape (ne,)
        Cosine and sine of the polygon's edge-normal angles and the edges' offsets.
    form : str
        What :attr:`form` says (why this form).
    """

    def __init__(self, k: int, m: int, cph: NDArray, sph: NDArray, c_e: NDArray, form: str = "numpy") -> None:
        self.k, self.m = k, m
        self.cph, self.sph, self.c_e = cph[None, :], sph[None, :], c_e
        self.form = form
        a = np.arange(2)
        blk = lambda i, j: ((2 * i)[:, None, None] + a[None, :, None]) * (2 * k) + (2 * j)[:, None, None] + a  # noqa: E731
        ar = np.arange(k)
        self._diag_idx = blk(ar, ar).reshape(-1)
        self._up_idx = blk(ar[:-1], ar[1:]).reshape(-1)
        self._lo_idx = blk(ar[1:], ar[:-1]).reshape(-1)
        self._ridge_idx = np.arange(2 * k) * (2 * k + 1)
        ne = c_e.size
        self._len_rows = (np.repeat(np.arange(k), ne), np.tile(np.arange(ne), k))

    def point(
        self,
        W: NDArray,
        slot: int,
        O: NDArray,
        R: NDArray,
        S: float,
        L: float,
        goal: NDArray,
        beta: float,
        density,
        field_: SplineField,
    ):
        """Geometry, exact ℓ∞ violation and eq. 31 cost at the waypoints ``W`` ``(k+1, 2)``.

        Returns ``(D (k, 2), ell (k,), E (k, m, 2) or None, dist (k, m) or None, V, f)``; the C form
        writes them into buffer ``slot`` (0 or 1), valid until the next call on that slot.
        """
        D = W[1:] - W[:-1]
        ell2 = (D * D).sum(axis=1)
        ell = np.sqrt(ell2)
        v_step = float(ell.max()) - S
        v_len = float(ell.sum()) - L
        if O.shape[0]:
            Dm = D[:, None, :]
            rel = O[None, :, :] - W[:-1, None, :]  # (k, m, 2): centre minus segment start
            t = (rel * Dm).sum(axis=2) / np.maximum(ell2, 1e-300)[:, None]  # 0 for zero-length segments
            t = np.minimum(np.maximum(t, 0.0), 1.0)
            E = t[..., None] * Dm - rel  # closest point minus centre
            dist = np.sqrt((E * E).sum(axis=2))
            v_clr = float((R[None, :] - dist).max())
        else:
            E = dist = None
            v_clr = -np.inf
        V = max(v_step, v_len, v_clr, 0.0)
        dx = W[:, 0] - goal[0]
        dy = W[:, 1] - goal[1]
        gd = np.sqrt(dx * dx + dy * dy + _GOAL_EPS2) - _GOAL_EPS
        f = float(np.sum(gd) + beta * np.sum(density.value(W)))
        return D, ell, E, dist, V, f

    def model(
        self,
        W: NDArray,
        D: NDArray,
        ell: NDArray,
        goal: NDArray,
        beta: float,
        field_: SplineField,
        lam: NDArray,
        ridge: float,
    ) -> tuple[NDArray, NDArray]:
        """Gradient ``g`` ``(2k,)`` and PSD Hessian ``B`` ``(2k, 2k)`` of the cost model at ``W``
        (see :mod:`solvers.qp.sqp`); ``lam`` ``(k+1,)``: the previous QP's step and length multipliers."""
        k = self.k
        I2 = np.eye(2)
        Wv = W[1:]
        Gv = Wv - goal
        r = np.sqrt(np.einsum("ij,ij->i", Gv, Gv) + _GOAL_EPS2)
        ug = Gv / r[:, None]
        _, gP, HP = field_.derivatives(Wv)
        g = (ug + beta * gP).reshape(-1)
        rr = np.maximum(r, 1e-3)
        Hb = (I2[None] - ug[:, :, None] * ug[:, None, :]) / rr[:, None, None]
        if beta > 0:
            Hd = beta * HP
            lo = 0.5 * (Hd[:, 0, 0] + Hd[:, 1, 1]) - np.sqrt(
                0.25 * (Hd[:, 0, 0] - Hd[:, 1, 1]) ** 2 + Hd[:, 0, 1] ** 2
            )
            neg = lo < 0
            if neg.any():  # project those 2×2 blocks onto the PSD cone (closed form)
                hi = Hd[:, 0, 0] + Hd[:, 1, 1] - lo  # the larger eigenvalue
                gap = hi - lo
                # l1⁺ v1 v1ᵀ with v1 v1ᵀ = (H − l2 I)/(l1 − l2); 0 if both eigenvalues are ≤ 0
                w = np.where(
                    neg & (hi > 0) & (gap > 0), np.maximum(hi, 0.0) / np.where(gap > 0, gap, 1.0), 0.0
                )
                Hp = (Hd - lo[:, None, None] * I2[None]) * w[:, None, None]
                Hd = np.where(neg[:, None, None], Hp, Hd)
            Hb = Hb + Hd
        B = np.zeros((2 * k, 2 * k))
        Bf = B.reshape(-1)
        # curvature of step and length constraints: λ (I − uuᵀ)/‖d‖ on segment s = (wp_s, wp_{s+1})
        lam_s = np.maximum(lam[:k], 0.0) + max(float(lam[k]), 0.0)
        if (lam_s > 0).any():
            ellc = np.maximum(ell, 1e-3)
            U = D / ellc[:, None]
            K = lam_s[:, None, None] * (I2[None] - U[:, :, None] * U[:, None, :]) / ellc[:, None, None]
            Hb = Hb + K  # variable wp_{s+1} is index s
            Hb[:-1] += K[1:]  # wp_s for s >= 1 is index s - 1
            Bf[self._up_idx] = -K[1:].reshape(-1)
            Bf[self._lo_idx] = -K[1:].reshape(-1)
        Bf[self._diag_idx] = Hb.reshape(-1)
        Bf[self._ridge_idx] += ridge
        return g, B

    def rows(self, W, D, ell, E, dist, goal, O, R, S, L, kappa, reach, reach_extra, use_len, nv):
        """The rows ``G z ≤ h`` of one QP (step rows, gauge rows and ``Σ t ≤ L`` when ``use_len``,
        clearance rows of the segments' first end points ``s ≥ 1``, then of their second ones).

        Returns ``(G (rows, nv), h (rows,), ss, ee, i_len)``: the (segment, edge) of each step row
        and the row of ``Σ t ≤ L``.
        """
        k = self.k
        isig = nv - 1
        c_e = self.c_e
        small = ell < 1e-9
        U = D / np.maximum(ell, 1e-9)[:, None]
        if small.any():
            to_goal = goal - W[:-1][small]
            nrm = np.linalg.norm(to_goal, axis=1)
            U[small] = np.where(nrm[:, None] > 0, to_goal / np.where(nrm > 0, nrm, 1.0)[:, None], [1.0, 0.0])
        # polygon edge normals per segment, a vertex of the polygon on the direction u_s
        cph, sph = self.cph, self.sph
        Nx = U[:, 0:1] * cph - U[:, 1:2] * sph  # (k, E)
        Ny = U[:, 1:2] * cph + U[:, 0:1] * sph
        nd = Nx * D[:, 0:1] + Ny * D[:, 1:2]  # n·d_s at the current point
        # step rows: n·(Δ_{s+1} − Δ_s) − σ ≤ S c_e − κ − n·d_s (only edges within reach)
        ss, ee = np.nonzero(nd + reach >= S * c_e[None, :] - kappa)
        n_step = ss.size
        nl = k * c_e.size if use_len else 0
        n_len = nl + 1 if use_len else 0
        sel_s = sel_j = None
        n_c1 = n_c2 = 0
        if dist is not None:
            sel_s, sel_j = np.nonzero(dist <= R[None, :] + reach + reach_extra)
            first = sel_s >= 1
            n_c1 = int(np.count_nonzero(first))
            n_c2 = sel_s.size
        m_rows = n_step + n_len + n_c1 + n_c2
        G = np.zeros((m_rows, nv))
        h = np.empty(m_rows)
        if n_step:
            r = np.arange(n_step)
            nx_, ny_ = Nx[ss, ee], Ny[ss, ee]
            c2 = 2 * ss
            G[r, c2] = nx_
            G[r, c2 + 1] = ny_
            m1 = ss >= 1
            G[r[m1], c2[m1] - 2] = -nx_[m1]
            G[r[m1], c2[m1] - 1] = -ny_[m1]
            G[:n_step, isig] = -1.0
            h[:n_step] = S * c_e[ee] - kappa - nd[ss, ee]
        if use_len:
            # gauge rows: n·(d_s + Δd_s) ≤ c_e t_s + σ, and Σ t_s ≤ L − κ + σ
            sl, el = self._len_rows
            r = n_step + np.arange(nl)
            nx_, ny_ = Nx[sl, el], Ny[sl, el]
            G[r, 2 * sl] = nx_
            G[r, 2 * sl + 1] = ny_
            m1 = sl >= 1
            G[r[m1], 2 * sl[m1] - 2] = -nx_[m1]
            G[r[m1], 2 * sl[m1] - 1] = -ny_[m1]
            G[r, 2 * k + sl] = -c_e[el]
            G[n_step : n_step + nl, isig] = -1.0
            G[n_step + nl, 2 * k : 2 * k + k] = 1.0
            G[n_step + nl, isig] = -1.0
            h[n_step : n_step + nl] = -nd[sl, el]
            h[n_step + nl] = L - kappa
        if n_c2:
            dv = dist[sel_s, sel_j]
            vn = E[sel_s, sel_j] / np.where(dv > 0, dv, 1.0)[:, None]
            vn[dv <= 0] = (1.0, 0.0)  # centre on the segment: any side will do
            req = np.minimum(R[sel_j] + kappa, dv)
            Oj = O[sel_j]
            # end point s (a variable unless s == 0) and end point s + 1 (always a variable)
            row = n_step + n_len
            for e, vm, o, rq in (
                (sel_s[first], vn[first], Oj[first], req[first]),
                (sel_s + 1, vn, Oj, req),
            ):
                if not e.size:
                    continue
                r = row + np.arange(e.size)
                G[r, 2 * e - 2] = -vm[:, 0]
                G[r, 2 * e - 1] = -vm[:, 1]
                h[row : row + e.size] = np.einsum("ij,ij->i", vm, W[e] - o) - rq
                row += e.size
        return G, h, ss, ee, n_step + nl


class CKernels:
    """The model steps in compiled C on buffers allocated once (same interface as
    :class:`NumpyKernels`; returned arrays are views of those buffers)."""

    def __init__(
        self, lib: ctypes.CDLL, k: int, m: int, cph: NDArray, sph: NDArray, c_e: NDArray, form: str
    ) -> None:
        self.lib, self.k, self.m, self.form = lib, k, m, form
        ne = c_e.size
        self.ne = ne
        self._keep = [np.ascontiguousarray(a, dtype=float) for a in (cph, sph, c_e)]
        self._cph, self._sph, self._ce = (a.ctypes.data for a in self._keep)
        self.c_e = self._keep[2]
        mm = max(m, 1)
        self._slots = []
        for _ in range(2):
            bufs = (np.empty((k, 2)), np.empty(k), np.empty((k, mm, 2)), np.empty((k, mm)), np.empty(1))
            self._slots.append((bufs, tuple(b.ctypes.data for b in bufs)))
        self._g = np.empty(2 * k)
        self._B = np.empty((2 * k, 2 * k))
        nv_max = 3 * k + 1
        rows_max = 2 * k * ne + 1 + 2 * k * mm
        self._G = np.empty(rows_max * nv_max)
        self._h = np.empty(rows_max)
        self._ss = np.empty(k * ne, dtype=np.intc)
        self._ee = np.empty(k * ne, dtype=np.intc)
        self._counts = np.zeros(4, dtype=np.intc)
        self._N = np.empty((3, k * ne))
        self._ptr = {
            name: getattr(self, name).ctypes.data
            for name in ("_g", "_B", "_G", "_h", "_ss", "_ee", "_counts")
        }
        self._Nptr = tuple(self._N[i].ctypes.data for i in range(3))
        # the fused step (prepare, DAQP, after): bounds, DAQP's scaled arrays, the answer's use
        self._lb, self._ub, self._z, self._f = (np.empty(nv_max) for _ in range(4))
        self._H = np.empty(nv_max * nv_max)
        self._bu, self._bl = np.empty(nv_max + rows_max), np.empty(nv_max + rows_max)
        self._sense = np.zeros(nv_max + rows_max, dtype=np.intc)
        self._lam_new = np.empty(k + 1)
        self._out = np.empty(5)
        self._W = (np.empty((k + 1, 2)), np.empty((k + 1, 2)))
        self._fused_ptr = tuple(
            getattr(self, name).ctypes.data for name in ("_lb", "_ub", "_H", "_f", "_bu", "_bl", "_sense")
        )
        self._after_ptr = (self._z.ctypes.data, self._lam_new.ctypes.data)
        self._field: SplineField | None = None
        self._ptrs: dict[int, tuple[NDArray, int]] = {}
        self._spline = _Spline()
        self._spline_ref = ctypes.byref(self._spline)

    def _ptr_of(self, a: NDArray) -> int:
        """``a.ctypes.data``, remembered per array object (building the ``ctypes`` view costs
        more than the arithmetic of a kernel call at this size; the arrays passed are those of
        one solve: its goal, circles, bounds and the kernels' own slot buffers)."""
        hit = self._ptrs.get(id(a))
        if hit is not None and hit[0] is a:
            return hit[1]
        if len(self._ptrs) > 256:
            self._ptrs.clear()
        p = a.ctypes.data
        self._ptrs[id(a)] = (a, p)  # the reference keeps the id from being reused
        return p

    def _bind(self, field_: SplineField) -> None:
        """Point the C spline struct at ``field_``'s tables (kept alive while bound)."""
        if field_ is self._field:
            return
        arrays = [np.ascontiguousarray(a, dtype=float) for a in field_.tables()]
        if arrays[4].shape[1:] != (4, 12) or arrays[5].shape[1:] != (4, 12):
            raise ValueError("spline tables: expected (intervals, 4, 12) basis matrices")
        s = self._spline
        s.lower, s.upper, s.bx, s.by, s.Mx, s.My, s.coef = (a.ctypes.data for a in arrays)
        s.nbx, s.nby, s.nyc = arrays[2].size, arrays[3].size, arrays[6].shape[1]
        self._field, self._field_arrays = field_, arrays

    def point(self, W, slot, O, R, S, L, goal, beta, density, field_):
        ptr = self._ptr_of
        self._bind(field_)
        (D, ell, E, dist, f), (pD, pl, pE, pd, pf) = self._slots[slot]
        m = O.shape[0]
        V = self.lib.qp_point(
            self.k,
            m,
            ptr(W),
            ptr(goal),
            beta,
            _GOAL_EPS,
            self._spline_ref,
            ptr(O),
            ptr(R),
            S,
            L,
            pD,
            pl,
            pE,
            pd,
            pf,
        )
        if m == 0:
            return D, ell, None, None, V, float(f[0])
        return D, ell, E[:, :m], dist[:, :m], V, float(f[0])

    def model(self, W, D, ell, goal, beta, field_, lam, ridge):
        ptr = self._ptr_of
        self._bind(field_)
        lam = np.ascontiguousarray(lam, dtype=float)
        p = self._ptr
        self.lib.qp_model(
            self.k,
            ptr(W),
            ptr(D),
            ptr(ell),
            ptr(goal),
            beta,
            _GOAL_EPS,
            self._spline_ref,
            ptr(lam),
            ridge,
            p["_g"],
            p["_B"],
        )
        return self._g, self._B

    def rows(self, W, D, ell, E, dist, goal, O, R, S, L, kappa, reach, reach_extra, use_len, nv):
        ptr = self._ptr_of
        m = O.shape[0]
        if m and self.m != m:
            raise ValueError(f"circles: the kernels were built for {self.m} circles, got {m}")
        p = self._ptr
        pE = ptr(E) if m else self._slots[0][1][2]
        pd = ptr(dist) if m else self._slots[0][1][3]
        # E and dist are views (k, m[, 2]) of (k, m_buf[, 2]) buffers: the C indexes with the buffer's m
        mb = self.m if m else 0
        rows = self.lib.qp_rows(
            self.k,
            mb,
            self.ne,
            nv,
            int(use_len),
            ptr(W),
            ptr(D),
            ptr(ell),
            pE,
            pd,
            ptr(goal),
            self._cph,
            self._sph,
            self._ce,
            ptr(O),
            ptr(R),
            S,
            L,
            kappa,
            reach,
            reach_extra,
            p["_G"],
            p["_h"],
            p["_ss"],
            p["_ee"],
            p["_counts"],
            *self._Nptr,
        )
        n_step = int(self._counts[0])
        G = self._G[: rows * nv].reshape(rows, nv)
        nl = self.k * self.ne if use_len else 0
        return G, self._h[:rows], self._ss[:n_step], self._ee[:n_step], n_step + nl


    def prepare(self, need_model, W, D, ell, E, dist, goal, beta, field_, lam, ridge, O, R, S, L,
                kappa, reach, reach_extra, use_len, nv, lo, hi, rho, V, mu, scale):
        """One QP for DAQP in units of ``scale`` (m), in one C call: :meth:`model` (into the
        buffers read by :meth:`after`) when ``need_model``, :meth:`rows`, the variable bounds of
        ``solvers.qp.sqp._step_bounds`` and DAQP's scaled arrays.

        Returns ``(H (nv, nv), f (nv,), G (rows, nv), bu, bl (nv + rows,), sense (nv + rows,))``:
        views of buffers, valid until the next call (the numbers ``QPCompiled._daqp_solve``
        hands DAQP).
        """
        self._bind(field_)
        ptr = self._ptr_of
        m = O.shape[0]
        lam = np.ascontiguousarray(lam, dtype=float)
        p = self._ptr
        pE = ptr(E) if m else self._slots[0][1][2]
        pd = ptr(dist) if m else self._slots[0][1][3]
        mb = self.m if m else 0
        rows = self.lib.qp_prepare(
            self.k, mb, self.ne, nv, int(use_len), int(need_model),
            ptr(W), ptr(D), ptr(ell), pE, pd, ptr(goal), beta, _GOAL_EPS,
            self._spline_ref, ptr(lam), ridge, self._cph, self._sph, self._ce,
            ptr(O), ptr(R), S, L, kappa, reach, reach_extra, ptr(lo), ptr(hi),
            rho, V, mu, scale,
            p["_g"], p["_B"], p["_G"], p["_h"], p["_ss"], p["_ee"], p["_counts"], *self._Nptr,
            *self._fused_ptr,
        )  # fmt: skip
        self._rows, self._nv, self._mb = rows, nv, mb
        self._use_len = use_len
        n = nv + rows
        return (
            self._H[: nv * nv].reshape(nv, nv),
            self._f[:nv],
            self._G[: rows * nv].reshape(rows, nv),
            self._bu[:n],
            self._bl[:n],
            self._sense[:n],
        )

    def after(self, exitflag, x, lamd, scale, row_tol, R, dist, V, mu, W, slot):
        """Use DAQP's answer to the QP of the last :meth:`prepare` (one C call).

        Returns None if there is no usable step (DAQP failed, a non-finite answer, or a row or
        bound missed by more than ``row_tol`` m), else ``(z (nv,), lam_new (k+1,) or None, Wn
        (k+1, 2), sigma, dq, v_model, pred, step_inf)``: the step (m), the carried step and length
        multipliers (None unless every row multiplier is finite), the next iterate (written into
        buffer ``slot``), the slack, the model's decrease of the cost, the model's violation, the
        predicted merit decrease and the step's ∞-norm (m). Views of buffers, valid until the next
        call.
        """
        nv, rows, k = self._nv, self._rows, self.k
        ptr = self._ptr_of
        n_step = int(self._counts[0])
        i_len = n_step + k * self.ne if self._use_len else -1
        x = np.ascontiguousarray(x, dtype=float)
        lamd = np.ascontiguousarray(lamd, dtype=float)
        pd = ptr(dist) if self._mb else self._slots[0][1][3]
        Wn = self._W[slot]
        p = self._ptr
        code = self.lib.qp_after(
            k, self._mb, nv, rows, int(exitflag), x.ctypes.data, lamd.ctypes.data, scale, row_tol,
            p["_G"], p["_h"], self._fused_ptr[0], self._fused_ptr[1], p["_g"], p["_B"], ptr(R), pd,
            V, mu, p["_ss"], p["_ee"], n_step, self._ce, i_len, ptr(W), *self._after_ptr,
            ptr(Wn), self._out.ctypes.data,
        )  # fmt: skip
        if code < 0:
            return None
        o = self._out
        lam_new = self._lam_new if code == 1 else None
        return self._z[:nv], lam_new, Wn, float(o[0]), float(o[1]), float(o[2]), float(o[3]), float(o[4])


def make(k: int, m: int, cph: NDArray, sph: NDArray, c_e: NDArray, compiled: bool | None = None):
    """The kernels for ``k`` segments and ``m`` circles: C when ``compiled`` is True or None (auto:
    unless :data:`ENV_KERNELS` says numpy) and the library builds, else numpy (with the reason)."""
    if compiled is False or (compiled is None and not enabled_by_env()):
        return NumpyKernels(k, m, cph, sph, c_e, "numpy (compiled=False or RHO_BENCH_QP_KERNELS=numpy)")
    lib, why = load_library()
    if lib is None:
        if compiled:
            raise RuntimeError(f"compiled=True but the C kernels are unavailable: {why}")
        return NumpyKernels(k, m, cph, sph, c_e, f"numpy ({why})")
    return CKernels(lib, k, m, cph, sph, c_e, why)
