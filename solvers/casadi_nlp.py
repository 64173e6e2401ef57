"""CasADi back-ends: IPOPT (``casadi-ipopt``) and ``sqpmethod`` (``casadi-sqp``) on one NLP per shape.

The density field
-----------------
:class:`CasadiDensity` reproduces :meth:`memory.DensityMap.value` exactly (to round-off) as a CasADi
expression whose B-spline **coefficients are a parameter**: the knots depend only on the grid, so
the NLP is built once per :class:`formulations.Shape` and each new density map is passed as
parameter values. Two equivalent evaluators are offered (``mode``):

``"gather"`` (default)
    Per point: clamp to the rectangle of cell centres, find the knot interval with ``casadi.low``,
    gather the 16 active coefficients and 2 × 6 local knots with symbolic indexing, and run de Boor's
    algorithm in an expanded SX function mapped over the points. About 20 MX nodes for all points.
``"bspline"``
    ``casadi.bspline(q, C, knots, [3, 3], 1, {"inline": True})`` per point, with the coefficients
    re-ordered to CasADi's column-major convention (x fastest; FITPACK's ``tck`` is x-major, y
    fastest). Same numbers; its derivative graph is ~10× larger, so it is slower inside a solver.

Neither can be expanded to SX (``BSplineParametric`` and ``Low`` have no SX evaluation in CasADi
3.8.2; an SX coefficient vector of ~40,000 entries would also be slow to pass), so the NLP is an MX
graph that calls an *expanded* SX function for all other maths (cost and constraints written once
in :mod:`formulations.expressions`) and the density evaluator above for ``P``.

The clamp uses ``if_else(p < lo, lo, if_else(p > hi, hi, p))`` rather than ``fmin``/``fmax``:
CasADi differentiates ``fmax(p, lo)`` at ``p == lo`` as 1/2, while :meth:`DensityMap.gradient`
counts a point on the clamp box as inside (full gradient). Values are identical either way.

The NLP (:class:`CasadiNLP`)
----------------------------
Built once per shape: cost and constraints from :mod:`formulations.expressions` over SX symbols
(:data:`CASADI_OPS`), the gathered knots/coefficients entering as inputs (their derivative is zero
almost everywhere), so gradient, Jacobian and Lagrangian Hessian are expanded SX functions handed to
``nlpsol`` (``grad_f``/``jac_g``/``hess_lag`` for IPOPT, ``jac_fg``/``hess_lag`` for sqpmethod); MX
only gathers. ``nlpsol``'s own ``expand=True`` is impossible here (see above) and unnecessary.
Parameters: start, goal, ``α·d_e2g``, step and length bounds, obstacle centres and clearances, and a
*window* of B-spline coefficients around ``wp_1`` (option ``window_m``, default 6 m ≥ ``d_l``; it
is rebuilt larger on demand, and cut out of the whole coefficient vector inside CasADi), so a
function call costs the same on a 20 m or a 70 m map. Implied box bounds ``wp_1 ± length_max``
keep every iterate inside the window and SQP steps finite.

Solving (:class:`CasadiCompiled`)
---------------------------------
Primal and dual warm start (``lam_g0``/``lam_x0`` of the previous solve, shifted one waypoint on when
the warm start is the shifted previous path; a repeated last waypoint is first moved one step
towards the goal). IPOPT uses a cold and a warm instance (``warm_start_init_point``,
``mu_init`` 1e-6). ``sqpmethod`` uses the exact Hessian, eigen-clipped to positive definite in a
small numpy callback (CasADi's ``regularize`` made convergence linear; its ``eigen-clip`` misbehaves
in 3.8.2; BFGS needs ~5× more iterations), with DAQP as QP solver and a longer line search.
A failed or early-stopped attempt is followed by a cold retry from the formulation's initial guess
and, if still unsolved, by fallbacks of the same plug-in (IPOPT: monotone barrier, then L-BFGS;
sqpmethod: BFGS); the lowest objective among exactly feasible results wins, and ``iterations`` sums
all attempts. Statuses come from ``stats()["return_status"]`` (:func:`map_status`); the exact check
decides success.
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from formulations import expressions as ex
from formulations.obstacles import point_segment_distance
from memory import DensityMap, Grid
from solvers.base import finish, guarded_solve, prepare_warm_start

__all__ = [
    "CasadiDensity",
    "CasadiNLP",
    "CasadiBackend",
    "CasadiCompiled",
    "DENSITY_MODES",
    "CASADI_OPS",
    "backends",
    "map_status",
]

#: Density evaluator modes of :class:`CasadiDensity`.
DENSITY_MODES = ("gather", "bspline")


def _de_boor_cubic(x: Any, t: Any, c: list[Any]) -> Any:
    """Cubic de Boor recursion on one interval.

    Parameters
    ----------
    x : SX scalar
        Evaluation point, in ``[t[2], t[3]]``.
    t : SX vector, shape (6,)
        Knots ``T[k-2] .. T[k+3]`` around the interval ``[T[k], T[k+1])``.
    c : list of 4 SX scalars
        Coefficients ``c[k-3] .. c[k]``.
    """
    d = list(c)
    for r in range(1, 4):
        for j in range(3, r - 1, -1):
            a = (x - t[j - 1]) / (t[j + 3 - r] - t[j - 1])
            d[j] = (1 - a) * d[j - 1] + a * d[j]
    return d[3]


class CasadiDensity:
    """Parametric CasADi evaluator of a :class:`memory.DensityMap` field on one grid.

    Parameters
    ----------
    grid : Grid
        The density grid (at least 4 × 4 cells). Knots are derived from it once.
    mode : {"gather", "bspline"}
        Evaluator (see the module docstring). Both reproduce :meth:`DensityMap.value` and
        :meth:`DensityMap.gradient` to round-off.

    Attributes
    ----------
    n_coef : int
        Length of the coefficient parameter vector: ``nx * ny`` (an interpolating spline has as
        many coefficients as cells), ordered as :meth:`coefficients` says.
    """

    def __init__(self, grid: Grid, mode: str = "gather") -> None:
        if mode not in DENSITY_MODES:
            raise ValueError(f"mode: must be one of {DENSITY_MODES}, got {mode!r}")
        self.grid = grid
        self.mode = mode
        ref = DensityMap(grid, np.zeros(grid.shape)).spline_data()
        self.tx = ref.tx
        self.ty = ref.ty
        self.lower = ref.lower
        self.upper = ref.upper
        self.ncx = len(ref.tx) - 4
        self.ncy = len(ref.ty) - 4
        self.n_coef = self.ncx * self.ncy
        self._cache_key: DensityMap | None = None
        self._cache_val: NDArray[np.float64] | None = None
        self._functions: dict[int, ca.Function] = {}
        # SX core of the "gather" mode: one point, local knots and 16 coefficients -> value.
        xs = ca.SX.sym("q", 2)
        tx6 = ca.SX.sym("tx", 6)
        ty6 = ca.SX.sym("ty", 6)
        c16 = ca.SX.sym("c", 16)
        rows = [_de_boor_cubic(xs[1], ty6, [c16[4 * a + b] for b in range(4)]) for a in range(4)]
        val = _de_boor_cubic(xs[0], tx6, rows)
        self._core = ca.Function("density_core", [xs, tx6, ty6, c16], [val])

    # ---- numeric side ----------------------------------------------------------------------
    def coefficients(self, density: DensityMap) -> NDArray[np.float64]:
        """The parameter vector for ``density``, shape ``(n_coef,)``.

        In ``"gather"`` mode FITPACK's x-major order (``c[i * ncy + j]``), in ``"bspline"`` mode
        CasADi's column-major order (``c[i + j * ncx]``). The last map's vector is cached, so
        passing the same :class:`DensityMap` object again costs nothing.

        Raises
        ------
        ValueError
            If the map's grid differs from this evaluator's grid.
        """
        if density is self._cache_key and self._cache_val is not None:
            return self._cache_val
        if density.grid != self.grid:
            raise ValueError(f"density: its grid {density.grid} differs from the compiled grid {self.grid}")
        sd = density.spline_data()
        if (
            sd.tx.shape != self.tx.shape
            or not np.array_equal(sd.tx, self.tx)
            or not np.array_equal(sd.ty, self.ty)
        ):
            raise ValueError("density: its spline knots differ from the compiled grid's knots")
        c = np.asarray(sd.coeffs, dtype=float)
        if self.mode == "bspline":
            c = c.reshape(self.ncx, self.ncy).ravel(order="F")
        c = np.ascontiguousarray(c)
        self._cache_key, self._cache_val = density, c
        return c

    # ---- symbolic side ---------------------------------------------------------------------
    def _clamp(self, W: ca.MX) -> ca.MX:
        k = W.shape[1]
        lo = ca.repmat(ca.DM(self.lower), 1, k)
        hi = ca.repmat(ca.DM(self.upper), 1, k)
        return ca.if_else(W < lo, lo, ca.if_else(W > hi, hi, W))

    def expr(self, W: ca.MX, C: ca.MX, offset: int = 0) -> ca.MX:
        """Field values at the points ``W`` (MX, shape ``(2, k)``, m): an MX column ``(k,)``.

        ``C`` is an MX vector holding the :attr:`n_coef` coefficients from entry ``offset`` on
        (so a solver can keep them at the end of its one parameter vector without a slice copy).
        """
        if W.shape[0] != 2:
            raise ValueError(f"W: expected shape (2, k), got {W.shape}")
        k = W.shape[1]
        Q = self._clamp(W)
        if self.mode == "bspline":
            if offset or C.numel() != self.n_coef:
                C = C[offset : offset + self.n_coef]
            knots = [list(self.tx), list(self.ty)]
            vals = [ca.bspline(Q[:, i], C, knots, [3, 3], 1, {"inline": True}) for i in range(k)]
            return ca.vertcat(*vals)
        tx6, ty6, c16 = self.gather(Q, C, offset)
        return self._core.map(k)(Q, tx6, ty6, c16).T

    #: Rows of the gathered block per point: 6 x-knots, 6 y-knots, 16 coefficients.
    GATHER_ROWS = 28

    def clamp_sx(self, W: ca.SX) -> ca.SX:
        """The clamp of the points ``W`` (SX, ``(2, k)``) to the box of cell centres."""
        return self._clamp(W)

    def gather(
        self, Q: ca.MX, C: ca.MX, offset: int = 0, window: tuple[int, int, Any, Any] | None = None
    ) -> tuple[ca.MX, ca.MX, ca.MX]:
        """Local knots ``(6, k)``, ``(6, k)`` and coefficients ``(16, k)`` of clamped points ``Q``.

        Piecewise constant in ``Q`` (the knot interval's index), so their derivative is zero
        almost everywhere; :meth:`local_value` turns them into the field value.

        ``window = (wx, wy, i0, j0)``: ``C`` holds only the coefficients ``i0 ≤ i < i0 + wx``,
        ``j0 ≤ j < j0 + wy`` (x-major, ``c[(i − i0) wy + (j − j0)]``), ``i0, j0`` symbolic; indices
        outside the window are clamped to its border (see :meth:`window_of`).
        """
        k = Q.shape[1]
        bx = ca.DM(self.tx[3 : self.ncx + 1])  # distinct breakpoints x_0 .. x_end
        by = ca.DM(self.ty[3 : self.ncy + 1])
        jx = ca.fmin(ca.low(bx, Q[0, :].T), bx.numel() - 2)  # interval 0 .. nint - 1
        jy = ca.fmin(ca.low(by, Q[1, :].T), by.numel() - 2)
        kx = jx + 3  # FITPACK interval index: [t[k], t[k+1])
        ky = jy + 3
        offs6 = ca.DM(np.arange(-2, 4))
        ix = ca.repmat(offs6, 1, k) + ca.repmat(kx.T, 6, 1)
        iy = ca.repmat(offs6, 1, k) + ca.repmat(ky.T, 6, 1)
        tx6 = ca.reshape(ca.MX(ca.DM(self.tx))[ca.vec(ix)], 6, k)
        ty6 = ca.reshape(ca.MX(ca.DM(self.ty))[ca.vec(iy)], 6, k)
        a = ca.DM(np.repeat(np.arange(4), 4) - 3)
        b = ca.DM(np.tile(np.arange(4), 4) - 3)
        if window is None:
            ic = ca.repmat(a * self.ncy + b + offset, 1, k) + ca.repmat((kx * self.ncy + ky).T, 16, 1)
        else:
            wx, wy, i0, j0 = window
            li = ca.fmin(ca.fmax(ca.repmat(a, 1, k) + ca.repmat(kx.T - i0, 16, 1), 0), wx - 1)
            lj = ca.fmin(ca.fmax(ca.repmat(b, 1, k) + ca.repmat(ky.T - j0, 16, 1), 0), wy - 1)
            ic = li * wy + lj + offset
        c16 = ca.reshape(C[ca.vec(ic)], 16, k)
        return tx6, ty6, c16

    def window_shape(self, reach: float) -> tuple[int, int]:
        """Coefficient window ``(wx, wy)`` that covers any box ``centre ± reach`` (m)."""
        h = self.grid.cell
        wx = min(self.ncx, int(np.ceil(2 * reach / h)) + 8)
        wy = min(self.ncy, int(np.ceil(2 * reach / h)) + 8)
        return wx, wy

    def window_of(self, centre: ArrayLike, reach: float, shape: tuple[int, int]) -> tuple[int, int]:
        """Origin ``(i0, j0)`` of a ``shape`` window holding every coefficient that the field uses
        on ``centre ± reach`` (m), clamped box included.

        Raises
        ------
        ValueError
            If the window is too small for ``reach`` (build it with :meth:`window_shape`).
        """
        c = np.asarray(centre, dtype=float)
        out = []
        for axis, (t, nc, w) in enumerate(((self.tx, self.ncx, shape[0]), (self.ty, self.ncy, shape[1]))):
            brk = t[3 : nc + 1]
            lo = np.clip(c[axis] - reach, brk[0], brk[-1])
            hi = np.clip(c[axis] + reach, brk[0], brk[-1])
            k_lo = min(int(np.searchsorted(brk, lo, side="right")) - 1, len(brk) - 2) + 3
            k_hi = min(int(np.searchsorted(brk, hi, side="right")) - 1, len(brk) - 2) + 3
            first, last = k_lo - 3, k_hi  # coefficients in use
            if last - first + 1 > w:
                raise ValueError(
                    f"reach: {reach} m needs {last - first + 1} coefficients, the window has {w}"
                )
            i0 = min(max(first - (w - (last - first + 1)) // 2, 0), nc - w)
            out.append(int(i0))
        return out[0], out[1]

    def local_value(self, Q: Any, G: Any) -> Any:
        """Field values ``(k,)`` at clamped points ``Q`` ``(2, k)`` from a gathered block ``G``
        ``(28, k)`` (rows: 6 x-knots, 6 y-knots, 16 coefficients), symbolic (SX or MX)."""
        k = Q.shape[1]
        return self._core.map(k)(Q, G[0:6, :], G[6:12, :], G[12:28, :]).T

    def function(self, k: int) -> ca.Function:
        """``Function("density", [W (2, k), C (n_coef,)], [P (k,)])`` (cached per ``k``)."""
        f = self._functions.get(k)
        if f is None:
            W = ca.MX.sym("W", 2, k)
            C = ca.MX.sym("C", self.n_coef)
            f = ca.Function("density", [W, C], [self.expr(W, C)], ["W", "C"], ["P"])
            self._functions[k] = f
        return f

    def evaluate(self, density: DensityMap, points: ArrayLike) -> tuple[NDArray, NDArray]:
        """Value ``(k,)`` and gradient ``(k, 2)`` at ``points`` ``(k, 2)`` (m) through CasADi.

        A checking aid (tests compare it with :meth:`DensityMap.value` / ``gradient``).
        """
        p = np.atleast_2d(np.asarray(points, dtype=float))
        k = p.shape[0]
        f = self._functions.get(-k)
        if f is None:
            W = ca.MX.sym("W", 2, k)
            C = ca.MX.sym("C", self.n_coef)
            P = self.expr(W, C)
            # each value depends only on its own point, so the gradient of the sum gives all rows
            f = ca.Function("density_vg", [W, C], [P, ca.gradient(ca.sum1(P), W)])
            self._functions[-k] = f
        v, g = f(p.T, self.coefficients(density))
        return np.asarray(v, dtype=float).ravel(), np.asarray(g, dtype=float).T


# ---------------------------------------------------------------------------------------------
# The NLP, built once per shape from formulations.expressions
# ---------------------------------------------------------------------------------------------
class _CasadiOps:
    """:class:`formulations.expressions.ArrayOps` over CasADi SX/MX column vectors."""

    sqrt = staticmethod(ca.sqrt)
    fmin = staticmethod(ca.fmin)
    fmax = staticmethod(ca.fmax)

    @staticmethod
    def sum(a: Any) -> Any:
        return ca.sum1(ca.sum2(a))

    @staticmethod
    def vcat(parts: Any) -> Any:
        return ca.vertcat(*parts)

    @staticmethod
    def rows(col: Any, m: int) -> Any:
        return ca.repmat(col, 1, m)

    @staticmethod
    def cols(vec: Any, k: int) -> Any:
        return ca.repmat(vec.T, k, 1)


CASADI_OPS = _CasadiOps()


def _row_major(M: Any) -> Any:
    """A CasADi ``(k, m)`` matrix flattened row by row (numpy's ``reshape(-1)``)."""
    return ca.reshape(M.T, -1, 1)


class _EigenClip(ca.Callback):
    """``H ↦ V max(Λ, floor) Vᵀ`` for a dense symmetric ``(nx, nx)`` matrix (numpy ``eigh``)."""

    def __init__(self, nx: int, floor: float, cap: float = np.inf) -> None:
        ca.Callback.__init__(self)
        self.nx = nx
        self.floor = float(floor)
        self.cap = float(cap)
        #: How many Hessians passed unchanged / were clipped (diagnostics).
        self.n_pd = 0
        self.n_clipped = 0
        self._floor_eye = self.floor * np.eye(nx)
        self.construct("eigen_clip", {})

    def get_n_in(self) -> int:
        return 1

    def get_n_out(self) -> int:
        return 1

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(self.nx, self.nx)

    def get_sparsity_out(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(self.nx, self.nx)

    def eval(self, arg: list) -> list:
        H = arg[0].full()
        if not np.isfinite(self.cap):
            try:  # already safely positive definite: keep the exact Hessian (cheap test)
                np.linalg.cholesky(H - self._floor_eye)
                self.n_pd += 1
                return [H]
            except np.linalg.LinAlgError:
                pass
        self.n_clipped += 1
        w, V = np.linalg.eigh(0.5 * (H + H.T))
        return [(V * np.clip(w, self.floor, self.cap)) @ V.T]


class CasadiNLP:
    """The sub-problem of one shape as a CasADi NLP ``{x, p, f, g}`` with ``g ≤ 0``.

    Parameter vector ``p`` (length :attr:`n_p`): ``[start (2), goal (2), beta, step_max,
    length_max, cx (m), cy (m), R (m), i0, j0, coefficients]``. With ``reach`` (m) the
    coefficients are only a window of ``wx × wy`` around ``start`` (origin ``i0, j0``) that covers
    ``start ± reach``; without, all ``n_coef``. The window keeps every CasADi function call cheap
    whatever the map size (each call copies ``p``). The constraint rows follow
    :data:`formulations.CONSTRAINT_GROUPS` and the row order of ``SubProblem.constraint_values``.
    """

    def __init__(
        self,
        subproblem: Any,
        density_mode: str = "gather",
        point_clearance: bool = True,
        hessian_floor: float = 1e-6,
        hessian_cap: float = np.inf,
        reach: float | None = None,
    ) -> None:
        self.subproblem = subproblem
        n, m, nx = subproblem.n, subproblem.m, subproblem.nx
        self.n, self.m, self.nx = n, m, nx
        self.density = dens = CasadiDensity(subproblem.shape.grid, density_mode)
        self.n_small = 9 + 3 * m
        self.reach = None if reach is None else float(reach)
        self.window: tuple[int, int] | None = None
        if self.reach is not None and density_mode == "gather":
            w = dens.window_shape(self.reach)
            if w[0] * w[1] < dens.n_coef:
                self.window = w
        self.n_c = dens.n_coef if self.window is None else self.window[0] * self.window[1]
        self.n_p = self.n_small + self.n_c
        self.sizes = subproblem.constraint_sizes()
        if not point_clearance:
            self.sizes["point"] = 0
        self.ng = sum(self.sizes.values())

        # SX core: all maths except the density field, written once in formulations.expressions.
        xs = ca.SX.sym("x", nx)
        ps = ca.SX.sym("ps", self.n_small)
        Pv = ca.SX.sym("P", n)
        start, goal = ps[0:2], ps[2:4]
        beta, step_max, length_max = ps[4], ps[5], ps[6]
        cx, cy, R = ps[7 : 7 + m], ps[7 + m : 7 + 2 * m], ps[7 + 2 * m : 7 + 3 * m]
        ops = CASADI_OPS
        X, Y = ex.split_waypoints(xs, start, ops)
        f = ex.cost(X, Y, goal, beta, lambda _X, _Y: Pv, ops)
        groups = [ex.step_constraint(X, Y, step_max, ops), ex.length_constraint(X, Y, length_max, ops)]
        if m:
            if point_clearance:
                groups.append(_row_major(ex.point_clearance_constraint(X, Y, cx, cy, R, m, ops)))
            groups.append(_row_major(ex.segment_clearance_constraint(X, Y, cx, cy, R, m, ops)))
        g = ca.vertcat(*groups)
        self.core = ca.Function("rho_core", [xs, ps, Pv], [f, g], ["x", "ps", "P"], ["f", "g"])

        #: Hand-built derivative functions per nlpsol plug-in (empty in "bspline" mode).
        self.derivatives: dict[str, dict[str, ca.Function]] = {}
        x = ca.MX.sym("x", nx)
        p = ca.MX.sym("p", self.n_p)
        W = ca.horzcat(p[0:2], ca.reshape(x, 2, n - 1))
        if density_mode == "bspline":
            # MX graph, derivatives generated by nlpsol (slower; kept as a cross-check)
            P = self.density.expr(W, p, offset=self.n_small)
            f_mx, g_mx = self.core(x, p[: self.n_small], P)
        else:
            # All maths in SX with the gathered knots/coefficients as inputs (their derivative
            # w.r.t. x is zero a.e.), so every derivative is an expanded SX function; MX only
            # gathers the 28 numbers per waypoint out of the coefficient block of p.
            Gs = ca.SX.sym("G", CasadiDensity.GATHER_ROWS, n)
            Ws = ca.horzcat(start, ca.reshape(xs, 2, n - 1))
            Ps = self.density.local_value(self.density.clamp_sx(Ws), Gs)
            fs = ca.substitute(f, Pv, Ps)
            lam_f = ca.SX.sym("lam_f")
            lam_g = ca.SX.sym("lam_g", self.ng)
            lag = lam_f * fs + ca.dot(lam_g, g)
            H = ca.hessian(lag, xs)[0]
            grad = ca.gradient(fs, xs)
            jac = ca.jacobian(g, xs)
            sx_f = ca.Function("rho_f", [xs, ps, Gs], [fs])
            sx_g = ca.Function("rho_g", [xs, ps], [g])
            sx_grad = ca.Function("rho_grad_f", [xs, ps, Gs], [fs, grad])
            sx_jac = ca.Function("rho_jac_g", [xs, ps], [g, jac])
            sx_jac_fg = ca.Function("rho_jac_fg", [xs, ps, Gs], [fs, grad, g, jac])
            sx_hess = ca.Function("rho_hess_l", [xs, ps, Gs, lam_f, lam_g], [H])
            sx_hess_triu = ca.Function("rho_hess_l_triu", [xs, ps, Gs, lam_f, lam_g], [ca.triu(H)])
            #: The expanded SX functions (for inspection).
            self.sx = {f.name(): f for f in (sx_f, sx_g, sx_grad, sx_jac, sx_jac_fg, sx_hess, sx_hess_triu)}
            Q = self.density.clamp_sx(W)
            win = None
            if self.window is not None:
                win = (*self.window, p[self.n_small - 2], p[self.n_small - 1])
            G = ca.vertcat(*self.density.gather(Q, p, offset=self.n_small, window=win))
            pss = p[: self.n_small]
            f_mx = sx_f(x, pss, G)
            g_mx = sx_g(x, pss)
            lf = ca.MX.sym("lam_f")
            lg = ca.MX.sym("lam_g", self.ng)
            xp, hin = ["x", "p"], ["x", "p", "lam_f", "lam_g"]
            self.derivatives["ipopt"] = {
                "grad_f": ca.Function("nlp_grad_f", [x, p], sx_grad(x, pss, G), xp, ["f", "grad_f_x"]),
                "jac_g": ca.Function("nlp_jac_g", [x, p], sx_jac(x, pss), xp, ["g", "jac_g_x"]),
                "hess_lag": ca.Function(
                    "nlp_hess_l",
                    [x, p, lf, lg],
                    [sx_hess_triu(x, pss, G, lf, lg)],
                    hin,
                    ["triu_hess_gamma_x_x"],
                ),
            }
            # sqpmethod needs a positive definite Hessian for its QP; CasADi's "regularize" (a
            # Gershgorin shift) is so conservative that convergence turns linear and slow, and its
            # "eigen-clip" misbehaves in 3.8.2, so the exact Hessian is eigen-clipped here.
            self._clip = _EigenClip(nx, hessian_floor, hessian_cap)
            self.derivatives["sqpmethod"] = {
                "jac_fg": ca.Function(
                    "nlp_jac_fg", [x, p], sx_jac_fg(x, pss, G), xp, ["f", "grad_f_x", "g", "jac_g_x"]
                ),
                "hess_lag": ca.Function(
                    "nlp_hess_l",
                    [x, p, lf, lg],
                    [self._clip(ca.densify(sx_hess(x, pss, G, lf, lg)))],
                    hin,
                    ["hess_gamma_x_x"],
                ),
            }
        self.problem = {"x": x, "p": p, "f": f_mx, "g": g_mx}
        self.lbg = ca.DM.inf(self.ng) * -1
        self.ubg = ca.DM.zeros(self.ng)
        self._c_density: DensityMap | None = None
        self._c_dm: ca.DM | None = None

    def runner(self, solver: ca.Function) -> ca.Function:
        """``run(x0, lam_g0, lam_x0, lbx, ubx, small, C) -> (x, f, lam_g, lam_x)`` around ``solver``.

        ``C`` is the whole coefficient vector (a DM cached per density map): cutting the window
        out of it happens inside CasADi, so no large array crosses from Python per solve.
        """
        nx, ng = self.nx, self.ng
        X0, LG, LX = ca.MX.sym("x0", nx), ca.MX.sym("lam_g0", ng), ca.MX.sym("lam_x0", nx)
        LBX, UBX = ca.MX.sym("lbx", nx), ca.MX.sym("ubx", nx)
        SM = ca.MX.sym("small", self.n_small)
        CF = ca.MX.sym("C", self.density.n_coef)
        if self.window is None:
            Cw = CF
        else:
            wx, wy = self.window
            base = ca.DM(np.add.outer(np.arange(wx) * self.density.ncy, np.arange(wy)).reshape(-1))
            Cw = CF[base + SM[self.n_small - 2] * self.density.ncy + SM[self.n_small - 1]]
        r = solver(
            x0=X0, p=ca.vertcat(SM, Cw), lbx=LBX, ubx=UBX, lbg=self.lbg, ubg=self.ubg, lam_g0=LG, lam_x0=LX
        )
        return ca.Function(
            "run",
            [X0, LG, LX, LBX, UBX, SM, CF],
            [r["x"], r["f"], r["lam_g"], r["lam_x"]],
            ["x0", "lam_g0", "lam_x0", "lbx", "ubx", "small", "C"],
            ["x", "f", "lam_g", "lam_x"],
        )

    def needs(self, params: Any) -> float:
        """Half-width (m) of the box the waypoints of ``params`` live in (``length_max``)."""
        return float(params.length_max) * (1 + 1e-9) + 1e-9

    def fits(self, params: Any) -> bool:
        """Whether the compiled window covers the waypoints' box for ``params``."""
        return self.window is None or self.needs(params) <= self.reach

    def parameters(self, params: Any) -> tuple[NDArray[np.float64], ca.DM]:
        """``(small, C)`` for :meth:`runner`: the small parameters ``(n_small,)`` and the whole
        coefficient vector as a DM (converted once per density map object)."""
        if params.density is not self._c_density:
            self._c_dm = ca.DM(self.density.coefficients(params.density).tolist())
            self._c_density = params.density
        c = params.circles
        i0 = j0 = 0
        if self.window is not None:
            i0, j0 = self.density.window_of(params.start, self.needs(params), self.window)
        small = np.concatenate(
            [
                params.start,
                params.goal,
                [params.beta, params.step_max, params.length_max],
                c[:, 0],
                c[:, 1],
                params.clearance,
                [i0, j0],
            ]
        )
        return small, self._c_dm

    def p_value(self, params: Any) -> NDArray[np.float64]:
        """The NLP's parameter vector ``p`` for ``params`` (numpy; for checks and inspection)."""
        small, _ = self.parameters(params)
        c = self.density.coefficients(params.density)
        if self.window is not None:
            wx, wy = self.window
            i0, j0 = int(small[-2]), int(small[-1])
            c = c.reshape(self.density.ncx, self.density.ncy)[i0 : i0 + wx, j0 : j0 + wy].reshape(-1)
        return np.concatenate([small, c])

    def shift_multipliers(self, lam_g: NDArray[np.float64]) -> NDArray[np.float64]:
        """Multipliers of the previous solve moved one waypoint on (to go with a shifted warm start:
        segment/waypoint ``s + 1`` becomes ``s``; the last row is repeated)."""
        out = []
        i = 0
        for name in ("step", "length", "point", "segment"):
            rows = self.sizes.get(name, 0)
            block = lam_g[i : i + rows]
            i += rows
            if name == "length" or rows == 0:
                out.append(block)
                continue
            width = 1 if name == "step" else self.m
            M = block.reshape(self.n - 1, width)
            out.append(np.vstack([M[1:], M[-1:]]).reshape(-1))
        return np.concatenate(out)


# ---------------------------------------------------------------------------------------------
# Status mapping
# ---------------------------------------------------------------------------------------------
#: Solver return statuses that mean "converged".
_CONVERGED = {"Solve_Succeeded"}
#: Statuses of a solver that stopped early; the point is kept as ``feasible`` if it passes the
#: exact check, otherwise the mapped failure status below is reported.
_EARLY_STOP = {
    "Solved_To_Acceptable_Level": "infeasible",
    "Feasible_Point_Found": "infeasible",
    "Maximum_Iterations_Exceeded": "max_iterations",
    "Maximum_CpuTime_Exceeded": "timeout",
    "Maximum_WallTime_Exceeded": "timeout",
    "Search_Direction_Becomes_Too_Small": "infeasible",
    "Restoration_Failed": "infeasible",
}
#: Statuses that claim infeasibility (kept even if the returned point happens to be feasible).
_INFEASIBLE = {"Infeasible_Problem_Detected", "Infeasible_Problem"}


def map_status(return_status: str, success: bool) -> tuple[str, bool]:
    """CasADi/IPOPT ``return_status`` → (:data:`solvers.base.SUB_STATUSES` entry, early stop?).

    ``early stop`` True means: report ``feasible`` instead if the exact check passes.
    """
    if return_status in _CONVERGED or (success and return_status not in _EARLY_STOP):
        return "optimal", False
    if return_status in _EARLY_STOP:
        return _EARLY_STOP[return_status], True
    if return_status in _INFEASIBLE:
        return "infeasible", False
    return "solver_error", False


# ---------------------------------------------------------------------------------------------
# Compiled solvers and back-ends
# ---------------------------------------------------------------------------------------------
_IPOPT_DEFAULTS: dict[str, Any] = {
    "print_level": 0,
    "sb": "yes",
    "max_iter": 200,
    "max_wall_time": 10.0,
    "mu_strategy": "adaptive",
    "tol": 1e-8,
    "constr_viol_tol": 1e-8,
}
_IPOPT_WARM: dict[str, Any] = {
    "warm_start_init_point": "yes",
    "mu_init": 1e-6,
    "warm_start_bound_push": 1e-9,
    "warm_start_bound_frac": 1e-9,
    "warm_start_slack_bound_push": 1e-9,
    "warm_start_slack_bound_frac": 1e-9,
    "warm_start_mult_bound_push": 1e-9,
}


def _extend_last_waypoint(x0: NDArray[np.float64], params: Any, margin: float = 1e-3) -> NDArray[np.float64]:
    """Replace a repeated last waypoint of a warm start by one step towards the goal.

    The RHO warm start is the previous sub-path shifted by one waypoint, often with its last point
    repeated. A zero-length last segment makes its clearance constraint degenerate (the closest
    point parameter jumps) and leaves the new last waypoint a full step from where it will go;
    IPOPT then needs more iterations warm than cold. The step is taken only if its segment keeps
    ``R_j + margin`` (m) from every obstacle and stays within the step and length bounds.
    """
    if x0.shape[0] < 4:
        return x0
    a, b = x0[-4:-2], x0[-2:]
    if float(np.hypot(*(b - a))) > 1e-9:
        return x0
    v = params.goal - b
    dist = float(np.hypot(*v))
    W = np.vstack([params.start, x0.reshape(-1, 2)])
    used = float(np.sum(np.hypot(*(W[1:] - W[:-1]).T)))
    step = min(params.step_max, dist, params.length_max - used) * (1 - 1e-6)
    if step <= 1e-9:
        return x0
    c = b + v / dist * step
    circ = params.circles
    if circ.size:
        d = point_segment_distance(circ[:, :2], b[None, :], c[None, :])
        if np.any(d < params.clearance + margin):
            return x0
    out = x0.copy()
    out[-2:] = c
    return out


class CasadiCompiled:
    """One CasADi ``nlpsol`` (or a cold/warm pair for IPOPT) for one shape.

    Built by :meth:`CasadiBackend.compile`; see :class:`solvers.base.Compiled`. Keeps the last
    solution's multipliers: a solve with a ``warm_start`` starts from them (shifted one waypoint
    on when ``warm_start`` is the previous solution shifted, as the RHO planner passes it).
    """

    def __init__(
        self,
        name: str,
        subproblem: Any,
        plugin: str,
        options: dict[str, Any],
        density_mode: str = "gather",
        point_clearance: bool = True,
    ):
        t0 = time.perf_counter()
        self.name = name
        self.subproblem = subproblem
        self.plugin = plugin
        options = dict(options)
        floor = float(options.pop("hessian_floor", 1e-6))
        self.box_bounds = bool(options.pop("box_bounds", True))
        self.warm_start = str(options.pop("warm_start", "primal-dual"))
        if self.warm_start not in ("primal-dual", "primal", "none"):
            raise ValueError(
                f"warm_start: must be 'primal-dual', 'primal' or 'none', got {self.warm_start!r}"
            )
        reach = options.pop("window_m", 6.0)
        self._nlp_args = {
            "density_mode": density_mode,
            "point_clearance": point_clearance,
            "hessian_floor": floor,
        }
        self._fname = "".join(ch if ch.isalnum() else "_" for ch in name).strip("_") or "rho"
        if plugin == "ipopt":
            unknown = set(options) - {"ipopt", "ipopt_warm"}
            if unknown:
                raise ValueError(f"options: unknown casadi-ipopt option(s) {sorted(unknown)}")
        self.fallback = bool(options.pop("fallback", True))
        self._fallbacks: list[tuple[str, ca.Function]] = []
        self._options = options
        self._build(None if reach is None else float(reach))
        self.tol = 1e-6
        #: The solver's own objective value (CasADi evaluation) at its last returned point.
        self.last_objective = float("nan")
        self._last_x: NDArray[np.float64] | None = None
        self._last_lam_g: NDArray[np.float64] | None = None
        self._last_lam_x: NDArray[np.float64] | None = None
        self.build_time_s = time.perf_counter() - t0

    def _build(self, reach: float | None) -> None:
        """(Re)build the NLP (coefficient window ``reach`` m, or the whole grid) and its solvers."""
        self.nlp = CasadiNLP(self.subproblem, reach=reach, **self._nlp_args)
        base = {"print_time": False, "calc_lam_p": False, "expand": False}
        options, fname = self._options, self._fname
        if self.plugin == "ipopt":
            ipopt = {**_IPOPT_DEFAULTS, **options.get("ipopt", {})}
            warm = {**ipopt, **_IPOPT_WARM, **options.get("ipopt_warm", {})}
            base.update(self.nlp.derivatives.get("ipopt", {}))
            cold_s = ca.nlpsol(fname + "_cold", "ipopt", self.nlp.problem, {**base, "ipopt": ipopt})
            warm_s = ca.nlpsol(fname + "_warm", "ipopt", self.nlp.problem, {**base, "ipopt": warm})
            self._cold, self._warm = self.nlp.runner(cold_s), self.nlp.runner(warm_s)
            if self.fallback:
                # last resorts after a warm and a cold failure, steadier on degenerate sub-problems
                # (collapsed waypoints near the goal): IPOPT's monotone barrier update, then L-BFGS
                mono = {**ipopt, "mu_strategy": "monotone", "mu_init": 1e-2}
                lbfgs = {**ipopt, "hessian_approximation": "limited-memory"}
                self._fallbacks = [
                    (
                        "monotone fallback",
                        self.nlp.runner(
                            ca.nlpsol(fname + "_mono", "ipopt", self.nlp.problem, {**base, "ipopt": mono})
                        ),
                    ),
                    (
                        "L-BFGS fallback",
                        self.nlp.runner(
                            ca.nlpsol(fname + "_lbfgs", "ipopt", self.nlp.problem, {**base, "ipopt": lbfgs})
                        ),
                    ),
                ]
        else:
            opts = {**base, **self.nlp.derivatives.get(self.plugin, {}), **options}
            self._cold = self._warm = self.nlp.runner(ca.nlpsol(fname, self.plugin, self.nlp.problem, opts))
            if opts.get("hessian_approximation") == "exact" and self.fallback:
                # last resort after a warm and a cold exact-Hessian failure: BFGS (slower, steadier
                # where the exact Hessian is badly conditioned, e.g. a waypoint on the goal)
                bfgs = {k: v for k, v in opts.items() if k not in ("hess_lag",)}
                bfgs.update(hessian_approximation="limited-memory", max_iter=150)
                self._fallbacks = [
                    (
                        "BFGS fallback",
                        self.nlp.runner(ca.nlpsol(fname + "_bfgs", self.plugin, self.nlp.problem, bfgs)),
                    )
                ]
        self._lam0 = (np.zeros(self.nlp.ng), np.zeros(self.subproblem.nx))

    def solve(self, params: Any, warm_start: NDArray[np.float64] | None = None) -> Any:
        """Solve one sub-problem; see :meth:`solvers.base.Compiled.solve`."""
        return guarded_solve(
            self.subproblem, params, self.build_time_s, lambda t0: self._solve(params, warm_start, t0)
        )

    def _run(self, solver: ca.Function, args: dict[str, Any]) -> tuple[NDArray, str, bool, int, str, Any]:
        lam_g0, lam_x0 = args.get("lam_g0", self._lam0[0]), args.get("lam_x0", self._lam0[1])
        out = solver(
            x0=args["x0"],
            lam_g0=lam_g0,
            lam_x0=lam_x0,
            lbx=args["lbx"],
            ubx=args["ubx"],
            small=args["small"],
            C=args["C"],
        )
        self.last_objective = float(out["f"])
        stats = solver.stats()
        x = np.asarray(out["x"], dtype=float).reshape(-1)
        return_status = str(stats.get("return_status", "unknown"))
        status, early = map_status(return_status, bool(stats.get("success", False)))
        lam = (
            np.asarray(out["lam_g"], dtype=float).reshape(-1),
            np.asarray(out["lam_x"], dtype=float).reshape(-1),
        )
        return x, status, early, int(stats.get("iter_count", 0)), return_status, lam

    def _solve(self, params: Any, warm_start: NDArray[np.float64] | None, t0: float) -> Any:
        sp = self.subproblem
        if self.warm_start == "none":
            warm_start = None
        x0 = prepare_warm_start(sp, params, warm_start)
        if warm_start is not None:
            x0 = _extend_last_waypoint(x0, params)
        message = ""
        if not self.nlp.fits(params):
            # the coefficient window is too small for this length bound: rebuild (timed, rare)
            self._build(self.nlp.needs(params) * 1.25)
            self._last_x = self._last_lam_g = self._last_lam_x = None
            message = f"rebuilt for a {self.nlp.reach:.2f} m window; "
        small, C = self.nlp.parameters(params)
        # Implied bounds: every waypoint lies within length_max of wp_1. They keep SQP steps finite
        # where a linearised step constraint is vacuous (zero-length segments near the goal).
        if self.box_bounds:
            reach = params.length_max * (1 + 1e-9) + 1e-9
            lbx = np.tile(params.start - reach, sp.n - 1)
            ubx = np.tile(params.start + reach, sp.n - 1)
            x0 = np.clip(x0, lbx, ubx)
        else:
            lbx, ubx = np.full(sp.nx, -np.inf), np.full(sp.nx, np.inf)
        base = {"small": small, "C": C, "lbx": lbx, "ubx": ubx}
        warm = (
            warm_start is not None
            and self.warm_start == "primal-dual"
            and self._last_lam_g is not None
            and self._last_x is not None
        )
        attempts: list[tuple[str, ca.Function, dict[str, Any]]] = []
        if warm:
            lam_g, lam_x = self._last_lam_g, self._last_lam_x
            if x0.shape[0] > 2 and np.allclose(x0[:-2], self._last_x[2:], rtol=0, atol=1e-9):
                lam_g = self.nlp.shift_multipliers(lam_g)
                lam_x = np.concatenate([lam_x[2:], lam_x[-2:]])
            attempts.append(("warm", self._warm, {**base, "x0": x0, "lam_g0": lam_g, "lam_x0": lam_x}))
        else:
            attempts.append(("warm" if warm_start is not None else "cold", self._cold, {**base, "x0": x0}))
        if warm_start is not None:
            # A warm start can strand a local method (e.g. near the goal, where the bounds shrink
            # and the shifted path violates them): retry cold, from the feasible initial guess.
            attempts.append(("cold retry", self._cold, {**base, "x0": None}))
        for label, fb in self._fallbacks:
            attempts.append((label, fb, {**base, "x0": None}))
        self._last_x = self._last_lam_g = self._last_lam_x = None
        iters = 0
        notes: list[str] = []
        best: tuple[float, tuple] | None = None  # least violation so far
        feasible: tuple[float, tuple] | None = None  # lowest objective among exactly feasible early stops
        guess: NDArray[np.float64] | None = None
        for label, solver, args in attempts:
            if label.endswith("fallback") and feasible is not None:
                break  # a feasible early stop is good enough; the fallback is for failures
            if args["x0"] is None:  # the feasible initial guess, computed only when a retry needs it
                if guess is None:
                    guess = sp.initial_guess(params)
                args["x0"] = guess
            run = self._run(solver, args)
            xr, st, early_r, it, rs, lam = run
            iters += it
            notes.append(f"{label}: {rs}")
            viol = sp.violation(xr, params) if np.all(np.isfinite(xr)) else np.inf
            if best is None or viol < best[0]:
                best = (viol, run)
            if viol <= self.tol and (st == "optimal" or early_r):
                # an early stop at a feasible point (e.g. "search direction too small" after one
                # iteration from a degenerate warm start) is kept, but the next attempt may do
                # better; the lowest objective among the feasible results wins
                if feasible is None or self.last_objective < feasible[0]:
                    feasible = (self.last_objective, run)
                if st == "optimal":
                    break
        if feasible is not None:
            best = (0.0, feasible[1])
        assert best is not None
        x, status, early, _, return_status, lams = best[1]
        if len(notes) == 1:
            msg = "" if status == "optimal" else f"{self.plugin}: {return_status}"
        else:
            msg = f"{self.plugin}: " + "; ".join(notes)
        sol = finish(sp, params, x, status, iters, t0, self.build_time_s, message + msg)
        if early and sol.feasible:
            sol = replace(sol, status="feasible")
        if np.all(np.isfinite(x)):
            self._last_x = x
            self._last_lam_g, self._last_lam_x = lams
        return sol


class CasadiBackend:
    """A CasADi route: ``casadi-ipopt`` or ``casadi-sqp`` (see :func:`backends`).

    Parameters
    ----------
    name : str
        The registry name.
    plugin : {"ipopt", "sqpmethod"}
        The ``nlpsol`` plug-in.
    density_mode : {"gather", "bspline"}
        How the density field is evaluated (:class:`CasadiDensity`).
    point_clearance : bool
        Include the (redundant, smooth) waypoint clearance rows besides the segment rows.
    **options
        Back-end options: ``window_m`` (m, default 6; ``None`` = whole grid), ``box_bounds``
        (default True), ``warm_start`` (``"primal-dual"``, ``"primal"`` or ``"none"``),
        ``fallback`` (default True), ``hessian_floor`` (sqpmethod eigen-clip floor, 1e-6).
        ``nlpsol`` options: for IPOPT, ``ipopt={...}`` (merged over the defaults: quiet,
        ``max_iter`` 200, ``max_wall_time`` 10 s, ``mu_strategy`` adaptive) and ``ipopt_warm={...}``
        (extra options of the warm instance); for ``sqpmethod`` any of its options (``qpsol``,
        ``max_iter``, ...).
    """

    def __init__(
        self,
        name: str,
        plugin: str,
        density_mode: str = "gather",
        point_clearance: bool = True,
        **options: Any,
    ) -> None:
        if plugin not in ("ipopt", "sqpmethod"):
            raise ValueError(f"plugin: must be 'ipopt' or 'sqpmethod', got {plugin!r}")
        if density_mode not in DENSITY_MODES:
            raise ValueError(f"density_mode: must be one of {DENSITY_MODES}, got {density_mode!r}")
        self.name = name
        self.plugin = plugin
        self.density_mode = density_mode
        self.point_clearance = bool(point_clearance)
        self.options = options

    def compile(self, subproblem: Any) -> CasadiCompiled:
        """Build the NLP for ``subproblem.shape`` (see :class:`solvers.base.Backend`)."""
        return CasadiCompiled(
            self.name, subproblem, self.plugin, self.options, self.density_mode, self.point_clearance
        )


#: Default ``sqpmethod`` options: exact Hessian (eigen-clipped by the NLP, see ``_EigenClip``).
SQP_DEFAULTS: dict[str, Any] = {
    "hessian_approximation": "exact",
    "max_iter": 40,
    "max_iter_ls": 20,
    "beta": 0.5,
    "print_header": False,
    "print_iteration": False,
    "print_status": False,
    "error_on_fail": False,
    "tol_pr": 1e-8,
    "tol_du": 1e-7,
}
#: QP plug-in of ``casadi-sqp``.
SQP_QPSOL = "daqp"


def _ipopt(**options: Any) -> CasadiBackend:
    return CasadiBackend("casadi-ipopt", "ipopt", **options)


def _sqp(**options: Any) -> CasadiBackend:
    qpsol = options.pop("qpsol", SQP_QPSOL)
    qp_opts = {"error_on_fail": False, **options.pop("qpsol_options", {})}
    density_mode = options.pop("density_mode", "gather")
    return CasadiBackend(
        "casadi-sqp",
        "sqpmethod",
        density_mode=density_mode,
        **{**SQP_DEFAULTS, "qpsol": qpsol, "qpsol_options": qp_opts, **options},
    )


def backends() -> dict[str, Any]:
    """The CasADi back-ends that work here: ``casadi-ipopt`` and ``casadi-sqp`` (IPOPT, and
    ``sqpmethod`` with the DAQP QP plug-in)."""
    out: dict[str, Any] = {}
    if ca.has_nlpsol("ipopt"):
        out["casadi-ipopt"] = _ipopt
    if ca.has_nlpsol("sqpmethod") and ca.has_conic(SQP_QPSOL):
        out["casadi-sqp"] = _sqp
    return out
