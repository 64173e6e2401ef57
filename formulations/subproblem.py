"""One RHO sub-problem (paper eq. 31–37): shape, parameters, numpy evaluation, exact feasibility.

Decision vector ``x`` (length ``nx = 2 (n − 1)``): the free waypoints ``wp_2..wp_n`` interleaved,
``[x_2, y_2, x_3, y_3, ..., x_n, y_n]`` (m); ``wp_1 = params.start`` is fixed.

Constraint groups (``g ≤ 0``; smooth forms, see :mod:`formulations.expressions`):

============  =============  ==============================================================
name          shape          value
============  =============  ==============================================================
``step``      (n−1,)         ``‖wp_{s+1} − wp_s‖² − step_max²`` (m²), s = 1..n−1
``length``    (1,)           ``Σ_s sqrt(‖wp_{s+1} − wp_s‖² + ε_L²) − length_max`` (m)
``point``     ((n−1)·m,)     ``R_j² − ‖wp_i − O_j‖²`` (m²), i = 2..n, row ``(i−2)·m + j``
``segment``   ((n−1)·m,)     ``R_j² − ‖c_sj − O_j‖²`` (m²), segment s, row ``(s−1)·m + j``
============  =============  ==============================================================

with ``R_j = r_j + d_safe``, ``step_max = d_I`` if ``d_e2g > d_r`` else ``d_I / n``, and
``length_max = d_l`` if ``d_e2g > d_r`` else ``d_e2g``. The map bounds (``Params.bounds``, optional)
are a box on the decision variables, ``Params.box``, that every back-end applies as variable bounds.
:meth:`SubProblem.violation` judges a point
*exactly* (norms, not squares; exact segment–circle distance), in metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from formulations import expressions as ex
from memory.grid import DensityMap, Grid

__all__ = ["Shape", "Params", "SubProblem", "CONSTRAINT_GROUPS"]

#: Names of the constraint groups, in the order :meth:`SubProblem.constraint_values` returns them.
CONSTRAINT_GROUPS: tuple[str, ...] = ("step", "length", "point", "segment")


@dataclass(frozen=True)
class Shape:
    """What a back-end compiles once for.

    Parameters
    ----------
    n : int
        Waypoints per sub-path, ``wp_1`` (the fixed current position) included; ``n ≥ 2``.
    n_circles : int
        Number of circular obstacles (walls are converted to circle chains by the planner), ≥ 0.
    grid : Grid
        Geometry of the density grid (the B-spline knots depend on it).
    """

    n: int
    n_circles: int
    grid: Grid

    def __post_init__(self) -> None:
        if int(self.n) != self.n or self.n < 2:
            raise ValueError(f"n: waypoints per sub-path must be an integer >= 2, got {self.n}")
        if int(self.n_circles) != self.n_circles or self.n_circles < 0:
            raise ValueError(f"n_circles: must be an integer >= 0, got {self.n_circles}")
        if not isinstance(self.grid, Grid):
            raise ValueError(f"grid: expected a memory.Grid, got {type(self.grid).__name__}")
        object.__setattr__(self, "n", int(self.n))
        object.__setattr__(self, "n_circles", int(self.n_circles))

    @property
    def nx(self) -> int:
        """Number of decision variables, ``2 (n − 1)``."""
        return 2 * (self.n - 1)


@dataclass
class Params:
    """Everything that changes between solves of one :class:`Shape`.

    Parameters
    ----------
    start : array_like, shape (2,)
        ``wp_1``, the current position (m).
    goal : array_like, shape (2,)
        Goal (m).
    d_e2g : float
        End-to-goal distance of the previous sub-path (m), finite, ≥ 0 (for the first sub-problem:
        ``‖start − goal‖``).
    alpha : float
        Density weight α (Remark 3), ≥ 0; the density cost is ``α · d_e2g · Σ P``.
    d_I : float
        Maximum step between consecutive waypoints (m), > 0.
    d_l : float
        Maximum sub-path length, the look-ahead (m), > 0.
    d_r : float
        Distance to goal below which step and length bounds shrink (m), > 0.
    d_safe : float
        Inflation of every obstacle (m), ≥ 0.
    circles : array_like, shape (n_circles, 3)
        ``(x, y, r)`` in m, physical radius ``r > 0``; the clearance required is ``r + d_safe``.
    density : DensityMap
        The crowd field P on the shape's grid (the planner scales it to max 1).
    n : int
        Waypoints per sub-path (must equal the compiled ``Shape.n``); it sets the near-goal step
        bound ``d_I / n``.
    bounds : array_like, shape (4,), optional
        The map ``(x_min, x_max, y_min, y_max)`` (m, as ``World.bounds``): every free waypoint must
        lie inside (a box on
        the decision variables, applied by every back-end). None: unbounded.
    """

    start: NDArray[np.float64]
    goal: NDArray[np.float64]
    d_e2g: float
    alpha: float
    d_I: float
    d_l: float
    d_r: float
    d_safe: float
    circles: NDArray[np.float64]
    density: DensityMap
    n: int
    bounds: NDArray[np.float64] | None = None

    def __post_init__(self) -> None:
        self.start = np.asarray(self.start, dtype=float).reshape(-1)
        self.goal = np.asarray(self.goal, dtype=float).reshape(-1)
        c = np.asarray(self.circles, dtype=float)
        self.circles = c.reshape(-1, 3) if c.size else np.zeros((0, 3))
        if self.bounds is not None:
            self.bounds = np.asarray(self.bounds, dtype=float).reshape(-1)

    def box(self, k: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Lower and upper bounds ``(2 k,)`` (m) of ``k`` interleaved free waypoints (±inf if unbounded)."""
        if self.bounds is None:
            return np.full(2 * k, -np.inf), np.full(2 * k, np.inf)
        b = self.bounds
        lo, hi = np.empty(2 * k), np.empty(2 * k)
        lo[0::2], lo[1::2], hi[0::2], hi[1::2] = b[0], b[2], b[1], b[3]
        return lo, hi

    @property
    def near_goal(self) -> bool:
        """True when ``d_e2g ≤ d_r``: the bounds shrink (eq. 33–34)."""
        return self.d_e2g <= self.d_r

    @property
    def step_max(self) -> float:
        """Eq. 33: bound on each step (m), ``d_I``, or ``d_I / n`` when ``d_e2g ≤ d_r``."""
        return self.d_I / self.n if self.near_goal else self.d_I

    @property
    def length_max(self) -> float:
        """Bound on the sub-path length (m): ``d_l``, or ``d_e2g`` near the goal."""
        return self.d_e2g if self.near_goal else self.d_l

    @property
    def beta(self) -> float:
        """Weight of the density term ``α · d_e2g``."""
        return self.alpha * self.d_e2g

    @property
    def clearance(self) -> NDArray[np.float64]:
        """Required centre distances ``r_j + d_safe`` (m), shape ``(n_circles,)``."""
        return self.circles[:, 2] + self.d_safe


