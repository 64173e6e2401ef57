"""The world snapshot every planner takes: the same map, memory estimate, start and goal."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from formulations.obstacles import Obstacles
from memory.grid import DensityMap

__all__ = ["World"]


@dataclass(frozen=True, eq=False)
class World:
    """What a planner sees when it plans.

    Parameters
    ----------
    obstacles : Obstacles
        Static circles and walls (physical sizes, no inflation).
    density : DensityMap
        The crowd estimate the planner uses (a memory's ``estimate(t)``), on the map's grid.
    start, goal : array_like, shape (2,)
        Positions (m).
    d_safe : float
        Clearance (m) every path must keep from every obstacle surface (robot radius + margin).
    t : float
        Planning time (s), in the scenario's clock.
    bounds : tuple of float, optional
        Walkable rectangle ``(xmin, xmax, ymin, ymax)`` (m); defaults to the density grid's bounds.
    """

    obstacles: Obstacles
    density: DensityMap
    start: NDArray[np.float64]
    goal: NDArray[np.float64]
    d_safe: float = 0.3
    t: float = 0.0
    bounds: tuple[float, float, float, float] | None = None

    def __post_init__(self) -> None:
        for name in ("start", "goal"):
            p = np.asarray(getattr(self, name), dtype=float).reshape(-1)
            if p.shape != (2,) or not np.all(np.isfinite(p)):
                raise ValueError(f"{name}: expected a finite (x, y) in m, got {getattr(self, name)}")
            object.__setattr__(self, name, p)
        if not np.isfinite(self.density.values).all():
            raise ValueError("density: the crowd map holds NaN or infinite values")
        if not (np.isfinite(self.d_safe) and self.d_safe >= 0):
            raise ValueError(f"d_safe: must be a finite length >= 0 m, got {self.d_safe}")
        if self.bounds is None:
            object.__setattr__(self, "bounds", self.density.grid.bounds)
        xmin, xmax, ymin, ymax = self.bounds
        for name in ("start", "goal"):
            x, y = getattr(self, name)
            if not (xmin <= x <= xmax and ymin <= y <= ymax):
                raise ValueError(f"{name}: ({x:.3f}, {y:.3f}) m lies outside the map bounds {self.bounds}")
            clear = self.obstacles.distance_to_points(getattr(self, name))[0]
            if clear < self.d_safe:
                raise ValueError(self._inside_message(name, clear))

    def _inside_message(self, name: str, clear: float) -> str:
        p = getattr(self, name)
        c = self.obstacles.circles
        if c.shape[0]:
            d = np.linalg.norm(c[:, :2] - p, axis=1) - c[:, 2]
            j = int(np.argmin(d))
            if d[j] < self.d_safe:
                return (
                    f"{name}: ({p[0]:.3f}, {p[1]:.3f}) m is inside obstacle {j} at "
                    f"({c[j, 0]:.3f}, {c[j, 1]:.3f}) of radius {c[j, 2]:.3f} m inflated by "
                    f"d_safe = {self.d_safe} m (clearance {d[j]:.3f} m)"
                )
        return (
            f"{name}: ({p[0]:.3f}, {p[1]:.3f}) m is within d_safe = {self.d_safe} m of a wall "
            f"(clearance {clear:.3f} m)"
        )

    def with_density(self, density: DensityMap) -> World:
        """The same snapshot with another crowd estimate (e.g. a different memory)."""
        return World(self.obstacles, density, self.start, self.goal, self.d_safe, self.t, self.bounds)

    @staticmethod
    def validate_point(p: ArrayLike) -> NDArray[np.float64]:
        """A finite ``(2,)`` float array, or a ValueError."""
        a = np.asarray(p, dtype=float).reshape(-1)
        if a.shape != (2,) or not np.all(np.isfinite(a)):
            raise ValueError(f"point: expected a finite (x, y) in m, got {p}")
        return a
