"""Working memory (WM): live tracks → Gaussian mixture → a map restricted to the field of view.

Each confirmed track contributes one Gaussian with the track's filtered position as mean and the
position block of its Kalman covariance P as covariance (the paper's eq. 12). Each component
carries one person, so the rasterised map (:attr:`WorkingMemory.counts`) is the expected number
of people per cell; the paper's equal-weight mixture (w_i = 1/n_p) normalised per Remark 1 over the
whole grid (eq. 14, the normaliser :attr:`WorkingMemory.grid_total`) is
:meth:`WorkingMemory.probability`. Cells outside the field-of-view mask carry no WM evidence and
are 0.

``person_sigma`` (m, default 0) widens every component to P + person_sigma² I: a person is then a
blob of that size rather than a point known to within the Kalman covariance (a few cm). Use the
ground truth's kernel here when a WM map is compared with a smoothed truth, or the WM on a 1 m grid
is a set of one-cell spikes. The sensor weight (eq. 29) still uses the Kalman covariance alone
(:attr:`WorkingMemory.mean_variance`).

:class:`SharedWorkingMemory` is one working memory that several memories read (a line-up fed the
same detections: :func:`memory.crowd_memory.share_working_memories`): the first of them to observe a
step runs the tracker, the others find that step done. Its maps are the ones each memory's own working
memory would hold (the same inputs, the same code), computed once.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from memory import _checks as ck
from memory.gmm import _rasterize_trusted
from memory.grid import Grid
from memory.tracker import MultiTargetTracker, Tracks, check_detections

__all__ = ["WorkingMemory", "SharedWorkingMemory", "check_fov", "check_in_grid", "check_tracks"]


def check_fov(grid: Grid, fov: ArrayLike, name: str = "fov") -> NDArray[np.bool_]:
    """Return the field-of-view mask as a ``(ny, nx)`` bool array (True = the sensor sees the cell).

    Parameters
    ----------
    grid : Grid
    fov : array_like of bool (or 0/1), shape (ny, nx)
    name : str
        The argument's name, for error messages.
    """
    if isinstance(fov, np.ndarray) and fov.dtype == bool:
        m = fov  # the usual case: no conversion, one shape check
    else:
        m = np.asarray(fov) if isinstance(fov, np.ndarray) else ck.float_array(fov, name)
        if m.dtype.kind not in "biuf":
            raise ck.ArgumentTypeError(f"{name}: must be a boolean mask, got {ck.describe(m)}")
    if m.shape != grid.shape:
        raise ValueError(f"{name}: expected a (ny, nx) = {grid.shape} mask, got shape {m.shape}")
    if m.dtype != bool:
        if not np.all((m == 0) | (m == 1)):
            raise ValueError(f"{name}: must be a boolean mask (or 0/1 values)")
        m = m.astype(bool)
    return m


def check_in_grid(grid: Grid, points: NDArray[np.float64], name: str = "detections") -> None:
    """Raise a ``ValueError`` naming ``name`` if any point (m), shape ``(N, 2)``, lies outside the grid."""
    if points.shape[0] == 0:
        return
    inside = grid.contains(points)
    if not np.all(inside):
        bad = points[~inside][0]
        raise ValueError(
            f"{name}: ({bad[0]:.3f}, {bad[1]:.3f}) m lies outside the map bounds {grid.bounds} "
            f"(x_min, x_max, y_min, y_max); {int((~inside).sum())} of {points.shape[0]} points are outside"
        )


def check_tracks(tracks: Tracks, name: str = "tracks") -> Tracks:
    """Return ``tracks`` after checking it is a :class:`Tracks` with finite positions and covariances.

    :class:`Tracks` checks itself when built; this re-checks (two small vectorised passes) in case
    its arrays were changed in place afterwards.
    """
    ck.instance(tracks, Tracks, name, "a memory.Tracks")
    if len(tracks) and not (np.isfinite(tracks.positions).all() and np.isfinite(tracks.covariances).all()):
        raise ValueError(f"{name}: positions and covariances must be finite (NaN or infinity found)")
    return tracks


class WorkingMemory:
    """Tracks the detections and keeps the current WM map.

    Parameters
    ----------
    grid : Grid
        The map's grid.
    tracker : MultiTargetTracker, optional
        The tracker to run on detections. Default: ``MultiTargetTracker()`` with its defaults.
    n_sigma : float
        Truncation radius of each Gaussian (standard deviations), default 4.
    person_sigma : float
        Extent of one person (m), >= 0, added to each track's position covariance as
        ``person_sigma² I`` when rasterising. Default 0 (the paper: the Kalman covariance alone).

    Attributes
    ----------
    counts : ndarray, shape (ny, nx)
        Expected people per cell seen by the sensor (0 outside the field of view).
    fov : ndarray of bool, shape (ny, nx)
        The last field-of-view mask.
    grid_total : float
        Σ over the whole grid of the rasterised mixture *before* the field-of-view mask (people):
        the normaliser Σ_{ij ∈ M} p(x_ij | λ) of Remark 1 (eq. 14) for the equal-weight mixture
        (the weights 1/n_p cancel in the ratio). 0 without confirmed tracks.
    tracks : Tracks
        The last confirmed tracks.
    t : float or None
        Time (s) of the last update.
    """

    def __init__(
        self,
        grid: Grid,
        tracker: MultiTargetTracker | None = None,
        n_sigma: float = 4.0,
        person_sigma: float = 0.0,
    ) -> None:
        self.grid = ck.instance(grid, Grid, "grid", "a memory.Grid")
        if tracker is not None:
            ck.instance(tracker, MultiTargetTracker, "tracker", "a memory.MultiTargetTracker")
        self.n_sigma = ck.scalar(n_sigma, "n_sigma", "standard deviations, the truncation radius", gt=0.0)
        self.person_sigma = ck.scalar(
            person_sigma, "person_sigma", "m, the extent of a person", ge=0.0, le=ck.MAX_SCALE
        )
        self.tracker = tracker if tracker is not None else MultiTargetTracker()
        self.reset()

    def reset(self) -> None:
        """Forget the tracks and the map."""
        self.tracker.reset()
        self.counts = self.grid.zeros()
        self.grid_total = 0.0
        self.fov = np.zeros(self.grid.shape, bool)
        self.tracks = Tracks.empty(float("nan"))
        self.t: float | None = None

    def update(self, detections: ArrayLike | None, fov: ArrayLike, t: float) -> None:
        """Run the tracker on one time step's detections and rebuild the map.

        Parameters
        ----------
        detections : array_like, shape (N, 2), or None
            Detected positions (m), inside the grid's rectangle; empty or None when nobody is seen.
        fov : array_like of bool, shape (ny, nx)
            Cells the sensor sees at this step.
        t : float
            Time stamp (s), not earlier than the previous update's.
        """
        z = check_detections(detections)
        check_in_grid(self.grid, z)
        mask = check_fov(self.grid, fov)
        t = ck.scalar(t, "t", "s")
        tracks = self.tracker.step(z, t)
        self._set(tracks, mask, float(t))

    def update_tracks(self, tracks: Tracks, fov: ArrayLike, t: float) -> None:
        """Use externally tracked pedestrians instead of running the tracker.

        Parameters
        ----------
        tracks : Tracks
            Positions (m) and position covariances (m²) of the tracked people.
        fov : array_like of bool, shape (ny, nx)
        t : float
            Time stamp (s), not earlier than the previous update's.
        """
        check_tracks(tracks)
        t = ck.scalar(t, "t", "s")
        if self.t is not None and t < self.t:
            raise ValueError(f"t: time stamps must not go backwards ({t} s after {self.t} s)")
        mask = check_fov(self.grid, fov)
        self._set(tracks, mask, float(t))

    def _set(self, tracks: Tracks, mask: NDArray[np.bool_], t: float) -> None:
        if len(tracks):
            cov = tracks.covariances
            if self.person_sigma > 0:
                cov = cov + (self.person_sigma**2) * np.eye(2)
            # the tracks are checked (a Tracks is, when built; update_tracks re-checks): no second pass
            c = _rasterize_trusted(self.grid, tracks.positions, cov, np.ones(len(tracks)), self.n_sigma)
            total = float(c.sum())
            if not mask.all():  # a full view keeps every cell
                c *= mask
        else:
            c = self.grid.zeros()
            total = 0.0
        self.counts, self.grid_total, self.fov, self.tracks, self.t = c, total, mask, tracks, t

    @property
    def density(self) -> NDArray[np.float64]:
        """Expected people per m² seen by the sensor, shape (ny, nx)."""
        return self.counts / self.grid.cell_area

    @property
    def mean_variance(self) -> float:
        """Σ (m²): the tracks' mean position variance ``mean (P_xx + P_yy) / 2``.

        Without confirmed tracks, the detection variance r² of the tracker: the sensor's own
        uncertainty about a cell it sees empty.
        """
        mv = self.tracks.mean_variance
        return self.tracker.measurement_variance if mv is None else mv

    def probability(self) -> NDArray[np.float64]:
        """The WM map p̂_s of eq. 14, shape (ny, nx): the equal-weight mixture normalised over the
        whole grid M (Remark 1), then restricted to the field of view (0 outside it).

        ``counts / grid_total``: sums to 1 when the whole mixture lies in view, less when part of it
        falls outside the view (that part is no evidence but stays in Remark 1's normaliser; our
        reading, see :mod:`memory.ppum`). All zeros when nobody is tracked.
        """
        if self.grid_total <= 0.0:
            return self.grid.zeros()
        return self.counts / self.grid_total


class SharedWorkingMemory(WorkingMemory):
    """A :class:`WorkingMemory` several memories read, updated once per sensor step.

    The memories sharing it each call :meth:`update` with the step's detections; the first call at a
    time stamp runs the tracker and rebuilds the map, a repeated call at that time stamp with equal
    inputs (detections, field of view; or tracks) is the step already done and changes nothing. The
    same time stamp with other inputs raises: those memories were fed differently and cannot share.
    :meth:`reset` (called by any sharing memory's ``reset``) forgets the tracks for all of them.

    Parameters are :class:`WorkingMemory`'s.

    Raises
    ------
    ValueError
        ``working_memory: shared ...`` on a second step at the same time stamp with other inputs.
    """

    def reset(self) -> None:
        """Forget the tracks, the map and the last step's inputs."""
        super().reset()
        self._last: tuple | None = None  # (t s, kind, inputs) of the last step taken

    def _done(self, t: float, kind: str, inputs: tuple) -> bool:
        last = self._last
        if last is None or last[0] != t:
            return False
        if last[1] == kind and all(np.array_equal(a, b) for a, b in zip(last[2], inputs, strict=True)):
            return True
        raise ValueError(
            f"working_memory: shared by memories fed different {kind} at t = {t} s; give each its own"
        )

    def update(self, detections: ArrayLike | None, fov: ArrayLike, t: float) -> None:
        """:meth:`WorkingMemory.update`, once per time stamp (see the class docstring)."""
        z = check_detections(detections)
        mask = check_fov(self.grid, fov)
        t = ck.scalar(t, "t", "s")
        if self._done(t, "detections", (z, mask)):
            return
        super().update(z, mask, t)
        self._last = (t, "detections", (z.copy(), mask.copy()))

    def update_tracks(self, tracks: Tracks, fov: ArrayLike, t: float) -> None:
        """:meth:`WorkingMemory.update_tracks`, once per time stamp (see the class docstring)."""
        check_tracks(tracks)
        mask = check_fov(self.grid, fov)
        t = ck.scalar(t, "t", "s")
        inputs = (tracks.ids, tracks.positions, tracks.covariances, mask)
        if self._done(t, "tracks", inputs):
            return
        super().update_tracks(tracks, mask, t)
        self._last = (t, "tracks", tuple(np.array(a, copy=True) for a in inputs))
