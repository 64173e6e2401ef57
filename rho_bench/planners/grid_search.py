"""The grid search behind the baselines A*, CG1 and CG2.

One search serves all three (only the edge cost and the crowd map differ):

1. **Occupancy.** A planning grid of square cells of side ``cell`` (m) covers ``world.bounds``. A cell
   is *free* if the exact clearance of its centre to every obstacle surface (circles and walls) is at
   least ``d_safe + cell·√2/2``. The extra half cell diagonal is the discretisation error: every
   point of an 8-connected move between two free centres lies within ``cell·√2/2`` of one of its
   ends, and clearance is 1-Lipschitz, so every such move is exactly clear at ``d_safe``.
2. **Edge cost.** Per cell ``c = 1 + β·ρ`` with ρ the crowd map at the cell centre (the world's
   :class:`~memory.grid.DensityMap`, interpolated as documented there, clipped at 0, and by default
   divided by its maximum so that β means the same for any memory). A move of length ``d`` (m)
   between cells ``a`` and ``b`` costs ``d·(c_a + c_b)/2``, i.e. ``d·(1 + β·ρ̄)``. β = 0 is the
   shortest path (A*).
3. **Search.** Dijkstra over the 8-connected free cells, compiled: scikit-image
   :class:`skimage.graph.MCP_Geometric` (``sampling = (cell, cell)`` so costs are in m). Dijkstra
   returns the same optimum as A* with an admissible heuristic; only the number of expanded cells
   differs.
4. **Ends.** The real start and goal are joined to the nearest free cell centre whose straight
   connection passes the exact clearance check (searched within ``connect_radius``); if there is
   none, the start or goal is enclosed and the status is ``no_path``.
5. **Any-angle smoothing** (default on, ``smooth=True``): greedy line-of-sight shortcutting — from
   each kept vertex jump to the farthest later vertex whose straight segment is exactly clear *and*
   whose cost ``∫(1 + β·ρ) ds`` is no larger than that of the grid path it replaces. For A* this is
   plain shortcutting; for CG1/CG2 it never raises the search cost. ``smooth=False`` returns the raw
   8-connected path (with collinear vertices merged).
6. **Judgement.** The final path is ``reached`` only if
   :func:`formulations.obstacles.is_path_clear` passes on every segment; otherwise ``infeasible``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from skimage.graph import MCP_Geometric

from formulations.obstacles import Obstacles, is_path_clear, point_segment_distance, segment_clearances
from memory.grid import Grid
from rho_bench.planners.result import IterationRecord, PlanResult
from rho_bench.worlds.snapshot import World

__all__ = [
    "DEFAULT_CELL",
    "DENSITY_SCALES",
    "GridProblem",
    "build_grid_problem",
    "grid_shortest_path",
    "plan_on_grid",
]

#: Side (m) of a planning-grid cell unless the caller gives one.
DEFAULT_CELL: float = 0.1
#: How ρ is taken from the world's map: ``"max"`` divides by the map maximum (ρ ∈ [0, 1]),
#: ``"none"`` uses the values as they are (people/m² for ground truth, a mass for a memory).
DENSITY_SCALES: tuple[str, ...] = ("max", "none")


@dataclass(frozen=True, eq=False)
class GridProblem:
    """A world rasterised for the grid search.

    Attributes
    ----------
    grid : Grid
        The planning grid (cells of side ``grid.cell`` m over ``world.bounds``).
    free : ndarray of bool, shape (ny, nx)
        Cells whose centre keeps ``d_safe + cell·√2/2`` (m) from every obstacle surface.
    rho : ndarray, shape (ny, nx)
        Crowd value per cell, after clipping at 0 and the chosen scaling.
    costs : ndarray, shape (ny, nx)
        ``1 + β·ρ`` on free cells, ``inf`` on blocked ones.
    beta : float
        Congestion weight (dimensionless when ``density_scale="max"``).
    """

    grid: Grid
    free: NDArray[np.bool_]
    rho: NDArray[np.float64]
    costs: NDArray[np.float64]
    beta: float

    def line_costs(
        self, a: NDArray[np.float64], b: NDArray[np.float64], step: float | None = None
    ) -> NDArray:
        """``∫(1 + β·ρ) ds`` (m) along straight segments ``a[k] → b[k]``, shapes ``(K, 2)``.

        ρ is taken per cell (piecewise constant), sampled by the midpoint rule with at least one
        sample every ``step`` m (default: a quarter cell). Shape ``(K,)``.
        """
        a = np.asarray(a, dtype=float).reshape(-1, 2)
        b = np.asarray(b, dtype=float).reshape(-1, 2)
        lengths = np.linalg.norm(b - a, axis=1)
        if a.shape[0] == 0:
            return np.zeros(0)
        if self.beta == 0.0:
            return lengths
        h = self.grid.cell / 4 if step is None else step
        m = max(int(np.ceil(lengths.max() / h)), 1)
        s = (np.arange(m) + 0.5) / m
        pts = a[:, None, :] + s[None, :, None] * (b - a)[:, None, :]
        idx = self.grid.world_to_index(pts.reshape(-1, 2), clip=True)
        rho = self.rho[idx[:, 0], idx[:, 1]].reshape(a.shape[0], m)
        return lengths * (1.0 + self.beta * rho.mean(axis=1))


def _check_options(cell: float, beta: float, density_scale: str) -> None:
    if not (np.isfinite(cell) and cell > 0):
        raise ValueError(f"cell: must be a positive length in m, got {cell}")
    if not (np.isfinite(beta) and beta >= 0):
        raise ValueError(f"beta: must be a finite number >= 0, got {beta}")
    if density_scale not in DENSITY_SCALES:
        raise ValueError(f"density_scale: must be one of {DENSITY_SCALES}, got {density_scale!r}")


def _blocked(grid: Grid, obstacles: Obstacles, thresh: float) -> NDArray[np.bool_]:
    """Cells whose centre is closer than ``thresh`` (m) to an obstacle surface, shape ``(ny, nx)``.

    The same exact clearance as :meth:`Obstacles.distance_to_points`, evaluated only in each
    obstacle's bounding window.
    """
    xc, yc = grid.x_centers, grid.y_centers
    out = np.zeros(grid.shape, dtype=bool)
    for x, y, r in obstacles.circles:
        R = r + thresh
        ix = slice(np.searchsorted(xc, x - R), np.searchsorted(xc, x + R, side="right"))
        iy = slice(np.searchsorted(yc, y - R), np.searchsorted(yc, y + R, side="right"))
        dx, dy = xc[ix] - x, yc[iy] - y
        out[iy, ix] |= dy[:, None] ** 2 + dx[None, :] ** 2 < R * R
    for x1, y1, x2, y2 in obstacles.segments:
        ix = slice(
            np.searchsorted(xc, min(x1, x2) - thresh), np.searchsorted(xc, max(x1, x2) + thresh, "right")
        )
        iy = slice(
            np.searchsorted(yc, min(y1, y2) - thresh), np.searchsorted(yc, max(y1, y2) + thresh, "right")
        )
        xx, yy = np.meshgrid(xc[ix], yc[iy])
        if xx.size == 0:
            continue
        d = point_segment_distance(np.stack([xx, yy], axis=-1), np.array([x1, y1]), np.array([x2, y2]))
        out[iy, ix] |= d < thresh
    return out


def build_grid_problem(
    world: World, *, cell: float = DEFAULT_CELL, beta: float = 0.0, density_scale: str = "max"
) -> GridProblem:
    """Rasterise ``world`` for the search (see the module docstring for the rules).

    Parameters
    ----------
    world : World
    cell : float
        Planning-cell side (m).
    beta : float
        Congestion weight β ≥ 0 of the edge cost ``d·(1 + β·ρ)``.
    density_scale : {"max", "none"}
        How ρ is taken from ``world.density``.
    """
    _check_options(cell, beta, density_scale)
    xmin, xmax, ymin, ymax = world.bounds
    grid = Grid.from_bounds(xmin, xmax, ymin, ymax, cell)
    centres = grid.centers().reshape(-1, 2)
    # Centres of the last row/column may fall outside the bounds when the size is not a multiple.
    inside = (centres[:, 0] <= xmax) & (centres[:, 1] <= ymax)
    free = ~_blocked(grid, world.obstacles, world.d_safe + cell * np.sqrt(2.0) / 2) & inside.reshape(
        grid.shape
    )
    if beta > 0:
        dg = world.density.grid
        if dg.shape == grid.shape and dg.cell == grid.cell and np.allclose(dg.origin, grid.origin):
            rho = np.clip(world.density.values, 0.0, None)  # the spline interpolates the centres
        else:
            rho = np.clip(world.density.value(centres), 0.0, None).reshape(grid.shape)
        if density_scale == "max":
            peak = float(world.density.values.max())
            rho = rho / peak if peak > 0 else np.zeros_like(rho)
    else:
        rho = np.zeros(grid.shape)
    costs = np.where(free, 1.0 + beta * rho, np.inf)
    return GridProblem(grid=grid, free=free, rho=rho, costs=costs, beta=float(beta))


def grid_shortest_path(
    costs: NDArray[np.float64], start: tuple[int, int], goal: tuple[int, int], cell: float = 1.0
) -> tuple[list[tuple[int, int]], float, int]:
    """Minimum-cost 8-connected path between two cells (compiled Dijkstra, scikit-image).

    Parameters
    ----------
    costs : ndarray, shape (ny, nx)
        Cost per unit length of each cell (> 0); ``inf`` marks a blocked cell.
    start, goal : tuple of int
        ``(row, col)`` indices.
    cell : float
        Cell side (m); move lengths are ``cell`` and ``cell·√2``.

    Returns
    -------
    path : list of (row, col)
        From ``start`` to ``goal``; empty if the goal cannot be reached.
    cost : float
        ``Σ d·(c_a + c_b)/2`` over the moves (m if costs are dimensionless); ``inf`` if unreachable.
    expanded : int
        Number of cells the search settled.
    """
    costs = np.asarray(costs, dtype=float)
    for name, c in (("start", start), ("goal", goal)):
        if not np.isfinite(costs[c]):
            raise ValueError(f"{name}: cell {c} is blocked (infinite cost)")
    mcp = MCP_Geometric(costs, fully_connected=True, sampling=(cell, cell))
    cum, _ = mcp.find_costs([start], [goal], find_all_ends=False)
    expanded = int(np.isfinite(cum).sum())
    total = float(cum[goal])
    if not np.isfinite(total):
        return [], float("inf"), expanded
    path = [tuple(int(v) for v in p) for p in mcp.traceback(goal)]
    return path, total, expanded


def _connect(
    point: NDArray[np.float64], problem: GridProblem, world: World, radius: float
) -> tuple[int, int] | None:
    """Nearest free cell whose centre is joined to ``point`` by an exactly clear segment."""
    grid = problem.grid
    near = grid.disc_mask(point, radius) & problem.free
    rows, cols = np.nonzero(near)
    if rows.size == 0:
        return None
    centres = grid.index_to_world(np.stack([rows, cols], axis=1))
    order = np.argsort(np.linalg.norm(centres - point, axis=1), kind="stable")
    clear = segment_clearances(np.broadcast_to(point, centres.shape), centres, world.obstacles)
    for k in order:
        if clear[k] >= world.d_safe:
            return int(rows[k]), int(cols[k])
    return None


def _merge_collinear(path: NDArray[np.float64]) -> NDArray[np.float64]:
    """Drop repeated points and vertices that lie on the straight line through their neighbours."""
    step = np.linalg.norm(np.diff(path, axis=0), axis=1)
    p = np.vstack([path[:1], path[1:][step > 1e-12]])
    if p.shape[0] < 3:
        return p
    d1 = p[1:-1] - p[:-2]
    d2 = p[2:] - p[1:-1]
    cross = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    dot = np.sum(d1 * d2, axis=1)
    straight = (np.abs(cross) <= 1e-9 * np.linalg.norm(d1, axis=1) * np.linalg.norm(d2, axis=1)) & (dot > 0)
    return np.vstack([p[:1], p[1:-1][~straight], p[-1:]])


def _shortcut(path: NDArray[np.float64], problem: GridProblem, world: World) -> NDArray[np.float64]:
    """Greedy line-of-sight shortcutting, exact-clear and never more costly (see module docstring)."""
    n = path.shape[0]
    if n < 3:
        return path
    seg = problem.line_costs(path[:-1], path[1:])
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    out = [0]
    i = 0
    while i < n - 1:
        cand = np.arange(i + 2, n)
        nxt = i + 1
        if cand.size:
            clear = segment_clearances(np.broadcast_to(path[i], (cand.size, 2)), path[cand], world.obstacles)
            ok = cand[clear >= world.d_safe]
            if ok.size:
                if problem.beta == 0.0:
                    nxt = int(ok[-1])
                else:
                    direct = problem.line_costs(np.broadcast_to(path[i], (ok.size, 2)), path[ok])
                    better = ok[direct <= cum[ok] - cum[i] + 1e-9]
                    if better.size:
                        nxt = int(better[-1])
        out.append(nxt)
        i = nxt
    return path[out]


def plan_on_grid(
    world: World,
    *,
    planner: str,
    beta: float = 0.0,
    cell: float = DEFAULT_CELL,
    density_scale: str = "max",
    smooth: bool = True,
    connect_radius: float | None = None,
) -> PlanResult:
    """Plan a path on ``world`` with the grid search (module docstring).

    Parameters
    ----------
    world : World
        The snapshot; ``world.density`` is the crowd map (only read when ``beta > 0``).
    planner : str
        Name recorded in the result (``"astar"``, ``"cg1"``, ``"cg2"``).
    beta : float
        Congestion weight β ≥ 0; edge cost ``d·(1 + β·ρ)``.
    cell : float
        Planning-cell side (m).
    density_scale : {"max", "none"}
        ``"max"``: ρ divided by the map maximum; ``"none"``: the map's own values.
    smooth : bool
        Any-angle shortcutting after the search (default True).
    connect_radius : float, optional
        How far (m) to look for a free cell to join the start and the goal to (default
        ``3·cell + d_safe``).

    Returns
    -------
    PlanResult
        ``reached`` (path from ``world.start`` to ``world.goal``, exactly clear), ``no_path``
        (start or goal enclosed, or the two not connected) or ``infeasible`` (the final exact check
        failed — a bug guard; the inflation rule makes it unreachable in exact arithmetic).
        ``build_time_s`` is the rasterisation, ``plan_time_s`` everything (build included).
    """
    if not isinstance(world, World):
        raise ValueError(f"world: expected a rho_bench.worlds.World, got {type(world).__name__}")
    world.check()  # a start or goal outside the map, or inside an obstacle: refused before any work
    t0 = time.perf_counter()
    problem = build_grid_problem(world, cell=cell, beta=beta, density_scale=density_scale)
    t_build = time.perf_counter() - t0
    radius = 3 * cell + world.d_safe if connect_radius is None else float(connect_radius)
    if not (np.isfinite(radius) and radius > 0):
        raise ValueError(f"connect_radius: must be a positive length in m, got {connect_radius}")

    def done(status: str, path: NDArray, msg: str, records: list[IterationRecord]) -> PlanResult:
        return PlanResult(
            planner=planner,
            status=status,
            path=np.array(path, dtype=float),  # a writable copy (world.start is read-only)
            plan_time_s=time.perf_counter() - t0,
            backend=None,
            build_time_s=t_build,
            iterations=records,
            message=msg,
        )

    s_cell = _connect(world.start, problem, world, radius)
    if s_cell is None:
        return done("no_path", world.start[None, :], "start: enclosed — no free grid cell reachable", [])
    g_cell = _connect(world.goal, problem, world, radius)
    if g_cell is None:
        return done("no_path", world.start[None, :], "goal: enclosed — no free grid cell reachable", [])
    t1 = time.perf_counter()
    cells, cost, expanded = grid_shortest_path(problem.costs, s_cell, g_cell, problem.grid.cell)
    t_search = time.perf_counter() - t1
    if not cells:
        rec = IterationRecord(t_search, expanded, float(np.linalg.norm(world.goal - world.start)), "no_path")
        return done("no_path", world.start[None, :], "start and goal are not connected on the grid", [rec])
    centres = problem.grid.index_to_world(np.asarray(cells))
    path = _merge_collinear(np.vstack([world.start, centres, world.goal]))
    if smooth:
        path = _shortcut(path, problem, world)
        path = _merge_collinear(path)
    rec = IterationRecord(time.perf_counter() - t1, expanded, float(np.linalg.norm(path[-1] - world.goal)))
    if not is_path_clear(path, world.obstacles, world.d_safe):
        rec.status = "infeasible"
        return done("infeasible", path, "the final path failed the exact clearance check", [rec])
    return done("reached", path, "", [rec])
