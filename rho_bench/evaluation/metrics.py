"""Path metrics: length, eq. 31 cost, crowd-weighted length, density integral, clearance, turn, success.

Two costs, two names: :func:`eq31_cost` (column ``eq31_cost``, m) is the paper's eq. 31 summed
along the path; :func:`weighted_length` (column ``weighted_length_m``, m) is ``∫ (1 + α P̂) ds``.

Every metric takes the path as an ``(N, 2)`` array of waypoints (m) and is defined the same for every
planner, so the numbers compare paths and not planners' own bookkeeping.

The paper's cost (eq. 31) is written per sub-path; summed along a whole path we read it as

    C = Σ_k ‖w_k − goal‖ + α · Σ_k ‖w_k − goal‖ · P(w_k)

with ``w_k`` the path resampled every ``spacing`` m from the start (default 0.5 m, the end included),
``P`` the crowd map divided by its maximum (as RHO sees it) and the per-point weight ``‖w_k − goal‖``
standing for ``d_e2g`` (eq. 31's scale ``p(d_e2g) = α·d_e2g``, Remark 3). α defaults to 1.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from formulations.obstacles import Obstacles, is_path_clear, path_clearance
from memory.grid import DensityMap
from rho_bench.evaluation.travel_time import as_path as _as_path

__all__ = [
    "resample",
    "path_length",
    "eq31_cost",
    "weighted_length",
    "density_integral",
    "min_clearance",
    "turn_angles",
    "max_turn_angle",
    "is_success",
    "path_metrics",
]


def resample(path: ArrayLike, spacing: float) -> NDArray[np.float64]:
    """Points every ``spacing`` m of arc length along the polyline, start and end included. ``(M, 2)``."""
    p = _as_path(path)
    if not (np.isfinite(spacing) and spacing > 0):
        raise ValueError(f"spacing: must be a positive length in m, got {spacing}")
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    total = cum[-1]
    if total == 0:
        return p[:1].copy()
    s = np.arange(0.0, total, spacing)
    if total - s[-1] > 1e-9:
        s = np.append(s, total)
    return np.stack([np.interp(s, cum, p[:, 0]), np.interp(s, cum, p[:, 1])], axis=1)


def path_length(path: ArrayLike) -> float:
    """Length of the polyline (m)."""
    p = _as_path(path)
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


def eq31_cost(
    path: ArrayLike, goal: ArrayLike, density: DensityMap, alpha: float = 1.0, spacing: float = 0.5
) -> float:
    """Eq. 31 summed along the path (module docstring), in m.

    Parameters
    ----------
    path : array_like, shape (N, 2)
    goal : array_like, shape (2,)
    density : DensityMap
        The crowd map; divided by its maximum (all zeros stays zeros).
    alpha : float
        Weight α ≥ 0 of the density term.
    spacing : float
        Resampling step (m).
    """
    if not (np.isfinite(alpha) and alpha >= 0):
        raise ValueError(f"alpha: must be finite and >= 0, got {alpha}")
    w = resample(path, spacing)
    g = np.asarray(goal, dtype=float).reshape(2)
    d = np.linalg.norm(w - g, axis=1)
    P = np.clip(density.scaled_to_max().value(w), 0.0, None)
    return float(d.sum() + alpha * np.sum(d * P))


def density_integral(path: ArrayLike, density: DensityMap, step: float = 0.05) -> float:
    """``∫ ρ ds`` along the path (map unit × m; people/m for a density in people/m²).

    ρ is the map's documented interpolation clipped at 0, by the midpoint rule every ≤ ``step`` m.
    """
    p = _as_path(path)
    if not (np.isfinite(step) and step > 0):
        raise ValueError(f"step: must be a positive length in m, got {step}")
    a, b = p[:-1], p[1:]
    seg = np.linalg.norm(b - a, axis=1)
    if seg.size == 0 or seg.sum() == 0:
        return 0.0
    total = 0.0
    for ai, bi, li in zip(a, b, seg, strict=True):
        if li == 0:
            continue
        m = max(int(np.ceil(li / step)), 1)
        s = ((np.arange(m) + 0.5) / m)[:, None]
        total += li * float(np.clip(density.value(ai + s * (bi - ai)), 0.0, None).mean())
    return total


def min_clearance(path: ArrayLike, obstacles: Obstacles) -> float:
    """Smallest exact distance (m) from any point of the path to any obstacle surface (inf if none)."""
    return float(path_clearance(_as_path(path), obstacles).min())


def turn_angles(path: ArrayLike) -> NDArray[np.float64]:
    """Heading change (rad, in [0, π]) at each interior vertex, zero-length segments skipped.

    Shape ``(M,)`` with ``M`` the number of non-zero segments minus one (empty for a straight
    two-point path or a point).
    """
    p = _as_path(path)
    d = np.diff(p, axis=0)
    d = d[np.linalg.norm(d, axis=1) > 1e-12]
    if d.shape[0] < 2:
        return np.zeros(0)
    u = d / np.linalg.norm(d, axis=1)[:, None]
    return np.arccos(np.clip(np.sum(u[:-1] * u[1:], axis=1), -1.0, 1.0))


def max_turn_angle(path: ArrayLike) -> float:
    """Largest heading change (degrees, in [0, 180]) at an interior vertex; 0 for a straight path.

    Zero-length segments are skipped (:func:`turn_angles`).
    """
    a = turn_angles(path)
    return float(np.degrees(a).max()) if a.size else 0.0


def is_success(
    path: ArrayLike, status: str, goal: ArrayLike, obstacles: Obstacles, d_safe: float, tol: float = 1e-6
) -> bool:
    """``reached``, ending at the goal (within ``tol`` m), and exactly clear at ``d_safe`` (m)."""
    p = _as_path(path)
    g = np.asarray(goal, dtype=float).reshape(2)
    return bool(
        status == "reached" and np.linalg.norm(p[-1] - g) <= tol and is_path_clear(p, obstacles, d_safe, tol)
    )


def path_metrics(
    path: ArrayLike,
    *,
    status: str,
    goal: ArrayLike,
    obstacles: Obstacles,
    d_safe: float,
    density: DensityMap,
    alpha: float = 1.0,
) -> dict[str, float | bool]:
    """All path metrics as a dict.

    Keys: ``length_m``, ``eq31_cost``, ``density_integral`` (of ``density``), ``min_clearance_m``,
    ``max_turn_deg``, ``success``.
    """
    p = _as_path(path)
    return {
        "length_m": path_length(p),
        "eq31_cost": eq31_cost(p, goal, density, alpha),
        "density_integral": density_integral(p, density),
        "min_clearance_m": min_clearance(p, obstacles),
        "max_turn_deg": max_turn_angle(p),
        "success": is_success(p, status, goal, obstacles, d_safe),
    }


def weighted_length(path: ArrayLike, density: DensityMap, alpha: float = 0.3, spacing: float = 0.1) -> float:
    """Crowd-weighted length of a path (m): ``∫ (1 + α P̂(s)) ds``, ``P̂`` the density over its maximum.

    Stored as ``weighted_length_m``; not eq. 31 (that is :func:`eq31_cost`).

    Sampled every ``spacing`` (m) along each segment (midpoint rule). The same figure for every planner,
    so paths from different planners and back-ends compare on one scale.
    """
    P = np.asarray(path, dtype=float).reshape(-1, 2)
    if P.shape[0] < 2:
        return 0.0
    if not spacing > 0:
        raise ValueError(f"spacing: must be > 0 m, got {spacing}")
    vmax = float(density.values.max())
    seg = np.diff(P, axis=0)
    L = np.linalg.norm(seg, axis=1)
    total = float(L.sum())
    if vmax <= 0 or alpha == 0:
        return total
    pts, w = [], []
    for a, d, ell in zip(P[:-1], seg, L, strict=True):
        k = max(int(np.ceil(ell / spacing)), 1)
        t = (np.arange(k) + 0.5) / k
        pts.append(a + t[:, None] * d)
        w.append(np.full(k, ell / k))
    q = np.concatenate(pts)
    wt = np.concatenate(w)
    return total + alpha * float(np.sum(wt * density.value(q))) / vmax
