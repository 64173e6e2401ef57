"""Map snapshots: what a figure needs of a run's world, stored beside the result table.

A run's task may return a :class:`MapSnapshot` under the row key ``"_snapshot"``; the store writes it
once to ``DIR/maps/<id>.npz`` (atomically, deduplicated by the id: every planner of one instance
shares a file) and records ``map_file`` in the row. Reports draw from these files and never rebuild a
world. Layers are float32 maps on one regular grid, mean-pooled to at most :data:`MAX_CELLS` cells a
side (a figure needs no more).

Layers a plan run stores: ``estimate`` (the map the planner saw, its memory's unit) and ``truth``
(ground truth at planning time, people/m²); a memory evaluation stores ``truth`` and each memory's
map normalised to sum 1 (paper Fig. 4).
"""

from __future__ import annotations

import hashlib
import io
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from memory.grid import DensityMap, Grid
from rho_bench.worlds.snapshot import World

__all__ = [
    "MapSnapshot",
    "MAX_CELLS",
    "pooled",
    "read_snapshot",
    "snapshot_id",
    "snapshot_of_maps",
    "snapshot_of_world",
    "write_snapshot",
]

#: Largest number of cells per side of a stored layer.
MAX_CELLS: int = 120


@dataclass(frozen=True, eq=False)
class MapSnapshot:
    """A run's map, compact.

    Attributes
    ----------
    id : str
        Identity (the instance it shows); the file name in ``DIR/maps``.
    bounds : ndarray, shape (4,)
        ``(xmin, xmax, ymin, ymax)`` of the world (m).
    extent : ndarray, shape (4,)
        ``(xmin, xmax, ymin, ymax)`` of the layers (m).
    circles : ndarray, shape (K, 3)
        Circular obstacles ``x, y, r`` (m).
    walls : ndarray, shape (M, 4)
        Wall segments ``x1, y1, x2, y2`` (m).
    start, goal : ndarray, shape (2,)
        Robot start and goal (m); NaN when the run has none.
    d_safe : float
        Clearance the planners kept (m).
    t : float
        When the layers hold (s).
    layers : dict of str to ndarray, shape (H, W)
        Named maps (module docstring), row 0 at ``ymin``.
    """

    id: str
    bounds: NDArray[np.float64]
    extent: NDArray[np.float64]
    circles: NDArray[np.float64]
    walls: NDArray[np.float64]
    start: NDArray[np.float64]
    goal: NDArray[np.float64]
    d_safe: float
    t: float
    layers: dict[str, NDArray[np.float32]] = field(default_factory=dict)

    def to_bytes(self) -> bytes:
        """The snapshot as compressed ``.npz`` bytes."""
        buf = io.BytesIO()
        arrays = {f"layer__{k}": v for k, v in self.layers.items()}
        np.savez_compressed(
            buf,
            id=np.array(self.id),
            bounds=self.bounds,
            extent=self.extent,
            circles=self.circles,
            walls=self.walls,
            start=self.start,
            goal=self.goal,
            d_safe=np.array(self.d_safe),
            t=np.array(self.t),
            **arrays,
        )
        return buf.getvalue()

    @classmethod
    def from_npz(cls, data: np.lib.npyio.NpzFile) -> MapSnapshot:
        """Inverse of :meth:`to_bytes` (from an opened ``.npz``)."""
        layers = {k[len("layer__") :]: data[k] for k in data.files if k.startswith("layer__")}
        return cls(
            id=str(data["id"]),
            bounds=data["bounds"],
            extent=data["extent"],
            circles=data["circles"].reshape(-1, 3),
            walls=data["walls"].reshape(-1, 4),
            start=data["start"],
            goal=data["goal"],
            d_safe=float(data["d_safe"]),
            t=float(data["t"]),
            layers=layers,
        )


def pooled(values: NDArray[np.float64], max_cells: int = MAX_CELLS) -> NDArray[np.float32]:
    """``values`` (H, W) mean-pooled by the smallest integer factor that fits ``max_cells`` a side."""
    v = np.asarray(values, dtype=float)
    f = max(1, int(np.ceil(max(v.shape) / max_cells)))
    if f > 1:
        h, w = (v.shape[0] // f) * f, (v.shape[1] // f) * f
        v = v[:h, :w].reshape(h // f, f, w // f, f).mean(axis=(1, 3))
    return v.astype(np.float32)


def _extent(grid: Grid, shape: tuple[int, ...]) -> NDArray[np.float64]:
    """Extent (m) of ``grid`` cropped to what :func:`pooled` keeps of a map of ``shape``."""
    f = max(1, int(np.ceil(max(shape) / MAX_CELLS)))
    h, w = (shape[0] // f) * f, (shape[1] // f) * f
    x0, y0 = grid.bounds[0], grid.bounds[2]
    return np.array([x0, x0 + w * grid.cell, y0, y0 + h * grid.cell])


def snapshot_of_world(snapshot_id: str, world: World, layers: dict[str, DensityMap]) -> MapSnapshot:
    """The snapshot of ``world`` with the given named maps (all on one grid)."""
    g = next(iter(layers.values())).grid
    return MapSnapshot(
        id=snapshot_id,
        bounds=np.asarray(world.bounds if world.bounds is not None else g.bounds, dtype=float),
        extent=_extent(g, g.shape),
        circles=np.asarray(world.obstacles.circles, dtype=float).reshape(-1, 3),
        walls=np.asarray(world.obstacles.segments, dtype=float).reshape(-1, 4),
        start=np.asarray(world.start, dtype=float),
        goal=np.asarray(world.goal, dtype=float),
        d_safe=float(world.d_safe),
        t=float(world.t),
        layers={k: pooled(m.values) for k, m in layers.items()},
    )


def snapshot_of_maps(snapshot_id: str, grid: Grid, maps: dict[str, NDArray], t: float) -> MapSnapshot:
    """A snapshot of bare maps (values on ``grid``, shape (H, W)) with no obstacles, start or goal."""
    return MapSnapshot(
        id=snapshot_id,
        bounds=np.asarray(grid.bounds, dtype=float),
        extent=_extent(grid, grid.shape),
        circles=np.zeros((0, 3)),
        walls=np.zeros((0, 4)),
        start=np.full(2, np.nan),
        goal=np.full(2, np.nan),
        d_safe=0.0,
        t=float(t),
        layers={k: pooled(v) for k, v in maps.items()},
    )


def snapshot_id(*parts: object) -> str:
    """A short stable id from the parts that identify an instance."""
    return hashlib.sha1("|".join(map(str, parts)).encode()).hexdigest()[:16]


def write_snapshot(root: str | Path, snap: MapSnapshot) -> str:
    """Write ``snap`` to ``root/maps/<id>.npz`` unless there already; returns the path relative to root."""
    rel = f"maps/{snap.id}.npz"
    path = Path(root) / rel
    if path.is_file():
        return rel
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".npz", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(snap.to_bytes())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return rel


def read_snapshot(root: str | Path, rel: str) -> MapSnapshot | None:
    """The snapshot stored at ``root/rel``, or None if it is absent or unreadable."""
    path = Path(root) / rel
    try:
        with np.load(path, allow_pickle=False) as data:
            return MapSnapshot.from_npz(data)
    except (OSError, ValueError, KeyError):
        return None
