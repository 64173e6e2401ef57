"""Gaussian-mixture rasterisation onto a :class:`~memory.grid.Grid`, and the Remark-1 normalisation.

A mixture of ``n`` bivariate Gaussians (means in m, covariances in m², weights in people or in
probability) becomes one value per cell: the weight of each component that falls in the cell.

- :func:`rasterize_gmm` — the fast path. For an axis-aligned covariance (the constant-velocity
  Kalman filter with per-axis noise gives one) the cell value is the exact integral of the
  Gaussian over the cell (products of error functions), and each component is truncated to the
  cells that meet the box ``μ ± n_sigma·σ`` — the mass left out is at most ``1 − (1 − 2Φ(−n_sigma))²``
  (1.3e-4 of the component at 4σ). A correlated covariance is evaluated at the cell centres times
  the cell area, inside the ellipse of Mahalanobis radius ``n_sigma`` (mass left out
  ``exp(−n_sigma²/2)``, 3.4e-4 at 4σ, plus the sampling error of a σ below about one cell).
- :func:`rasterize_gmm_dense` — the untruncated reference: every component evaluated at every cell
  centre (``n·ny·nx`` exponentials), times the cell area.
- :func:`normalize` — Remark 1: p̂_ij = p_ij / Σ p (all-zero stays all-zero).

Size limits: :func:`rasterize_gmm` works on components in chunks of at most
:data:`PATCH_CHUNK_ELEMENTS` patch cells (so a few hundred wide components on a large grid do not
exhaust memory; below that size the numbers are those of one pass); :func:`rasterize_gmm_dense`
refuses more than :data:`memory._checks.MAX_ARRAY_ELEMENTS` component-cell pairs ``n · ny · nx``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import erf, ndtr

from memory import _checks as ck
from memory.grid import Grid

__all__ = ["rasterize_gmm", "rasterize_gmm_dense", "normalize", "truncation_loss", "check_gmm"]

_SQRT2 = np.sqrt(2.0)

PATCH_CHUNK_ELEMENTS = 4_000_000
"""Largest number of patch cells (components × patch rows × patch columns) rasterised in one pass."""


def truncation_loss(n_sigma: float, correlated: bool = False) -> float:
    """Upper bound on the fraction of one component's mass that :func:`rasterize_gmm` leaves out.

    ``1 − (1 − 2Φ(−n_sigma))²`` for an axis-aligned covariance (box truncation), ``exp(−n_sigma²/2)``
    for a correlated one (ellipse of Mahalanobis radius ``n_sigma``; 3.4e-4 at 4σ).

    Parameters
    ----------
    n_sigma : float
        Truncation radius (standard deviations), finite and > 0.
    correlated : bool
        Whether the covariance has a non-zero off-diagonal term.
    """
    n_sigma = ck.scalar(n_sigma, "n_sigma", "standard deviations", gt=0.0)
    if ck.boolean(correlated, "correlated"):
        return float(np.exp(-0.5 * n_sigma * n_sigma))
    inside = 1.0 - 2.0 * float(ndtr(-n_sigma))
    return 1.0 - inside * inside


def check_gmm(
    means: ArrayLike, covs: ArrayLike, weights: ArrayLike | None
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Validate and return ``means (n, 2)``, ``covs (n, 2, 2)``, ``weights (n,)`` as float arrays.

    Parameters
    ----------
    means : array_like, shape (n, 2) or (2,)
        Component means (m).
    covs : array_like, shape (n, 2, 2) or (2, 2) for one component
        Component covariances (m²).
    weights : array_like, shape (n,), or None
        Component weights (>= 0); None gives 1/n each.

    Raises
    ------
    ValueError
        Wrong shapes, non-finite values, a covariance that is not symmetric positive definite, or a
        negative weight; the message names the argument.
    """
    mu = ck.float_array(means, "means")
    if mu.ndim == 1 and mu.shape[0] == 2:
        mu = mu[None, :]
    if mu.ndim != 2 or mu.shape[1] != 2:
        raise ValueError(f"means: expected shape (n, 2) in m, got {mu.shape}")
    n = mu.shape[0]
    cov = ck.float_array(covs, "covs")
    if cov.shape == (2, 2) and n == 1:
        cov = cov[None]
    if cov.shape != (n, 2, 2):
        raise ValueError(f"covs: expected shape ({n}, 2, 2) in m², got {cov.shape}")
    if weights is None:
        w = np.full(n, 1.0 / n) if n else np.zeros(0)
    else:
        w = ck.float_array(weights, "weights").reshape(-1)
        if w.shape != (n,):
            raise ValueError(f"weights: expected shape ({n},), got {w.shape}")
    if n:
        ck.all_finite(mu, "means")
        ck.all_finite(cov, "covs")
        ck.in_range(w, "weights", 0.0, what="weights")
        sxx, syy, sxy, syx = cov[:, 0, 0], cov[:, 1, 1], cov[:, 0, 1], cov[:, 1, 0]
        if np.any(np.abs(sxy - syx) > 1e-9 * np.sqrt(np.abs(cov[:, 0, 0] * cov[:, 1, 1])) + 1e-15):
            raise ValueError("covs: each covariance must be symmetric")
        if np.any(sxx <= 0) or np.any(syy <= 0) or np.any(sxx * syy - sxy * sxy <= 0):
            raise ValueError("covs: each covariance must be positive definite (variances > 0, det > 0)")
    return mu, cov, w


