"""Multi-target tracker: constant-velocity Kalman filters, gated Hungarian association, birth and death.

Each call to :meth:`MultiTargetTracker.step` takes the detections of one time step (an ``(N, 2)``
array of positions in m, possibly empty) and its time stamp (s):

1. every track is predicted to the new time (:func:`memory.kalman.predict`);
2. detections are assigned to tracks by ``scipy.optimize.linear_sum_assignment`` on the squared
   Mahalanobis distance ``(z − Hx)ᵀ S⁻¹ (z − Hx)``; pairs above ``gate`` (default the 99.9 % χ²
   quantile with 2 degrees of freedom, 13.82) are not allowed. Confirmed tracks are assigned
   first; tentative tracks then share the detections left over (a matching cascade, so a newborn
   track with a wide covariance cannot steal an established track's detection);
3. assigned tracks are updated; a tentative track becomes confirmed after ``birth_hits`` hits;
4. a confirmed track is deleted after ``death_misses`` consecutive steps without a detection; a
   tentative track is deleted on its first miss;
5. each unassigned detection starts a tentative track (velocity 0 with prior std ``velocity_std``).

Steps 1-5 run as one C call where the memory's C loops are in use (:mod:`memory._ckernels`
``tracker_step``, the default where a C compiler works): the same operations in the same order,
the assignment breaking ties as ``linear_sum_assignment`` does, so the same tracks bit for bit
(``tests/test_memory_c_kernels.py``). The numpy form below (with scipy's assignment) runs under
``RHO_BENCH_MEMORY_KERNELS=numpy``, with the numba loops, and without a compiler.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import linear_sum_assignment

from memory import _checks as ck
from memory import _kernels
from memory.grid import as_points
from memory.kalman import MAX_STEP_S, _innovation, _plain, _predict, _update, cv_model

__all__ = ["Tracks", "MultiTargetTracker", "check_detections"]


def _gated_pairs(
    x: NDArray[np.float64], s: NDArray[np.float64], z: NDArray[np.float64], gate: float
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]:
    """Every (track, detection) pair inside the gate: rows (k,), cols (k,), squared Mahalanobis d² (k,).

    Same numbers as the dense ``(n, m)`` matrix ``(dx, dy) S⁻¹ (dx, dy)ᵀ`` (the same formula, entry by
    entry), but only for the pairs that can pass: d² >= |d|² / λ_max(S), so a detection farther than
    √(gate λ_max) from a track (a window along x on the detections sorted by x, then the disc) cannot.
    """
    s00, s01, s10, s11 = s[:, 0, 0], s[:, 0, 1], s[:, 1, 0], s[:, 1, 1]
    half = 0.5 * (s00 - s11)
    lam = 0.5 * (s00 + s11) + np.sqrt(half * half + s01 * s01)  # λ_max of each (symmetric) S
    r2 = gate * lam * (1.0 + 1e-6) + 1e-300  # a margin over rounding: the exact test follows
    rad = np.sqrt(r2)
    order = np.argsort(z[:, 0], kind="stable")
    zx = z[order, 0]
    lo = np.searchsorted(zx, x[:, 0] - rad, "left")
    hi = np.searchsorted(zx, x[:, 0] + rad, "right")
    cnt = hi - lo
    k = int(cnt.sum())
    if k == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0)
    rows = np.repeat(np.arange(x.shape[0]), cnt)
    starts = np.cumsum(cnt) - cnt
    cols = order[np.repeat(lo - starts, cnt) + np.arange(k)]
    dx = z[cols, 0] - x[rows, 0]
    dy = z[cols, 1] - x[rows, 1]
    near = dx * dx + dy * dy <= r2[rows]
    rows, cols, dx, dy = rows[near], cols[near], dx[near], dy[near]
    det = s00 * s11 - s01 * s10
    d2 = (s11[rows] * dx * dx - 2.0 * s01[rows] * dx * dy + s00[rows] * dy * dy) / det[rows]
    ok = d2 <= gate
    return rows[ok], cols[ok], d2[ok]


def _assign(
    rows: NDArray[np.int64], cols: NDArray[np.int64], d2: NDArray[np.float64], gate: float
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Optimal assignment over the gated pairs: matched (tracks, detections).

    The same pairs as ``linear_sum_assignment`` on the dense matrix with every pair outside the gate
    priced ``1e6 + gate`` (it then maximises the number of gated pairs, then minimises their d²,
    which splits over the connected components of the gate graph): a pair that is the only one of
    both its track and its detection is matched as it is; the rest go to ``linear_sum_assignment``.
    """
    lone = (np.bincount(rows)[rows] == 1) & (np.bincount(cols)[cols] == 1)
    if lone.all():
        return rows, cols
    rest = ~lone
    rr, rri = np.unique(rows[rest], return_inverse=True)
    cc, cci = np.unique(cols[rest], return_inverse=True)
    cost = np.full((rr.size, cc.size), 1e6 + gate)
    cost[rri, cci] = d2[rest]
    ti, di = linear_sum_assignment(cost)
    keep = cost[ti, di] <= gate
    return np.concatenate([rows[lone], rr[ti[keep]]]), np.concatenate([cols[lone], cc[di[keep]]])


