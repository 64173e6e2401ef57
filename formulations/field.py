"""Fast evaluation of a :class:`memory.DensityMap`'s field (value, gradient, Hessian) at a few points.

``DensityMap.value`` / ``gradient`` go through FITPACK, whose derivative routines cost ~50–100 µs
per call even for ten points. A sequential-QP back-end evaluates the field several times per
sub-problem, so :class:`SplineField` evaluates *the same* cubic B-spline (same knots, same
coefficients, same clamping rule; equal to FITPACK's numbers to ~1e-13) with a few batched numpy
operations: for each point the 4 × 4 block of coefficients is contracted with the point's 4 basis
values (and their first and second derivatives) along each axis. The basis-to-monomial matrices
depend only on the knots and are cached per grid.
"""

from __future__ import annotations

import math
import weakref

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import BSpline

from memory.grid import DensityMap, Grid

__all__ = ["SplineField"]

_AXIS_CACHE: dict[tuple[Grid, int], tuple[NDArray, NDArray]] = {}
_FIELD_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _axis_tables(t: NDArray[np.float64]) -> tuple[NDArray, NDArray]:
    """Breakpoints (distinct knots) and, per interval, the ``(4 powers, 4 bases)`` matrix ``M`` with
    ``B_{i+k}(x) = Σ_p M[i, p, k] (x − bp[i])^p`` for the 4 bases non-zero on interval ``i``."""
    bp = np.unique(t)
    nc = len(t) - 4
    left = bp[:-1]
    spl = BSpline(t, np.eye(nc), 3, extrapolate=False)
    nint = len(left)
    M = np.empty((nint, 4, 4))
    cols = np.arange(nint)[:, None] + np.arange(4)[None, :]
    for p in range(4):
        vals = spl(left, nu=p) / math.factorial(p)  # (nint, nc)
        M[:, p, :] = np.take_along_axis(vals, cols, axis=1)
    # Columns grouped by derivative order: [:, :, 4o:4o+4] maps powers to the o-th derivative of
    # the 4 bases (d/dx of Σ_p a_p d^p is Σ_p p a_p d^(p-1)).
    S = np.diag(np.arange(1.0, 4.0), k=1)  # (S @ M)[p] = (p+1) M[p+1]
    stacked = [M, S @ M, S @ S @ M]
    return bp, np.concatenate(stacked, axis=2)


class SplineField:
    """The cubic B-spline field of one :class:`memory.DensityMap`, evaluated in batched numpy.

    Use :meth:`of` (cached per density map) rather than the constructor.

    Parameters
    ----------
    density : DensityMap
    """

    def __init__(self, density: DensityMap) -> None:
        sd = density.spline_data()
        self.lower = np.asarray(sd.lower, dtype=float)
        self.upper = np.asarray(sd.upper, dtype=float)
        nxc, nyc = len(sd.tx) - 4, len(sd.ty) - 4
        self.coeffs = np.ascontiguousarray(np.asarray(sd.coeffs, dtype=float).reshape(nxc, nyc))
        g = density.grid
        for axis, t in ((0, sd.tx), (1, sd.ty)):
            key = (g, axis)
            if key not in _AXIS_CACHE:
                _AXIS_CACHE[key] = _axis_tables(np.asarray(t, dtype=float))
        self._bx, self._Mx = _AXIS_CACHE[(g, 0)]
        self._by, self._My = _AXIS_CACHE[(g, 1)]
        ar = np.arange(4)
        self._offsets = (ar[:, None] * nyc + ar[None, :]).reshape(1, 4, 4)
        self._nyc = nyc
        self._flat = self.coeffs.reshape(-1)
        self._powers = np.arange(4.0)

    @classmethod
    def of(cls, density: DensityMap) -> SplineField:
        """The (cached) field of ``density``."""
        f = _FIELD_CACHE.get(density)
        if f is None:
            f = cls(density)
            _FIELD_CACHE[density] = f
        return f

    def _eval(self, points: ArrayLike, order: int) -> tuple[NDArray, NDArray]:
        p = np.asarray(points, dtype=float).reshape(-1, 2)
        q = np.minimum(np.maximum(p, self.lower), self.upper)
        inside = (p >= self.lower) & (p <= self.upper)
        k = 4 * (order + 1)
        ix = np.searchsorted(self._bx, q[:, 0], side="right") - 1
        iy = np.searchsorted(self._by, q[:, 1], side="right") - 1
        ix = np.minimum(np.maximum(ix, 0), len(self._bx) - 2)  # np.clip is slower at this size
        iy = np.minimum(np.maximum(iy, 0), len(self._by) - 2)
        vx = np.power((q[:, 0] - self._bx[ix])[:, None], self._powers)[:, None, :]  # (N, 1, 4)
        vy = np.power((q[:, 1] - self._by[iy])[:, None], self._powers)[:, None, :]
        Bx = (vx @ self._Mx[ix, :, :k]).reshape(-1, order + 1, 4)  # (N, order+1, 4 bases)
        By = (vy @ self._My[iy, :, :k]).reshape(-1, order + 1, 4)
        C = self._flat[(ix * self._nyc + iy)[:, None, None] + self._offsets]  # (N, 4, 4)
        D = Bx @ C @ By.transpose(0, 2, 1)  # (N, order+1, order+1): d^a/dx^a d^b/dy^b
        return D, inside

    def tables(self) -> tuple[NDArray, NDArray, NDArray, NDArray, NDArray, NDArray, NDArray]:
        """The arrays that define the field, for a compiled evaluator of the same spline:
        ``(lower (2,), upper (2,), bx (nbx,), by (nby,), Mx (nbx−1, 4, 12), My (nby−1, 4, 12),
        coeffs (nxc, nyc))`` — the clamp rectangle (m), the breakpoints along x and y (m), per
        interval the powers-to-bases matrices of the value and its first and second derivatives,
        and the spline coefficients. Read-only by convention."""
        return self.lower, self.upper, self._bx, self._by, self._Mx, self._My, self.coeffs

    def value(self, points: ArrayLike) -> NDArray[np.float64]:
        """Field value at each point (m), shape ``(N,)``; same as ``DensityMap.value``."""
        D, _ = self._eval(points, 0)
        return D[:, 0, 0]

    def value_gradient(self, points: ArrayLike) -> tuple[NDArray, NDArray]:
        """Value ``(N,)`` and gradient ``(N, 2)`` (zero along a clamped axis)."""
        D, inside = self._eval(points, 1)
        g = np.stack([D[:, 1, 0], D[:, 0, 1]], axis=1) * inside
        return D[:, 0, 0], g

    def derivatives(self, points: ArrayLike) -> tuple[NDArray, NDArray, NDArray]:
        """Value ``(N,)``, gradient ``(N, 2)`` and Hessian ``(N, 2, 2)``, as
        ``DensityMap.derivatives``."""
        D, inside = self._eval(points, 2)
        ix = inside[:, 0].astype(float)
        iy = inside[:, 1].astype(float)
        g = np.stack([D[:, 1, 0] * ix, D[:, 0, 1] * iy], axis=1)
        hxy = D[:, 1, 1] * ix * iy
        H = np.empty((D.shape[0], 2, 2))
        H[:, 0, 0] = D[:, 2, 0] * ix
        H[:, 1, 1] = D[:, 0, 2] * iy
        H[:, 0, 1] = hxy
        H[:, 1, 0] = hxy
        return D[:, 0, 0], g, H
