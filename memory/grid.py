"""Square-cell grids and density maps on them.

A :class:`Grid` is an axis-aligned rectangle of ``ny × nx`` square cells of side ``cell`` (m), with
its lower-left corner at ``origin`` (m). Arrays on a grid are indexed ``[row, col] = [iy, ix]``: row
0 is the bottom row (smallest y).

A :class:`DensityMap` holds one value per cell (``(ny, nx)``) and a time stamp. Its continuous
field, used by every planner and reproduced exactly by every solver back-end, is **the cubic
interpolating B-spline through the cell-centre values** (FITPACK ``RectBivariateSpline`` with
``kx = ky = 3`` and ``s = 0``), evaluated at the query point **clamped to the rectangle of cell
centres**. Outside that rectangle the field is therefore constant along the clamped axis and its
gradient along that axis is 0. :meth:`DensityMap.spline_data` returns the knots and coefficients so
that another evaluator (a CasADi ``bspline`` interpolant, say) reproduces the same numbers.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import RectBivariateSpline

from memory import _checks as ck
from memory._checks import MAX_GRID_CELLS

__all__ = ["Grid", "DensityMap", "SplineData", "as_points", "MAX_GRID_CELLS"]

_MIN_RELATIVE_CELL = 1e-9
"""A cell must be larger than this times the largest coordinate of the grid's corners (float resolution)."""


def as_points(points: ArrayLike, name: str = "points") -> NDArray[np.float64]:
    """Return ``points`` (m) as a float ``(N, 2)`` array; a single ``(2,)`` point becomes ``(1, 2)``.

    Parameters
    ----------
    points : array_like, shape (N, 2) or (2,)
        World coordinates ``(x, y)`` (m).
    name : str
        The argument's name, used in error messages.

    Raises
    ------
    ValueError
        If the array is not of shape ``(N, 2)`` or ``(2,)``, or holds NaN or infinity.
    ArgumentTypeError
        If ``points`` is not numeric (a ``TypeError`` and a ``ValueError``).
    """
    p = ck.float_array(points, name)
    if p.ndim == 1 and p.shape[0] == 2:
        p = p[None, :]
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"{name}: expected shape (N, 2) or (2,), got {p.shape}")
    if not np.isfinite(p).all():
        raise ValueError(f"{name}: must be finite (no NaN or infinity)")
    return p


def _pair(x: object, name: str, what: str) -> tuple[object, object]:
    if not isinstance(x, (tuple, list, np.ndarray)):
        raise ck.ArgumentTypeError(f"{name}: must be {what}, got {ck.describe(x)}")
    if (isinstance(x, np.ndarray) and x.ndim != 1) or len(x) != 2:
        raise ValueError(f"{name}: must be {what}, got {ck.describe(x)}")
    return x[0], x[1]


