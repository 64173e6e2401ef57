"""Obstacles (circles and wall segments) and the exact clearance check every planner is judged by.

Clearance is measured between the robot's path — a polyline, segment by segment, not just its
vertices — and each obstacle: for a circle ``(x, y, r)`` it is ``dist(segment, centre) − r``; for a
wall segment it is the segment–segment distance. A path is *clear* at inflation ``d_safe`` (m) if
every clearance is ≥ ``d_safe − tol``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "Obstacles",
    "point_segment_distance",
    "segment_segment_distance",
    "path_clearance",
    "segment_clearances",
    "is_path_clear",
    "outside_bounds",
]


def _as_array(a: ArrayLike, cols: int, name: str) -> NDArray[np.float64]:
    arr = np.asarray(a, dtype=float)
    if arr.size == 0:
        return np.zeros((0, cols))
    if arr.ndim == 1 and arr.shape[0] == cols:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != cols:
        raise ValueError(f"{name}: expected shape (N, {cols}), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: must be finite (no NaN or infinity)")
    return arr


@dataclass(frozen=True, eq=False)
class Obstacles:
    """Static obstacles of a map.

    Parameters
    ----------
    circles : array_like, shape (m, 3)
        ``(x, y, r)`` in m; ``r > 0`` is the physical radius, without any safety inflation.
    segments : array_like, shape (k, 4)
        Walls as segments ``(x1, y1, x2, y2)`` in m (zero thickness).
    """

    circles: NDArray[np.float64]
    segments: NDArray[np.float64]

    def __init__(self, circles: ArrayLike = (), segments: ArrayLike = ()) -> None:
        c = _as_array(circles, 3, "circles")
        s = _as_array(segments, 4, "segments")
        if np.any(c[:, 2] <= 0):
            j = int(np.argmax(c[:, 2] <= 0))
            raise ValueError(f"circles: obstacle {j} has radius {c[j, 2]} m; radii must be > 0")
        c.setflags(write=False)
        s.setflags(write=False)
        object.__setattr__(self, "circles", c)
        object.__setattr__(self, "segments", s)

    @property
    def n_circles(self) -> int:
        """Number of circular obstacles."""
        return self.circles.shape[0]

    @property
    def n_segments(self) -> int:
        """Number of wall segments."""
        return self.segments.shape[0]

    def walls_as_circles(self, spacing: float, radius: float) -> NDArray[np.float64]:
        """Approximate each wall by a chain of circles ``(x, y, r)`` of radius ``radius`` (m).

        Centres are placed along the wall at most ``spacing`` (m) apart, ends included. The chain
        covers the wall; with ``spacing ≤ radius`` the gap between neighbours is at most
        ``radius − sqrt(radius² − spacing²/4)`` deep.
        """
        if not (spacing > 0 and radius > 0):
            raise ValueError(f"spacing and radius must be > 0 m, got {spacing}, {radius}")
        out = []
        for x1, y1, x2, y2 in self.segments:
            length = float(np.hypot(x2 - x1, y2 - y1))
            k = max(int(np.ceil(length / spacing)), 1)
            s = np.linspace(0.0, 1.0, k + 1)
            out.append(np.stack([x1 + s * (x2 - x1), y1 + s * (y2 - y1), np.full(k + 1, radius)], 1))
        return np.concatenate(out) if out else np.zeros((0, 3))

    def distance_to_points(self, points: ArrayLike) -> NDArray[np.float64]:
        """Signed clearance (m) of each point to the nearest obstacle surface, shape ``(N,)``.

        ``+inf`` where there are no obstacles.
        """
        p = _as_array(points, 2, "points")
        d = np.full(p.shape[0], np.inf)
        if self.n_circles:
            dc = np.linalg.norm(p[:, None, :] - self.circles[None, :, :2], axis=2) - self.circles[:, 2]
            d = np.minimum(d, dc.min(axis=1))
        if self.n_segments:
            s = self.segments
            ds = point_segment_distance(p[:, None, :], s[None, :, :2], s[None, :, 2:])
            d = np.minimum(d, ds.min(axis=1))
        return d


def point_segment_distance(p: ArrayLike, a: ArrayLike, b: ArrayLike) -> NDArray[np.float64]:
    """Euclidean distance (m) from points ``p`` to segments ``[a, b]``; broadcasts over ``(..., 2)``."""
    p, a, b = (np.asarray(v, dtype=float) for v in (p, a, b))
    ab = b - a
    denom = np.sum(ab * ab, axis=-1)
    t = np.where(denom > 0, np.sum((p - a) * ab, axis=-1) / np.where(denom > 0, denom, 1.0), 0.0)
    t = np.clip(t, 0.0, 1.0)
    proj = a + t[..., None] * ab
    return np.linalg.norm(p - proj, axis=-1)


def _segments_intersect(a, b, c, d) -> NDArray[np.bool_]:
    def cross(o, u, v):
        return (u[..., 0] - o[..., 0]) * (v[..., 1] - o[..., 1]) - (u[..., 1] - o[..., 1]) * (
            v[..., 0] - o[..., 0]
        )

    d1, d2 = cross(c, d, a), cross(c, d, b)
    d3, d4 = cross(a, b, c), cross(a, b, d)
    return ((d1 > 0) != (d2 > 0)) & ((d3 > 0) != (d4 > 0)) & (d1 != 0) & (d2 != 0)


def segment_segment_distance(a: ArrayLike, b: ArrayLike, c: ArrayLike, d: ArrayLike) -> NDArray:
    """Distance (m) between segments ``[a, b]`` and ``[c, d]``; broadcasts over ``(..., 2)``.

    0 where they cross.
    """
    a, b, c, d = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (a, b, c, d)))
    dist = np.minimum.reduce(
        [
            point_segment_distance(a, c, d),
            point_segment_distance(b, c, d),
            point_segment_distance(c, a, b),
            point_segment_distance(d, a, b),
        ]
    )
    return np.where(_segments_intersect(a, b, c, d), 0.0, dist)


def path_clearance(path: ArrayLike, obstacles: Obstacles) -> NDArray[np.float64]:
    """Exact clearance (m) of each segment of a polyline to the nearest obstacle surface.

    Parameters
    ----------
    path : array_like, shape (N, 2)
        Waypoints (m), N ≥ 1; a single point is treated as a zero-length segment.
    obstacles : Obstacles

    Returns
    -------
    ndarray, shape (max(N - 1, 1),)
        For segment k (from ``path[k]`` to ``path[k+1]``): the smallest distance from any point
        of the segment to any obstacle surface, negative inside a circle. ``+inf`` if there are
        no obstacles.
    """
    p = _as_array(path, 2, "path")
    if p.shape[0] == 0:
        raise ValueError("path: needs at least one point")
    if p.shape[0] == 1:
        p = np.vstack([p, p])
    return segment_clearances(p[:-1], p[1:], obstacles)


def segment_clearances(a: ArrayLike, b: ArrayLike, obstacles: Obstacles) -> NDArray[np.float64]:
    """Exact clearance (m) of each straight segment ``a[k] → b[k]`` to the nearest obstacle surface.

    Parameters
    ----------
    a, b : array_like, shape (K, 2)
        Segment end points (m); the segments need not join up.
    obstacles : Obstacles

    Returns
    -------
    ndarray, shape (K,)
        Negative inside a circle, 0 where a wall is crossed, ``+inf`` without obstacles.
    """
    a = np.asarray(a, dtype=float).reshape(-1, 2)
    b = np.asarray(b, dtype=float).reshape(-1, 2)
    if a.shape != b.shape:
        raise ValueError(f"a, b: need the same shape (K, 2), got {a.shape} and {b.shape}")
    out = np.full(a.shape[0], np.inf)
    if obstacles.n_circles:
        c = obstacles.circles
        dc = point_segment_distance(c[None, :, :2], a[:, None, :], b[:, None, :]) - c[None, :, 2]
        out = np.minimum(out, dc.min(axis=1))
    if obstacles.n_segments:
        s = obstacles.segments
        ds = segment_segment_distance(a[:, None, :], b[:, None, :], s[None, :, :2], s[None, :, 2:])
        out = np.minimum(out, ds.min(axis=1))
    return out


def is_path_clear(path: ArrayLike, obstacles: Obstacles, d_safe: float, tol: float = 1e-6) -> bool:
    """True if every segment of ``path`` keeps at least ``d_safe − tol`` (m) from every obstacle."""
    if not d_safe >= 0:
        raise ValueError(f"d_safe: must be >= 0 m, got {d_safe}")
    return bool(np.all(path_clearance(path, obstacles) >= d_safe - tol))


def outside_bounds(path: ArrayLike, bounds: ArrayLike) -> float:
    """How far (m) the farthest vertex of ``path`` ``(N, 2)`` lies outside ``bounds``
    ``(x_min, x_max, y_min, y_max)``; ≤ 0 when every vertex (hence every segment) is inside."""
    P = _as_array(path, 2, "path")
    b = np.asarray(bounds, dtype=float).reshape(4)
    if P.shape[0] == 0:
        return 0.0
    ex = np.concatenate([b[0] - P[:, 0], P[:, 0] - b[1], b[2] - P[:, 1], P[:, 1] - b[3]])
    return float(ex.max())
