"""Social-navigation metrics of a robot among people: encounters, zone times, path geometry.

People are the tidy trajectory table of :mod:`rho_bench.worlds.trajectories` (``t, id, x, y[, vx, vy]``;
s, m) or its :class:`~rho_bench.evaluation.closed_loop.CrowdReplay`; the robot is a timed trajectory,
an ``(K, 3)`` array ``t, x, y`` (s, m, m), linear between its samples.

**Where a person is** (the table's own rule, that of ``positions_at(df, t, mode="linear")``): at a
sample time of the table, where it is sampled; strictly between two consecutive sample times ``T_k <
T_{k+1}`` of the table, linearly interpolated if the person is sampled at both, absent otherwise. So a
person exists only between their first and last sample and a gap in a track (a sample time of the
table at which the person is missing) is never bridged. The rule presumes a table on common sample
times, as the simulated worlds and the resampled recordings
(:func:`rho_bench.evaluation.real_crowds.resample`) are: raw per-person time stamps must be resampled
first, or people would exist only at their own instants.

**Encounters** (Vintr et al., IROS 2020: the people a robot meets along its path; the radii are
Hall's proxemic zones as centre distances, intimate < 0.45 m and personal < 1.2 m): for each radius
``r``, the number of distinct people whose centre comes closer than ``r`` to the robot's centre, and
the time (s) during which at least one person is that close; plus the smallest centre distance (m).

**Resolution: exact, no time step.** The evaluation times are the robot's samples together with every
sample time of the table inside the robot's time span; between two consecutive evaluation times both
the robot and every present person move linearly, so the squared distance is a quadratic in time. Its
minimum over the interval gives the closest approach (so a person passing between two samples is
never skipped, whatever their speed), its roots give the exact entry and exit times, and the time in
a zone is the exact measure of the union of the people's in-zone intervals. The closed loop uses the
same computation on its own steps (robot and people linear within an ORCA step).

**Path geometry** (Francis et al., "Principles and guidelines for evaluating social robot navigation
algorithms", 2023): :func:`path_efficiency` (straight line between the path's ends / path length) and
:func:`path_irregularity` (total absolute heading change, rad).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray

from rho_bench.evaluation.closed_loop import CrowdReplay
from rho_bench.evaluation.metrics import path_length, turn_angles
from rho_bench.evaluation.travel_time import TravelTime, as_path
from rho_bench.worlds.trajectories import add_velocities, check_table

__all__ = [
    "ZONES",
    "Encounters",
    "as_replay",
    "encounters",
    "encounters_at_samples",
    "zone_columns",
    "timed_path",
    "open_loop_trajectory",
    "path_efficiency",
    "path_irregularity",
]

#: (interval, person) cells per block of :func:`encounters_at_samples` (keeps temporaries in cache).
_BLOCK = 8192
#: Hall's proxemic zones as centre-distance radii (m): the default radii of :func:`encounters`.
ZONES: dict[str, float] = {"intimate": 0.45, "personal": 1.2}


@dataclass(frozen=True)
class Encounters:
    """Who the robot met and for how long.

    Attributes
    ----------
    radii : tuple of float
        The radii (m), centre to centre.
    people : tuple of int
        Per radius, the number of distinct people who came closer than it.
    time_s : tuple of float
        Per radius, the time (s) during which at least one person was closer than it.
    min_distance_m : float
        Smallest centre distance robot–person (m); inf when nobody was present.
    duration_s : float
        Time span of the robot trajectory evaluated (s).
    """

    radii: tuple[float, ...]
    people: tuple[int, ...]
    time_s: tuple[float, ...]
    min_distance_m: float
    duration_s: float

    def at(self, radius: float) -> tuple[int, float]:
        """``(people, time_s)`` of one of :attr:`radii` (m)."""
        for r, n, s in zip(self.radii, self.people, self.time_s, strict=True):
            if r == radius:
                return n, s
        raise KeyError(f"radius {radius} m was not evaluated; radii are {self.radii}")


def zone_columns(enc: Encounters, prefix: str) -> dict[str, float | int]:
    """Row columns of the :data:`ZONES` in ``enc``: ``{prefix}_{zone}_people`` and ``{prefix}_{zone}_s``.

    E.g. ``prefix="social"`` gives ``social_intimate_people``, ``social_intimate_s``,
    ``social_personal_people``, ``social_personal_s``.
    """
    out: dict[str, float | int] = {}
    for zone, r in ZONES.items():
        n, s = enc.at(r)
        out[f"{prefix}_{zone}_people"] = int(n)
        out[f"{prefix}_{zone}_s"] = float(s)
    return out


def _check_robot(robot_txy: ArrayLike) -> NDArray[np.float64]:
    r = np.asarray(robot_txy, dtype=float)
    if r.ndim != 2 or r.shape[1] != 3 or r.shape[0] < 1:
        raise ValueError(f"robot_txy: expected shape (K, 3) with K >= 1 (t, x, y), got {r.shape}")
    if not np.all(np.isfinite(r)):
        raise ValueError("robot_txy: t, x and y must be finite")
    if np.any(np.diff(r[:, 0]) <= 0):
        raise ValueError("robot_txy: times must be strictly increasing")
    return r


def _check_radii(radii: Sequence[float]) -> tuple[float, ...]:
    rr = tuple(float(r) for r in radii)
    if not rr or not all(np.isfinite(r) and r > 0 for r in rr):
        raise ValueError(f"radii: expected one or more finite radii > 0 m, got {radii}")
    return rr


def as_replay(people: pd.DataFrame | CrowdReplay | None) -> CrowdReplay:
    """``people`` as a :class:`CrowdReplay`: a table (``t, id, x, y``; ``vx, vy`` added by finite
    differences when missing) is indexed once; a replay is returned as it is; None is nobody."""
    if isinstance(people, CrowdReplay):
        return people
    if people is None or len(people) == 0:
        return CrowdReplay(None)
    check_table(people, "people")
    if "vx" not in people.columns or "vy" not in people.columns:
        people = add_velocities(people)
    return CrowdReplay(people)


def encounters_at_samples(
    robot_txy: ArrayLike,
    sample: ArrayLike,
    person: ArrayLike,
    xy: ArrayLike,
    radii: Sequence[float] = (ZONES["intimate"], ZONES["personal"]),
) -> Encounters:
    """Encounters of a robot with people given at the robot's own sample times.

    Between two consecutive samples the robot and every person present at both move linearly
    (module docstring: exact closest approach, entry and exit); a person present at one sample only
    counts for the distance at that instant.

    Parameters
    ----------
    robot_txy : array_like, shape (K, 3)
        ``t, x, y`` of the robot (s, m, m), strictly increasing times.
    sample : array_like of int, shape (R,)
        For each person row, the robot sample (row of ``robot_txy``) it belongs to.
    person : array_like of int, shape (R,)
        Person id of each row (distinct ids are distinct people); at most one row per sample and id.
    xy : array_like, shape (R, 2)
        Person positions (m).
    radii : sequence of float
        Zone radii (m), centre to centre.

    Returns
    -------
    Encounters
    """
    r = _check_robot(robot_txy)
    rr = _check_radii(radii)
    k = np.asarray(sample, dtype=np.int64).reshape(-1)
    pid = np.asarray(person).reshape(-1)
    pxy = np.asarray(xy, dtype=float).reshape(-1, 2)
    if not (k.size == pid.size == pxy.shape[0]):
        raise ValueError(f"sample, person, xy: lengths differ ({k.size}, {pid.size}, {pxy.shape[0]})")
    if k.size and (k.min() < 0 or k.max() >= r.shape[0]):
        raise ValueError(f"sample: indices must be in [0, {r.shape[0]}), got {k.min()}…{k.max()}")
    duration = float(r[-1, 0] - r[0, 0])
    if k.size == 0:
        return Encounters(rr, (0,) * len(rr), (0.0,) * len(rr), float("inf"), duration)
    if not np.all(np.isfinite(pxy)):
        raise ValueError("xy: person positions must be finite")
    col, P = _columns(pid)
    S = r.shape[0]
    flat = k * P + col  # (sample, person) cells; flat indexing (numpy's 2-index path is slow)
    present = np.zeros(S * P, dtype=bool)
    present[flat] = True
    present = present.reshape(S, P)
    rx, ry = np.zeros(S * P), np.zeros(S * P)
    rx[flat] = pxy[:, 0] - r[k, 1]  # person minus robot (m)
    ry[flat] = pxy[:, 1] - r[k, 2]
    rx, ry = rx.reshape(S, P), ry.reshape(S, P)
    closest2 = np.where(present, rx * rx + ry * ry, np.inf).min(axis=0)  # (P,), at the samples
    dt = np.diff(r[:, 0])  # (S-1,)
    times = [0.0] * len(rr)
    step = max(_BLOCK // max(P, 1), 1)  # intervals per block: the temporaries stay in cache
    for s0 in range(0, S - 1, step):
        s1 = min(s0 + step, S - 1)
        ax, ay, pa = rx[s0:s1], ry[s0:s1], present[s0:s1]
        dx, dy = rx[s0 + 1 : s1 + 1] - ax, ry[s0 + 1 : s1 + 1] - ay
        both = pa & present[s0 + 1 : s1 + 1]  # linear over the interval
        A = dx * dx + dy * dy
        B = 2.0 * (ax * dx + ay * dy)
        C = ax * ax + ay * ay
        with np.errstate(divide="ignore", invalid="ignore"):
            u_star = np.clip(np.where(A > 0, -B / (2.0 * A), 0.0), 0.0, 1.0)
        seg_min2 = np.where(both, np.maximum(C + u_star * (B + u_star * A), 0.0), np.inf)
        closest2 = np.minimum(closest2, seg_min2.min(axis=0))
        for n, radius in enumerate(rr):
            r2 = radius * radius
            i, j = np.nonzero(seg_min2 < r2)  # the few (interval, person) pairs that enter the zone
            if i.size:
                times[n] += _zone_time(A[i, j], B[i, j], C[i, j] - r2, i, dt[s0:s1])
    people = tuple(int(np.count_nonzero(closest2 < radius * radius)) for radius in rr)
    return Encounters(rr, people, tuple(times), float(np.sqrt(closest2.min())), duration)


def _columns(pid: NDArray) -> tuple[NDArray[np.int64], int]:
    """Dense column ``(R,)`` of each person id and the number of distinct ids (no sort for small ints)."""
    if pid.dtype.kind in "iuf" and pid.size:
        ip = pid.astype(np.int64)
        lo, hi = int(ip.min()), int(ip.max())
        if np.array_equal(ip, pid) and lo >= 0 and hi < 4 * pid.size + 1024:
            used = np.zeros(hi + 1, dtype=bool)
            used[ip] = True
            remap = np.cumsum(used) - 1
            return remap[ip], int(remap[-1]) + 1
    _, col = np.unique(pid, return_inverse=True)
    return col.reshape(-1), int(col.max()) + 1


def _zone_time(A: NDArray, B: NDArray, c: NDArray, row: NDArray, dt: NDArray) -> float:
    """Measure (s) of the union over people of ``{u ∈ [0, 1] : A u² + B u + c < 0}`` per interval.

    One entry per (interval ``row``, person) pair whose closest approach is inside the zone, so the
    set is a non-empty interval ``[u0, u1]`` of the interval's fraction ``u``; ``dt`` (s) per row.
    """
    if A.size == 0:
        return 0.0
    quad = A > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        sq = np.sqrt(np.maximum(B * B - 4.0 * A * c, 0.0))
        u0 = np.clip(np.where(quad, (-B - sq) / (2.0 * A), 0.0), 0.0, 1.0)
        u1 = np.clip(np.where(quad, (-B + sq) / (2.0 * A), 1.0), 0.0, 1.0)
    order = np.lexsort((u0, row))
    # Offset each interval's fractions by 2·row: sorted starts, a running maximum of the ends never
    # reaches into the next interval, so one pass gives the union length of every interval at once.
    s0 = 2.0 * row[order] + u0[order]
    s1 = 2.0 * row[order] + u1[order]
    prev = np.concatenate([[-np.inf], np.maximum.accumulate(s1)[:-1]])
    covered = np.maximum(s1 - np.maximum(s0, prev), 0.0)
    return float(np.sum(covered * dt[row[order]]))


def encounters(
    robot_txy: ArrayLike,
    people: pd.DataFrame | CrowdReplay | None,
    radii: Sequence[float] = (ZONES["intimate"], ZONES["personal"]),
) -> Encounters:
    """Encounters of a timed robot trajectory with the people of a trajectory table.

    Exact for the module's motion model (no time step: the robot's samples and the table's sample
    times inside the robot's span are the evaluation times; module docstring).

    Parameters
    ----------
    robot_txy : array_like, shape (K, 3)
        ``t, x, y`` of the robot (s, m, m), strictly increasing times, same clock as the table.
    people : DataFrame, CrowdReplay or None
        The trajectory table (``t, id, x, y[, vx, vy]``) or its replay; None or empty: nobody.
    radii : sequence of float
        Zone radii (m), centre to centre; default Hall's intimate (0.45) and personal (1.2) zones.

    Returns
    -------
    Encounters
        Zeros and ``min_distance_m = inf`` when nobody is present during the robot's span.
    """
    r = _check_robot(robot_txy)
    replay = as_replay(people)
    t_lo, t_hi = float(r[0, 0]), float(r[-1, 0])
    f_times, f_of_row, agent, pxy = replay.rows_between(t_lo, t_hi)
    inner = f_times[(f_times > t_lo) & (f_times < t_hi)]
    t = np.union1d(r[:, 0], inner)
    robot = np.stack([t, np.interp(t, r[:, 0], r[:, 1]), np.interp(t, r[:, 0], r[:, 2])], axis=1)
    if f_times.size == 0:
        return encounters_at_samples(robot, [], [], np.zeros((0, 2)), radii)
    # Dense frames (F, P) of the people seen in the window, then each sample in its frame bracket.
    col, P = _columns(agent)
    F = f_times.size
    flat = f_of_row * P + col
    fpres = np.zeros(F * P, dtype=bool)
    fpres[flat] = True
    fpres = fpres.reshape(F, P)
    fxy = np.zeros((F * P, 2))
    fxy[flat] = pxy
    fxy = fxy.reshape(F, P, 2)
    k = np.clip(np.searchsorted(f_times, t, side="right") - 1, 0, F - 1)
    exact = f_times[k] == t
    k1 = np.minimum(k + 1, F - 1)
    inside = (t >= f_times[0]) & (t <= f_times[-1])
    span = f_times[k1] - f_times[k]
    w = np.where(exact | (span <= 0), 0.0, (t - f_times[k]) / np.where(span > 0, span, 1.0))
    pres = inside[:, None] & fpres[k] & (exact[:, None] | fpres[k1])
    pos = (1.0 - w)[:, None, None] * fxy[k] + w[:, None, None] * fxy[k1]
    s_idx, p_idx = np.nonzero(pres)
    return encounters_at_samples(robot, s_idx, p_idx, pos.reshape(-1, 2)[s_idx * P + p_idx], radii)


def timed_path(path: ArrayLike, times: ArrayLike) -> NDArray[np.float64]:
    """A path with the time at each waypoint: ``(N, 3)`` array ``t, x, y`` (s, m, m).

    Parameters
    ----------
    path : array_like, shape (N, 2)
        Waypoints (m).
    times : array_like, shape (N,)
        Cumulative time (s) at each waypoint, strictly increasing.
    """
    p = as_path(path)
    t = np.asarray(times, dtype=float).reshape(-1)
    if t.size != p.shape[0]:
        raise ValueError(f"times: expected {p.shape[0]} times, one per waypoint, got {t.size}")
    out = np.column_stack([t, p])
    return _check_robot(out)


def open_loop_trajectory(path: ArrayLike, travel: TravelTime, t0: float) -> NDArray[np.float64]:
    """The robot moving along the planned ``path`` at the speeds of a travel-time estimate.

    The estimate's pieces (``travel.starts``/``ends``, lengths ``ℓ_k``, speeds ``v(ρ_k)``) are driven
    one after the other from ``t0``: the robot reaches the end of piece ``k`` at
    ``t0 + Σ_{j≤k} ℓ_j / v_j``, so it arrives at ``t0 + travel.total_s``.

    Parameters
    ----------
    path : array_like, shape (N, 2)
        The path the estimate was made of (m); only its first point is used when it has no length.
    travel : TravelTime
        ``travel_time(path, ...)`` (or ``travel_time_static``) of that path.
    t0 : float
        Departure time (s).

    Returns
    -------
    ndarray, shape (K + 1, 3)
        ``t, x, y`` (s, m, m) at the start and at the end of each of the K pieces (pieces that take
        no time dropped, so ``t`` strictly increases); ``(1, 3)`` for a path without length.
    """
    p = as_path(path)
    if not np.isfinite(t0):
        raise ValueError(f"t0: must be finite seconds, got {t0}")
    if travel.lengths.size == 0:
        return np.array([[float(t0), p[0, 0], p[0, 1]]])
    t = float(t0) + np.concatenate([[0.0], np.cumsum(travel.lengths / travel.speeds)])
    xy = np.vstack([travel.starts[:1], travel.ends])
    # a piece that takes no time (zero length, or below the clock's resolution at a large t0) adds no
    # sample: the times stay strictly increasing, as :func:`encounters` requires
    keep = np.r_[True, np.diff(t) > 0]
    return np.column_stack([t[keep], xy[keep]])


def path_efficiency(path: ArrayLike) -> float:
    """Straight-line distance between the path's ends / path length (1 for a straight path).

    Francis et al. 2023's path efficiency; for a reached path the ends are start and goal. NaN for a
    path without length.
    """
    p = as_path(path)
    length = path_length(p)
    if length <= 0:
        return float("nan")
    return float(np.linalg.norm(p[-1] - p[0]) / length)


def path_irregularity(path: ArrayLike) -> float:
    """Total absolute heading change along the path (rad): Francis et al. 2023's path irregularity.

    The sum of the turn angles at the interior vertices (:func:`~rho_bench.evaluation.metrics.turn_angles`,
    zero-length segments skipped); 0 for a straight path, π/2 for an L.
    """
    return float(turn_angles(path).sum())
