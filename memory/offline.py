"""The off-line memory (OLM): expected people per cell at any time, from a fitted count model.

:class:`CountModel` is what a model offers (``predict(t) -> (ny, nx)``, e.g. :class:`memory.FreMEn`),
:class:`StaticCounts` a time-invariant one, and :class:`OfflineMemory` wraps a model on a grid, checks
its predictions and caches them per time. The memory that uses the OLM alone is
:class:`memory.offline_only.OfflineOnly`.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from memory import _checks as ck
from memory.grid import Grid

__all__ = ["CountModel", "StaticCounts", "OfflineMemory", "TOTAL_RTOL"]

#: :meth:`OfflineMemory.total` takes a model's closed-form total when its error bound is at most this
#: fraction of it: far below the 1e-9 relative the pinned memory maps are held to, a few hundred times
#: the rounding of a pairwise sum over 40 000 cells.
TOTAL_RTOL = 1e-12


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

    def total(self, t: float) -> float:
        """Expected people on the whole grid at ``t`` (s): ``counts(t).sum()``.

        A model with ``predict_total(t) -> (total, bound)`` (:class:`memory.fremen.FreMEn`) gives it
        without predicting every cell, used when its error bound is below :data:`TOTAL_RTOL` of the
        total (last bits of the sum; else, or with a cached map at ``t``, the map is summed).
        """
        t = ck.scalar(t, "t", "s")
        if self.time_step is None and not (self._cache is not None and self._cache[0] == t):
            part = getattr(self.model, "predict_total", None)
            if part is not None and callable(part):
                total, bound = part(t)
                if np.isfinite(total) and total > 0.0 and 0.0 <= bound <= TOTAL_RTOL * total:
                    return float(total)
        return float(self.counts(t).sum())

    def _model_time(self, t: float) -> float:
        """The time the model is evaluated at for a query at ``t`` (s): ``t``, or its bin's start."""
        if self.time_step is None:
            return t
        return float(np.floor(t / self.time_step) * self.time_step)

    def density(self, t: float) -> NDArray[np.float64]:
        """Expected people per m² at ``t`` (s), shape (ny, nx)."""
        return self.counts(t) / self.grid.cell_area
