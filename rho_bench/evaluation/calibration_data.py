"""The nine-cell calibration's data: the paper's targets, the seeds, and every path's corridor reading.

What :mod:`rho_bench.evaluation.calibration` fits (its docstring holds the method): the paper's
Table II, the development seeds, the benchmarks on their memories, the planned paths
(:class:`PathCase`, :func:`planner_cases`) and their corridor reading at any free speed
(:class:`CorridorReader`), averaged per cell (:func:`cell_features`).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from memory.grid import DensityMap
from rho_bench.evaluation.closed_loop import CrowdReplay
from rho_bench.evaluation.travel_time import LinearCrowdModel, corridor_density, cut_path
from rho_bench.evaluation.yardsticks import CALIBRATION_SCENARIO
from rho_bench.planners.registry import run_planner
from rho_bench.worlds.instances import make_instance
from rho_bench.worlds.scenario import load_scenario

__all__ = [
    "ArrayLike1",
    "PAPER_TABLE_II",
    "PAPER_ASTAR_S",
    "PAPER_RHO_30_S",
    "DEV_SEEDS",
    "BENCHMARKS",
    "POWERS",
    "FEATURES",
    "PathCase",
    "CorridorReader",
    "plan_case",
    "log_progress",
    "planner_cases",
    "cell_keys",
    "cell_features",
    "paper_targets",
    "straight_line_m",
]

#: A 1-D array of numbers.
ArrayLike1 = Sequence[float] | NDArray[np.float64]

#: The paper's Table II: mean estimated travel time (s) per planner and crowd size (30 tests each).
PAPER_TABLE_II: dict[str, dict[int, float]] = {
    "cg1": {30: 106.23, 60: 141.24, 100: 179.51},
    "cg2": {30: 106.31, 60: 131.5, 100: 163.09},
    "astar": {30: 118.52, 60: 153.63, 100: 212.22},
    "rho": {30: 88.28, 60: 97.23, 100: 111.59},
}
#: The paper's Table II, A* column (s) per crowd size: the A*-only fit's targets.
PAPER_ASTAR_S: dict[int, float] = dict(PAPER_TABLE_II["astar"])
#: The paper's RHO at crowd 30 (s): the straight line's free-flow time must lie below it (rule R3).
PAPER_RHO_30_S: float = PAPER_TABLE_II["rho"][30]
#: Development seeds of the calibration (never reported).
DEV_SEEDS: tuple[int, ...] = tuple(range(100, 110))
#: The nine-cell fit's planners, each on its own memory (Table II's benchmarks; RHO held out).
BENCHMARKS: tuple[tuple[str, str], ...] = (("astar", "truth"), ("cg1", "olm"), ("cg2", "pum"))
#: Exponents p of the loads ``S_p`` read from every path (1: the linear load; the others: ``power``).
POWERS: tuple[float, ...] = (0.25, 0.5, 0.75, 1.0, 1.5, 2.0)
#: A path's features: its length ``L`` (m), then ``S_p = Σ ℓ_k ρ_k^p`` for every p of :data:`POWERS`.
FEATURES: tuple[str, ...] = ("length_m", *(f"load_p{p:g}" for p in POWERS))


@dataclass(frozen=True, eq=False)
class PathCase:
    """One calibration path: a planner's path on one instance and how to read its crowd.

    Attributes
    ----------
    crowd, seed : int
    path : ndarray, shape (N, 2)
        Waypoints (m).
    truth : callable
        ``truth(t) -> DensityMap`` (people/m²).
    t0 : float
        Planning time (s).
    time_step : float
        Arrival-time rounding (s), the crowd table's frame interval (as the scoring does).
    status : str
    planner : str
        The planner that made the path.
    memory : str
        The memory it planned on.
    """

    crowd: int
    seed: int
    path: NDArray[np.float64]
    truth: Callable[[float], DensityMap]
    t0: float
    time_step: float
    status: str
    planner: str = "astar"
    memory: str = "truth"


class CorridorReader:
    """The corridor reading of one path at any free speed, as :func:`travel_time` reads it.

    The same pieces, times and batches of pieces as ``travel_time(case.path, case.truth, case.t0,
    LinearCrowdModel(v0), time_step=case.time_step)`` (so the same floats), with every batch's
    densities remembered: a fixed point re-reads mostly the same frames.

    Parameters
    ----------
    case : PathCase
    """

    def __init__(self, case: PathCase) -> None:
        model = LinearCrowdModel()
        self.case = case
        self._width, self._quad = model.width, model.quad_step
        self.starts, self.ends = cut_path(case.path, model.piece)
        self.lengths = np.linalg.norm(self.ends - self.starts, axis=1)
        self._mid = np.cumsum(self.lengths) - self.lengths / 2
        self._memo: dict[tuple[float, int, int], NDArray[np.float64]] = {}

    def rho(self, v0: float) -> NDArray[np.float64]:
        """Mean corridor density of every piece (people/m², shape (K,)), read at speed ``v0`` (m/s)."""
        if not (math.isfinite(v0) and v0 > 0):
            raise ValueError(f"v0: must be a finite speed > 0 m/s, got {v0}")
        step = self.case.time_step
        t = self.case.t0 + self._mid / v0
        times = np.round(t / step) * step if step > 0 else t
        out = np.empty(self.lengths.size)
        uniq, inv = np.unique(times, return_inverse=True)
        for i, tk in enumerate(uniq):
            sel = np.flatnonzero(inv == i)
            key = (float(tk), int(sel[0]), int(sel[-1]))
            if key not in self._memo:
                dm = self.case.truth(float(tk))
                self._memo[key] = corridor_density(
                    self.starts[sel], self.ends[sel], dm, self._width, self._quad
                )
            out[sel] = self._memo[key]
        return out

    def features(self, v0: float) -> NDArray[np.float64]:
        """The path's :data:`FEATURES` (``L`` in m, then ``S_p``) read at speed ``v0`` (m/s)."""
        r = self.rho(v0)
        return np.array([self.lengths.sum(), *(float(np.sum(self.lengths * r**p)) for p in POWERS)])


