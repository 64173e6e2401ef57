"""A guide route for the receding horizon (the ``rho-guided`` planner; not in the paper).

Why. The paper's sub-problem (eq. 31) pulls every waypoint straight at the goal and pushes it down
the density gradient, over a look-ahead of ``d_l`` = 5 m. On Case 2 with the true crowd this has no
good α: a small α walks straight through a patch it is told about (the gradient at the patch's
front is small against ``Σ‖wp − goal‖``), a large one turns the patch into a wall the horizon
cannot see around, and the sub-path settles in front of it (``stalled``) — the local-minimum
trap of every potential-field method. Walls (Case 3's city) trap it the same way.

What. Before the first sub-problem, the congestion-aware grid search of
:mod:`rho_bench.planners.grid_search` (edge cost ``d·(1 + β_g ρ)``, ρ the same map RHO plans on,
scaled to max 1) gives a coarse route. Each iteration's sub-problem then aims at a *carrot* on
that route instead of the goal: the farthest route point at most ``lookahead`` metres of route
beyond the robot's own projection on it that the robot can see (the straight segment to it is
exactly clear of every obstacle at ``d_safe``), pushed out along the ray to just beyond the
horizon's reach when it is nearer (:meth:`GuideRoute.aim`). Everything else is the paper's sub-problem: the
density term, the clearance, step and length constraints, the warm start, the exact checks. The
final carrot is the goal itself, so the stopping rule is unchanged.

The guide is a named part of the planner (``RHOConfig.guide = "route"``), registered as
``rho-guided`` beside the paper's pure ``rho``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from formulations.obstacles import Obstacles, is_path_clear
from rho_bench.planners.grid_search import plan_on_grid
from rho_bench.worlds.snapshot import World

__all__ = ["GuideRoute", "guide_route"]


@dataclass
class GuideRoute:
    """A polyline from start to goal and the robot's progress along it.

    Attributes
    ----------
    points : ndarray, shape (k, 2)
        Route vertices (m), start first, goal last.
    arc : ndarray, shape (k,)
        Arc length (m) at each vertex; ``arc[-1]`` is the route's length.
    progress : float
        Arc length (m) of the robot's last projection; never decreases.
    """

    points: NDArray[np.float64]
    arc: NDArray[np.float64]
    progress: float = 0.0

    @classmethod
    def of(cls, points: NDArray[np.float64]) -> GuideRoute:
        """A route through ``points`` ``(k, 2)`` (m), k ≥ 2."""
        P = np.asarray(points, dtype=float).reshape(-1, 2)
        if P.shape[0] < 2 or not np.isfinite(P).all():
            raise ValueError(f"guide route: expected >= 2 finite points, got shape {P.shape}")
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))])
        return cls(P, arc)

    @property
    def length(self) -> float:
        """Route length (m)."""
        return float(self.arc[-1])

    def at(self, s: float | NDArray) -> NDArray[np.float64]:
        """Point(s) at arc length ``s`` (m), clipped to the route: shape (2,) or (len(s), 2)."""
        s = np.clip(np.asarray(s, dtype=float), 0.0, self.length)
        x = np.interp(s, self.arc, self.points[:, 0])
        y = np.interp(s, self.arc, self.points[:, 1])
        return np.stack([x, y], axis=-1)

    def _nearest(self, p: NDArray[np.float64], window: float) -> float:
        """Arc length (m) of the route point nearest to ``p`` among arc lengths
        ``[progress, progress + window]`` (no state changes)."""
        A, B = self.points[:-1], self.points[1:]
        D = B - A
        L2 = np.maximum((D * D).sum(axis=1), 1e-300)
        t = np.clip(((p - A) * D).sum(axis=1) / L2, 0.0, 1.0)
        s = self.arc[:-1] + t * np.sqrt(L2)
        d = np.linalg.norm(A + t[:, None] * D - p, axis=1)
        ok = (self.arc[1:] >= self.progress) & (self.arc[:-1] <= self.progress + window)
        j = int(np.argmin(np.where(ok, d, np.inf)))
        return max(self.progress, min(float(s[j]), self.progress + window))

    def project(self, p: NDArray[np.float64], window: float) -> float:
        """Arc length (m) of the point of the route nearest to ``p`` among arc lengths
        ``[progress, progress + window]``; also advances :attr:`progress` to it."""
        self.progress = self._nearest(p, window)
        return self.progress

    def remaining(self, p: NDArray[np.float64]) -> float:
        """Route length (m) left beyond the projection of ``p`` (within 2 m of route past
        :attr:`progress`, without moving it)."""
        s = self._nearest(p, 2.0 + 1e-9)
        return self.length - s + float(np.linalg.norm(self.at(s) - p))

    def carrot(self, p: NDArray[np.float64], world: World, lookahead: float, step: float = 0.25) -> NDArray:
        """The farthest visible route point within ``lookahead`` m of route past the robot at ``p``.

        Visible: the straight segment from ``p`` is exactly clear of ``world.obstacles`` at
        ``world.d_safe``. When none beyond the projection is visible, the projection itself.
        """
        s0 = self.project(p, lookahead)
        if s0 + lookahead >= self.length and _clear(p, self.points[-1], world):
            return self.points[-1].copy()
        for s in np.arange(min(s0 + lookahead, self.length), s0, -step):
            q = self.at(s)
            if _clear(p, q, world):
                return q
        return self.at(s0)


    def aim(self, p: NDArray[np.float64], world: World, lookahead: float, beyond: float) -> NDArray:
        """What the sub-problem aims at: the :meth:`carrot`, or — when it is not the goal and lies
        closer than ``beyond`` m — the point ``beyond`` m from ``p`` on the ray through it.

        The sub-path (at most ``d_l`` long) then never reaches its aim before the goal, so its
        waypoints do not pile up on it (zero-length segments make the smoothed norms of eq. 31 and
        34 degenerate: IPOPT needs hundreds of iterations there).
        """
        q = self.carrot(p, world, lookahead)
        v = q - p
        d = float(np.hypot(v[0], v[1]))
        if d < beyond and d > 1e-9 and np.linalg.norm(q - self.points[-1]) > 1e-9:
            return p + v * (beyond / d)
        return q


def _clear(a: NDArray, b: NDArray, world: World) -> bool:
    """Whether the segment ``a → b`` is exactly clear of ``world.obstacles`` at ``world.d_safe``
    (:func:`formulations.obstacles.is_path_clear`), judged against the obstacles whose bounding
    box lies within ``d_safe + 1`` m of the segment's: every other one is farther than that from
    every point of the segment, so it cannot fail the test (the same verdict). Only where there
    are walls: the exact segment–segment distances cost far more than the filter, circles alone
    less."""
    P = np.stack([a, b])
    obs = world.obstacles
    if obs.n_segments:
        obs = _near(obs, P, world.d_safe + 1.0)
    return bool(is_path_clear(P, obs, world.d_safe))


def _near(obs: Obstacles, P: NDArray, reach: float) -> Obstacles:
    """The circles and wall segments of ``obs`` whose bounding box is within ``reach`` (m) of the
    bounding box of the points ``P`` (N, 2) (a lower bound of their distance to the polyline)."""
    lo, hi = P.min(axis=0), P.max(axis=0)
    c, s = obs.circles, obs.segments
    gap = np.maximum(np.maximum(lo - c[:, :2], c[:, :2] - hi), 0.0)
    keep_c = np.hypot(gap[:, 0], gap[:, 1]) - c[:, 2] <= reach
    s_lo = np.minimum(s[:, :2], s[:, 2:])
    s_hi = np.maximum(s[:, :2], s[:, 2:])
    gap = np.maximum(np.maximum(lo - s_hi, s_lo - hi), 0.0)
    keep_s = np.hypot(gap[:, 0], gap[:, 1]) <= reach
    if keep_c.all() and keep_s.all():
        return obs
    return Obstacles(c[keep_c], s[keep_s])


def guide_route(world: World, beta: float, cell: float) -> GuideRoute | None:
    """The congestion-aware grid route (``d·(1 + β ρ/max ρ)``, cells of ``cell`` m) or None if
    the grid search finds no path."""
    r = plan_on_grid(world, planner="guide", beta=beta, cell=cell, density_scale="max", smooth=True)
    if r.status != "reached" or r.path.shape[0] < 2:
        return None
    return GuideRoute.of(r.path)
