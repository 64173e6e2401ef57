"""The OLM alone as a crowd memory: :class:`OfflineOnly` ignores the sensor (memory ``olm``)."""

from __future__ import annotations

from numpy.typing import ArrayLike

from memory import _checks as ck
from memory.crowd_memory import _Base
from memory.grid import DensityMap
from memory.offline import OfflineMemory
from memory.tracker import Tracks, check_detections
from memory.working import check_fov, check_in_grid, check_tracks

__all__ = ["OfflineOnly"]


class OfflineOnly(_Base):
    """The OLM alone: ignores the sensor (but still checks its input).

    Parameters
    ----------
    olm : OfflineMemory
    mode : {"normalized", "occupancy", "peak"}
        BPA of :meth:`estimate`. Default "normalized" (the paper).
    rho_c : float
        Crowding density for the occupancy BPA (people/m²), default 0.5.
    name : str, optional
        Default "olm" ("olm-occupancy" in occupancy mode).
    """

    base_name = "olm"

    def __init__(
        self, olm: OfflineMemory, mode: str = "normalized", rho_c: float = 0.5, name: str | None = None
    ):
        super().__init__(olm, mode, rho_c, name)

    def observe(self, detections: ArrayLike | None, fov: ArrayLike, t: float) -> None:
        """Check the input and note the time; the OLM does not learn on line."""
        t = self._check_t(t)
        check_in_grid(self.grid, check_detections(detections))
        check_fov(self.grid, fov)
        self.t = t

    def observe_tracks(self, tracks: Tracks, fov: ArrayLike, t: float) -> None:
        """Check the input and note the time (as :meth:`observe`, for already-tracked people)."""
        t = self._check_t(t)
        check_tracks(tracks)
        check_fov(self.grid, fov)
        self.t = t

    def reset(self) -> None:
        """Forget the last time stamp."""
        self.t = None

    def estimate(self, t: float) -> DensityMap:
        """The OLM's mass of "crowded" at ``t`` (s), a :class:`DensityMap` of values in [0, 1]."""
        t = ck.scalar(t, "t", "s")
        return DensityMap(self.grid, self._bpa_from_counts(self.olm.counts(t)), t)
