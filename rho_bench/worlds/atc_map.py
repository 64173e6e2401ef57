"""The ATC shopping centre's static obstacles, read from its occupancy image.

The data folder's ``atc_20121024/localization_grid_white.jpg`` (2800 × 1200 px, greyscale; dark =
a laser return off something fixed) is drawn by its source repository with
``extent = [-60, 80, -40, 20]`` m, so one pixel is 0.05 m; the README calls that alignment
approximate. Rule (ours): the image is cut into square blocks of ``block`` m (default 2 m); a block
is an obstacle when at least ``min_dark`` (2 %) of its pixels are dark (< 128) **and no recorded
person was ever inside it** (``walked``: the samples of the recording the map serves) — so an
approximate alignment can never put a wall where people walked. Each obstacle block becomes the
circle inscribed in it (centre the block's centre, radius ``block / 2``); two diagonal neighbours
leave a gap of ``(√2 − 1)·block`` (0.83 m), narrower than a robot keeping ``d_safe = 0.5`` m.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["ATC_MAP_FILE", "ATC_MAP_EXTENT", "atc_obstacle_circles"]

#: The occupancy image's file name in ``atc_20121024/``.
ATC_MAP_FILE = "localization_grid_white.jpg"
#: ``(xmin, xmax, ymin, ymax)`` (m) the image spans (its source repository's ``extent``).
ATC_MAP_EXTENT = (-60.0, 80.0, -40.0, 20.0)
_DARK = 128


def atc_obstacle_circles(
    image: str | Path,
    bounds: tuple[float, float, float, float],
    walked: ArrayLike,
    block: float = 2.0,
    min_dark: float = 0.02,
) -> NDArray[np.float64]:
    """Obstacle circles ``(K, 3)`` = ``x, y, r`` (m) of the ATC image inside ``bounds`` (module rule).

    Parameters
    ----------
    image : str or Path
        The occupancy image.
    bounds : tuple
        ``(xmin, xmax, ymin, ymax)`` (m) of the map; blocks are laid from ``(xmin, ymin)``.
    walked : array_like, shape (N, 2)
        Recorded positions (m); a block holding any of them is never an obstacle.
    block : float
        Block side (m).
    min_dark : float
        Share of dark pixels that makes a block occupied, in (0, 1].

    Raises
    ------
    ValueError
        If the image cannot be read or the parameters are out of range.
    """
    from PIL import Image, UnidentifiedImageError

    if not block > 0 or not 0 < min_dark <= 1:
        raise ValueError(f"atc map: block must be > 0 m and min_dark in (0, 1], got {block}, {min_dark}")
    try:
        px = np.asarray(Image.open(image).convert("L"), dtype=np.uint8)
    except (OSError, UnidentifiedImageError) as exc:
        raise ValueError(f"{Path(image).name}: cannot read the ATC occupancy image ({exc})") from None
    ex0, ex1, ey0, ey1 = ATC_MAP_EXTENT
    h, w = px.shape
    sx, sy = (ex1 - ex0) / w, (ey1 - ey0) / h  # m per pixel; row 0 is the top (y = ey1)
    xmin, xmax, ymin, ymax = bounds
    nx, ny = int(np.floor((xmax - xmin) / block)), int(np.floor((ymax - ymin) / block))
    if nx < 1 or ny < 1:
        return np.zeros((0, 3))
    # pixel centres -> block index
    cols = ex0 + (np.arange(w) + 0.5) * sx
    rows = ey1 - (np.arange(h) + 0.5) * sy
    bx = np.floor((cols - xmin) / block).astype(int)
    by = np.floor((rows - ymin) / block).astype(int)
    okx, oky = (bx >= 0) & (bx < nx), (by >= 0) & (by < ny)
    dark = (px < _DARK)[np.ix_(oky, okx)].astype(float)
    total = np.zeros((ny, nx))
    count = np.zeros((ny, nx))
    iy, ix = np.meshgrid(by[oky], bx[okx], indexing="ij")
    np.add.at(total, (iy, ix), 1.0)
    np.add.at(count, (iy, ix), dark)
    occupied = (total > 0) & (count >= min_dark * np.maximum(total, 1.0))
    p = np.asarray(walked, dtype=float).reshape(-1, 2)
    if p.shape[0]:
        wx = np.floor((p[:, 0] - xmin) / block).astype(int)
        wy = np.floor((p[:, 1] - ymin) / block).astype(int)
        keep = (wx >= 0) & (wx < nx) & (wy >= 0) & (wy < ny)
        occupied[wy[keep], wx[keep]] = False
    jy, jx = np.nonzero(occupied)
    return np.column_stack(
        [xmin + (jx + 0.5) * block, ymin + (jy + 0.5) * block, np.full(jx.size, block / 2.0)]
    )