def _axis_patch(
    lo_edge: float, cell: float, n_cells: int, mu: NDArray, sd: NDArray, n_sigma: float
) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """1-D cell masses for each component over a common-width patch: indices (n, K), masses (n, K)."""
    # clip before the cast, so a component far off the grid does not overflow int64
    first = np.clip(np.floor((mu - n_sigma * sd - lo_edge) / cell), 0, n_cells - 1).astype(np.int64)
    last = np.clip(np.floor((mu + n_sigma * sd - lo_edge) / cell), 0, n_cells - 1).astype(np.int64)
    k = int((last - first).max()) + 1
    idx = first[:, None] + np.arange(k)[None, :]
    edges = lo_edge + cell * np.concatenate([idx, idx[:, -1:] + 1], axis=1)
    cdf = 0.5 * (1.0 + erf((edges - mu[:, None]) / (_SQRT2 * sd[:, None])))
    mass = np.diff(cdf, axis=1)
    mass[idx > last[:, None]] = 0.0
    return np.minimum(idx, n_cells - 1), mass


def rasterize_gmm(
    grid: Grid,
    means: ArrayLike,
    covs: ArrayLike,
    weights: ArrayLike | None = None,
    n_sigma: float = 4.0,
) -> NDArray[np.float64]:
    """Weight of a Gaussian mixture in each cell, truncated at ``n_sigma``.

    Parameters
    ----------
    grid : Grid
    means : array_like, shape (n, 2)
        Component means (m).
    covs : array_like, shape (n, 2, 2)
        Component covariances (m²), symmetric positive definite.
    weights : array_like, shape (n,), optional
        Component weights (e.g. 1 person each, or 1/n for a probability mixture). Default 1/n.
    n_sigma : float
        Truncation radius in standard deviations, > 0 (default 4).

    Returns
    -------
    ndarray, shape (ny, nx)
        Σ_i w_i ∫_cell N(x; μ_i, Σ_i) dx per cell (the weight in the cell; divide by the cell area
        for a density). Mass falling outside the grid is lost; a component well inside keeps at
        least ``1 − truncation_loss(n_sigma)`` of its weight.
    """
    ck.instance(grid, Grid, "grid", "a memory.Grid")
    n_sigma = ck.scalar(n_sigma, "n_sigma", "standard deviations, the truncation radius", gt=0.0)
    mu, cov, w = check_gmm(means, covs, weights)
    return _rasterize_trusted(grid, mu, cov, w, n_sigma)


