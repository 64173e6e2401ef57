"""Random initial sub-paths for one RHO sub-problem: Algorithm 2's "series of random waypoints".

The paper (Algorithm 2, line 3) creates "a series of random waypoints" ``wp^c ∈ R^{n×2}`` for each
sub-problem and says nothing more. **The sampling rule is ours**: a *straight sub-path at a random
heading*, so that every sample is exactly feasible (a local solver started from a feasible point
stays well defined, and every back-end accepts it as it is):

1. a heading θ ~ U[0, 2π) (all directions, the goal's included, none preferred);
2. the clear reach ``ρ`` along that heading from ``wp_1``: the distance to the first inflated circle
   (radius ``r_j + d_safe + margin``) or to the map bounds, whichever comes first;
3. a length ``L = f · min(length_max, (n−1)·step_max, ρ)`` with f ~ U[½, 1) (shorter than the reach,
   never shorter than half of it, so a sample explores the heading rather than sitting on ``wp_1``);
4. ``wp_{i+1} = wp_1 + i · (L / (n−1)) · (cos θ, sin θ)``, i = 1..n−1: equal steps ≤ ``step_max``,
   length ≤ ``length_max`` (eq. 33–34), and the segment misses every inflated circle (eq. 36–37).

A draw whose reach is below ``min_reach`` (``wp_1`` against an obstacle, heading into it) or that
fails the formulation's exact check (:meth:`formulations.SubProblem.is_feasible`, 1e-6 m) is
re-drawn, at most ``tries`` times per sample; a sample that never passes is left out (the caller
sees fewer than ``k``). The draws come from the caller's :class:`numpy.random.Generator` only, so
the same generator state gives the same samples.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from formulations.subproblem import Params, SubProblem

__all__ = ["random_subpaths", "clear_reach", "DEFAULT_TRIES", "LENGTH_FRACTION"]

#: Draws per sample before it is left out.
DEFAULT_TRIES: int = 16
#: The length fraction ``f`` of the reach is drawn from ``U[LENGTH_FRACTION)``.
LENGTH_FRACTION: tuple[float, float] = (0.5, 1.0)
#: Clearance margin (m) added to every inflated radius when the reach is measured.
MARGIN: float = 1e-6


def clear_reach(params: Params, u: NDArray[np.float64], margin: float = MARGIN) -> float:
    """Distance (m) from ``wp_1`` along the unit vector ``u`` ``(2,)`` before the ray meets an
    inflated circle (``r_j + d_safe + margin``) or leaves ``params.bounds``; ``inf`` if never.

    A circle ``wp_1`` is already inside (within the margin) blocks the ray at 0 unless the ray points
    away from its centre.
    """
    p = params.start
    reach = np.inf
    c = params.circles
    if c.shape[0]:
        R = params.clearance + margin
        rel = c[:, :2] - p  # (m, 2)
        proj = rel @ u  # along the ray to the closest approach
        d2 = (rel * rel).sum(axis=1)
        disc = proj * proj - (d2 - R * R)
        inside = d2 <= R * R
        if np.any(inside & (proj > 0)):
            return 0.0
        hit = (~inside) & (disc >= 0) & (proj > 0)
        if hit.any():
            reach = float(np.min(proj[hit] - np.sqrt(disc[hit])))
    b = params.bounds
    if b is not None:
        for k, (lo, hi) in enumerate(((b[0], b[1]), (b[2], b[3]))):
            if u[k] > 0:
                reach = min(reach, (hi - p[k]) / u[k])
            elif u[k] < 0:
                reach = min(reach, (lo - p[k]) / u[k])
    return max(float(reach), 0.0)


def random_subpaths(
    sp: SubProblem,
    params: Params,
    k: int,
    rng: np.random.Generator,
    tries: int = DEFAULT_TRIES,
    min_reach: float = 1e-6,
) -> list[NDArray[np.float64]]:
    """Up to ``k`` exactly feasible random initial sub-paths (the module docstring's rule, ours).

    Parameters
    ----------
    sp : SubProblem
        The sub-problem (its shape sets ``n``; its exact check judges every sample).
    params : Params
        This sub-problem's parameters: ``wp_1 = params.start``, the bounds of eq. 33–34, the circles
        and ``d_safe``, the map bounds.
    k : int
        Samples wanted (≥ 1).
    rng : numpy.random.Generator
        Source of every draw.
    tries : int
        Draws per sample before it is left out.
    min_reach : float
        Shortest clear reach (m) a heading may have.

    Returns
    -------
    list of ndarray, each shape (2 (n−1),)
        Decision vectors ``[x_2, y_2, ..., x_n, y_n]`` (m), in draw order; fewer than ``k`` only when a
        sample failed ``tries`` times.
    """
    n = sp.n
    cap = min(params.length_max, (n - 1) * params.step_max) * (1 - 1e-9)
    steps = np.arange(1, n, dtype=float)[:, None] / (n - 1)  # (n-1, 1): fraction of L at wp_2..wp_n
    lo, hi = LENGTH_FRACTION
    out: list[NDArray[np.float64]] = []
    for _ in range(int(k)):
        for _ in range(int(tries)):
            theta = float(rng.uniform(0.0, 2.0 * np.pi))
            frac = float(rng.uniform(lo, hi))
            u = np.array([np.cos(theta), np.sin(theta)])
            reach = clear_reach(params, u)
            if reach < min_reach and cap > 0:
                continue
            L = frac * min(cap, reach * (1 - 1e-9))
            x = (params.start[None, :] + steps * L * u[None, :]).reshape(-1)
            if sp.is_feasible(x, params):
                out.append(x)
                break
    return out
