"""What a simulated world lets a memory observe: the robot's sensor feed and the paper's Case 1 feed.

- :func:`feed_sensor` — scans at given instants (:func:`scan_times`: ``sensor.rate`` Hz): the true
  positions at the scan time (nearest sample) go through :meth:`Sensor.detect`; detections outside
  the grid are dropped; every memory gets ``observe(detections, fov_mask, t)`` (protocol ``robot``).
- :func:`feed_anomalous` — the paper's Case 1 tracking result (protocols ``paper`` and
  ``paper-symmetric``, :data:`PAPER_PROTOCOLS`): at each instant the true positions of the people an
  attractor holds (:func:`~rho_bench.worlds.crowd_sim.attracted_at`). Protocol ``paper`` (as
  printed): PUM gets them exact, every other memory with white Gaussian noise; ``paper-symmetric``
  (ours): every memory gets the noisy ones. A memory's field of view is the cells whose centre lies
  within :data:`PAPER_FOV_RADIUS` of one of the positions it is given (only the anomaly's cells are
  updated, never a claim that a cell without anomalous people is empty).

The memories fed are any objects with ``observe``; which ones exist is :mod:`rho_bench.memory_lineup`.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from memory import PUM, Grid
from rho_bench.worlds.crowd_sim import attracted_at
from rho_bench.worlds.sensor import Sensor
from rho_bench.worlds.trajectories import SampleIndex

__all__ = [
    "PAPER_FOV_RADIUS",
    "PAPER_PROTOCOLS",
    "AnomalousScan",
    "scan_times",
    "feed_sensor",
    "feed_anomalous",
    "anomalous_positions",
    "anomalous_detections",
    "exact_fed",
]

#: Paper protocol: a cell is "observed" if its centre lies within this distance (m) of a detection.
PAPER_FOV_RADIUS = 1.5
#: The Case 1 protocols fed by :func:`feed_anomalous`: the paper's (PUM exact, PPUM noisy) and our
#: symmetric variant (everyone noisy).
PAPER_PROTOCOLS = ("paper", "paper-symmetric")


def scan_times(sensor: Sensor, t0: float, t1: float) -> np.ndarray:
    """Scan instants (s) in ``[t0, t1]`` at the sensor's rate."""
    if t1 < t0:
        return np.zeros(0)
    dt = 1.0 / sensor.spec.rate
    return t0 + dt * np.arange(int(np.floor((t1 - t0) / dt + 1e-9)) + 1)


def feed_sensor(
    memories: Iterable,
    sensor: Sensor,
    trajectories: pd.DataFrame,
    grid: Grid,
    times: Sequence[float] | np.ndarray,
    rng: np.random.Generator,
    index: SampleIndex | None = None,
) -> int:
    """Scan at each of ``times`` (s, increasing; see :func:`scan_times`) and let every memory
    observe each scan. Returns the number of scans. The same detections go to every memory.

    ``index``: the table's :class:`~rho_bench.worlds.trajectories.SampleIndex` if the caller keeps
    one (an instance's runs feed the same table many times); default: built here."""
    mems = list(memories)
    fov_cache: dict[tuple, np.ndarray] = {}
    index = SampleIndex(trajectories) if index is None else index
    times = np.asarray(times, dtype=float).reshape(-1)
    for t in times:
        pose = sensor.pose_at(float(t))
        fov = fov_cache.get(pose)
        if fov is None:
            fov = sensor.fov_mask(grid, pose)
            if sensor.spec.path is None:
                fov_cache[pose] = fov
        det = sensor.detect(index.nearest(float(t)), pose, rng)
        det = det[grid.contains(det)] if det.shape[0] else det
        for m in mems:
            m.observe(det, fov, float(t))
    return int(times.size)


def anomalous_positions(trajectories: pd.DataFrame, t: float) -> tuple[np.ndarray, np.ndarray]:
    """The true positions at ``t`` (s, nearest sample) of the people an attractor holds.

    Returns
    -------
    positions : ndarray, shape (N, 2)
        Exact positions (m), in the table's row order.
    ids : ndarray, shape (N,)
        The person id of each position.
    """
    held = attracted_at(trajectories, float(t))
    times = np.unique(trajectories["t"].to_numpy(dtype=float))
    if held.size == 0 or times.size == 0:
        return np.zeros((0, 2)), np.zeros(0, dtype=np.int64)
    k = int(np.clip(np.searchsorted(times, t), 0, times.size - 1))
    if k > 0 and abs(times[k - 1] - t) <= abs(times[k] - t):
        k -= 1
    rows = trajectories[trajectories["t"].to_numpy() == times[k]]
    rows = rows[np.isin(rows["id"].to_numpy(), held)]
    return rows[["x", "y"]].to_numpy(dtype=float), rows["id"].to_numpy(dtype=np.int64)


def _check_noise(noise_sd: float) -> float:
    if not (np.isfinite(noise_sd) and noise_sd >= 0):
        raise ValueError(f"noise_sd: must be a finite length >= 0 m, got {noise_sd}")
    return float(noise_sd)


def _with_noise(pts: np.ndarray, noise_sd: float, rng: np.random.Generator) -> np.ndarray:
    """``pts`` plus N(0, noise_sd²) per coordinate (no draw for no points or no noise)."""
    if noise_sd > 0 and pts.shape[0]:
        return pts + rng.normal(0.0, noise_sd, pts.shape)
    return pts