def _finite(v: float) -> bool:
    try:
        return math.isfinite(float(v))
    except (TypeError, ValueError):
        return False


class SubProblem:
    """The RHO sub-problem of one :class:`Shape`, evaluated with numpy.

    Parameters
    ----------
    shape : Shape
    """

    def __init__(self, shape: Shape) -> None:
        if not isinstance(shape, Shape):
            raise ValueError(f"shape: expected a formulations.Shape, got {type(shape).__name__}")
        self.shape = shape
        self.n = shape.n
        self.m = shape.n_circles
        self.nx = shape.nx
        self._checked_density: DensityMap | None = None

    def __repr__(self) -> str:
        return f"SubProblem(n={self.n}, n_circles={self.m}, grid={self.shape.grid.shape})"

    # ---- bounds ----------------------------------------------------------------------------
    def step_max(self, params: Params) -> float:
        """Eq. 33: ``d_I`` if ``d_e2g > d_r`` else ``d_I / n`` (m)."""
        return params.step_max

    def length_max(self, params: Params) -> float:
        """Eq. 34: ``d_l`` if ``d_e2g > d_r`` else ``d_e2g`` (m)."""
        return params.length_max

    def constraint_sizes(self) -> dict[str, int]:
        """Number of rows of each constraint group."""
        k = self.n - 1
        return {"step": k, "length": 1, "point": k * self.m, "segment": k * self.m}

    # ---- validation ------------------------------------------------------------------------
    def validate(self, params: Params) -> None:
        """Raise ``ValueError`` naming the bad parameter (bound, obstacle, density) and the rule."""
        if not isinstance(params, Params):
            raise ValueError(f"params: expected formulations.Params, got {type(params).__name__}")
        if params.n != self.n:
            raise ValueError(f"n: params are for n = {params.n} waypoints, the shape has n = {self.n}")
        for name in ("start", "goal"):
            p = getattr(params, name)
            if p.shape != (2,) or not (math.isfinite(p[0]) and math.isfinite(p[1])):
                raise ValueError(f"{name}: expected a finite (x, y) in m, got {p}")
        for name in ("d_I", "d_l", "d_r"):
            v = getattr(params, name)
            if not (_finite(v) and v > 0):
                raise ValueError(f"{name}: must be a finite length > 0 m, got {v}")
        if not (_finite(params.d_safe) and params.d_safe >= 0):
            raise ValueError(f"d_safe: must be a finite length >= 0 m, got {params.d_safe}")
        if not (_finite(params.alpha) and params.alpha >= 0):
            raise ValueError(f"alpha: must be finite and >= 0, got {params.alpha}")
        if not (_finite(params.d_e2g) and params.d_e2g >= 0):
            raise ValueError(f"d_e2g: must be a finite distance >= 0 m, got {params.d_e2g}")
        b = params.bounds
        if b is not None:
            finite = b.shape == (4,) and all(map(math.isfinite, b.tolist()))
            if not finite or not (b[0] < b[1] and b[2] < b[3]):
                raise ValueError(
                    f"bounds: expected finite (x_min, x_max, y_min, y_max) in m with min < max, got {b}"
                )
            s = params.start
            if not (b[0] <= s[0] <= b[1] and b[2] <= s[1] <= b[3]):
                raise ValueError(f"start: ({s[0]:.3f}, {s[1]:.3f}) m lies outside the map bounds {tuple(b)}")
        c = params.circles
        if c.shape != (self.m, 3):
            raise ValueError(f"circles: expected shape ({self.m}, 3) for this shape, got {c.shape}")
        # (a finite sum means all finite; one reduction each: this runs before every solve)
        if not math.isfinite(float(c.sum())) and not np.isfinite(c).all():
            j = int(np.argmax(~np.all(np.isfinite(c), axis=1)))
            raise ValueError(f"circles: obstacle {j} is not finite: {c[j]}")
        if c.shape[0] and float(c[:, 2].min()) <= 0:
            j = int(np.argmax(c[:, 2] <= 0))
            raise ValueError(f"circles: obstacle {j} has radius {c[j, 2]} m; radii must be > 0")
        d = params.density
        if d is self._checked_density:  # immutable: checked once
            return
        if not isinstance(d, DensityMap):
            raise ValueError(f"density: expected a memory.DensityMap, got {type(d).__name__}")
        if d.grid != self.shape.grid:
            raise ValueError(
                f"density: grid {d.grid} differs from the compiled shape's grid {self.shape.grid}"
            )
        if not np.isfinite(d.values).all():
            raise ValueError("density: values must be finite (NaN or infinity found)")
        self._checked_density = d

    # ---- geometry --------------------------------------------------------------------------
    def waypoints(self, x: ArrayLike, params: Params) -> NDArray[np.float64]:
        """All waypoints ``(n, 2)`` (m), ``wp_1 = params.start`` first."""
        x = np.asarray(x, dtype=float).reshape(self.n - 1, 2)
        return np.vstack([params.start[None, :], x])

    # ---- cost ------------------------------------------------------------------------------
    def cost(self, x: ArrayLike, params: Params) -> float:
        """Eq. 31 (m): ``Σ_{i=1..n} ‖wp_i − goal‖_ε + α d_e2g Σ_{i=1..n} P(wp_i)``."""
        return self._cost_at(self.waypoints(x, params), params)

    @staticmethod
    def _cost_at(W: NDArray[np.float64], params: Params) -> float:
        """:meth:`cost` at the waypoints ``W`` ``(n, 2)``."""
        return float(ex.cost(W[:, 0], W[:, 1], params.goal, params.beta, lambda X, Y: _density(params, X, Y)))

    def cost_grad(self, x: ArrayLike, params: Params) -> NDArray[np.float64]:
        """Gradient of :meth:`cost` with respect to ``x``, shape ``(nx,)``."""
        W = self.waypoints(x, params)[1:]
        v = W - params.goal
        g = v / np.sqrt(np.sum(v * v, axis=1) + ex.GOAL_EPS**2)[:, None]
        g = g + params.beta * params.density.gradient(W)
        return g.reshape(-1)

    # ---- constraints -----------------------------------------------------------------------
    def constraint_values(self, x: ArrayLike, params: Params) -> dict[str, NDArray[np.float64]]:
        """The smooth constraint values (``g ≤ 0`` when met), one flat array per group."""
        W = self.waypoints(x, params)
        X, Y = W[:, 0], W[:, 1]
        c = params.circles
        R = params.clearance
        return {
            "step": ex.step_constraint(X, Y, self.step_max(params)),
            "length": np.atleast_1d(ex.length_constraint(X, Y, self.length_max(params))),
            "point": np.asarray(ex.point_clearance_constraint(X, Y, c[:, 0], c[:, 1], R, self.m)).reshape(-1),
            "segment": np.asarray(ex.segment_clearance_constraint(X, Y, c[:, 0], c[:, 1], R, self.m)).reshape(
                -1
            ),
        }

    def constraint_jacobians(self, x: ArrayLike, params: Params) -> dict[str, NDArray[np.float64]]:
        """Jacobians of :meth:`constraint_values` w.r.t. ``x``: ``(rows, nx)`` per group.

        The segment group uses the envelope theorem (the closest-point parameter held fixed), exact
        up to ``SEGMENT_EPS``.
        """
        n, m, nx = self.n, self.m, self.nx
        W = self.waypoints(x, params)
        D = W[1:] - W[:-1]  # (n-1, 2), segment s from wp_s to wp_{s+1}
        k = n - 1
        # step
        Js = np.zeros((k, n, 2))
        Js[np.arange(k), np.arange(1, n)] = 2 * D
        Js[np.arange(k), np.arange(k)] = -2 * D
        # length
        ell = np.sqrt(np.sum(D * D, axis=1) + ex.LENGTH_EPS**2)
        U = D / ell[:, None]
        Jl = np.zeros((1, n, 2))
        Jl[0, 1:] += U
        Jl[0, :-1] -= U
        # point
        c = params.circles
        O = c[:, :2]
        Jp = np.zeros((k, m, n, 2))
        diff = W[1:, None, :] - O[None, :, :]  # (k, m, 2)
        Jp[np.arange(k)[:, None], np.arange(m)[None, :], np.arange(1, n)[:, None]] = -2 * diff
        # segment
        A = W[:-1, None, :]
        Dm = D[:, None, :]
        den = np.sum(D * D, axis=1)[:, None] + ex.SEGMENT_EPS
        t = np.clip(np.sum((O[None] - A) * Dm, axis=2) / den, 0.0, 1.0)  # (k, m)
        E = A + t[..., None] * Dm - O[None]
        Jg = np.zeros((k, m, n, 2))
        ks = np.arange(k)[:, None]
        ms = np.arange(m)[None, :]
        Jg[ks, ms, np.arange(k)[:, None]] = -2 * E * (1 - t)[..., None]
        Jg[ks, ms, np.arange(1, n)[:, None]] = -2 * E * t[..., None]
        return {
            "step": Js[:, 1:].reshape(k, nx),
            "length": Jl[:, 1:].reshape(1, nx),
            "point": Jp[:, :, 1:].reshape(k * m, nx),
            "segment": Jg[:, :, 1:].reshape(k * m, nx),
        }

    # ---- exact judge -----------------------------------------------------------------------
    def violations(self, x: ArrayLike, params: Params) -> dict[str, NDArray[np.float64]]:
        """Exact constraint excesses (m; > 0 is violated), one array per group.

        ``step``: ``‖d_s‖ − step_max``; ``length``: ``Σ‖d_s‖ − length_max``; ``bounds`` ``(nx,)``:
        distance of each free coordinate outside the map (``params.bounds``; ≤ 0 inside);
        ``clearance`` ``(n−1, m)``: ``R_j − dist(segment s, O_j)`` (segments include their end
        points, so this also covers point clearance).
        """
        W = self.waypoints(x, params)
        L = np.linalg.norm(W[1:] - W[:-1], axis=1)
        lo, hi = params.box(self.n - 1)
        xf = W[1:].reshape(-1)
        out = {
            "step": L - self.step_max(params),
            "length": np.atleast_1d(L.sum() - self.length_max(params)),
            "bounds": np.maximum(lo - xf, xf - hi),
        }
        out["clearance"] = _clearance_excess(W, params)
        return out

    def violation(self, x: ArrayLike, params: Params) -> float:
        """Largest exact constraint violation (m), 0 if feasible: the largest entry of
        :meth:`violations` (the same numbers, without building the groups)."""
        return self._violation_at(self.waypoints(x, params), params)

    def _violation_at(self, W: NDArray[np.float64], params: Params) -> float:
        """:meth:`violation` at the waypoints ``W`` ``(n, 2)``."""
        L = np.linalg.norm(W[1:] - W[:-1], axis=1)
        worst = max(float(L.max()) - self.step_max(params), float(L.sum()) - self.length_max(params))
        b = params.bounds
        if b is not None:
            xs, ys = W[1:, 0], W[1:, 1]
            worst = max(
                worst, float(max((b[0] - xs).max(), (xs - b[1]).max(), (b[2] - ys).max(), (ys - b[3]).max()))
            )
        excess = _clearance_excess(W, params)
        if excess.size:
            worst = max(worst, float(excess.max()))
        return max(worst, 0.0)

    def evaluate(self, x: ArrayLike, params: Params) -> tuple[float, float]:
        """Cost (eq. 31, :meth:`cost`) and largest exact violation (m, :meth:`violation`) at ``x``.

        The one judge of a returned point that every back-end family uses (through
        ``solvers.family_kit.finish``): ``(nan, inf)`` if ``x`` is not a finite ``(nx,)`` vector.
        """
        xa = np.asarray(x, dtype=float).reshape(-1)
        if xa.shape != (self.nx,) or not np.isfinite(xa).all():
            return float("nan"), float("inf")
        W = self.waypoints(xa, params)
        return self._cost_at(W, params), self._violation_at(W, params)

    def is_feasible(self, x: ArrayLike, params: Params, tol: float = 1e-6) -> bool:
        """True if :meth:`violation` ≤ ``tol`` (m) and ``x`` is finite."""
        x = np.asarray(x, dtype=float)
        if x.shape != (self.nx,) or not np.isfinite(x).all():
            return False
        return self.violation(x, params) <= tol

    # ---- a starting point ------------------------------------------------------------------
    def initial_guess(self, params: Params, margin: float = 1e-6) -> NDArray[np.float64]:
        """A feasible starting point: steps towards the goal, deflected around obstacles.

        From ``wp_1``, each next waypoint is one step (``≤ step_max``, ``≤ length_max/(n−1)``, not
        past the goal) in the direction of the goal, turned by the smallest multiple of 15° (up to
        ±165°) whose segment keeps ``R_j + margin`` from every obstacle and whose end stays inside
        ``params.bounds``; if none does, the waypoint
        stays where it is (a zero-length segment). Feasible whenever ``wp_1`` is.
        """
        n = self.n
        h = min(self.step_max(params), self.length_max(params) / (n - 1)) * (1 - 1e-9)
        c = params.circles
        R = params.clearance + margin
        angles = np.deg2rad(np.array([0.0] + [s * a for a in range(15, 180, 15) for s in (1, -1)]))
        ca, sa = np.cos(angles), np.sin(angles)
        out = np.empty((n - 1, 2))
        p = params.start.copy()
        for i in range(n - 1):
            v = params.goal - p
            dist = float(np.hypot(v[0], v[1]))
            step = min(h, dist)
            if step <= 1e-12:
                out[i] = p
                continue
            u = v / dist
            dirs = np.stack([ca * u[0] - sa * u[1], sa * u[0] + ca * u[1]], axis=1)  # (A, 2) unit
            cand = p[None, :] + step * dirs
            if self.m:
                # squared distance from each centre to each segment p → p + step·dir
                rel = c[:, :2] - p  # (m, 2)
                proj = rel @ dirs.T  # (m, A)
                t = np.minimum(np.maximum(proj, 0.0), step)
                d2 = (rel * rel).sum(axis=1)[:, None] - 2.0 * t * proj + t * t
                ok = (d2 >= (R * R)[:, None]).all(axis=0)
            else:
                ok = np.ones(len(angles), dtype=bool)
            if params.bounds is not None:
                b = params.bounds
                inside = (cand[:, 0] >= b[0]) & (cand[:, 0] <= b[1])
                ok &= inside & (cand[:, 1] >= b[2]) & (cand[:, 1] <= b[3])
            if ok.any():
                p = cand[int(np.argmax(ok))]
            out[i] = p
        return out.reshape(-1)


