"""The paper's yardstick: the expected travel time of a path through a crowd (Section IV-B).

The paper draws a 1 m wide virtual corridor along the path, measures the crowd inside it and turns it
into a travel time with a model it does not give in closed form (Trautman 2015). Ours:

1. Cut the path into straight pieces of at most ``piece`` m (default 1 m): every polyline segment is
   split into ``ceil(L / piece)`` equal parts, so pieces never straddle a corner.
2. For piece ``k`` (length ``ℓ_k``) take the ``width × ℓ_k`` rectangle centred on it (default width
   1 m; no end caps). The expected number of people in it is the integral of the ground-truth density
   (people/m²) over the rectangle — midpoint rule on a lattice of spacing ≤ ``quad_step`` (default
   0.1 m), per-cell values (``DensityMap.cell_value``: piecewise constant, never negative), 0 outside
   the map. ``ρ_k`` = people / area, i.e. the mean density over the rectangle.
3. **Space–time**: ρ_k is read from the ground truth at the time the robot reaches the piece's
   middle when it drives at its nominal speed ``v0``: ``t_k = t_0 + s_k / v0`` (``s_k`` the arc length
   to the middle). Arrival times do not depend on the crowd, so adding people can only slow the robot
   (the estimate is monotone). The **static** variant reads every piece from one map (the density at
   planning time).
4. ``T = Σ_k ℓ_k / v(ρ_k)`` with the Weidmann speed–density relation
   ``v(ρ) = v0 · (1 − exp(−γ · (1/ρ − 1/ρ_max)))``, ``γ = 1.913 m⁻²``, ``ρ_max = 5.4 m⁻²``;
   ``v(0) = v0``, and the speed is never below ``v_min`` (default 0.05 m/s, reached at and beyond
   ``ρ_max``), so T stays finite.

Any model with ``v0``, ``piece``, ``width``, ``quad_step`` and ``speed(rho)`` works in place of
Weidmann's, e.g. :class:`LinearCrowdModel`, ``v(ρ) = v0 / (1 + κ ρ)`` (the ``robot-crowd`` yardstick).

``time_saving(t_ben, t_rho) = (T_ben − T_RHO) / T_ben`` is the paper's T_s.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from memory.grid import DensityMap

__all__ = [
    "WEIDMANN_GAMMA",
    "WEIDMANN_RHO_MAX",
    "TravelTimeModel",
    "LinearCrowdModel",
    "TravelTime",
    "cut_path",
    "corridor_density",
    "travel_time",
    "travel_time_static",
    "time_saving",
]

#: Weidmann's fit constant γ (m⁻²).
WEIDMANN_GAMMA: float = 1.913
#: Weidmann's jam density ρ_max (people/m²).
WEIDMANN_RHO_MAX: float = 5.4

TruthFn = Callable[[float], DensityMap]


@dataclass(frozen=True)
class TravelTimeModel:
    """Parameters of the estimator (all overridable).

    Parameters
    ----------
    v0 : float
        Robot's nominal (free) speed (m/s).
    gamma : float
        Weidmann γ (m⁻²).
    rho_max : float
        Jam density (people/m²); at and above it the speed is ``v_min``.
    v_min : float
        Lowest speed (m/s), > 0, so the time stays finite.
    piece : float
        Longest piece (m) the path is cut into.
    width : float
        Corridor width (m).
    quad_step : float
        Largest quadrature spacing (m) inside a corridor rectangle.
    """

    v0: float = 1.0
    gamma: float = WEIDMANN_GAMMA
    rho_max: float = WEIDMANN_RHO_MAX
    v_min: float = 0.05
    piece: float = 1.0
    width: float = 1.0
    quad_step: float = 0.1

    def __post_init__(self) -> None:
        for name in ("v0", "gamma", "rho_max", "v_min", "piece", "width", "quad_step"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name}: must be a finite number > 0, got {v}")
        if self.v_min > self.v0:
            raise ValueError(f"v_min: must be <= v0 = {self.v0} m/s, got {self.v_min}")

    def speed(self, rho: ArrayLike) -> NDArray[np.float64]:
        """Weidmann speed (m/s) at density ``rho`` (people/m²), clamped to ``[v_min, v0]``."""
        r = np.asarray(rho, dtype=float)
        if np.any(r < 0) or not np.all(np.isfinite(r)):
            raise ValueError("rho: densities must be finite and >= 0 people/m²")
        with np.errstate(divide="ignore", over="ignore"):
            inv = np.where(r > 0, 1.0 / np.where(r > 0, r, 1.0), np.inf)
        v = self.v0 * (1.0 - np.exp(-self.gamma * (inv - 1.0 / self.rho_max)))
        v = np.where(r >= self.rho_max, self.v_min, v)
        return np.clip(v, self.v_min, self.v0)


@dataclass(frozen=True)
class LinearCrowdModel:
    """A robot slowed linearly in time by the crowd: ``v(ρ) = v0 / (1 + κ ρ)``.

    The time through a piece of length ℓ at corridor density ρ is ``ℓ (1 + κ ρ) / v0``: every
    person/m² in the 1 m corridor adds ``κ / v0`` s per metre. It is linear in ``(1 / v0, κ / v0)``,
    which is what lets :mod:`rho_bench.evaluation.calibration` fit it by linear least squares.

    Parameters
    ----------
    v0 : float
        Free speed (m/s), > 0.
    kappa : float
        Slow-down per density κ (m², i.e. per person/m²), >= 0.
    piece, width, quad_step : float
        As :class:`TravelTimeModel` (m).
    """

    v0: float = 1.0
    kappa: float = 0.0
    piece: float = 1.0
    width: float = 1.0
    quad_step: float = 0.1

    def __post_init__(self) -> None:
        for name in ("v0", "piece", "width", "quad_step"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name}: must be a finite number > 0, got {v}")
        if not (np.isfinite(self.kappa) and self.kappa >= 0):
            raise ValueError(f"kappa: must be a finite number >= 0 m², got {self.kappa}")

    def speed(self, rho: ArrayLike) -> NDArray[np.float64]:
        """Speed (m/s) ``v0 / (1 + κ ρ)`` at density ``rho`` (people/m², finite, >= 0)."""
        r = np.asarray(rho, dtype=float)
        if np.any(r < 0) or not np.all(np.isfinite(r)):
            raise ValueError("rho: densities must be finite and >= 0 people/m²")
        return self.v0 / (1.0 + self.kappa * r)


@dataclass(frozen=True)
class TravelTime:
    """An estimate and its pieces.

    Attributes
    ----------
    total_s : float
        Estimated travel time T (s).
    free_s : float
        ``length / v0`` (s): the time through an empty map.
    length_m : float
    starts, ends : ndarray, shape (K, 2)
        The pieces (m).
    lengths : ndarray, shape (K,)
        Piece lengths ℓ_k (m).
    times : ndarray, shape (K,)
        When the density of each piece was read (s); all equal in the static variant.
    rho : ndarray, shape (K,)
        Mean corridor density ρ_k (people/m²).
    speeds : ndarray, shape (K,)
        v(ρ_k) (m/s).
    width_m : float
        Corridor width (m).
    """

    total_s: float
    free_s: float
    length_m: float
    starts: NDArray[np.float64]
    ends: NDArray[np.float64]
    lengths: NDArray[np.float64]
    times: NDArray[np.float64]
    rho: NDArray[np.float64]
    speeds: NDArray[np.float64]
    width_m: float = 1.0

    @property
    def people(self) -> NDArray[np.float64]:
        """Expected number of people in each piece's corridor, ``ρ_k · width · ℓ_k``. Shape (K,)."""
        return self.rho * self.lengths * self.width_m