def anomalous_detections(
    trajectories: pd.DataFrame, t: float, noise_sd: float, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """The paper's noisy tracking result at ``t`` (s): the people an attractor holds, with white noise.

    Parameters
    ----------
    trajectories : DataFrame
        A simulated run (its ``attrs["attracted"]``, :func:`~rho_bench.worlds.crowd_sim.simulate`).
    t : float
        Time (s); positions are the nearest sample's.
    noise_sd : float
        Standard deviation (m) of the white Gaussian noise on each coordinate, >= 0.
    rng : numpy.random.Generator

    Returns
    -------
    detections : ndarray, shape (N, 2)
        Noisy positions (m): :func:`anomalous_positions` plus the noise.
    ids : ndarray, shape (N,)
        The person id of each detection.
    """
    noise_sd = _check_noise(noise_sd)
    pts, ids = anomalous_positions(trajectories, t)
    return _with_noise(pts, noise_sd, rng), ids


def exact_fed(memory: object) -> bool:
    """Whether protocol ``paper`` feeds ``memory`` the exact anomalous coordinates: a :class:`memory.PUM`
    (any BPA). Every other memory (PPUM in any reading, the OLM) gets the noisy ones."""
    return isinstance(memory, PUM)


@dataclass(frozen=True)
class AnomalousScan:
    """What the paper protocol's feed gave the memories at one instant (the ``log`` of
    :func:`feed_anomalous`).

    Attributes
    ----------
    t : float
        Time (s).
    detections : ndarray, shape (N, 2)
        The noisy positions inside the grid (m): what PPUM (and, under ``paper-symmetric``, PUM) observed.
    ids : ndarray, shape (N,)
        Person id of each detection.
    exact : ndarray, shape (M, 2)
        The exact positions inside the grid (m): what PUM observed under ``paper``.
    exact_ids : ndarray, shape (M,)
        Person id of each exact position.
    protocol : str
        ``paper`` or ``paper-symmetric``.
    """

    t: float
    detections: np.ndarray
    ids: np.ndarray
    exact: np.ndarray
    exact_ids: np.ndarray
    protocol: str


def feed_anomalous(
    memories: Iterable,
    trajectories: pd.DataFrame,
    grid: Grid,
    times: Sequence[float] | np.ndarray,
    rng: np.random.Generator,
    noise_sd: float,
    fov_radius: float = PAPER_FOV_RADIUS,
    log: list | None = None,
    protocol: str = "paper",
) -> int:
    """The paper protocol's feed: at each of ``times`` (s) every memory observes the anomalous people.

    Section IV-A: "For simplicity, we extract the coordinates of anomalous pedestrians to represent
    sensor tracking results in the PUM model. In the case of the PPUM model, which requires a GMM
    input, we manually introduce some white noise."

    Parameters
    ----------
    memories : iterable
        Memories with ``observe(detections (N, 2) m, fov (ny, nx) bool, t s)``.
    trajectories : DataFrame
        The evaluated run (with ``attrs["attracted"]``).
    grid : Grid
    times : sequence of float
        Instants (s), increasing.
    rng : numpy.random.Generator
        Draws the noise: one N(0, noise_sd²) pair per anomalous person per instant, whichever
        protocol (so PPUM sees the same detections under both).
    noise_sd : float
        White noise (m) per coordinate, >= 0.
    fov_radius : float
        A memory's field of view is the cells whose centre lies within this distance (m) of one of
        the positions it is given; none given: nothing in view (the memory keeps what it had).
    log : list, optional
        One :class:`AnomalousScan` per instant is appended to it.
    protocol : {"paper", "paper-symmetric"}
        ``paper`` (as printed): memories for which :func:`exact_fed` holds (PUM) observe the exact
        positions, the rest the noisy ones. ``paper-symmetric`` (ours): every memory observes the
        same noisy positions.

    Returns
    -------
    int
        The number of instants.

    Raises
    ------
    ValueError
        A bad ``noise_sd``, ``fov_radius`` or ``protocol``, named in the message.
    """
    noise_sd = _check_noise(noise_sd)
    if not (np.isfinite(fov_radius) and fov_radius > 0):
        raise ValueError(f"fov_radius: must be a finite length > 0 m, got {fov_radius}")
    if protocol not in PAPER_PROTOCOLS:
        raise ValueError(f"protocol: must be one of {', '.join(PAPER_PROTOCOLS)}, got {protocol!r}")
    mems = list(memories)
    exact_of = [protocol == "paper" and exact_fed(m) for m in mems]
    xc, yc = np.meshgrid(grid.x_centers, grid.y_centers)

    def inside(pts: np.ndarray, ids: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        keep = grid.contains(pts) if pts.shape[0] else np.zeros(0, bool)
        pts, ids = pts[keep], ids[keep]
        fov = np.zeros(grid.shape, bool)
        for x, y in pts:
            fov |= (xc - x) ** 2 + (yc - y) ** 2 <= fov_radius**2
        return pts, ids, fov

    times = np.asarray(times, dtype=float).reshape(-1)
    for t in times:
        pos, ids = anomalous_positions(trajectories, float(t))
        det, det_ids, det_fov = inside(_with_noise(pos, noise_sd, rng), ids)
        ex, ex_ids, ex_fov = inside(pos, ids)
        if log is not None:
            scan = AnomalousScan(float(t), det.copy(), det_ids.copy(), ex.copy(), ex_ids.copy(), protocol)
            log.append(scan)
        for m, exact in zip(mems, exact_of, strict=True):
            if exact:
                m.observe(ex, ex_fov, float(t))
            else:
                m.observe(det, det_fov, float(t))
    return int(times.size)