def plan_case(inst: Any, planner: str, memory: str, crowd: int, seed: int) -> PathCase:
    """Plan ``planner`` on instance ``inst`` (a :func:`make_instance` result built on ``memory``)."""
    r = run_planner(planner, inst.world)
    replay = CrowdReplay(inst.trajectories)
    step = replay.frame_dt if np.isfinite(replay.frame_dt) else 0.0
    return PathCase(crowd, seed, r.path, inst.truth, inst.t_plan, step, r.status, planner, memory)


def log_progress(msg: str) -> None:
    """Print one progress line on stderr (the commands' default ``progress``)."""
    print(msg, file=sys.stderr, flush=True)


def planner_cases(
    scenario: str = CALIBRATION_SCENARIO,
    crowds: Sequence[int] = (30, 60, 100),
    seeds: Sequence[int] = DEV_SEEDS,
    benchmarks: Sequence[tuple[str, str]] = BENCHMARKS,
    progress: Callable[[str], None] | None = log_progress,
) -> list[PathCase]:
    """Every benchmark's path on every (crowd, seed) instance of ``scenario``, on its own memory.

    ``progress(message)`` is told after every instance (default: a line on stderr).
    """
    out: list[PathCase] = []
    n = len(crowds) * len(seeds)
    t_start = time.perf_counter()
    for i, (crowd, seed) in enumerate(((c, s) for c in crowds for s in seeds), start=1):
        t1 = time.perf_counter()
        parts = []
        for planner, memory in benchmarks:
            inst = make_instance(scenario, int(seed), crowd=int(crowd), memory=memory)
            case = plan_case(inst, planner, memory, int(crowd), int(seed))
            out.append(case)
            length = float(np.sum(np.linalg.norm(np.diff(case.path, axis=0), axis=1)))
            parts.append(f"{planner}+{memory} {case.status} {length:.2f} m")
        if progress is not None:
            now = time.perf_counter()
            progress(
                f"[{i}/{n}] crowd {crowd} seed {seed}: "
                + ", ".join(parts)
                + f" ({now - t1:.1f} s, {now - t_start:.0f} s in all)"
            )
    return out


def cell_keys(cases: Sequence[PathCase]) -> list[tuple[str, str, int]]:
    """The cells ``(planner, memory, crowd)`` of ``cases``: :data:`BENCHMARKS` order, then crowd."""
    order = {pm: i for i, pm in enumerate(BENCHMARKS)}
    keys = {(c.planner, c.memory, c.crowd) for c in cases}
    return sorted(keys, key=lambda k: (order.get((k[0], k[1]), len(order)), k[0], k[1], k[2]))


def cell_features(
    readers: Sequence[CorridorReader], v0: float
) -> tuple[list[tuple[str, str, int]], NDArray[np.float64], NDArray[np.float64]]:
    """The cells' mean :data:`FEATURES` over their reached paths, read at speed ``v0`` (m/s).

    Returns
    -------
    keys : list of (planner, memory, crowd)
    features : ndarray, shape (cells, len(FEATURES))
    runs : ndarray, shape (len(readers), len(FEATURES))
        Every path's own features (NaN rows for paths that did not reach).
    """
    cases = [r.case for r in readers]
    keys = cell_keys(cases)
    runs = np.full((len(readers), len(FEATURES)), np.nan)
    for i, r in enumerate(readers):
        if r.case.status == "reached":
            runs[i] = r.features(v0)
    means = []
    for planner, memory, crowd in keys:
        sel = [
            i
            for i, c in enumerate(cases)
            if (c.planner, c.memory, c.crowd) == (planner, memory, crowd) and c.status == "reached"
        ]
        if not sel:
            raise ValueError(f"cases: no reached path for {planner}+{memory} at crowd {crowd}")
        means.append(runs[sel].mean(axis=0))
    return keys, np.asarray(means), runs


def paper_targets(keys: Sequence[tuple[str, str, int]]) -> NDArray[np.float64]:
    """The paper's Table II time (s) of every cell ``(planner, memory, crowd)``, shape (cells,)."""
    return np.array([PAPER_TABLE_II[p][c] for p, _, c in keys], dtype=float)


@lru_cache(maxsize=8)
def straight_line_m(scenario: str = CALIBRATION_SCENARIO) -> float:
    """Length (m) of the straight line from the scenario's robot start to its goal."""
    scn = load_scenario(scenario)
    return float(np.linalg.norm(np.subtract(scn.robot.goal, scn.robot.start)))
