"""Built-in random maps: 20 m × 20 m, circular obstacles and a smooth crowd field (paper Case 2 setup).

``random_world(seed)`` is what ``rho-bench plan`` plans on and what the tests and benchmarks call
"Case-2-like maps": the same seed always gives the same map.
"""

from __future__ import annotations

import numpy as np

from formulations.obstacles import Obstacles
from memory.grid import DensityMap, Grid
from rho_bench.worlds.snapshot import World

__all__ = ["random_world", "crowd_field", "random_circles", "MAP_SIZE", "START", "GOAL"]

#: Side of the square map (m).
MAP_SIZE = 20.0
#: Largest map side (m) and number of grid cells :func:`random_world` accepts.
MAX_SIZE = 1000.0
MAX_CELLS = 4_000_000
#: Fixed start and goal (m), in opposite corners.
START = (1.0, 1.0)
GOAL = (19.0, 19.0)


def random_circles(
    rng: np.random.Generator,
    n: int,
    size: float,
    radius: tuple[float, float],
    keep_clear: list[tuple[float, float]],
    clear_distance: float,
    gap: float,
) -> np.ndarray:
    """``n`` circles ``(x, y, r)`` (m) placed uniformly in ``[2, size − 2]²`` by rejection.

    Each circle keeps ``clear_distance`` (m) between its surface and every point of ``keep_clear``,
    and ``gap`` (m) between its surface and every other circle's, so the map has no closed pockets
    narrower than ``gap``.
    """
    out: list[tuple[float, float, float]] = []
    pts = np.asarray(keep_clear, dtype=float).reshape(-1, 2)
    tries = 0
    while len(out) < n:
        tries += 1
        if tries > 100_000:
            raise ValueError(f"n_obstacles: could not place {n} obstacles with gap {gap} m in {size} m")
        r = float(rng.uniform(*radius))
        c = rng.uniform(2.0, size - 2.0, size=2)
        if np.any(np.linalg.norm(pts - c, axis=1) < r + clear_distance):
            continue
        if any(np.hypot(c[0] - x, c[1] - y) < r + rr + gap for x, y, rr in out):
            continue
        out.append((float(c[0]), float(c[1]), r))
    return np.array(out).reshape(-1, 3)


def crowd_field(
    grid: Grid, rng: np.random.Generator, n_blobs: int = 4, peak: tuple[float, float] = (0.5, 2.0)
) -> DensityMap:
    """A smooth crowd density (people/m²): a sum of ``n_blobs`` isotropic Gaussian blobs.

    Centres uniform over the map's interior, standard deviations uniform in [1.2, 2.5] m, peak
    densities uniform in ``peak`` (people/m²).
    """
    xmin, xmax, ymin, ymax = grid.bounds
    xs, ys = grid.x_centers, grid.y_centers
    v = np.zeros(grid.shape)
    for _ in range(n_blobs):
        cx = rng.uniform(xmin + 0.15 * (xmax - xmin), xmax - 0.15 * (xmax - xmin))
        cy = rng.uniform(ymin + 0.15 * (ymax - ymin), ymax - 0.15 * (ymax - ymin))
        s = rng.uniform(1.2, 2.5)
        a = rng.uniform(*peak)
        v += (
            a
            * np.exp(-((ys[:, None] - cy) ** 2) / (2 * s * s))
            * np.exp(-((xs[None, :] - cx) ** 2) / (2 * s * s))
        )
    return DensityMap(grid, v, t=0.0)


def random_world(
    seed: int = 0,
    n_obstacles: int = 15,
    n_blobs: int = 4,
    size: float = MAP_SIZE,
    cell: float = 0.1,
    d_safe: float = 0.3,
    radius: tuple[float, float] = (0.4, 1.0),
) -> World:
    """The built-in random map (paper Case 2 layout).

    Parameters
    ----------
    seed : int
        Seed of ``numpy.random.default_rng``; the same seed gives the same map.
    n_obstacles : int
        Circular obstacles (default 15), radii uniform in ``radius`` (m).
    n_blobs : int
        Gaussian crowd blobs of the density field.
    size : float
        Side of the square map (m), default 20.
    cell : float
        Grid cell (m), default 0.1 (a 200 × 200 grid).
    d_safe : float
        Clearance every path must keep (m).

    Returns
    -------
    World
        Start ``(1, 1)`` and goal ``(19, 19)`` scaled to ``size``, obstacles kept ≥ 1 m away from
        both, the crowd field in people/m².
    """
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"seed: must be an integer >= 0, got {seed!r}")
    for name, v, hi in (("n_obstacles", n_obstacles, 1000), ("n_blobs", n_blobs, 1000)):
        if isinstance(v, bool) or not isinstance(v, int | np.integer) or not 0 <= v <= hi:
            raise ValueError(f"{name}: must be an integer in [0, {hi}], got {v!r}")
    if not (isinstance(size, int | float) and np.isfinite(size) and 4 < size <= MAX_SIZE):
        raise ValueError(f"size: the map side must be in (4, {MAX_SIZE:g}] m, got {size!r}")
    if not (isinstance(cell, int | float) and np.isfinite(cell) and 0 < cell <= size / 4):
        raise ValueError(f"cell: must be in (0, size / 4] m, got {cell!r}")
    if (size / cell) ** 2 > MAX_CELLS:
        raise ValueError(f"cell: {cell} m on a {size} m map gives more than {MAX_CELLS:,} cells")
    if not (isinstance(d_safe, int | float) and np.isfinite(d_safe) and 0 <= d_safe < size / 8):
        raise ValueError(f"d_safe: must be in [0, size / 8) m, got {d_safe!r}")
    rng = np.random.default_rng(seed)
    k = size / MAP_SIZE
    start = (START[0] * k, START[1] * k)
    goal = (GOAL[0] * k, GOAL[1] * k)
    grid = Grid.from_bounds(0.0, size, 0.0, size, cell)
    circles = random_circles(
        rng, int(n_obstacles), size, radius, [start, goal], clear_distance=1.0 + d_safe, gap=2 * d_safe + 0.4
    )
    density = crowd_field(grid, rng, n_blobs)
    return World(Obstacles(circles=circles), density, start, goal, d_safe=d_safe, t=0.0)