@dataclass(frozen=True)
class Grid:
    """A rectangle of square cells.

    Parameters
    ----------
    origin : tuple of float
        World coordinates (m) of the lower-left corner ``(x0, y0)``.
    cell : float
        Side of a cell (m), > 0.
    shape : tuple of int
        ``(ny, nx)``: number of rows (along y) and columns (along x), each ≥ 1, with
        ``ny · nx <=`` :data:`MAX_GRID_CELLS` (20 000 000).

    Raises
    ------
    ValueError
        A non-finite origin or corner, a cell that is not a positive length (or too small to be
        resolved in floating point at the origin: < 1e-9 × the largest corner coordinate), a shape
        that is not two integers >= 1, or more than :data:`MAX_GRID_CELLS` cells.
    ArgumentTypeError
        A value of the wrong type (e.g. a string).
    """

    origin: tuple[float, float]
    cell: float
    shape: tuple[int, int]

    def __post_init__(self) -> None:
        x0, y0 = _pair(self.origin, "origin", "two finite numbers (x0, y0) in m")
        ox, oy = ck.scalar(x0, "origin"), ck.scalar(y0, "origin")
        cell = ck.scalar(self.cell, "cell", "m", gt=0.0)
        n0, n1 = _pair(self.shape, "shape", "two integers (ny, nx) >= 1")
        ny, nx = ck.integer(n0, "shape", ge=1), ck.integer(n1, "shape", ge=1)
        if ny * nx > MAX_GRID_CELLS:
            raise ValueError(
                f"shape: {ny} × {nx} = {ny * nx:,} cells, more than the maximum MAX_GRID_CELLS = "
                f"{MAX_GRID_CELLS:,}"
            )
        far = max(abs(ox), abs(oy), abs(ox + nx * cell), abs(oy + ny * cell))
        if not np.isfinite(far):
            raise ValueError(
                f"cell: the far corner of {ny} × {nx} cells of {cell:g} m from {self.origin} overflows"
            )
        if cell <= _MIN_RELATIVE_CELL * far:
            raise ValueError(
                f"cell: {cell:g} m is too small to be resolved at coordinates of {far:g} m "
                f"(must exceed {_MIN_RELATIVE_CELL:g} × the largest corner coordinate)"
            )
        object.__setattr__(self, "origin", (ox, oy))
        object.__setattr__(self, "cell", cell)
        object.__setattr__(self, "shape", (ny, nx))

    @classmethod
    def from_bounds(cls, xmin: float, xmax: float, ymin: float, ymax: float, cell: float) -> Grid:
        """Grid covering ``[xmin, xmax] × [ymin, ymax]`` (m) with cells of side ``cell`` (m).

        The number of cells is rounded up so the grid covers the whole rectangle.

        Parameters
        ----------
        xmin, xmax, ymin, ymax : float
            Finite bounds (m), ``xmax > xmin`` and ``ymax > ymin``.
        cell : float
            Side of a cell (m), > 0.

        Raises
        ------
        ValueError
            Non-finite or empty bounds, a cell that is not a positive length, or a rectangle that
            would need more than :data:`MAX_GRID_CELLS` cells (the message names ``cell``).
        """
        xmin = ck.scalar(xmin, "xmin", "m")
        xmax = ck.scalar(xmax, "xmax", "m")
        ymin = ck.scalar(ymin, "ymin", "m")
        ymax = ck.scalar(ymax, "ymax", "m")
        if not xmax > xmin:
            raise ValueError(f"xmax: must be > xmin = {xmin:g} m, got {xmax:g}")
        if not ymax > ymin:
            raise ValueError(f"ymax: must be > ymin = {ymin:g} m, got {ymax:g}")
        cell = ck.scalar(cell, "cell", "m", gt=0.0)
        fx = (xmax - xmin) / cell
        fy = (ymax - ymin) / cell
        if not (fx <= MAX_GRID_CELLS and fy <= MAX_GRID_CELLS and fx * fy <= 4.0 * MAX_GRID_CELLS):
            raise ValueError(
                f"cell: {cell:g} m cells over {xmax - xmin:g} m × {ymax - ymin:g} m would be about "
                f"{fx * fy:.3g} cells, more than the maximum MAX_GRID_CELLS = {MAX_GRID_CELLS:,}; "
                "use larger cells"
            )
        nx = max(1, int(np.ceil(fx - 1e-9)))
        ny = max(1, int(np.ceil(fy - 1e-9)))
        if nx * ny > MAX_GRID_CELLS:
            raise ValueError(
                f"cell: {cell:g} m cells over {xmax - xmin:g} m × {ymax - ymin:g} m would be "
                f"{ny} × {nx} = {nx * ny:,} cells, more than the maximum "
                f"MAX_GRID_CELLS = {MAX_GRID_CELLS:,}; "
                "use larger cells"
            )
        return cls((xmin, ymin), cell, (ny, nx))

    # ---- geometry -------------------------------------------------------------------------
    @property
    def ny(self) -> int:
        """Number of rows (cells along y)."""
        return self.shape[0]

    @property
    def nx(self) -> int:
        """Number of columns (cells along x)."""
        return self.shape[1]

    @property
    def cell_area(self) -> float:
        """Area of one cell (m²)."""
        return self.cell * self.cell

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """``(xmin, xmax, ymin, ymax)`` of the whole rectangle (m)."""
        x0, y0 = self.origin
        return (x0, x0 + self.nx * self.cell, y0, y0 + self.ny * self.cell)

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """Same as :attr:`bounds`, in the order matplotlib's ``imshow(extent=...)`` wants."""
        return self.bounds

    @cached_property
    def x_centers(self) -> NDArray[np.float64]:
        """x coordinates (m) of the column centres, shape ``(nx,)``."""
        return self.origin[0] + (np.arange(self.nx) + 0.5) * self.cell

    @cached_property
    def y_centers(self) -> NDArray[np.float64]:
        """y coordinates (m) of the row centres, shape ``(ny,)``."""
        return self.origin[1] + (np.arange(self.ny) + 0.5) * self.cell

    def centers(self) -> NDArray[np.float64]:
        """Cell centres (m), shape ``(ny, nx, 2)``, ``[..., 0] = x`` and ``[..., 1] = y``."""
        xx, yy = np.meshgrid(self.x_centers, self.y_centers)
        return np.stack([xx, yy], axis=-1)

    def contains(self, points: ArrayLike) -> NDArray[np.bool_]:
        """Whether each point (m), shape ``(N, 2)``, lies in the closed rectangle. Shape ``(N,)``."""
        p = as_points(points)
        xmin, xmax, ymin, ymax = self.bounds
        return (p[:, 0] >= xmin) & (p[:, 0] <= xmax) & (p[:, 1] >= ymin) & (p[:, 1] <= ymax)

    def world_to_index(self, points: ArrayLike, clip: bool = False) -> NDArray[np.int64]:
        """Cell index ``(row, col)`` of each point (m).

        Parameters
        ----------
        points : array_like, shape (N, 2)
            World coordinates (m).
        clip : bool
            If True, points outside are mapped to the nearest border cell; if False (default), a
            point outside the rectangle raises.

        Returns
        -------
        ndarray of int, shape (N, 2)
            ``[:, 0]`` is the row (y), ``[:, 1]`` the column (x). A point on the far edge belongs
            to the last cell.
        """
        p = as_points(points)
        if not ck.boolean(clip, "clip"):
            inside = self.contains(p)
            if not np.all(inside):
                bad = p[~inside][0]
                raise ValueError(
                    f"points: ({bad[0]:.3f}, {bad[1]:.3f}) m lies outside the grid bounds "
                    f"{self.bounds}; pass clip=True to map it to the border"
                )
        col = np.floor((p[:, 0] - self.origin[0]) / self.cell).astype(np.int64)
        row = np.floor((p[:, 1] - self.origin[1]) / self.cell).astype(np.int64)
        col = np.clip(col, 0, self.nx - 1)
        row = np.clip(row, 0, self.ny - 1)
        return np.stack([row, col], axis=1)

    def index_to_world(self, index: ArrayLike) -> NDArray[np.float64]:
        """Centre (m) of each cell ``(row, col)``, shape ``(N, 2)`` as ``(x, y)``.

        Parameters
        ----------
        index : array_like of int, shape (N, 2) or (2,)
            ``(row, col)`` of cells of this grid, ``0 <= row < ny`` and ``0 <= col < nx``.
        """
        idx = index if isinstance(index, np.ndarray) else ck.float_array(index, "index")
        if idx.dtype.kind not in "iu":
            if idx.dtype.kind not in "fb":
                raise ck.ArgumentTypeError(f"index: must be integer (row, col) pairs, got {ck.describe(idx)}")
            if idx.size and not np.array_equal(idx, np.floor(idx)):
                raise ValueError("index: must be integer (row, col) pairs (non-integral or NaN value found)")
        if idx.ndim == 1:
            idx = idx[None, :]
        if idx.ndim != 2 or idx.shape[1] != 2:
            raise ValueError(f"index: expected shape (N, 2) of (row, col), got {idx.shape}")
        if idx.size and (
            idx[:, 0].min() < 0
            or idx[:, 0].max() >= self.ny
            or idx[:, 1].min() < 0
            or idx[:, 1].max() >= self.nx
        ):
            raise ValueError(f"index: (row, col) must lie in [0, {self.ny}) × [0, {self.nx}) for this grid")
        x = self.origin[0] + (idx[:, 1] + 0.5) * self.cell
        y = self.origin[1] + (idx[:, 0] + 0.5) * self.cell
        return np.stack([x, y], axis=1)

    def disc_mask(self, center: ArrayLike, radius: float) -> NDArray[np.bool_]:
        """Cells whose centre lies within ``radius`` (m) of ``center`` (m). Shape ``(ny, nx)``.

        Parameters
        ----------
        center : array_like, shape (2,)
            Centre of the disc (m), finite.
        radius : float
            Radius (m), finite and >= 0.
        """
        c = _center(center)
        radius = ck.scalar(radius, "radius", "m", ge=0.0)
        dx = self.x_centers[None, :] - c[0]
        dy = self.y_centers[:, None] - c[1]
        return dx * dx + dy * dy <= radius * radius

    def sector_mask(self, center: ArrayLike, heading: float, fov: float, radius: float) -> NDArray[np.bool_]:
        """Cells whose centre lies in a circular sector (a sensor's field of view).

        Parameters
        ----------
        center : array_like, shape (2,)
            Apex of the sector (m).
        heading : float
            Direction of the sector's axis (rad, from +x, counter-clockwise).
        fov : float
            Full opening angle (rad), in (0, 2π]; 2π gives a disc.
        radius : float
            Range (m), >= 0.

        Returns
        -------
        ndarray of bool, shape (ny, nx)
        """
        fov = ck.scalar(fov, "fov", "rad", gt=0.0, le=2 * np.pi + 1e-12)
        heading = ck.scalar(heading, "heading", "rad")
        disc = self.disc_mask(center, radius)
        if fov >= 2 * np.pi - 1e-12:
            return disc
        c = _center(center)
        ang = np.arctan2(self.y_centers[:, None] - c[1], self.x_centers[None, :] - c[0])
        diff = np.abs((ang - heading + np.pi) % (2 * np.pi) - np.pi)
        return disc & (diff <= fov / 2)

    def zeros(self) -> NDArray[np.float64]:
        """A ``(ny, nx)`` array of zeros."""
        return np.zeros(self.shape)


