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

    A snapshot is checked once, when it is made (:meth:`check`), and cannot change afterwards: it is
    frozen, and ``start`` and ``goal`` are read-only copies (a caller's array that is changed later
    does not move them). Every planner calls :meth:`check` again before any work, so a snapshot
    forced past these guards (``object.__setattr__``) is refused the same way.

    Parameters
    ----------
    obstacles : Obstacles
        Static circles and walls (physical sizes, no inflation).
    density : DensityMap
        The crowd estimate the planner uses (a memory's ``estimate(t)``), on the map's grid.
    start, goal : array_like, shape (2,)
        Positions (m), inside ``bounds`` and at least ``d_safe`` from every obstacle.
    d_safe : float
        Clearance (m) every path must keep from every obstacle surface (robot radius + margin).
    t : float
        Planning time (s), in the scenario's clock.
    bounds : tuple of float, optional
        Walkable rectangle ``(xmin, xmax, ymin, ymax)`` (m); defaults to the density grid's bounds.

    Raises
    ------
    ValueError
        For a start or goal that is not a finite point, lies outside ``bounds`` or within
        ``d_safe`` of an obstacle (the message names which, its coordinates and the bounds), bad
        bounds, a non-finite density or a negative ``d_safe``.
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
            p = np.array(getattr(self, name), dtype=float).reshape(-1)  # a copy: no alias of the caller's
            if p.shape != (2,) or not np.all(np.isfinite(p)):
                raise ValueError(f"{name}: expected a finite (x, y) in m, got {getattr(self, name)}")
            p.setflags(write=False)
            object.__setattr__(self, name, p)
        if not np.isfinite(self.density.values).all():
            raise ValueError("density: the crowd map holds NaN or infinite values")
        if not (np.isfinite(self.d_safe) and self.d_safe >= 0):
            raise ValueError(f"d_safe: must be a finite length >= 0 m, got {self.d_safe}")
        b = self.density.grid.bounds if self.bounds is None else self.bounds
        try:
            box = tuple(float(v) for v in b)
        except (TypeError, ValueError):
            box = ()
        if len(box) != 4 or not all(np.isfinite(box)) or not (box[0] < box[1] and box[2] < box[3]):
            raise ValueError(f"bounds: expected finite (xmin, xmax, ymin, ymax) in m with min < max, got {b}")
        object.__setattr__(self, "bounds", box)
        self.check()

    def check(self) -> None:
        """Refuse a start or goal no planner can start from or reach: not a finite ``(2,)`` point,
        outside :attr:`bounds`, or within ``d_safe`` of an obstacle.

        Raises
        ------
        ValueError
            Naming which point (``start`` or ``goal``), its coordinates and the map bounds, or the
            obstacle it is too close to.
        """
        xmin, xmax, ymin, ymax = self.bounds
        for name in ("start", "goal"):
            p = np.asarray(getattr(self, name), dtype=float).reshape(-1)
            if p.shape != (2,) or not np.all(np.isfinite(p)):
                raise ValueError(f"{name}: expected a finite (x, y) in m, got {getattr(self, name)}")
            x, y = p
            if not (xmin <= x <= xmax and ymin <= y <= ymax):
                raise ValueError(
                    f"{name}: ({x:.3f}, {y:.3f}) m lies outside the map bounds "
                    f"x in [{xmin:g}, {xmax:g}] m, y in [{ymin:g}, {ymax:g}] m"
                )
            clear = self.obstacles.distance_to_points(p)[0]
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
