"""A scenario's static geometry: obstacles for planners and sensor, walkable polygon for JuPedSim."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.prepared import prep

from formulations.obstacles import Obstacles
from rho_bench.worlds.scenario import Scenario

__all__ = [
    "obstacle_circles",
    "scenario_obstacles",
    "walkable_polygon",
    "random_free_point",
    "GatherSpots",
    "gathering_spots",
]

#: Circles become regular polygons with this many vertices per quarter in the simulation geometry.
_QUAD_SEGS = 2


def obstacle_circles(scenario: Scenario, seed: int = 0) -> NDArray[np.float64]:
    """All circular obstacles ``(x, y, r)`` (m), shape ``(m, 3)``: the fixed ones, then the random ones.

    Random obstacles (``[geometry.random_obstacles]``) are drawn by rejection from
    ``numpy.random.default_rng([seed, 7])``: centres uniform in ``region``, radii uniform in
    ``[radius_min, radius_max]``, surfaces at least ``gap`` apart and at least ``keep_clear`` from
    the robot's start and goal, every gate and every roam point. The same seed gives the same layout.

    Raises
    ------
    ValueError
        If the obstacles cannot be placed (region too small for ``count``).
    """
    g = scenario.geometry
    fixed = np.asarray(g.obstacles, dtype=float).reshape(-1, 3)
    ro = g.random_obstacles
    if ro is None or ro.count == 0:
        return fixed
    rng = np.random.default_rng([int(seed), 7])
    keep = [scenario.robot.start, scenario.robot.goal]
    if scenario.roam is not None:
        keep += list(scenario.roam.points)
    keep_pts = np.asarray(keep, dtype=float)
    gate_rects = [gt.rect for gt in scenario.gates]
    circles = [tuple(c) for c in fixed]
    x0, x1, y0, y1 = ro.region
    tries = 0
    while len(circles) < len(fixed) + ro.count:
        tries += 1
        if tries > 20000:
            raise ValueError(
                f"geometry.random_obstacles: could not place {ro.count} obstacles in region "
                f"{list(ro.region)} with gap {ro.gap} m and keep_clear {ro.keep_clear} m"
            )
        r = rng.uniform(ro.radius_min, ro.radius_max)
        c = np.array([rng.uniform(x0 + r, x1 - r), rng.uniform(y0 + r, y1 - r)])
        if np.any(np.linalg.norm(keep_pts - c, axis=1) < r + ro.keep_clear):
            continue
        if any(
            (rx0 - r - ro.keep_clear <= c[0] <= rx1 + r + ro.keep_clear)
            and (ry0 - r - ro.keep_clear <= c[1] <= ry1 + r + ro.keep_clear)
            for rx0, rx1, ry0, ry1 in gate_rects
        ):
            continue
        if circles:
            cc = np.asarray(circles)
            if np.any(np.linalg.norm(cc[:, :2] - c, axis=1) < cc[:, 2] + r + ro.gap):
                continue
        circles.append((c[0], c[1], r))
    return np.asarray(circles, dtype=float).reshape(-1, 3)


def scenario_obstacles(scenario: Scenario, seed: int = 0) -> Obstacles:
    """The planners' and sensor's :class:`Obstacles`: circles (see :func:`obstacle_circles`) and
    the walls as zero-thickness segments (m)."""
    walls = np.asarray(scenario.geometry.walls, dtype=float).reshape(-1, 4)
    return Obstacles(obstacle_circles(scenario, seed), walls)


def walkable_polygon(scenario: Scenario, seed: int = 0) -> shapely.Polygon:
    """The walkable area for JuPedSim: the outline minus wall strips and obstacle discs.

    Walls become strips ``wall_thickness`` wide (square caps, so corners close); each circle
    becomes a regular octagon circumscribing it (it contains the disc). If walls cut the area into
    pieces, the largest piece is kept (closed building blocks are not walkable).
    """
    g = scenario.geometry
    area = shapely.Polygon(g.outline)
    cuts = []
    for x1, y1, x2, y2 in g.walls:
        cuts.append(shapely.LineString([(x1, y1), (x2, y2)]).buffer(g.wall_thickness / 2, cap_style="square"))
    k = 4 * _QUAD_SEGS
    scale = 1.0 / math.cos(math.pi / k)
    for x, y, r in obstacle_circles(scenario, seed):
        cuts.append(shapely.Point(x, y).buffer(r * scale, quad_segs=_QUAD_SEGS))
    if cuts:
        area = area.difference(shapely.unary_union(cuts))
    if isinstance(area, shapely.MultiPolygon):
        area = max(area.geoms, key=lambda p: p.area)
    if not isinstance(area, shapely.Polygon) or area.is_empty:
        raise ValueError(f"geometry: scenario {scenario.name!r} leaves no walkable area")
    return shapely.Polygon(area.exterior.coords, [h.coords for h in area.interiors])


def random_free_point(
    rng: np.random.Generator,
    rect: tuple[float, float, float, float],
    free: shapely.Polygon,
    others: NDArray[np.float64],
    min_dist: float,
    tries: int = 30,
) -> NDArray[np.float64] | None:
    """A point uniform in ``rect`` inside the prepared polygon ``free`` and at least ``min_dist`` (m)
    from every row of ``others`` ``(k, 2)``; ``None`` after ``tries`` failed draws."""
    x0, x1, y0, y1 = rect
    for _ in range(tries):
        p = np.array([rng.uniform(x0, x1), rng.uniform(y0, y1)])
        if not shapely.contains_xy(getattr(free, "context", free), p[0], p[1]):
            continue
        if others.shape[0] and np.min(np.sum((others - p) ** 2, axis=1)) < min_dist * min_dist:
            continue
        return p
    return None


@dataclass(frozen=True, eq=False)
class GatherSpots:
    """The gathering spots of one run (see :class:`~rho_bench.worlds.scenario.Gather`).

    Attributes
    ----------
    centres : ndarray, shape (k, 2)
        Spot centres (m).
    weights : ndarray, shape (k,)
        Popularity: the probability that a person walking off picks each spot (sums to 1).
    radius : float
        Radius (m) of the standing area around each centre.
    seed : int
        The seed that drew them (the layout's or the run's, by ``gather.places``).
    """

    centres: NDArray[np.float64]
    weights: NDArray[np.float64]
    radius: float
    seed: int


def gathering_spots(scenario: Scenario, seed: int, layout_seed: int | None = None) -> GatherSpots:
    """The gathering spots of a ``[roam.gather]`` crowd for run ``seed`` on layout ``layout_seed``.

    Drawn from ``numpy.random.default_rng([s, 8])`` with ``s`` the layout seed (default ``seed``) when
    ``gather.places = "layout"``, else the run seed: the number of spots uniform in ``[spots_min,
    spots_max]``, the popularity weights ``Dirichlet(popularity, …, popularity)``, then centres by
    rejection, uniform in ``region`` (default the walkable area's bounding box), inside the walkable
    area shrunk by ``clearance`` (m), ``spacing`` (m) apart and ``keep_clear`` (m) from the robot's
    start and goal. If fewer than ``k`` fit in 5000 draws, the weights of the placed spots are
    renormalised.

    Raises
    ------
    ValueError
        If the scenario has no ``[roam.gather]`` table, or fewer than ``spots_min`` spots fit.
    """
    if scenario.roam is None or scenario.roam.gather is None:
        raise ValueError(f"roam.gather: scenario {scenario.name!r} has no [roam.gather] table")
    gt = scenario.roam.gather
    lseed = int(seed if layout_seed is None else layout_seed)
    s = lseed if gt.places == "layout" else int(seed)
    rng = np.random.default_rng([s, 8])
    k = int(rng.integers(gt.spots_min, gt.spots_max + 1))
    weights = rng.dirichlet(np.full(k, gt.popularity))
    poly = walkable_polygon(scenario, lseed)
    free = prep(poly.buffer(-gt.clearance))
    x0, y0, x1, y1 = poly.bounds
    if gt.region is not None:
        x0, x1, y0, y1 = gt.region
    keep = np.asarray([scenario.robot.start, scenario.robot.goal], dtype=float)
    centres: list[NDArray[np.float64]] = []
    for _ in range(5000):
        if len(centres) == k:
            break
        c = np.array([rng.uniform(x0, x1), rng.uniform(y0, y1)])
        if not free.contains(shapely.Point(c)):
            continue
        if np.any(np.linalg.norm(keep - c, axis=1) < gt.keep_clear):
            continue
        if centres and np.any(np.linalg.norm(np.asarray(centres) - c, axis=1) < gt.spacing):
            continue
        centres.append(c)
    if len(centres) < gt.spots_min:
        raise ValueError(
            f"roam.gather: only {len(centres)} gathering spots fit (spots_min = {gt.spots_min}); "
            "lower spacing or clearance"
        )
    w = weights[: len(centres)]
    return GatherSpots(np.asarray(centres, dtype=float).reshape(-1, 2), w / w.sum(), float(gt.radius), s)