def _associate_numpy(
    x: NDArray[np.float64],
    p: NDArray[np.float64],
    confirmed: NDArray[np.bool_],
    z: NDArray[np.float64],
    r: float,
    gate: float,
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Step 2 of the module docstring: matched (tracks, detections) of states x (n, 4), P (n, 4, 4)
    and detections z (m, 2) (m), n, m >= 1. The numpy form of the C loop ``associate``
    (:mod:`memory._ckernels`), which gives the same pairs."""
    rows, cols, d2 = _gated_pairs(x, _innovation(p, r), z, gate)
    # Cascade: confirmed tracks choose first, tentative ones (wide covariances, hence small
    # Mahalanobis distances) only get the detections left over.
    free = np.ones(z.shape[0], bool)
    mt, md = [], []
    conf = confirmed[rows]
    for sel in (conf, ~conf):
        if not sel.any():
            continue
        ok = sel & free[cols]
        if not ok.any():
            continue
        ti, di = _assign(rows[ok], cols[ok], d2[ok], gate)
        mt.append(ti)
        md.append(di)
        free[di] = False
    if not mt:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    return np.concatenate(mt), np.concatenate(md)


def _plain_counts(tr: MultiTargetTracker) -> bool:
    """Whether the C step takes the tracker's bookkeeping arrays: C-contiguous int64 and bool."""
    return all(
        a.flags.c_contiguous and a.dtype == d
        for a, d in ((tr.ids, np.int64), (tr.hits, np.int64), (tr.misses, np.int64), (tr.confirmed, np.bool_))
    )


def check_detections(detections: ArrayLike | None, name: str = "detections") -> NDArray[np.float64]:
    """Return detections (m) as a float ``(N, 2)`` array; ``None`` or an empty array gives ``(0, 2)``.

    Raises
    ------
    ValueError
        Not of shape ``(N, 2)``, or NaN / infinity; the message starts with ``name``.
    """
    if detections is None:
        return np.zeros((0, 2))
    d = ck.float_array(detections, name)
    if d.size == 0:
        return np.zeros((0, 2))
    return as_points(d, name)


@dataclass(frozen=True)
class Tracks:
    """Confirmed tracks at one time.

    Attributes
    ----------
    ids : ndarray of int, shape (n,)
        Track identities, unique over the tracker's life.
    positions : ndarray, shape (n, 2)
        Filtered positions (m).
    velocities : ndarray, shape (n, 2)
        Filtered velocities (m/s).
    covariances : ndarray, shape (n, 2, 2)
        Position covariances (m²), the position block of each track's P.
    t : float
        Time stamp (s); NaN only for "no time yet" (a tracker that has not stepped).

    Raises
    ------
    ValueError
        Inconsistent shapes, NaN or infinite positions, velocities or covariances, covariances
        that are not symmetric positive definite, or an infinite ``t``; the message names the field.
    """

    ids: NDArray[np.int64]
    positions: NDArray[np.float64]
    velocities: NDArray[np.float64]
    covariances: NDArray[np.float64]
    t: float

    def __post_init__(self) -> None:
        ids = self.ids if isinstance(self.ids, np.ndarray) else np.asarray(self.ids)
        if ids.ndim != 1 or (ids.size and ids.dtype.kind not in "iu"):
            raise ValueError(f"ids: expected a 1-D array of integer identities, got {ck.describe(self.ids)}")
        n = ids.shape[0]
        pos = ck.float_array(self.positions, "positions")
        vel = ck.float_array(self.velocities, "velocities")
        cov = ck.float_array(self.covariances, "covariances")
        if pos.shape != (n, 2):
            raise ValueError(f"positions: expected shape ({n}, 2) in m, got {pos.shape}")
        if vel.shape != (n, 2):
            raise ValueError(f"velocities: expected shape ({n}, 2) in m/s, got {vel.shape}")
        if cov.shape != (n, 2, 2):
            raise ValueError(f"covariances: expected shape ({n}, 2, 2) in m², got {cov.shape}")
        ck.all_finite(pos, "positions")
        ck.all_finite(vel, "velocities")
        ck.all_finite(cov, "covariances")
        if n:
            sxx, syy, sxy = cov[:, 0, 0], cov[:, 1, 1], cov[:, 0, 1]
            if not (
                np.all(sxx > 0)
                and np.all(syy > 0)
                and np.all(sxx * syy - sxy * sxy > 0)
                and np.allclose(sxy, cov[:, 1, 0], rtol=1e-9, atol=1e-15)
            ):
                raise ValueError("covariances: each must be symmetric positive definite (m²)")
        t = float("nan") if self.t is None else self.t
        if not (isinstance(t, float) and np.isnan(t)):
            t = ck.scalar(t, "t", "s")
        for name, v in (
            ("ids", ids),
            ("positions", pos),
            ("velocities", vel),
            ("covariances", cov),
            ("t", t),
        ):
            object.__setattr__(self, name, v)

    @classmethod
    def _trusted(
        cls, ids: NDArray, positions: NDArray, velocities: NDArray, covariances: NDArray, t: float
    ) -> Tracks:
        """Build without the checks, for the tracker (its arrays are valid by construction)."""
        obj = object.__new__(cls)
        for name, v in (
            ("ids", ids),
            ("positions", positions),
            ("velocities", velocities),
            ("covariances", covariances),
            ("t", t),
        ):
            object.__setattr__(obj, name, v)
        return obj

    def __len__(self) -> int:
        return int(self.ids.shape[0])

    @property
    def mean_variance(self) -> float | None:
        """Σ: the mean position variance (m²), ``mean_i (P_xx + P_yy) / 2``; None without tracks."""
        if len(self) == 0:
            return None
        return float(np.mean(0.5 * (self.covariances[:, 0, 0] + self.covariances[:, 1, 1])))

    @classmethod
    def empty(cls, t: float) -> Tracks:
        """No tracks at time ``t`` (s; NaN for "no time yet")."""
        return cls(np.zeros(0, np.int64), np.zeros((0, 2)), np.zeros((0, 2)), np.zeros((0, 2, 2)), t)


class MultiTargetTracker:
    """Gated-Hungarian multi-target tracker with constant-velocity Kalman filters.

    Parameters
    ----------
    r : float
        Detection noise standard deviation per axis (m), > 0. Default 0.1.
    q : float
        Acceleration noise spectral density per axis (m²/s³), >= 0. Default 0.5.
    gate : float
        Largest squared Mahalanobis distance for an assignment (dimensionless), > 0. Default 13.82
        (the 99.9 % χ² quantile with 2 degrees of freedom).
    birth_hits : int
        k: hits (including the first detection) before a track is confirmed, >= 1. Default 3.
    death_misses : int
        m: consecutive misses after which a confirmed track is deleted, >= 1. Default 3.
    velocity_std : float
        Prior standard deviation of a new track's velocity (m/s), > 0. Default 1.5.
    """

    def __init__(
        self,
        r: float = 0.1,
        q: float = 0.5,
        gate: float = 13.82,
        birth_hits: int = 3,
        death_misses: int = 3,
        velocity_std: float = 1.5,
    ) -> None:
        self.r = ck.scalar(r, "r", "m", gt=0.0, le=ck.MAX_SCALE)
        self.q = ck.scalar(q, "q", "m²/s³", ge=0.0, le=ck.MAX_SCALE)
        self.gate = ck.scalar(gate, "gate", "squared Mahalanobis distance", gt=0.0)
        self.birth_hits = ck.integer(birth_hits, "birth_hits", ge=1)
        self.death_misses = ck.integer(death_misses, "death_misses", ge=1)
        self.velocity_std = ck.scalar(velocity_std, "velocity_std", "m/s", gt=0.0, le=ck.MAX_SCALE)
        self.reset()

    def reset(self) -> None:
        """Forget all tracks and the last time stamp."""
        self.x = np.zeros((0, 4))
        self.P = np.zeros((0, 4, 4))
        self.ids = np.zeros(0, np.int64)
        self.hits = np.zeros(0, np.int64)
        self.misses = np.zeros(0, np.int64)
        self.confirmed = np.zeros(0, bool)
        self.t: float | None = None
        self._next_id = 0

    @property
    def measurement_variance(self) -> float:
        """r² (m²): the variance of one detection, used as Σ when no track is confirmed."""
        return self.r * self.r

    def step(self, detections: ArrayLike | None, t: float) -> Tracks:
        """Process the detections of one time step.

        Parameters
        ----------
        detections : array_like, shape (N, 2), or None
            Detected positions (m). ``None`` or an empty array: nobody detected.
        t : float
            Time stamp (s); must not be earlier than the previous call's, nor more than
            :data:`memory.kalman.MAX_STEP_S` later.

        Returns
        -------
        Tracks
            The confirmed tracks after the update.
        """
        t = ck.scalar(t, "t", "s")
        if self.t is not None and t < self.t:
            raise ValueError(f"t: time stamps must not go backwards ({t} s after {self.t} s)")
        if self.t is not None and not t - self.t <= MAX_STEP_S:
            raise ValueError(f"t: {t} s is more than MAX_STEP_S = {MAX_STEP_S:g} s after the previous step")
        z = check_detections(detections)
        kern = _kernels.kernels()
        whole = getattr(kern, "tracker_step", None)  # the C loops have it, numba's not
        if whole is not None and _plain(self.x, self.P) and _plain_counts(self):
            f, qm = cv_model(t - self.t, self.q) if self.t is not None and self.x.shape[0] else (None, None)
            self.t = t
            whole(self, z, f, qm)
            return self.tracks()
        if self.t is not None and self.x.shape[0]:
            self.x, self.P = _predict(self.x, self.P, t - self.t, self.q)
        self.t = t
        n, m = self.x.shape[0], z.shape[0]
        matched_t = np.zeros(0, np.int64)
        matched_d = np.zeros(0, np.int64)
        if n and m:
            associate = getattr(kern, "associate", None)  # the C loops have it, numba's not
            if associate is not None and _plain(self.x, self.P):
                r2 = self.r * self.r
                matched_t, matched_d = associate(self.x, self.P, self.confirmed, z, r2, self.gate)
            else:
                matched_t, matched_d = _associate_numpy(self.x, self.P, self.confirmed, z, self.r, self.gate)
        if matched_t.size:
            xu, pu = _update(self.x[matched_t], self.P[matched_t], z[matched_d], self.r)
            self.x[matched_t], self.P[matched_t] = xu, pu
        hit = np.zeros(n, bool)
        hit[matched_t] = True
        self.hits[hit] += 1
        self.misses[hit] = 0
        self.misses[~hit] += 1
        self.confirmed |= self.hits >= self.birth_hits
        alive = np.where(self.confirmed, self.misses < self.death_misses, self.misses == 0)
        self._keep(alive)
        new = np.ones(m, bool)
        new[matched_d] = False
        if np.any(new):
            self._birth(z[new])
        return self.tracks()

    def _keep(self, alive: NDArray[np.bool_]) -> None:
        self.x, self.P, self.ids = self.x[alive], self.P[alive], self.ids[alive]
        self.hits, self.misses, self.confirmed = self.hits[alive], self.misses[alive], self.confirmed[alive]

    def _birth(self, z: NDArray[np.float64]) -> None:
        k = z.shape[0]
        x = np.hstack([z, np.zeros((k, 2))])
        p = np.zeros((k, 4, 4))
        p[:, 0, 0] = p[:, 1, 1] = self.r**2
        p[:, 2, 2] = p[:, 3, 3] = self.velocity_std**2
        ids = np.arange(self._next_id, self._next_id + k, dtype=np.int64)
        self._next_id += k
        self.x = np.concatenate([self.x, x])
        self.P = np.concatenate([self.P, p])
        self.ids = np.concatenate([self.ids, ids])
        self.hits = np.concatenate([self.hits, np.ones(k, np.int64)])
        self.misses = np.concatenate([self.misses, np.zeros(k, np.int64)])
        self.confirmed = np.concatenate([self.confirmed, np.full(k, self.birth_hits <= 1)])

    def tracks(self) -> Tracks:
        """The confirmed tracks now (no prediction)."""
        c = self.confirmed
        return Tracks._trusted(
            ids=self.ids[c].copy(),
            positions=self.x[c, :2].copy(),
            velocities=self.x[c, 2:].copy(),
            covariances=self.P[c, :2, :2].copy(),
            t=float(self.t) if self.t is not None else float("nan"),
        )