def _clearance_excess(W: NDArray[np.float64], params: Params) -> NDArray[np.float64]:
    """``R_j − dist(segment s, O_j)`` (m), shape ``(n−1, m)`` for the circles in ``params`` (a
    caller may judge against a subset of the shape's circles, even none).

    :func:`formulations.obstacles.point_segment_distance` written out by coordinates: the same
    operations on the same numbers, without its broadcasting over ``(..., 2)`` (a few times faster
    at this size; the exact check runs after every sub-problem).
    """
    c = params.circles
    if not c.shape[0]:
        return np.zeros((W.shape[0] - 1, 0))
    ax, ay = W[:-1, 0:1], W[:-1, 1:2]  # (k, 1) segment starts
    abx, aby = W[1:, 0:1] - ax, W[1:, 1:2] - ay
    denom = abx * abx + aby * aby
    pos = denom > 0
    cx, cy = c[None, :, 0], c[None, :, 1]
    t = np.where(pos, ((cx - ax) * abx + (cy - ay) * aby) / np.where(pos, denom, 1.0), 0.0)
    t = np.clip(t, 0.0, 1.0)
    ex_, ey_ = cx - (ax + t * abx), cy - (ay + t * aby)
    return params.clearance[None, :] - np.sqrt(ex_ * ex_ + ey_ * ey_)


def _density(params: Params, X: NDArray, Y: NDArray) -> NDArray:
    return params.density.value(np.stack([X, Y], axis=1))
