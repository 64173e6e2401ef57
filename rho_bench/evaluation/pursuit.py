"""Pure pursuit on a polyline (the closed loop's path follower, :mod:`rho_bench.evaluation.closed_loop`).

The robot's projection on the path only moves forward: each step it is the nearest point, among the
segments whose projection falls in the arc-length window ``[s, s + 2 lookahead + 1]`` (m), and the
target is the point ``lookahead`` m of arc length beyond it.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["Pursuit"]


class Pursuit:
    """Pure pursuit on a polyline with a forward-only projection.

    Each step projects the robot only onto the segments that can hold the window
    ``[s, s + 2 lookahead + 1]`` of arc length (found by bisection on the cumulative lengths, with a
    margin far beyond rounding), so a long path costs per step what its window holds; the window
    test and the choice (first nearest in path order) are those of the whole path, so the target is
    the same to the bit.

    Parameters
    ----------
    path : ndarray, shape (N, 2)
        The path (m); zero-length segments are dropped.
    lookahead : float
        Look-ahead (m of arc length).
    """

    #: m: margin of the segment pre-selection around the window (rounding of ``cum + u·seg`` is ~1e-12 m)
    _MARGIN = 1e-3

    def __init__(self, path: NDArray[np.float64], lookahead: float) -> None:
        d = np.diff(path, axis=0)
        keep = np.linalg.norm(d, axis=1) > 1e-12
        pts = np.vstack([path[:1], path[1:][keep]])
        self.p = pts
        self.seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        self.cum = np.concatenate([[0.0], np.cumsum(self.seg)])
        self.length = float(self.cum[-1])
        self.lookahead = lookahead
        self.s = 0.0
        # per-path constants of the projection (the same expressions as per step before)
        self._a = pts[:-1]
        self._ab = pts[1:] - pts[:-1]
        self._den = np.maximum(self.seg**2, 1e-24)
        self._px, self._py = pts[:, 0].copy(), pts[:, 1].copy()

    def point_at(self, s: float) -> NDArray[np.float64]:
        """The path's point (m) at arc length ``s`` (m), clamped to ``[0, length]``."""
        if self.p.shape[0] == 1:
            return self.p[0]
        s = min(max(s, 0.0), self.length)
        return np.array([np.interp(s, self.cum, self._px), np.interp(s, self.cum, self._py)])

    def target(self, pos: NDArray[np.float64]) -> NDArray[np.float64]:
        """Move the projection forward to the robot at ``pos`` (m, shape (2,)); the target (m)."""
        if self.p.shape[0] == 1:
            return self.p[0]
        lo_s, hi_s = self.s - 1e-9, self.s + 2 * self.lookahead + 1.0
        # segments i whose span [cum[i], cum[i+1]] meets the window (a superset of those whose
        # projection can fall inside it); the rest never pass the window test below
        i0 = max(int(np.searchsorted(self.cum, lo_s - self._MARGIN, side="left")) - 1, 0)
        i1 = min(int(np.searchsorted(self.cum, hi_s + self._MARGIN, side="right")), self.seg.size)
        a, ab = self._a[i0:i1], self._ab[i0:i1]
        u = np.clip(np.sum((pos - a) * ab, axis=1) / self._den[i0:i1], 0.0, 1.0)
        s_proj = self.cum[i0:i1] + u * self.seg[i0:i1]
        dist = np.linalg.norm(a + u[:, None] * ab - pos, axis=1)
        window = (s_proj >= lo_s) & (s_proj <= hi_s)
        if np.any(window):
            k = np.flatnonzero(window)[np.argmin(dist[window])]
            self.s = max(self.s, float(s_proj[k]))
        return self.point_at(self.s + self.lookahead)