def as_path(path: ArrayLike) -> NDArray[np.float64]:
    """``path`` as a finite float ``(N, 2)`` array of waypoints (m), N >= 1, or a ValueError."""
    p = np.asarray(path, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2 or p.shape[0] < 1:
        raise ValueError(f"path: expected shape (N, 2) with N >= 1, got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError("path: waypoints must be finite")
    return p


def cut_path(path: ArrayLike, piece: float = 1.0) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Cut a polyline into straight pieces of at most ``piece`` m.

    Each segment of length L is split into ``ceil(L / piece)`` equal parts; zero-length segments are
    dropped.

    Returns
    -------
    starts, ends : ndarray, shape (K, 2)
    """
    p = as_path(path)
    if not (np.isfinite(piece) and piece > 0):
        raise ValueError(f"piece: must be a positive length in m, got {piece}")
    a, b = p[:-1], p[1:]
    seg = np.linalg.norm(b - a, axis=1)
    keep = seg > 0
    a, b, seg = a[keep], b[keep], seg[keep]
    k = np.maximum(np.ceil(seg / piece - 1e-12).astype(int), 1)
    rep = np.repeat(np.arange(a.shape[0]), k)
    first = np.repeat(np.cumsum(k) - k, k)
    j = np.arange(rep.size) - first
    s0 = (j / k[rep])[:, None]
    s1 = ((j + 1) / k[rep])[:, None]
    d = (b - a)[rep]
    return a[rep] + s0 * d, a[rep] + s1 * d


def corridor_density(
    starts: ArrayLike, ends: ArrayLike, density: DensityMap, width: float = 1.0, quad_step: float = 0.1
) -> NDArray[np.float64]:
    """Mean density (people/m²) over the ``width × ℓ`` rectangle centred on each piece.

    Parameters
    ----------
    starts, ends : array_like, shape (K, 2)
        Pieces (m); zero-length pieces get the density at their point.
    density : DensityMap
        Ground truth in people/m²; read per cell (piecewise constant), 0 outside the grid.
    width : float
        Corridor width (m).
    quad_step : float
        Largest quadrature spacing (m).

    Returns
    -------
    ndarray, shape (K,)
    """
    a = np.asarray(starts, dtype=float).reshape(-1, 2)
    b = np.asarray(ends, dtype=float).reshape(-1, 2)
    if a.shape[0] == 0:
        return np.zeros(0)
    d = b - a
    length = np.linalg.norm(d, axis=1)
    u = np.where(length[:, None] > 0, d / np.where(length > 0, length, 1.0)[:, None], [1.0, 0.0])
    n = np.stack([-u[:, 1], u[:, 0]], axis=1)
    m_l = max(int(np.ceil(length.max() / quad_step - 1e-9)), 1)
    m_w = max(int(np.ceil(width / quad_step - 1e-9)), 1)
    s = (np.arange(m_l) + 0.5) / m_l
    w = ((np.arange(m_w) + 0.5) / m_w - 0.5) * width
    pts = (
        a[:, None, None, :]
        + s[None, :, None, None] * d[:, None, None, :]
        + w[None, None, :, None] * n[:, None, None, :]
    ).reshape(-1, 2)
    vals = density.cell_value(pts) * density.grid.contains(pts)
    return vals.reshape(a.shape[0], m_l * m_w).mean(axis=1)


def _estimate(path: ArrayLike, maps: Callable[[NDArray], list[DensityMap]], times_fn, model) -> TravelTime:
    p = as_path(path)
    a, b = cut_path(p, model.piece)
    lengths = np.linalg.norm(b - a, axis=1)
    total_len = float(lengths.sum())
    if a.shape[0] == 0:
        e = np.zeros(0)
        return TravelTime(0.0, 0.0, 0.0, np.zeros((0, 2)), np.zeros((0, 2)), e, e, e, e, model.width)
    mid_s = np.cumsum(lengths) - lengths / 2
    times = times_fn(mid_s)
    rho = np.empty(a.shape[0])
    uniq, inv = np.unique(times, return_inverse=True)
    for i, dm in enumerate(maps(uniq)):
        sel = inv == i
        rho[sel] = corridor_density(a[sel], b[sel], dm, model.width, model.quad_step)
    v = model.speed(rho)
    return TravelTime(
        total_s=float(np.sum(lengths / v)),
        free_s=total_len / model.v0,
        length_m=total_len,
        starts=a,
        ends=b,
        lengths=lengths,
        times=times,
        rho=rho,
        speeds=v,
        width_m=model.width,
    )


def travel_time(
    path: ArrayLike,
    truth: TruthFn,
    t0: float,
    model: TravelTimeModel | None = None,
    time_step: float = 0.0,
) -> TravelTime:
    """Space–time travel-time estimate of ``path`` through the ground-truth crowd.

    Parameters
    ----------
    path : array_like, shape (N, 2)
        Waypoints (m), from the start.
    truth : callable
        ``truth(t) -> DensityMap`` in people/m² at time ``t`` (s).
    t0 : float
        Departure time (s), the planning time.
    model : TravelTimeModel, optional
        Defaults to ``TravelTimeModel()`` (v0 = 1 m/s, Weidmann constants).
    time_step : float
        If > 0, arrival times are rounded to multiples of it (s) so that pieces share maps (fewer
        calls of ``truth``); 0 (default) reads the truth at every piece's own time.

    Returns
    -------
    TravelTime
    """
    model = TravelTimeModel() if model is None else model
    if not np.isfinite(t0):
        raise ValueError(f"t0: must be finite seconds, got {t0}")
    if not (np.isfinite(time_step) and time_step >= 0):
        raise ValueError(f"time_step: must be >= 0 s, got {time_step}")

    def times_fn(s: NDArray) -> NDArray:
        t = t0 + s / model.v0
        return np.round(t / time_step) * time_step if time_step > 0 else t

    return _estimate(path, lambda ts: [truth(float(t)) for t in ts], times_fn, model)


def travel_time_static(
    path: ArrayLike, density: DensityMap, model: TravelTimeModel | None = None
) -> TravelTime:
    """Travel-time estimate with every piece read from one map (the density at planning time).

    Parameters
    ----------
    path : array_like, shape (N, 2)
    density : DensityMap
        People/m².
    model : TravelTimeModel, optional
    """
    model = TravelTimeModel() if model is None else model
    t = 0.0 if density.t is None else float(density.t)
    return _estimate(path, lambda ts: [density] * len(ts), lambda s: np.full(s.shape, t), model)


def time_saving(t_ben: ArrayLike, t_rho: ArrayLike) -> NDArray[np.float64] | float:
    """The paper's T_s = (T_ben − T_RHO) / T_ben (a fraction; × 100 for %).

    Parameters
    ----------
    t_ben, t_rho : float or array_like
        Travel times (s) of the benchmark and of RHO, > 0; arrays broadcast.
    """
    b = np.asarray(t_ben, dtype=float)
    r = np.asarray(t_rho, dtype=float)
    if np.any(~np.isfinite(b)) or np.any(b <= 0):
        raise ValueError(f"t_ben: travel times must be finite and > 0 s, got {t_ben}")
    if np.any(~np.isfinite(r)) or np.any(r < 0):
        raise ValueError(f"t_rho: travel times must be finite and >= 0 s, got {t_rho}")
    out = (b - r) / b
    return float(out) if out.ndim == 0 else out