def _center(center: ArrayLike) -> NDArray[np.float64]:
    c = as_points(center, "center")
    if c.shape[0] != 1:
        raise ValueError(f"center: expected one (2,) point in m, got shape {c.shape}")
    return c[0]


@dataclass(frozen=True)
class SplineData:
    """Knots and coefficients of the cubic B-spline a :class:`DensityMap` evaluates.

    Attributes
    ----------
    tx, ty : ndarray
        Knot vectors along x and y (m), shapes ``(nx + 4,)`` and ``(ny + 4,)``.
    coeffs : ndarray, shape ((nx) * (ny),)
        FITPACK coefficients, x-major: ``coeffs[i * ny + j]`` multiplies ``B_i(x) B_j(y)``.
    degree : int
        3 on both axes.
    lower, upper : ndarray, shape (2,)
        The clamp box ``(x, y)`` (m): the rectangle of cell centres.
    """

    tx: NDArray[np.float64]
    ty: NDArray[np.float64]
    coeffs: NDArray[np.float64]
    degree: int
    lower: NDArray[np.float64]
    upper: NDArray[np.float64]

    def __post_init__(self) -> None:
        arrs = {}
        for name in ("tx", "ty", "coeffs", "lower", "upper"):
            a = ck.float_array(getattr(self, name), name)
            if a.ndim != 1:
                raise ValueError(f"{name}: expected a 1-D array, got shape {a.shape}")
            ck.all_finite(a, name)
            arrs[name] = a
        degree = ck.integer(self.degree, "degree", ge=1, le=5)
        nc = (arrs["tx"].shape[0] - degree - 1) * (arrs["ty"].shape[0] - degree - 1)
        if arrs["coeffs"].shape[0] != max(nc, 0) or nc <= 0:
            raise ValueError(
                f"coeffs: expected (len(tx) - {degree + 1}) × (len(ty) - {degree + 1}) = {nc} coefficients, "
                f"got {arrs['coeffs'].shape[0]}"
            )
        for name in ("lower", "upper"):
            if arrs[name].shape != (2,):
                raise ValueError(f"{name}: expected shape (2,) as (x, y) in m, got {arrs[name].shape}")
        for name, a in arrs.items():
            object.__setattr__(self, name, a)
        object.__setattr__(self, "degree", degree)


