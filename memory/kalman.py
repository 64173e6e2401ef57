"""Constant-velocity Kalman filter, batched over targets.

State ``[x, y, vx, vy]`` (m, m/s); measurement ``[x, y]`` (m) with independent Gaussian noise of
standard deviation ``r`` (m) per axis. Process noise: white acceleration of spectral density ``q``
(m²/s³) per axis, discretised exactly:

    F = [[I, dt I], [0, I]],   Q = q [[dt³/3 I, dt²/2 I], [dt²/2 I, dt I]],   H = [I 0],   R = r² I.

The functions work on stacks: states ``(n, 4)``, covariances ``(n, 4, 4)``, so a tracker predicts and
updates all its tracks in a few numpy calls. :class:`KalmanCV` wraps one target.

The public :func:`predict`, :func:`update` and :func:`innovation` check their arrays (shapes,
finiteness) and name the bad argument; the tracker, whose arrays are valid by construction, calls the
unchecked ``_predict`` / ``_update`` / ``_innovation``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from memory import _checks as ck
from memory import _kernels

__all__ = ["cv_model", "predict", "update", "innovation", "KalmanCV", "H", "MAX_STEP_S"]

MAX_STEP_S = 1e12
"""Longest prediction step ``dt`` (s) :func:`cv_model` accepts (about 31 700 years; beyond some 1e102 s
``dt³`` overflows)."""

H = np.hstack([np.eye(2), np.zeros((2, 2))])
"""Measurement matrix (2, 4): the position block of the state."""


def _check_positive(value: float, name: str, unit: str, allow_zero: bool = False) -> float:
    if allow_zero:
        return ck.scalar(value, name, unit, ge=0.0, le=ck.MAX_SCALE)
    return ck.scalar(value, name, unit, gt=0.0, le=ck.MAX_SCALE)


def _check_states(x: ArrayLike, p: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    xa = ck.float_array(x, "x")
    if xa.ndim != 2 or xa.shape[1] != 4:
        raise ValueError(f"x: expected states of shape (n, 4) as [x, y, vx, vy], got {xa.shape}")
    pa = _check_covariances(p, xa.shape[0])
    ck.all_finite(xa, "x")
    return xa, pa


def _check_covariances(p: ArrayLike, n: int | None = None) -> NDArray[np.float64]:
    pa = ck.float_array(p, "p")
    if pa.ndim != 3 or pa.shape[1:] != (4, 4) or (n is not None and pa.shape[0] != n):
        raise ValueError(
            f"p: expected covariances of shape ({'n' if n is None else n}, 4, 4), got {pa.shape}"
        )
    ck.all_finite(pa, "p")
    return pa


def cv_model(dt: float, q: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Transition ``F`` (4, 4) and process noise ``Q`` (4, 4) over a step of ``dt`` s.

    Parameters
    ----------
    dt : float
        Step (s), 0 <= dt <= :data:`MAX_STEP_S`.
    q : float
        Acceleration noise spectral density per axis (m²/s³), >= 0.
    """
    dt = ck.scalar(dt, "dt", "s", ge=0.0, le=MAX_STEP_S)
    q = _check_positive(q, "q", "m²/s³", allow_zero=True)
    f = np.eye(4)
    f[0, 2] = f[1, 3] = dt
    qm = np.zeros((4, 4))
    qm[0, 0] = qm[1, 1] = q * dt**3 / 3
    qm[0, 2] = qm[2, 0] = qm[1, 3] = qm[3, 1] = q * dt**2 / 2
    qm[2, 2] = qm[3, 3] = q * dt
    return f, qm


