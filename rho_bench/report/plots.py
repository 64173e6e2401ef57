"""Map plots: a stored map snapshot with paths over it (the paper's Fig. 7 and Fig. 11).

One drawing routine for ``rho-bench plan --plot`` and the report's figures; both draw from a
:class:`~rho_bench.experiments.snapshots.MapSnapshot` (the report from the files a run stored), never
from a rebuilt world.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402
from numpy.typing import ArrayLike  # noqa: E402

from rho_bench.experiments.snapshots import MapSnapshot  # noqa: E402

__all__ = ["draw_snapshot", "plot_paths", "PLANNER_STYLES", "LAYER_LABELS"]

#: Colour, dash and width per planner, so paths that coincide stay visible.
PLANNER_STYLES: dict[str, tuple[str, str, float]] = {
    "rho": ("tab:red", "-", 2.4),
    "astar": ("black", "--", 1.8),
    "cg1": ("tab:green", "-.", 1.8),
    "cg2": ("tab:purple", ":", 2.2),
    "rho-guided": ("tab:blue", "-", 2.0),
    "rho-warm": ("tab:orange", "-", 2.0),
}
#: Colour-bar label per snapshot layer.
LAYER_LABELS: dict[str, str] = {
    "truth": "crowd density at planning time (people/m²)",
    "estimate": "the planner's crowd map at planning time",
    "arrival": "crowd density at arrival (people/m²; t0 + straight distance / robot-crowd v0)",
}


def draw_snapshot(fig: Any, ax: Any, snap: MapSnapshot, layer: str = "truth") -> None:
    """Draw a snapshot's ``layer`` as an image, its circles (with the ``d_safe`` ring), walls, start, goal."""
    if layer in snap.layers:
        values = snap.layers[layer]
        extent = tuple(snap.extent)
        im = ax.imshow(values, origin="lower", extent=extent, cmap="Blues", interpolation="nearest")
        fig.colorbar(im, ax=ax, shrink=0.8, label=LAYER_LABELS.get(layer, layer))
    for x, y, r in snap.circles:
        ax.add_patch(Circle((x, y), r, facecolor="tab:orange", edgecolor="saddlebrown", zorder=3))
        if snap.d_safe > 0:
            ax.add_patch(
                Circle((x, y), r + snap.d_safe, fill=False, ls=":", lw=0.6, edgecolor="saddlebrown", zorder=3)
            )
    for x1, y1, x2, y2 in snap.walls:
        ax.plot([x1, x2], [y1, y2], color="black", lw=2, zorder=3)
    if np.isfinite(snap.start).all():
        ax.plot(*snap.start, "o", color="tab:green", ms=9, mec="black", zorder=5, label="start")
    if np.isfinite(snap.goal).all():
        ax.plot(*snap.goal, "*", color="gold", ms=14, mec="black", zorder=5, label="goal")
    xmin, xmax, ymin, ymax = snap.bounds
    ax.set_xlim(xmin, xmax)
    ax.set_ylim(ymin, ymax)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def plot_paths(
    file: str | Path,
    snap: MapSnapshot | None,
    paths: Mapping[str, ArrayLike],
    *,
    layer: str | tuple[str, ...] = "truth",
    title: str = "",
    dpi: int = 110,
) -> Path:
    """Write one figure: the snapshot's map (if any) with every labelled path (m, shape (N, 2)).

    A label's first word picks the planner's style (:data:`PLANNER_STYLES`). The legend sits outside
    the axes so it never hides a path. ``layer`` may name several snapshot layers: one panel each,
    side by side, the same paths on every panel (layers the snapshot lacks are left out).

    Raises
    ------
    ValueError
        If the file's folder does not exist (named in the message).
    """
    file = Path(file)
    if not file.parent.is_dir():
        raise ValueError(f"--plot: folder {str(file.parent)!r} does not exist")
    wanted = (layer,) if isinstance(layer, str) else tuple(layer)
    shown = [w for w in wanted if snap is not None and w in snap.layers] or [wanted[0]]
    fig, axes = plt.subplots(1, len(shown), figsize=(8.2 + 5.2 * (len(shown) - 1), 5.8), layout="constrained")
    axes = np.atleast_1d(axes)
    for ax, name in zip(axes, shown, strict=True):
        if snap is not None:
            draw_snapshot(fig, ax, snap, name)
        for k, (label, p) in enumerate(paths.items()):
            q = np.asarray(p, dtype=float).reshape(-1, 2)
            key = label.split(" ")[0].split("/")[0].split("+")[0].lower()
            c, ls, lw = PLANNER_STYLES.get(key, (f"C{k}", "-", 2.0))
            ax.plot(q[:, 0], q[:, 1], ls, color=c, lw=lw, label=label, zorder=4)
        if len(shown) > 1:
            ax.set_title(LAYER_LABELS.get(name, name).split(" (")[0], fontsize=9)
    if title:
        fig.suptitle(title, fontsize=9)
    axes[-1].legend(loc="upper left", bbox_to_anchor=(1.25, 1.0), fontsize=8, framealpha=0.9)
    fig.savefig(file, dpi=dpi, metadata={"Software": None})
    plt.close(fig)
    return file
