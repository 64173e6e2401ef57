"""What every crowd memory offers (:class:`CrowdMemory`) and the plumbing the memories share.

Every memory answers two questions about time ``t`` (s):

- :meth:`CrowdMemory.estimate` — a :class:`DensityMap` whose values are the mass of "crowded"
  m(C) ∈ [0, 1] per cell: what a planner uses as P. Its scale depends on the BPA ``mode``:
  ``normalized`` (the paper's eq. 19: a Remark-1 normalised map, values ~ 1/cells, summing to 1)
  or ``occupancy`` (m(C) = ρ / (ρ + ρ_c), ρ in people/m², see :mod:`memory.fusion`) or ``peak``
  (m(C) = c / c_peak, people per cell over the busiest cell's, :func:`memory.fusion.peak_bpa`).
- :meth:`CrowdMemory.distribution` — the same belief as a distribution over the grid summing to 1
  (Remark 1), to score against a likewise normalised ground truth (e.g. by RMSE). In ``occupancy``
  mode the masses are first turned back into densities ρ = min(ρ_c m / (1 − m), ρ_max), ρ_max the
  jam density 5.4 people/m² by default (eq. 30 readily returns m = 1, an infinite density). In
  ``normalized`` and ``peak`` mode the masses are normalised as they are.

and takes sensor data through :meth:`CrowdMemory.observe` ``(detections (N, 2) m, fov (ny, nx) bool,
t s)``, which runs the tracker and the working memory internally (``observe_tracks`` takes
already-tracked people instead).

Tracker warm-up (PUM and PPUM, :meth:`observe` only): a person becomes a confirmed track after
``birth_hits`` scans, so a cell that has been in view for fewer consecutive scans than that cannot
yet show anyone and is *not* evidence of an empty cell: its stored evidence is left as it was until
it has been in view ``birth_hits`` scans in a row. (``observe_tracks`` takes the tracks as given
and stores every cell in view at once.)

:class:`_Base` holds the OLM, the BPA mode, the input checks and the time stamp (the memories of
:mod:`memory.offline_only`); :class:`_Observing` adds the working memory and the per-cell evidence
(:mod:`memory.pum`, :mod:`memory.ppum`).

:func:`share_working_memories` lets the memories of a line-up that are fed the same detections run
one tracker and one working memory between them (:class:`memory.working.SharedWorkingMemory`)
instead of one each: the same maps, computed once per sensor step.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable, Iterable
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from memory import _checks as ck
from memory.fusion import BPA_MODES, occupancy_bpa, occupancy_density, peak_bpa
from memory.gmm import normalize
from memory.grid import DensityMap, Grid
from memory.offline import OfflineMemory
from memory.tracker import MultiTargetTracker, Tracks
from memory.working import SharedWorkingMemory, WorkingMemory, check_tracks

__all__ = ["CrowdMemory", "share_working_memories"]


@runtime_checkable
class CrowdMemory(Protocol):
    """What every crowd memory offers (see the module docstring)."""

    name: str
    grid: Grid

    def observe(self, detections: ArrayLike | None, fov: ArrayLike, t: float) -> None:
        """Take one sensor step: detections (N, 2) in m (may be empty), fov (ny, nx) bool, t in s."""
        ...

    def estimate(self, t: float) -> DensityMap:
        """Mass of "crowded" per cell at t (s), values in [0, 1]."""
        ...

    def distribution(self, t: float) -> DensityMap:
        """The belief at t (s) as a distribution over the grid (sums to 1; all 0 if empty)."""
        ...


def _check_mode(mode: str, rho_c: float) -> float:
    if not isinstance(mode, str):
        raise ck.ArgumentTypeError(f"mode: must be one of {BPA_MODES}, got {ck.describe(mode)}")
    if mode not in BPA_MODES:
        raise ValueError(f"mode: must be one of {BPA_MODES}, got {mode!r}")
    return ck.scalar(rho_c, "rho_c", "people/m², the crowding density", gt=0.0)


class _Base:
    """Shared plumbing: the OLM, the BPA mode, input checks and the time stamp."""

    base_name = "memory"

    rho_max = 5.4
    """Cap (people/m²) when occupancy masses are turned back into densities for :meth:`distribution`."""

    def __init__(self, olm: OfflineMemory, mode: str, rho_c: float, name: str | None) -> None:
        ck.instance(olm, OfflineMemory, "olm", "a memory.OfflineMemory")
        self.rho_c = _check_mode(mode, rho_c)
        if name is not None:
            ck.instance(name, str, "name", "a str")
        self.olm = olm
        self.grid = olm.grid
        self.mode = mode
        self.name = name or (self.base_name + ("" if mode == "normalized" else "-" + mode))
        self.t: float | None = None

    def _check_t(self, t: float) -> float:
        t = ck.scalar(t, "t", "s")
        if self.t is not None and t < self.t:
            raise ValueError(f"t: time stamps must not go backwards ({t} s after {self.t} s)")
        return t

    def _bpa_from_counts(self, c: NDArray[np.float64]) -> NDArray[np.float64]:
        if self.mode == "occupancy":
            return occupancy_bpa(c / self.grid.cell_area, self.rho_c)
        if self.mode == "peak":
            return peak_bpa(c)
        return normalize(c)

    def _distribution_from_mass(self, m: NDArray[np.float64]) -> NDArray[np.float64]:
        if self.mode == "occupancy":
            return normalize(occupancy_density(m, self.rho_c, self.rho_max))
        return normalize(m)

    def distribution(self, t: float) -> DensityMap:
        """The belief at ``t`` (s) normalised over the grid (Remark 1); all 0 if it holds nobody.

        Returns
        -------
        DensityMap
            Values sum to 1 (probability per cell), shape (ny, nx), time stamp ``t``.
        """
        t = ck.scalar(t, "t", "s")
        return DensityMap(self.grid, self._distribution_from_mass(self.estimate(t).values), t)

    def estimate(self, t: float) -> DensityMap:  # pragma: no cover - overridden
        raise NotImplementedError


class _Observing(_Base):
    """A memory that runs a working memory and keeps per-cell evidence."""

    def __init__(self, olm, mode, rho_c, name, working_memory: WorkingMemory | None) -> None:
        super().__init__(olm, mode, rho_c, name)
        if working_memory is None:
            working_memory = WorkingMemory(self.grid)
        ck.instance(working_memory, WorkingMemory, "working_memory", "a memory.WorkingMemory")
        if working_memory.grid != self.grid:
            raise ValueError("working_memory: its grid differs from the OLM's grid")
        self.wm = working_memory
        self.reset()

    def reset(self) -> None:
        """Forget all evidence and tracks."""
        self.wm.reset()
        shape = self.grid.shape
        self.seen = np.zeros(shape, bool)
        self.ev_counts = np.zeros(shape)
        self.ev_t = np.full(shape, np.nan)
        self.in_view = np.zeros(shape, np.int64)  # consecutive scans each cell has been in view
        self.t = None
        self._reset_extra()

    def _reset_extra(self) -> None:
        pass

    def observe(self, detections: ArrayLike | None, fov: ArrayLike, t: float) -> None:
        """Track one sensor step and store its evidence on the cells in view.

        Parameters
        ----------
        detections : array_like, shape (N, 2), or None
            Detected people (m), inside the grid; empty or None when nobody is seen.
        fov : array_like of bool, shape (ny, nx)
            Cells the sensor sees.
        t : float
            Time stamp (s), not earlier than the previous one.
        """
        t = self._check_t(t)
        self.wm.update(detections, fov, t)
        self._store(t, self.wm.tracker.birth_hits)

    def observe_tracks(self, tracks: Tracks, fov: ArrayLike, t: float) -> None:
        """As :meth:`observe`, with already-tracked people (positions m, covariances m²).

        Parameters
        ----------
        tracks : Tracks
            Tracked people: positions (m), covariances (m²), finite.
        fov : array_like of bool, shape (ny, nx)
        t : float
            Time stamp (s), not earlier than the previous one.
        """
        t = self._check_t(t)
        check_tracks(tracks)
        self.wm.update_tracks(tracks, fov, t)
        self._store(t, 1)

    def _store(self, t: float, warm_up: int) -> None:
        # a cell counts as observed once it has been in view for `warm_up` consecutive scans
        # (before that the tracker cannot have confirmed anybody in it: see the module docstring)
        v = self.wm.fov
        self.in_view += 1  # in place, no temporaries: this runs at sensor rate
        self.in_view *= v
        f = v & (self.in_view >= warm_up) if warm_up > 1 else v
        self.seen |= f
        np.copyto(self.ev_counts, self.wm.counts, where=f)
        np.copyto(self.ev_t, t, where=f)
        self._store_extra(f, t)
        self.t = t

    def _store_extra(self, f: NDArray[np.bool_], t: float) -> None:
        pass


def _wm_settings(wm: WorkingMemory) -> tuple:
    """What makes two fresh working memories compute the same maps from the same inputs."""
    tr = wm.tracker
    return (
        wm.grid,
        wm.n_sigma,
        wm.person_sigma,
        (tr.r, tr.q, tr.gate, tr.birth_hits, tr.death_misses, tr.velocity_std),
    )


def share_working_memories(memories: Iterable[Any], key: Callable[[Any], Hashable] = type) -> int:
    """Give the observing memories of each group one :class:`~memory.working.SharedWorkingMemory`.

    A group is the memories with the same ``key(memory)`` (default: the same class; PUM and PPUM
    are fed apart under the paper's Case 1 protocol) whose working memories have the same settings
    (grid, truncation, person extent, tracker parameters; the plain classes, not a subclass) and
    have not observed yet. Each group
    then runs the tracker and rasterises the tracks once per sensor step instead of once per
    memory; every map is the one its own working memory would have held. Feed each group the
    same detections at each time stamp (a shared working memory raises otherwise). Memories that
    do not observe (the OLM alone) and groups of one keep what they have.

    Parameters
    ----------
    memories : iterable
        Crowd memories (fresh: none has observed).
    key : callable
        ``key(memory) -> hashable``: memories with different keys never share.

    Returns
    -------
    int
        The number of working memories the observing memories now use.
    """
    groups: dict[tuple, list[_Observing]] = {}
    for m in memories:
        if isinstance(m, _Observing):
            fresh = (
                m.t is None
                and m.wm.t is None
                and type(m.wm) is WorkingMemory
                and type(m.wm.tracker) is MultiTargetTracker
            )
            k = (key(m), _wm_settings(m.wm)) if fresh else ("own", id(m))
            groups.setdefault(k, []).append(m)
    for group in groups.values():
        if len(group) < 2:
            continue
        wm = group[0].wm
        tr = wm.tracker
        tracker = MultiTargetTracker(tr.r, tr.q, tr.gate, tr.birth_hits, tr.death_misses, tr.velocity_std)
        shared = SharedWorkingMemory(wm.grid, tracker, wm.n_sigma, wm.person_sigma)
        for m in group:
            m.wm = shared
    return len(groups)