def predict(
    x: NDArray[np.float64], p: NDArray[np.float64], dt: float, q: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Predict states ``(n, 4)`` and covariances ``(n, 4, 4)`` ``dt`` s ahead. Returns new arrays.

    Parameters
    ----------
    x : array_like, shape (n, 4)
        States ``[x, y, vx, vy]`` (m, m/s).
    p : array_like, shape (n, 4, 4)
        State covariances.
    dt : float
        Step (s), >= 0.
    q : float
        Acceleration noise spectral density per axis (m²/s³), >= 0.
    """
    x, p = _check_states(x, p)
    return _predict(x, p, dt, q)


def _predict(
    x: NDArray[np.float64], p: NDArray[np.float64], dt: float, q: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    f, qm = cv_model(dt, q)
    kern = _kernels.kernels()
    if kern is not None and _plain(x, p):
        x2, p2 = np.empty_like(x), np.empty_like(p)
        kern.kalman_predict(x, p, f, qm, x2, p2)
        return x2, p2
    x2 = x @ f.T
    p2 = f @ p @ f.T + qm
    return x2, p2


def innovation(p: NDArray[np.float64], r: float) -> NDArray[np.float64]:
    """Innovation covariances ``S = H P Hᵀ + R`` (n, 2, 2) (m²).

    Parameters
    ----------
    p : array_like, shape (n, 4, 4)
        State covariances.
    r : float
        Measurement noise standard deviation per axis (m), > 0.
    """
    return _innovation(_check_covariances(p), _check_positive(r, "r", "m"))


def _plain(x: NDArray, p: NDArray) -> bool:
    """Whether the compiled loops take these states: C-contiguous float64 (n, 4) and (n, 4, 4)."""
    return (
        x.dtype == np.float64 and p.dtype == np.float64 and x.flags.c_contiguous and p.flags.c_contiguous
    )


def _innovation(p: NDArray[np.float64], r: float) -> NDArray[np.float64]:
    return p[:, :2, :2] + (r * r) * np.eye(2)


def update(
    x: NDArray[np.float64], p: NDArray[np.float64], z: NDArray[np.float64], r: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Measurement update of states ``(n, 4)`` and covariances ``(n, 4, 4)`` with positions ``z (n, 2)`` (m).

    Uses the Joseph form, so the covariances stay symmetric positive definite.

    Parameters
    ----------
    x : array_like, shape (n, 4)
        States ``[x, y, vx, vy]`` (m, m/s).
    p : array_like, shape (n, 4, 4)
        State covariances.
    z : array_like, shape (n, 2)
        Measured positions (m), finite.
    r : float
        Measurement noise standard deviation per axis (m), > 0.
    """
    x, p = _check_states(x, p)
    za = ck.float_array(z, "z")
    if za.shape != (x.shape[0], 2):
        raise ValueError(f"z: expected positions of shape ({x.shape[0]}, 2) in m, got {za.shape}")
    ck.all_finite(za, "z")
    return _update(x, p, za, _check_positive(r, "r", "m"))


def _update(
    x: NDArray[np.float64], p: NDArray[np.float64], z: NDArray[np.float64], r: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    kern = _kernels.kernels()
    if kern is not None and _plain(x, p) and z.dtype == np.float64 and z.flags.c_contiguous:
        x2, p2 = np.empty_like(x), np.empty_like(p)
        kern.kalman_update(x, p, z, float(r * r), x2, p2)
        return x2, p2
    # K = P Hᵀ S⁻¹ (n, 4, 2) with the closed-form inverse of each 2 × 2 S = H P Hᵀ + r² I (as the
    # compiled loop; an LU solve differs in the last bits only)
    r2 = r * r
    s00 = p[:, 0, 0] + r2
    s01 = p[:, 0, 1]
    s10 = p[:, 1, 0]
    s11 = p[:, 1, 1] + r2
    det = s00 * s11 - s01 * s10
    inv = np.empty((p.shape[0], 2, 2))
    inv[:, 0, 0] = s11 / det
    inv[:, 0, 1] = -s01 / det
    inv[:, 1, 0] = -s10 / det
    inv[:, 1, 1] = s00 / det
    k = p[:, :, 0:1] * inv[:, None, 0, :]
    k += p[:, :, 1:2] * inv[:, None, 1, :]
    resid = z - x[:, :2]
    x2 = x + (k[:, :, 0] * resid[:, 0:1] + k[:, :, 1] * resid[:, 1:2])
    eye = np.broadcast_to(np.eye(4), p.shape)
    ikh = eye.copy()  # I − K H
    ikh[:, :, :2] -= k
    ikh_t = eye.copy()  # its transpose, contiguous (a strided operand slows matmul down)
    ikh_t[:, :2, :] -= k.transpose(0, 2, 1)
    p2 = ikh @ p @ ikh_t
    kk = k[:, :, None, 0] * k[:, None, :, 0]  # K Kᵀ, entry by entry
    kk += k[:, :, None, 1] * k[:, None, :, 1]
    kk *= r2
    p2 += kk
    p2 += p2.transpose(0, 2, 1).copy()
    p2 *= 0.5
    return x2, p2


class KalmanCV:
    """One constant-velocity target.

    Parameters
    ----------
    position : array_like, shape (2,)
        First measured position (m); the velocity starts at 0.
    r : float
        Measurement noise standard deviation per axis (m), > 0.
    q : float
        Acceleration noise spectral density per axis (m²/s³), >= 0.
    velocity_std : float
        Prior standard deviation of each velocity component (m/s), > 0.

    Attributes
    ----------
    x : ndarray, shape (4,)
        State ``[x, y, vx, vy]`` (m, m/s).
    P : ndarray, shape (4, 4)
        State covariance.
    """

    def __init__(
        self, position: ArrayLike, r: float = 0.1, q: float = 0.5, velocity_std: float = 1.5
    ) -> None:
        z = ck.float_array(position, "position").reshape(-1)
        if z.shape != (2,) or not np.isfinite(z).all():
            raise ValueError(f"position: expected a finite (2,) point in m, got {ck.describe(position)}")
        self.r = _check_positive(r, "r", "m")
        self.q = _check_positive(q, "q", "m²/s³", allow_zero=True)
        vs = _check_positive(velocity_std, "velocity_std", "m/s")
        self.x = np.array([z[0], z[1], 0.0, 0.0])
        self.P = np.diag([self.r**2, self.r**2, vs**2, vs**2])

    def predict(self, dt: float) -> None:
        """Advance the state ``dt`` s (>= 0)."""
        x, p = _predict(self.x[None], self.P[None], dt, self.q)
        self.x, self.P = x[0], p[0]

    def update(self, z: ArrayLike) -> None:
        """Fuse one position measurement (m), shape (2,)."""
        zz = ck.float_array(z, "z")
        if zz.size != 2:
            raise ValueError(f"z: expected one (2,) position in m, got shape {zz.shape}")
        zz = zz.reshape(1, 2)
        if not np.isfinite(zz).all():
            raise ValueError("z: the measurement must be finite")
        x, p = _update(self.x[None], self.P[None], zz, self.r)
        self.x, self.P = x[0], p[0]
