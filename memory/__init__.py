"""PPUM crowd memory: grids, tracking, working memory, off-line memory, fusion, PUM.

This package imports nothing else of rho-bench.

Bad input to any public function or constructor raises a ``ValueError`` (or
:class:`ArgumentTypeError`, a ``TypeError`` that is also a ``ValueError``, for a wrong type) whose
message starts with the argument's name; sizes are bounded by :data:`MAX_GRID_CELLS` and the other
limits documented in :mod:`memory._checks`.
"""

from memory._checks import MAX_ARRAY_ELEMENTS, MAX_GRID_CELLS, ArgumentTypeError
from memory.crowd_memory import CrowdMemory, share_working_memories
from memory.fremen import FreMEn
from memory.fusion import (
    BPA_MODES,
    balance,
    combine,
    dempster,
    occupancy_bpa,
    occupancy_density,
    peak_bpa,
    source_weight,
)
from memory.gmm import normalize, rasterize_gmm, rasterize_gmm_dense, truncation_loss
from memory.grid import DensityMap, Grid, SplineData, as_points
from memory.hypertime import WarpedHypertime, warp_time
from memory.kalman import KalmanCV
from memory.offline import CountModel, OfflineMemory, StaticCounts
from memory.offline_only import OfflineOnly
from memory.ppum import PPUM
from memory.pum import PUM
from memory.tracker import MultiTargetTracker, Tracks
from memory.working import SharedWorkingMemory, WorkingMemory

__all__ = [
    "WarpedHypertime",
    "warp_time",
    "ArgumentTypeError",
    "BPA_MODES",
    "CountModel",
    "CrowdMemory",
    "DensityMap",
    "FreMEn",
    "Grid",
    "KalmanCV",
    "MAX_ARRAY_ELEMENTS",
    "MAX_GRID_CELLS",
    "MultiTargetTracker",
    "OfflineMemory",
    "OfflineOnly",
    "PPUM",
    "PUM",
    "SharedWorkingMemory",
    "SplineData",
    "StaticCounts",
    "Tracks",
    "WorkingMemory",
    "as_points",
    "balance",
    "combine",
    "dempster",
    "normalize",
    "occupancy_bpa",
    "occupancy_density",
    "peak_bpa",
    "rasterize_gmm",
    "rasterize_gmm_dense",
    "share_working_memories",
    "source_weight",
    "truncation_loss",
]