def _rasterize_trusted(
    grid: Grid, mu: NDArray[np.float64], cov: NDArray[np.float64], w: NDArray[np.float64], n_sigma: float
) -> NDArray[np.float64]:
    """:func:`rasterize_gmm` without the input checks, for inputs valid by construction (float64
    means (n, 2), symmetric positive definite covariances (n, 2, 2), weights (n,) >= 0, n_sigma > 0:
    a working memory's tracks)."""
    out = np.zeros(grid.ny * grid.nx)
    if mu.shape[0] == 0:
        return out.reshape(grid.shape)
    sxx, syy, sxy = cov[:, 0, 0], cov[:, 1, 1], cov[:, 0, 1]
    sx, sy = np.sqrt(sxx), np.sqrt(syy)
    diag = np.abs(sxy) <= 1e-12 * sx * sy
    # Components share a patch width per call; group them by patch size (powers of 2 of the width in
    # cells) so one wide component does not widen every other component's patch.
    width = 2.0 * n_sigma * np.maximum(sx, sy) / grid.cell + 2.0
    bucket = np.floor(np.log2(np.minimum(width, 4.0 * max(grid.nx, grid.ny)))).astype(np.int64)
    for b in np.unique(bucket):
        sel = bucket == b
        # components per pass: the patch holds about (width + 1)² cells of each (capped by the grid)
        side = min(2.0 ** (int(b) + 1) + 1.0, float(max(grid.nx, grid.ny)) + 1.0)
        per = max(1, int(PATCH_CHUNK_ELEMENTS // (side * side)))
        for kind in ("sep", "cor"):
            idx = np.flatnonzero(sel & diag if kind == "sep" else sel & ~diag)
            for j in range(0, idx.size, per):
                c = idx[j : j + per]
                if kind == "sep":
                    _add_separable(out, grid, mu[c], sx[c], sy[c], w[c], n_sigma)
                else:
                    _add_sampled(out, grid, mu[c], cov[c], w[c], n_sigma)
    return out.reshape(grid.shape)


def _add_separable(
    out: NDArray, grid: Grid, mu: NDArray, sx: NDArray, sy: NDArray, w: NDArray, n_sigma: float
) -> None:
    x0, y0 = grid.origin
    cols, mx = _axis_patch(x0, grid.cell, grid.nx, mu[:, 0], sx, n_sigma)
    rows, my = _axis_patch(y0, grid.cell, grid.ny, mu[:, 1], sy, n_sigma)
    vals = (w[:, None, None] * my[:, :, None]) * mx[:, None, :]
    flat = rows[:, :, None] * grid.nx + cols[:, None, :]
    out += np.bincount(flat.reshape(-1), weights=vals.reshape(-1), minlength=out.size)


def _add_sampled(out: NDArray, grid: Grid, mu: NDArray, cov: NDArray, w: NDArray, n_sigma: float) -> None:
    x0, y0 = grid.origin
    h = grid.cell
    sx, sy = np.sqrt(cov[:, 0, 0]), np.sqrt(cov[:, 1, 1])
    c0 = np.clip(np.floor((mu[:, 0] - n_sigma * sx - x0) / h), 0, grid.nx - 1).astype(np.int64)
    c1 = np.clip(np.floor((mu[:, 0] + n_sigma * sx - x0) / h), 0, grid.nx - 1).astype(np.int64)
    r0 = np.clip(np.floor((mu[:, 1] - n_sigma * sy - y0) / h), 0, grid.ny - 1).astype(np.int64)
    r1 = np.clip(np.floor((mu[:, 1] + n_sigma * sy - y0) / h), 0, grid.ny - 1).astype(np.int64)
    kx, ky = int((c1 - c0).max()) + 1, int((r1 - r0).max()) + 1
    cols = c0[:, None] + np.arange(kx)[None, :]
    rows = r0[:, None] + np.arange(ky)[None, :]
    dx = (x0 + (cols + 0.5) * h - mu[:, 0:1])[:, None, :]
    dy = (y0 + (rows + 0.5) * h - mu[:, 1:2])[:, :, None]
    inv = np.linalg.inv(cov)
    det = np.linalg.det(cov)
    q = (
        inv[:, 0, 0, None, None] * dx * dx
        + 2 * inv[:, 0, 1, None, None] * dx * dy
        + inv[:, 1, 1, None, None] * dy * dy
    )
    valid = (q <= n_sigma * n_sigma) & (cols <= c1[:, None])[:, None, :] & (rows <= r1[:, None])[:, :, None]
    vals = np.where(valid, np.exp(-0.5 * q), 0.0) * (w * h * h / (2 * np.pi * np.sqrt(det)))[:, None, None]
    flat = np.minimum(rows, grid.ny - 1)[:, :, None] * grid.nx + np.minimum(cols, grid.nx - 1)[:, None, :]
    out += np.bincount(flat.reshape(-1), weights=vals.reshape(-1), minlength=out.size)


def rasterize_gmm_dense(
    grid: Grid, means: ArrayLike, covs: ArrayLike, weights: ArrayLike | None = None
) -> NDArray[np.float64]:
    """Untruncated reference: every component's density at every cell centre times the cell area.

    Parameters and result as :func:`rasterize_gmm`; costs ``n·ny·nx`` exponentials, at most
    :data:`memory._checks.MAX_ARRAY_ELEMENTS` (more raises a ``ValueError`` naming ``means``).
    """
    ck.instance(grid, Grid, "grid", "a memory.Grid")
    mu, cov, w = check_gmm(means, covs, weights)
    ck.max_elements(float(mu.shape[0]) * grid.ny * grid.nx, "means", "n components × ny × nx cells")
    if mu.shape[0] == 0:
        return grid.zeros()
    inv = np.linalg.inv(cov)
    det = np.linalg.det(cov)
    dx = grid.x_centers[None, None, :] - mu[:, 0, None, None]
    dy = grid.y_centers[None, :, None] - mu[:, 1, None, None]
    q = (
        inv[:, 0, 0, None, None] * dx * dx
        + 2 * inv[:, 0, 1, None, None] * dx * dy
        + inv[:, 1, 1, None, None] * dy * dy
    )
    coef = w * grid.cell_area / (2 * np.pi * np.sqrt(det))
    return np.einsum("n,nij->ij", coef, np.exp(-0.5 * q))


def normalize(values: ArrayLike) -> NDArray[np.float64]:
    """Remark 1: divide non-negative cell values by their sum so they sum to 1.

    An all-zero map stays all-zero (there is no distribution to report).

    Parameters
    ----------
    values : array_like, any shape
        Finite, non-negative values (e.g. people per cell).

    Returns
    -------
    ndarray
        Same shape, summing to 1 (or all zeros).
    """
    v = ck.in_range(ck.float_array(values, "values"), "values", 0.0)
    s = v.sum()
    return v / s if s > 0 else np.zeros_like(v)
