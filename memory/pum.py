"""PUM, the paper's predecessor: working-memory corrections to the OLM that decay with time.

PUM (the paper's predecessor; our reading): in counts, c(t) = c_OLM(t) + e^{−(t − t_c)/τ}
(c_WM(t_c) − c_OLM(t_c)) on cells last seen at t_c, clipped at 0; elsewhere c_OLM(t).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from memory import _checks as ck
from memory.crowd_memory import _Observing
from memory.grid import DensityMap
from memory.offline import OfflineMemory
from memory.working import WorkingMemory

__all__ = ["PUM"]


class PUM(_Observing):
    """Partial-update memory: WM corrections to the OLM that decay with time constant ``tau``.

    Parameters
    ----------
    olm : OfflineMemory
    tau : float
        Decay time constant (s), > 0. Default 10.
    mode : {"normalized", "occupancy", "peak"}
        BPA of :meth:`estimate`. Default "normalized".
    rho_c : float
        Crowding density for the occupancy BPA (people/m²), default 0.5.
    working_memory : WorkingMemory, optional
        Default: a ``WorkingMemory`` on the OLM's grid with the default tracker.
    name : str, optional
        Default "pum" ("pum-occupancy").
    """

    base_name = "pum"

    def __init__(
        self,
        olm: OfflineMemory,
        tau: float = 10.0,
        mode: str = "normalized",
        rho_c: float = 0.5,
        working_memory: WorkingMemory | None = None,
        name: str | None = None,
    ) -> None:
        self.tau = ck.scalar(tau, "tau", "s, the decay time constant", gt=0.0)
        super().__init__(olm, mode, rho_c, name, working_memory)

    def _reset_extra(self) -> None:
        self.ev_olm = np.zeros(self.grid.shape)

    def _store_extra(self, f, t) -> None:
        np.copyto(self.ev_olm, self.olm.counts(t), where=f)

    def counts(self, t: float) -> NDArray[np.float64]:
        """PUM's expected people per cell at ``t`` (s), shape (ny, nx)."""
        t = ck.scalar(t, "t", "s")
        c = np.array(self.olm.counts(t))
        if self.seen.any():
            s = self.seen
            decay = np.exp(-np.maximum(t - self.ev_t[s], 0.0) / self.tau)
            c[s] = np.maximum(c[s] + decay * (self.ev_counts[s] - self.ev_olm[s]), 0.0)
        return c

    def estimate(self, t: float) -> DensityMap:
        """PUM's mass of "crowded" at ``t`` (s)."""
        return DensityMap(self.grid, self._bpa_from_counts(self.counts(t)), t)
