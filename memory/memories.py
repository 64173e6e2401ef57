"""Crowd memories: the off-line memory alone, PUM, and PPUM (Algorithm 1), behind one protocol.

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

How PPUM fuses (our reading of Algorithm 1, see the report's fidelity section): each cell keeps its latest WM
evidence — the WM's people in the cell (and, for the printed ``normalized`` reading, its p̂_s), the
sensor weight w_s = (e^{Σγ} + 1)/2 of that observation and its time — and is overwritten when the
cell is seen again. ``estimate(t)`` fuses that evidence with the OLM's prediction *at t* by
:func:`memory.fusion.combine`; never-seen cells return the OLM.

Tracker warm-up (PUM and PPUM, :meth:`observe` only): a person becomes a confirmed track after
``birth_hits`` scans, so a cell that has been in view for fewer consecutive scans than that cannot
yet show anyone and is *not* evidence of an empty cell: its stored evidence is left as it was until
it has been in view ``birth_hits`` scans in a row. (``observe_tracks`` takes the tracks as given
and stores every cell in view at once.)

``normalized`` mode has two normalisers (``PPUM(normaliser=...)``):

- ``"own"`` (the default, eq. 14 as printed): each source is normalised on its own over the whole
  grid M (Remark 1). The OLM's map is m_f = p̂_f(t) = c_OLM(t) / Σ_M c_OLM(t); the WM's, at each scan,
  is the equal-weight mixture (w_i = 1/n_p, eq. 12) rasterised on the grid and divided by its sum
  over the grid, m_s = p̂_s = c_WM / Σ_M c_WM (:meth:`memory.WorkingMemory.probability`; the 1/n_p
  cancels in the ratio). Eq. 25–26 balance and eq. 30 combines them cell by cell, and **nothing
  follows**: no renormalisation, no rescaling. On masses ~ 1/cells eq. 30 returns about the product
  of its inputs, so fused cells hold far less than unfused ones; that is the printed method.
  Where the paper is silent we chose, by a written rule (ours, not the paper's; the rule: where the
  text names a set or an operation, take it as written, else keep the sensor's evidence local):
  *the WM's normaliser* — Remark 1 sums over M, the whole workspace, for both layers, so the WM's
  sum runs over the whole grid (mass of the mixture that falls outside the view — also that of a
  track the tracker still carries after its person left the view — counts in it), not over the
  field of view (that other reading is not implemented); *which cells carry WM evidence* — the
  cells in view at the scan (Algorithm 1 fuses "the overlaying area of m_s and m_f"), each keeping
  the p̂_s of the last scan that stored it; *a cell never in view* holds the OLM's p̂_f(t) (there
  is no WM evidence to fuse); *nobody tracked* (n_p = 0, eq. 14 reads 0/0) — p̂_s = 0 on the cells
  in view.
- ``"shared"`` (ours, the former default): both sources are put in Remark-1 units with one common
  normaliser N(t) = max(Σ OLM counts(t), Σ WM evidence counts) — the OLM's map is then exactly its
  p̂_f, and a person seen by the sensor weighs as much as a person predicted by the OLM (the paper
  divides the WM by its own n_p instead). Because eq. 30 on masses ~ 1/cells returns about their
  product, the fused cells are then rescaled to hold the mass of the weighted average
  m̄ = w_s m_s + w_f m_f (eq. 25) over them: eq. 30 decides the shape within the observed cells,
  eq. 25 how much of the map they hold. Neither the shared normaliser nor the rescale is in the paper.

``peak`` mode: both sources are divided by one common peak c_peak(t) = max(max_cells c_OLM(t),
max_cells c_WM evidence) (people per cell), so masses span [0, 1] and a person seen weighs as much
as a person predicted; eq. 26 and eq. 30 are applied as they are, with no rescaling (unlike
``normalized`` mode, eq. 30 then acts on masses of order 1, as the paper's Fig. 3 draws it).

PPUM with evidence ageing (``ageing_tau``, past the paper): the fused mass of a cell relaxes to
the OLM's with time constant τ since the cell was last seen: m = m_f + e^{−age/τ} (m' − m_f).

PUM (the paper's predecessor; our reading): in counts, c(t) = c_OLM(t) + e^{−(t − t_c)/τ}
(c_WM(t_c) − c_OLM(t_c)) on cells last seen at t_c, clipped at 0; elsewhere c_OLM(t).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from memory import _checks as ck
from memory import _kernels
from memory.fusion import (
    BPA_MODES,
    check_rule,
    combine_unchecked,
    occupancy_bpa,
    occupancy_density,
    peak_bpa,
    source_weight,
)
from memory.gmm import normalize
from memory.grid import DensityMap, Grid
from memory.tracker import Tracks, check_detections
from memory.working import WorkingMemory, check_fov, check_in_grid, check_tracks

__all__ = [
    "CrowdMemory",
    "CountModel",
    "StaticCounts",
    "OfflineMemory",
    "OfflineOnly",
    "PUM",
    "PPUM",
    "NORMALISERS",
]

#: PPUM's normalisers in ``normalized`` mode: ``own`` (eq. 14 as printed) and ``shared`` (ours).
NORMALISERS: tuple[str, ...] = ("own", "shared")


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


@runtime_checkable
class CountModel(Protocol):
    """A predictor of expected people per cell: ``predict(t) -> (ny, nx)`` (e.g. :class:`FreMEn`)."""

    def predict(self, t: float) -> NDArray[np.float64]: ...


class StaticCounts:
    """A time-invariant count model: the same expected people per cell at every t.

    Parameters
    ----------
    counts : array_like, shape (ny, nx)
        Expected people per cell, finite and >= 0.
    """

    def __init__(self, counts: ArrayLike) -> None:
        c = np.array(ck.float_array(counts, "counts"), dtype=float)
        if c.ndim != 2 or c.size == 0:
            raise ValueError(f"counts: expected a (ny, nx) array of people per cell, got shape {c.shape}")
        ck.in_range(c, "counts", 0.0, unit="people per cell")
        c.setflags(write=False)
        self.counts = c

    def predict(self, t: float) -> NDArray[np.float64]:
        """The counts (people per cell, shape (ny, nx)) at any finite time ``t`` (s)."""
        ck.scalar(t, "t", "s")
        return self.counts


class OfflineMemory:
    """The off-line memory (OLM): expected people per cell at any time, from a fitted count model.

    Parameters
    ----------
    grid : Grid
    model : CountModel
        Anything with ``predict(t) -> (ny, nx)`` expected people per cell, e.g. a fitted
        :class:`memory.fremen.FreMEn` or :class:`StaticCounts`.
    time_step : float, optional
        Opt-in, not the paper (it changes the numbers): predict once per bin of ``time_step`` s,
        at the bin's start ``floor(t / time_step) · time_step``, so a memory queried at sensor rate
        evaluates the model once per bin (the prediction is cached per time). The OLM is then off
        by at most ``time_step`` × its rate of change (FreMEn: Σ_k a_k 2π / T_k people per cell
        per second). Default None: predict at ``t`` itself.
    """

    def __init__(self, grid: Grid, model: CountModel, time_step: float | None = None) -> None:
        ck.instance(grid, Grid, "grid", "a memory.Grid")
        self.time_step = (
            None if time_step is None else ck.scalar(time_step, "time_step", "s, the OLM's time bin", gt=0.0)
        )
        if not callable(getattr(model, "predict", None)):
            raise ck.ArgumentTypeError(
                "model: needs a predict(t) method returning (ny, nx) people per cell, "
                f"got {ck.describe(model)}"
            )
        self.grid = grid
        self.model = model
        self._cache: tuple[float, NDArray] | None = None

    def counts(self, t: float) -> NDArray[np.float64]:
        """Expected people per cell at ``t`` (s), shape (ny, nx), >= 0 (read-only; cached per t).

        Raises
        ------
        ValueError
            ``t`` not a finite number (``t: ...``), or the model predicted the wrong shape, NaN,
            infinite or negative counts (``model: ...``).
        """
        t = self._model_time(ck.scalar(t, "t", "s"))
        if self._cache is not None and self._cache[0] == t:
            return self._cache[1]
        c = ck.float_array(self.model.predict(t), "model")
        if c.shape != self.grid.shape:
            raise ValueError(f"model: predicted shape {c.shape} does not match the grid {self.grid.shape}")
        mn, mx = c.min(), c.max()  # NaN propagates
        if not (mn >= 0.0 and mx < np.inf):
            if not np.isfinite(c).all():
                raise ValueError("model: predicted NaN or infinite counts")
            raise ValueError(f"model: predicted negative counts (minimum {mn:.6g}); counts must be >= 0")
        c = np.array(c)
        c.setflags(write=False)
        self._cache = (t, c)
        return c

    def counts_at(self, t: float, cells: NDArray[np.intp]) -> NDArray[np.float64]:
        """Expected people per cell at ``t`` (s) on some cells: ``counts(t).ravel()[cells]``, shape (k,).

        ``cells`` are flat (row-major) indices, valid by construction (the caller's own). A model with
        ``predict_cells(t, cells)`` (:class:`memory.fremen.FreMEn`) evaluates those cells only,
        unless the whole map at ``t`` is cached already; the numbers are the same either way.
        """
        t = ck.scalar(t, "t", "s")
        if self.time_step is not None:  # one full prediction per bin, cached, beats one per call
            return self.counts(t).ravel()[cells]
        if self._cache is not None and self._cache[0] == t:
            return self._cache[1].ravel()[cells]
        part = getattr(self.model, "predict_cells", None)
        if part is None or not callable(part) or 2 * cells.shape[0] > self.grid.ny * self.grid.nx:
            return self.counts(t).ravel()[cells]
        c = np.asarray(part(t, cells), dtype=float)
        if c.shape != cells.shape or not (c.size == 0 or (c.min() >= 0.0 and c.max() < np.inf)):
            return self.counts(t).ravel()[cells]  # the full map's checks name the problem
        return c

    def _model_time(self, t: float) -> float:
        """The time the model is evaluated at for a query at ``t`` (s): ``t``, or its bin's start."""
        if self.time_step is None:
            return t
        return float(np.floor(t / self.time_step) * self.time_step)

    def density(self, t: float) -> NDArray[np.float64]:
        """Expected people per m² at ``t`` (s), shape (ny, nx)."""
        return self.counts(t) / self.grid.cell_area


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


class PPUM(_Observing):
    """PPUM: per-cell WM evidence fused with the OLM's prediction at the query time (Algorithm 1).

    Parameters
    ----------
    olm : OfflineMemory
    gamma : float
        γ of eq. 29 (1/m²), < 0. The paper gives no value (nor a rule) for γ. Default −1 /m²,
        *our* choice by the unit rule: γ = −1 in the unit Σ is measured in (m²), adding no scale of
        ours, so that w_s = (e^{−Σ / 1 m²} + 1)/2 — the sensor's extra trust w_s − ½ falls by e at
        Σ = 1 m² (a track known to about a metre); Kalman tracks (Σ ≈ 0.01 m²) get w_s ≈ 0.995.
    mode : {"normalized", "occupancy", "peak"}
        BPA (see the module docstring). Default "normalized" (the paper's eq. 19).
    rho_c : float
        Crowding density for the occupancy BPA (people/m²), default 0.5.
    ageing_tau : float, optional
        If given (s, > 0), stale fused cells relax to the OLM with this time constant.
    working_memory : WorkingMemory, optional
        Default: a ``WorkingMemory`` on the OLM's grid with the default tracker.
    name : str, optional
        Default "ppum", with "-occupancy" / "-peak", "-ageing" and/or "-mean-balance" appended as
        they apply.
    balance_rule : {"paper", "mean"}
        Eq. 26 as printed (default) or the opt-in reading m_f' = 2 m̄ − m_s
        (see :func:`memory.fusion.balance`).
    normaliser : {"own", "shared"}
        ``normalized`` mode only. ``"own"`` (default): eq. 14 as printed, each source normalised on
        its own, eq. 25–30 and nothing after. ``"shared"`` (ours): one normaliser for both sources
        and the eq. 25 rescale of the fused cells (see the module docstring). The name gets
        "-shared" appended.

    Raises
    ------
    ValueError
        A bad ``gamma``, ``mode``, ``rho_c``, ``ageing_tau``, ``balance_rule`` or ``normaliser``
        (``"shared"`` outside ``normalized`` mode), named in the message.
    """

    base_name = "ppum"

    def __init__(
        self,
        olm: OfflineMemory,
        gamma: float = -1.0,
        mode: str = "normalized",
        rho_c: float = 0.5,
        ageing_tau: float | None = None,
        working_memory: WorkingMemory | None = None,
        name: str | None = None,
        balance_rule: str = "paper",
        normaliser: str = "own",
    ) -> None:
        _check_mode(mode, rho_c)  # before ``mode`` goes into the default name
        if not isinstance(normaliser, str):
            got = ck.describe(normaliser)
            raise ck.ArgumentTypeError(f"normaliser: must be one of {NORMALISERS}, got {got}")
        if normaliser not in NORMALISERS:
            raise ValueError(f"normaliser: must be one of {NORMALISERS}, got {normaliser!r}")
        if normaliser == "shared" and mode != "normalized":
            raise ValueError(f"normaliser: 'shared' applies to mode 'normalized' only, got mode {mode!r}")
        self.normaliser = normaliser
        self._printed = mode == "normalized" and normaliser == "own"
        self.gamma = ck.scalar(gamma, "gamma", "1/m²", lt=0.0)
        self.balance_rule = check_rule(balance_rule, "balance_rule")
        self.ageing_tau = (
            None
            if ageing_tau is None
            else ck.scalar(ageing_tau, "ageing_tau", "s, the ageing time constant", gt=0.0)
        )
        if name is None:
            name = (
                "ppum"
                + ("" if mode == "normalized" else "-" + mode)
                + ("-shared" if normaliser == "shared" else "")
                + ("-ageing" if ageing_tau else "")
                + ("-mean-balance" if balance_rule == "mean" else "")
            )
        super().__init__(olm, mode, rho_c, name, working_memory)

    def _reset_extra(self) -> None:
        self.ev_w = np.full(self.grid.shape, 0.75)
        self.ev_mass = np.zeros(self.grid.shape)  # p̂_s of eq. 14 per cell (the printed reading only)
        self._nz_buf = np.empty(self.grid.shape[0] * self.grid.shape[1], np.int64)
        self._refresh()

    def _store(self, t: float, warm_up: int) -> None:
        kern = _kernels.kernels()
        if kern is None:
            self._store_numpy(t, warm_up)
            return
        # _Observing._store + _store_extra + _refresh in one compiled pass over the cells
        w = float(source_weight(self.wm.mean_variance, self.gamma))
        n = kern.store(
            np.ascontiguousarray(self.wm.fov).reshape(-1),
            self.in_view.reshape(-1),
            int(warm_up),
            self.seen.reshape(-1),
            self.ev_counts.reshape(-1),
            np.ascontiguousarray(self.wm.counts, dtype=float).reshape(-1),
            self.ev_t.reshape(-1),
            float(t),
            self.ev_w.reshape(-1),
            w,
            self._wf_seen,
            self._unseen_f,
            self._nz_buf,
        )
        self._nz = self._nz_buf[:n].copy()
        if self._printed:  # the cells the kernel just stored: in view for warm_up scans in a row
            self._store_mass(self.wm.fov & (self.in_view >= warm_up))
        self.t = t

    def _store_numpy(self, t: float, warm_up: int) -> None:
        """_Observing._store + _store_extra (the same arrays), with the full-view case (every cell
        stored: a static sensor that sees the map) as fills instead of masked copies."""
        v = self.wm.fov
        self.in_view += 1
        self.in_view *= v
        f = v & (self.in_view >= warm_up) if warm_up > 1 else v
        if self._printed:
            self._store_mass(f)
        if not f.all():
            self.seen |= f
            np.copyto(self.ev_counts, self.wm.counts, where=f)
            np.copyto(self.ev_t, t, where=f)
            self._store_extra(f, t)
        else:
            if self._n_seen != self.seen.size:  # else every cell is seen already
                self.seen.fill(True)
                self._unseen_f.fill(0.0)
            np.copyto(self.ev_counts, self.wm.counts)
            self.ev_t.fill(t)
            w = float(source_weight(self.wm.mean_variance, self.gamma))
            self.ev_w.fill(w)
            self._wf_seen.fill(1.0 - w)
            self._nz = np.flatnonzero(self.ev_counts.reshape(-1) > 0.0)
        self._update_unseen()
        self.t = t

    def _store_mass(self, f: NDArray[np.bool_]) -> None:
        """Store eq. 14's p̂_s = c_WM / Σ_M c_WM of this scan on the cells ``f`` (0 if nobody is tracked)."""
        np.copyto(self.ev_mass, self.wm.probability(), where=f)

    def _update_unseen(self) -> None:
        # flat indices of the never-seen cells, recomputed only when the seen area grew
        n_seen = int(np.count_nonzero(self.seen))
        if n_seen != self._n_seen:
            self._n_seen = n_seen
            self._unseen = np.flatnonzero(~self.seen.reshape(-1))

    def _store_extra(self, f, t) -> None:
        w = source_weight(self.wm.mean_variance, self.gamma)
        np.copyto(self.ev_w, w, where=f)
        # _refresh's arrays change only on the cells just stored (now seen, weight w): update them
        # there (the same values: (1 − w)·1 and 0), and the non-empty evidence cells everywhere
        ff = f.reshape(-1)
        np.copyto(self._wf_seen, 1.0 - self.ev_w.reshape(-1), where=ff)
        np.copyto(self._unseen_f, 0.0, where=ff)
        self._nz = np.flatnonzero(self.ev_counts.reshape(-1) > 0.0)

    def _refresh(self) -> None:
        # Kept between observations so that estimate() does not recompute them: the cells whose
        # evidence holds people (elsewhere in the seen area m_s = 0 and eq. 26 + 30 give exactly 0),
        # the OLM's eq. 25 weight over the seen cells, and the mask of never-seen cells.
        s = self.seen.ravel()
        self._nz = np.flatnonzero(self.ev_counts.ravel() > 0.0)
        self._wf_seen = (1.0 - self.ev_w.ravel()) * s
        self._unseen_f = (~s).astype(float)
        self._n_seen = -1
        self._update_unseen()

    def estimate(self, t: float) -> DensityMap:
        """Fused mass of "crowded" at ``t`` (s); cells never seen hold the OLM's mass."""
        t = ck.scalar(t, "t", "s")
        s = self.seen.ravel()
        if not s.any():
            return DensityMap(self.grid, self._bpa_from_counts(self.olm.counts(t)), t)
        nz = self._nz
        w = self.ev_w.ravel()[nz]
        if self._printed:
            return self._estimate_printed(t, s, nz, w)
        ev = self.ev_counts.ravel()[nz]
        compiled = self.ageing_tau is None and self.mode in ("normalized", "occupancy")
        kern = _kernels.kernels() if compiled else None
        if kern is not None:
            return self._estimate_compiled(kern, t, self.olm.counts(t).ravel(), nz, ev, w)
        if compiled:
            return self._estimate_cells(t, nz, ev, w)
        c_f = self.olm.counts(t).ravel()
        if self.mode == "occupancy":
            c_c = self.rho_c * self.grid.cell_area  # ρ / (ρ + ρ_c) with ρ = c / area
            m_f = c_f / (c_f + c_c)
            ms_nz = ev / (ev + c_c)
            fused_nz = _fuse(ms_nz, m_f[nz], w, self.balance_rule)
        elif self.mode == "peak":
            c_peak = max(float(c_f.max()), float(ev.max()) if ev.size else 0.0)
            if c_peak <= 0:
                return DensityMap(self.grid, self.grid.zeros(), t)
            m_f = c_f * (1.0 / c_peak)
            ms_nz = ev * (1.0 / c_peak)
            fused_nz = _fuse(ms_nz, m_f[nz], w, self.balance_rule)
        else:
            n_ref = max(float(c_f.sum()), float(ev.sum()))
            if n_ref <= 0:
                return DensityMap(self.grid, self.grid.zeros(), t)
            m_f = c_f * (1.0 / n_ref)
            ms_nz = np.minimum(ev / n_ref, 1.0)
            fused_nz = _fuse(ms_nz, m_f[nz], w, self.balance_rule)
            target = float(np.dot(w, ms_nz) + np.dot(self._wf_seen, m_f))
            total = float(fused_nz.sum())
            if total > 0:
                fused_nz *= target / total
                np.minimum(fused_nz, 1.0, out=fused_nz)
        if self.ageing_tau is None:
            out = m_f * self._unseen_f
            out[nz] = fused_nz
        else:
            fused = np.zeros_like(m_f)
            fused[nz] = fused_nz
            age = np.maximum(t - np.where(s, self.ev_t.ravel(), t), 0.0)
            out = np.where(s, m_f + np.exp(-age / self.ageing_tau) * (fused - m_f), m_f)
        # a fresh array, finite and in [0, 1] by construction: no checks, no copy
        return DensityMap._trusted(self.grid, out.reshape(self.grid.shape), t)

    def _estimate_printed(self, t: float, s: NDArray[np.bool_], nz, w) -> DensityMap:
        """:meth:`estimate` of the printed ``normalized`` reading: eq. 14 per source, eq. 25–30, no more.

        m_f = c_OLM(t) / Σ_M c_OLM(t) everywhere (0 if the OLM predicts nobody); on the cells whose
        stored p̂_s is > 0 the fused mass of eq. 26 + 30; exactly 0 on the other seen cells (eq. 30
        with m_s = 0); m_f on never-seen cells. With ageing, seen cells relax to m_f.
        """
        c_f = self.olm.counts(t).ravel()
        total = float(c_f.sum())
        m_f = c_f / total if total > 0 else np.zeros_like(c_f)
        fused_nz = _fuse(self.ev_mass.ravel()[nz], m_f[nz], w, self.balance_rule)
        if self.ageing_tau is None:
            out = m_f * self._unseen_f
            out[nz] = fused_nz
        else:
            fused = np.zeros_like(m_f)
            fused[nz] = fused_nz
            age = np.maximum(t - np.where(s, self.ev_t.ravel(), t), 0.0)
            out = np.where(s, m_f + np.exp(-age / self.ageing_tau) * (fused - m_f), m_f)
        return DensityMap._trusted(self.grid, out.reshape(self.grid.shape), t)

    def _estimate_cells(self, t: float, nz, ev, w) -> DensityMap:
        """:meth:`estimate` without ageing (normalised and occupancy BPA), on the cells that need it:
        the output is the OLM's mass on never-seen cells, the fused mass on the non-empty evidence
        cells and exactly 0 on the rest of the seen area. The occupancy BPA needs the OLM on those
        cells only; the normalised one also needs Σ c_OLM and Σ w_f c_OLM over the grid. The same
        numbers (Σ w_f m_f is taken as Σ w_f c_OLM / N here, not Σ w_f (c_OLM / N): last bits)."""
        uns = self._unseen
        out = np.zeros(self.grid.ny * self.grid.nx)
        if self.mode == "occupancy":
            c_c = self.rho_c * self.grid.cell_area
            c = self.olm.counts_at(t, np.concatenate([uns, nz]) if uns.size else nz)
            m = c / (c + c_c)
            out[uns] = m[: uns.size]
            fused_nz = _fuse(ev / (ev + c_c), m[uns.size :], w, self.balance_rule)
        else:
            c_f = self.olm.counts(t).ravel()
            n_ref = max(float(c_f.sum()), float(ev.sum()))
            if n_ref <= 0:
                return DensityMap(self.grid, self.grid.zeros(), t)
            inv = 1.0 / n_ref
            ms_nz = np.minimum(ev / n_ref, 1.0)
            fused_nz = _fuse(ms_nz, c_f[nz] * inv, w, self.balance_rule)
            target = float(np.dot(w, ms_nz) + np.dot(self._wf_seen, c_f) * inv)
            total = float(fused_nz.sum())
            if total > 0:
                fused_nz *= target / total
                np.minimum(fused_nz, 1.0, out=fused_nz)
            if uns.size:
                out[uns] = c_f[uns] * inv
        out[nz] = fused_nz
        return DensityMap._trusted(self.grid, out.reshape(self.grid.shape), t)

    def _estimate_compiled(self, kern, t: float, c_f, nz, ev, w) -> DensityMap:
        """:meth:`estimate` without ageing, its full-grid passes in one compiled loop: the same
        numbers (up to the last bits of the sum Σ w_f m_f, sequential here)."""
        out = np.empty(c_f.shape[0])
        if self.mode == "occupancy":
            c_c = self.rho_c * self.grid.cell_area
            kern.olm_mass(c_f, 1.0, c_c, True, self._wf_seen, self._unseen_f, out)
            cf_nz = c_f[nz]
            fused_nz = _fuse(ev / (ev + c_c), cf_nz / (cf_nz + c_c), w, self.balance_rule)
        else:
            n_ref = max(float(c_f.sum()), float(ev.sum()))
            if n_ref <= 0:
                return DensityMap(self.grid, self.grid.zeros(), t)
            inv = 1.0 / n_ref
            wf_mf = kern.olm_mass(c_f, inv, 0.0, False, self._wf_seen, self._unseen_f, out)
            ms_nz = np.minimum(ev / n_ref, 1.0)
            fused_nz = _fuse(ms_nz, c_f[nz] * inv, w, self.balance_rule)
            target = float(np.dot(w, ms_nz) + wf_mf)
            total = float(fused_nz.sum())
            if total > 0:
                fused_nz *= target / total
                np.minimum(fused_nz, 1.0, out=fused_nz)
        out[nz] = fused_nz
        return DensityMap._trusted(self.grid, out.reshape(self.grid.shape), t)


def _fuse(
    m_s: NDArray[np.float64], m_f: NDArray[np.float64], w_s: NDArray[np.float64], rule: str = "paper"
) -> NDArray[np.float64]:
    """:func:`memory.fusion.combine` without the input checks (inputs valid by construction)."""
    if rule == "paper":
        b = 2.0 * w_s * m_s
        b += (1.0 - 2.0 * w_s) * m_f
    else:
        b = (2.0 * w_s - 1.0) * m_s
        b += (2.0 - 2.0 * w_s) * m_f
    np.clip(b, 0.0, 1.0, out=b)  # balanced OLM mass m_f' (eq. 26)
    ab = m_s * b
    den = (1.0 - m_s) * (1.0 - b)
    den += ab
    if den.size == 0 or den.min() > 0.0:
        return np.divide(ab, den, out=ab) if den.size else ab
    return combine_unchecked(m_s, m_f, w_s, rule)  # total conflict somewhere: the careful path