@dataclass(frozen=True, eq=False)
class DensityMap:
    """Values on a :class:`Grid` at one time.

    Parameters
    ----------
    grid : Grid
    values : array_like, shape (ny, nx)
        One finite, non-negative value per cell. The unit depends on the producer: people/m² for a
        ground-truth density, a mass in [0, 1] for a fused memory, a probability per cell for a
        normalised map (Remark 1).
    t : float, optional
        Time stamp (s).
    """

    grid: Grid
    values: NDArray[np.float64]
    t: float | None = None
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self) -> None:
        ck.instance(self.grid, Grid, "grid", "a memory.Grid")
        v = np.array(ck.float_array(self.values, "values"), dtype=float)
        if v.shape != self.grid.shape:
            raise ValueError(f"values: expected shape {self.grid.shape} (ny, nx), got {v.shape}")
        mn, mx = v.min(), v.max()  # NaN propagates: one check for finite and >= 0
        if not (mn >= 0.0 and mx < np.inf):
            if not np.isfinite(v).all():
                raise ValueError("values: must be finite (NaN or infinity found)")
            raise ValueError(f"values: must be >= 0 (minimum is {mn:.3g})")
        v.setflags(write=False)
        object.__setattr__(self, "values", v)
        if self.t is not None:
            object.__setattr__(self, "t", ck.scalar(self.t, "t", "s"))

    @classmethod
    def _trusted(cls, grid: Grid, values: NDArray[np.float64], t: float) -> DensityMap:
        """Build without the checks or the copy, for a producer whose ``values`` are a fresh,
        finite, non-negative float64 (ny, nx) array by construction (it is made read-only)."""
        obj = object.__new__(cls)
        values.setflags(write=False)
        for name, v in (("grid", grid), ("values", values), ("t", float(t)), ("_cache", {})):
            object.__setattr__(obj, name, v)
        return obj

    # ---- the documented interpolation ----------------------------------------------------
    @property
    def _spline(self) -> RectBivariateSpline:
        s = self._cache.get("spline")
        if s is None:
            g = self.grid
            if g.nx < 4 or g.ny < 4:
                raise ValueError(f"grid: the cubic interpolation needs at least 4 × 4 cells, got {g.shape}")
            s = RectBivariateSpline(g.x_centers, g.y_centers, self.values.T, kx=3, ky=3, s=0)
            self._cache["spline"] = s
        return s

    def _clamp(self, points: ArrayLike) -> tuple[NDArray, NDArray, NDArray]:
        p = as_points(points)
        box = self._cache.get("centre_box")
        if box is None:
            g = self.grid
            box = (np.array([g.x_centers[0], g.y_centers[0]]), np.array([g.x_centers[-1], g.y_centers[-1]]))
            self._cache["centre_box"] = box
        lo, hi = box
        q = np.minimum(np.maximum(p, lo), hi)  # np.clip's numbers, without its overhead
        inside = (p >= lo) & (p <= hi)
        return q, inside, p

    def value(self, points: ArrayLike) -> NDArray[np.float64]:
        """Field value at each point (m). Shape ``(N,)``.

        The cubic interpolating B-spline through the cell-centre values, at the point clamped to
        the rectangle of cell centres (see the module docstring). It may dip slightly below 0
        between cells next to a sharp peak.
        """
        q, _, _ = self._clamp(points)
        return self._spline.ev(q[:, 0], q[:, 1])

    def gradient(self, points: ArrayLike) -> NDArray[np.float64]:
        """Gradient of :meth:`value` at each point, shape ``(N, 2)`` as ``(d/dx, d/dy)`` (unit/m).

        Zero along an axis on which the point was clamped.
        """
        q, inside, _ = self._clamp(points)
        s = self._spline
        gx = s.ev(q[:, 0], q[:, 1], dx=1, dy=0)
        gy = s.ev(q[:, 0], q[:, 1], dx=0, dy=1)
        return np.stack([gx, gy], axis=1) * inside

    def derivatives(self, points: ArrayLike) -> tuple[NDArray, NDArray, NDArray]:
        """Value, gradient and Hessian of :meth:`value` at each point, in one pass.

        Returns
        -------
        value : ndarray, shape (N,)
        gradient : ndarray, shape (N, 2)
            As :meth:`gradient` (unit/m).
        hessian : ndarray, shape (N, 2, 2)
            Second derivatives (unit/m²); rows/columns of an axis on which the point was clamped
            are 0.
        """
        q, inside, _ = self._clamp(points)
        s = self._spline
        x, y = q[:, 0], q[:, 1]
        v = s.ev(x, y)
        g = np.stack([s.ev(x, y, dx=1, dy=0), s.ev(x, y, dx=0, dy=1)], axis=1) * inside
        hxx = s.ev(x, y, dx=2, dy=0) * inside[:, 0]
        hyy = s.ev(x, y, dx=0, dy=2) * inside[:, 1]
        hxy = s.ev(x, y, dx=1, dy=1) * inside[:, 0] * inside[:, 1]
        h = np.stack([np.stack([hxx, hxy], 1), np.stack([hxy, hyy], 1)], 1)
        return v, g, h

    def spline_data(self) -> SplineData:
        """Knots and coefficients of the interpolation, for exact reproduction elsewhere."""
        s = self._spline
        tx, ty, c = s.tck
        g = self.grid
        return SplineData(
            tx=np.asarray(tx, dtype=float),
            ty=np.asarray(ty, dtype=float),
            coeffs=np.asarray(c, dtype=float),
            degree=3,
            lower=np.array([g.x_centers[0], g.y_centers[0]]),
            upper=np.array([g.x_centers[-1], g.y_centers[-1]]),
        )

    # ---- conveniences ---------------------------------------------------------------------
    def cell_value(self, points: ArrayLike) -> NDArray[np.float64]:
        """Value of the cell that contains each point (nearest border cell outside). ``(N,)``."""
        idx = self.grid.world_to_index(points, clip=True)
        return self.values[idx[:, 0], idx[:, 1]]

    def total(self) -> float:
        """Sum of the cell values times the cell area: people, if the values are people/m²."""
        return float(self.values.sum() * self.grid.cell_area)

    def with_values(self, values: ArrayLike, t: float | None = None) -> DensityMap:
        """A new map on the same grid; the time stamp is kept unless ``t`` is given.

        Parameters
        ----------
        values : array_like, shape (ny, nx)
            Finite, non-negative cell values.
        t : float, optional
            Time stamp (s).
        """
        return DensityMap(self.grid, values, self.t if t is None else t)

    def scaled_to_max(self) -> DensityMap:
        """The map divided by its maximum (all zeros stays all zeros)."""
        m = float(self.values.max())
        return self if m <= 0 else self.with_values(self.values / m)
