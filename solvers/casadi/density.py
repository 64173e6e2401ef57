"""CasADi-family internal: the crowd density field and the array ops as CasADi expressions.

Used by :mod:`solvers.casadi.nlp` (and so by the ``casadi-*`` back-ends of
:mod:`solvers.casadi.backend`) only; the other families evaluate the field with numpy
(:class:`formulations.field.SplineField`).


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

The ops
-------
:data:`CASADI_OPS` is :class:`formulations.expressions.ArrayOps` over CasADi SX/MX column vectors,
so the NLP is built from the same expressions as the numpy evaluation.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from memory import DensityMap, Grid

__all__ = ["CASADI_OPS", "DENSITY_MODES", "CasadiDensity"]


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
