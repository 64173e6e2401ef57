"""Calibrating the ``robot-crowd`` yardstick on the paper's Table II: the nine benchmark cells.

The yardstick reads the crowd through the estimator's 1 m corridor
(:func:`~rho_bench.evaluation.travel_time.travel_time`): a path cut into pieces of length ``ℓ_k``
(m) with mean corridor densities ``ρ_k`` (people/m²), each read space–time at ``t_plan + s_k / v0``
(``s_k`` the arc length to the piece's middle, times rounded to the crowd table's frame interval), so
the reading depends on the fitted free speed ``v0`` itself and every fit below is iterated to a fixed
point in ``v0`` (the loads re-read at the new ``v0`` until ``v0`` moves by at most ``tol``). With
``L = Σ ℓ_k`` (m) and ``S_p = Σ ℓ_k ρ_k^p`` (``S_1``: people/m; with the 1 m corridor, the expected
number of people met along the path), every candidate form below is linear in its coefficients
given the reading, so each is a small linear least-squares problem.

**The data** (:func:`planner_cases`, ``python -m rho_bench.evaluation.calibration``): scenario
``case2`` with per-seed gatherings, development seeds 100–109 (as ``case2-dev.toml``; never seeds
0–29, never reported), crowds 30 / 60 / 100, and the three benchmarks of Table II each on its own
memory — A* (none: it ignores the crowd), CG1 + OLM, CG2 + PUM — with their default options (CG1's β
= 8, chosen on these seeds under the A*-only fit; CG2 the same β). The nine cells are the per-(planner,
crowd) means over the reached plans of the paper's nine benchmark times (Table II); RHO's column is
held out (the fit must not be told what RHO takes).

**Candidate forms** (``v(ρ)``: the speed law the yardstick integrates, ``T = Σ ℓ_k / v(ρ_k)``):

    linear      T = (L + κ S_1) / v0            v = v0 / (1 + κ ρ)              2 coefficients
    power       T = (L + κ S_p) / v0            v = v0 / (1 + κ ρ^p)            2 + p from the grid
    quadratic   T = (L + κ S_1 + μ S_2) / v0    v = v0 / (1 + κ ρ + μ ρ²)       3 coefficients
    trip-delay  T = t_d + (L + κ S_1) / v0      linear plus a fixed delay per trip   3 coefficients

``p`` ranges over :data:`POWERS` without 1 (p = 1 is ``linear``) and is the grid value with the least
squared residual, each value at its own fixed point. A fixed delay τ per person met in the corridor
is the ``linear`` form itself (people met = 1 m × S_1, τ = κ / v0), so it is not a separate candidate.

**The rule** (written down, and committed, before any nine-cell fit was run or looked at):

R1. Each form is fitted by unweighted least squares on the nine cell means. A fit is *physical* if
    1/v0 > 0 and κ, μ, t_d >= 0.
R2. Its free-flow time of the straight start–goal line is ``T_free = t_d + |goal − start| / v0``
    (25.456 m in ``case2``: no path is shorter, and no crowd is faster than none). ``U`` is the upper
    end of its two-sided 95 % confidence interval: Student t with n − k degrees of freedom (n = 9
    cells, k = the form's parameter count, p included), variance ``x0ᵀ C x0`` with the least-squares
    covariance ``C = s² (XᵀX)⁻¹``, ``s² = SSE / (n − k)`` (for ``power``: C at the chosen p).
R3. If ``linear`` is physical and its ``U`` is below the paper's RHO at crowd 30 (88.28 s), ``linear``
    is ``robot-crowd`` (the two-parameter form first, as issue 20 asks).
R4. Otherwise, among ``power``, ``quadratic`` and ``trip-delay`` that are physical with ``U`` < 88.28 s,
    the lowest held-out residual wins: leave each of the nine cells out in turn, refit on the other
    eight (``power`` re-chooses p on the eight; the reading stays that of the full fit's ``v0``),
    predict the cell left out; the score is the RMS of the nine prediction errors (s). A tie to
    0.01 s goes to fewer parameters, then to the order above.
R5. If no form passes R3 or R4, the same choice (R3, then R4's score) among the physical forms whose
    point ``T_free`` is below 88.28 s, and the record says the bound was not met; if none is, ``linear``,
    and the record says that the paper's RHO column stays impossible under every form tried.

The 95 % confidence region of the chosen fit (``(θ − θ̂)ᵀ XᵀX (θ − θ̂) <= k_θ s² F(k_θ, n − k)``
over its ``k_θ`` linear coefficients θ) is what :func:`ts_sensitivity` and :func:`paper_reading`
report the bounds over.

The A*-only fit (three cells, ``linear``; :func:`calibrate`, ``--cells astar``) stays as it was, for
the yardstick ``robot-crowd-astar``. ``python -m rho_bench.evaluation.calibration --out FILE``
simulates, fixes every form's reading and writes the record (:data:`CELLS_FILE` is the frozen one);
``--from FILE`` refits a record without simulating. The result is frozen in
:mod:`rho_bench.evaluation.yardsticks`, whose docstring holds the record.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import stats

from memory.grid import DensityMap
from rho_bench.evaluation.closed_loop import CrowdReplay
from rho_bench.evaluation.travel_time import LinearCrowdModel, corridor_density, cut_path, travel_time
from rho_bench.evaluation.yardsticks import (
    CALIBRATION_SCENARIO,
    ROBOT_CROWD_ASTAR_KAPPA,
    ROBOT_CROWD_ASTAR_V0,
)
from rho_bench.planners.registry import run_planner
from rho_bench.worlds.instances import make_instance
from rho_bench.worlds.scenario import load_scenario

__all__ = [
    "PAPER_ASTAR_S",
    "PAPER_TABLE_II",
    "PAPER_RHO_30_S",
    "DEV_SEEDS",
    "BENCHMARKS",
    "POWERS",
    "FEATURES",
    "FORMS",
    "LEVEL",
    "CELLS_FILE",
    "PathCase",
    "CalibrationFit",
    "FormFit",
    "NineCellFit",
    "path_load",
    "fit_linear",
    "astar_cases",
    "calibrate_cases",
    "calibrate",
    "CorridorReader",
    "planner_cases",
    "cell_features",
    "Reading",
    "read_fixed_point",
    "record_cells",
    "fit_form",
    "fit_record",
    "load_record",
    "nine_cell_fit",
    "straight_line_m",
    "region_boundary",
    "run_time",
    "ts_sensitivity",
    "paper_reading",
    "main",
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
#: The candidate forms, in the rule's order (module docstring).
FORMS: tuple[str, ...] = ("linear", "power", "quadratic", "trip-delay")
#: Confidence level of the free-flow bound (rule R2) and of the sensitivity region.
LEVEL: float = 0.95
#: The frozen record of the nine-cell calibration (``--out`` of the command).
CELLS_FILE: Path = Path(__file__).with_name("robot_crowd_cells.json")

#: Design columns of each form variant (``one``: the trip delay's constant).
_COLUMNS: dict[str, tuple[str, ...]] = {
    "linear": ("length_m", "load_p1"),
    "quadratic": ("length_m", "load_p1", "load_p2"),
    "trip-delay": ("one", "length_m", "load_p1"),
    **{f"power-{p:g}": ("length_m", f"load_p{p:g}") for p in POWERS if p != 1.0},
}


def _variants(form: str) -> list[str]:
    """The fixed-point variants of a form (``power``: one per grid exponent)."""
    return [v for v in _COLUMNS if v.startswith("power-")] if form == "power" else [form]


def _n_params(form: str) -> int:
    return 3 if form == "power" else len(_COLUMNS[form])


# ---------------------------------------------------------------------------------------------
# paths and their corridor reading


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


@dataclass(frozen=True)
class CalibrationFit:
    """The result of :func:`calibrate` (the A*-only fit).

    Attributes
    ----------
    v0 : float
        Free speed (m/s).
    kappa : float
        κ (m²).
    crowds : list of int
    targets_s : list of float
        The paper's A* times (s).
    mean_length_m : list of float
        L̄_c (m).
    mean_load : list of float
        D̄_c = mean Σ ℓ_k ρ_k (people/m), read at the final ``v0``.
    predicted_s : list of float
        ``L̄_c / v0 + κ D̄_c / v0`` (s).
    residuals_s : list of float
        ``predicted − target`` (s).
    iterations : int
        Fixed-point iterations on ``v0``.
    seeds : list of int
    scenario : str
    """

    v0: float
    kappa: float
    crowds: list[int]
    targets_s: list[float]
    mean_length_m: list[float]
    mean_load: list[float]
    predicted_s: list[float]
    residuals_s: list[float]
    iterations: int
    seeds: list[int]
    scenario: str


def path_load(case: PathCase, v0: float) -> tuple[float, float]:
    """``(L, D)`` of one path: length (m) and ``Σ ℓ_k ρ_k`` (people/m), ρ read at speed ``v0`` (m/s)."""
    tt = travel_time(case.path, case.truth, case.t0, LinearCrowdModel(v0=v0), time_step=case.time_step)
    return float(tt.lengths.sum()), float(np.sum(tt.lengths * tt.rho))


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


def fit_linear(
    length: ArrayLike1, load: ArrayLike1, target: ArrayLike1
) -> tuple[float, float, NDArray[np.float64]]:
    """Least squares ``T ≈ a L + b D``: returns ``(v0 = 1/a, κ = b/a, residuals predicted − T)``.

    Raises
    ------
    ValueError
        If the fit gives a non-positive ``a`` or a negative ``b`` (no physical speed law).
    """
    A = np.column_stack([np.asarray(length, dtype=float), np.asarray(load, dtype=float)])
    T = np.asarray(target, dtype=float)
    (a, b), *_ = np.linalg.lstsq(A, T, rcond=None)
    if not a > 0 or b < 0:
        raise ValueError(f"calibration: least squares gave 1/v0 = {a:.4g} s/m, kappa/v0 = {b:.4g} s·m")
    return float(1.0 / a), float(b / a), A @ np.array([a, b]) - T


def _case(inst: Any, planner: str, memory: str, crowd: int, seed: int) -> PathCase:
    r = run_planner(planner, inst.world)
    replay = CrowdReplay(inst.trajectories)
    step = replay.frame_dt if np.isfinite(replay.frame_dt) else 0.0
    return PathCase(crowd, seed, r.path, inst.truth, inst.t_plan, step, r.status, planner, memory)


def astar_cases(scenario: str, crowds: Sequence[int], seeds: Sequence[int]) -> list[PathCase]:
    """A*'s path on every (crowd, seed) instance of ``scenario`` (ground truth memory: A* reads none)."""
    out = []
    for crowd in crowds:
        for seed in seeds:
            inst = make_instance(scenario, int(seed), crowd=int(crowd), memory="truth")
            out.append(_case(inst, "astar", "truth", int(crowd), int(seed)))
    return out


def calibrate_cases(
    cases: Sequence[PathCase],
    targets: Mapping[int, float] = PAPER_ASTAR_S,
    v0_start: float = 0.3,
    tol: float = 1e-6,
    max_iter: int = 50,
    scenario: str = "",
) -> CalibrationFit:
    """Fit the A*-only ``(v0, κ)`` on ready paths: per-crowd means over ``cases``, fixed point in v0."""
    crowds = sorted({c.crowd for c in cases})
    missing = [c for c in crowds if c not in targets]
    if missing:
        raise ValueError(f"targets: no target time for crowd(s) {missing}")
    v0 = float(v0_start)
    it = 0
    while True:
        it += 1
        loads = [path_load(c, v0) for c in cases]
        Lm = [
            float(np.mean([ld[0] for c, ld in zip(cases, loads, strict=True) if c.crowd == k]))
            for k in crowds
        ]
        Dm = [
            float(np.mean([ld[1] for c, ld in zip(cases, loads, strict=True) if c.crowd == k]))
            for k in crowds
        ]
        T = [float(targets[k]) for k in crowds]
        v_new, kappa, res = fit_linear(Lm, Dm, T)
        done = abs(v_new - v0) < tol or it >= max_iter
        v0 = v_new
        if done:
            break
    # the loads at the final v0 (one more read, so data and constants agree exactly)
    loads = [path_load(c, v0) for c in cases]
    Lm = [float(np.mean([ld[0] for c, ld in zip(cases, loads, strict=True) if c.crowd == k])) for k in crowds]
    Dm = [float(np.mean([ld[1] for c, ld in zip(cases, loads, strict=True) if c.crowd == k])) for k in crowds]
    pred = [(lv + kappa * dv) / v0 for lv, dv in zip(Lm, Dm, strict=True)]
    return CalibrationFit(
        v0=v0,
        kappa=kappa,
        crowds=crowds,
        targets_s=T,
        mean_length_m=Lm,
        mean_load=Dm,
        predicted_s=pred,
        residuals_s=[p - t for p, t in zip(pred, T, strict=True)],
        iterations=it,
        seeds=sorted({c.seed for c in cases}),
        scenario=scenario,
    )


def calibrate(
    scenario: str = CALIBRATION_SCENARIO,
    crowds: Sequence[int] = (30, 60, 100),
    seeds: Sequence[int] = DEV_SEEDS,
    targets: Mapping[int, float] = PAPER_ASTAR_S,
) -> CalibrationFit:
    """Plan A* on every (crowd, seed) of ``scenario`` and fit the A*-only ``robot-crowd-astar`` constants."""
    return calibrate_cases(astar_cases(scenario, crowds, seeds), targets, scenario=scenario)


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def planner_cases(
    scenario: str = CALIBRATION_SCENARIO,
    crowds: Sequence[int] = (30, 60, 100),
    seeds: Sequence[int] = DEV_SEEDS,
    benchmarks: Sequence[tuple[str, str]] = BENCHMARKS,
    progress: Callable[[str], None] | None = _log,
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
            case = _case(inst, planner, memory, int(crowd), int(seed))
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


def _cell_keys(cases: Sequence[PathCase]) -> list[tuple[str, str, int]]:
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
    keys = _cell_keys(cases)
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


def _targets(keys: Sequence[tuple[str, str, int]]) -> NDArray[np.float64]:
    return np.array([PAPER_TABLE_II[p][c] for p, _, c in keys], dtype=float)


# ---------------------------------------------------------------------------------------------
# the forms and their least squares


@dataclass(frozen=True)
class FormFit:
    """One form fitted on the nine cells (module docstring, rules R1–R2).

    Attributes
    ----------
    form : str
        One of :data:`FORMS`.
    p : float
        The load's exponent (1 unless ``power``).
    columns : list of str
        The design columns (:data:`FEATURES` names, ``one`` for the trip delay).
    coef : list of float
        θ: the least-squares coefficients on ``columns`` (s/m for ``length_m``, s·m^(2p−1) for a load, s
        for ``one``).
    cov : list of list of float
        ``s² (XᵀX)⁻¹``, the covariance of θ.
    v0 : float
        Free speed ``1 / θ_length`` (m/s).
    kappa, mu, delay_s : float
        κ (m^(2p)), μ (m⁴; ``quadratic``, else 0), t_d (s; ``trip-delay``, else 0).
    v0_read : float
        The speed the loads were read at (m/s; the fixed point, equal to ``v0`` to ``tol``).
    predicted_s, residuals_s : list of float
        Per cell: the fit (s) and ``predicted − paper`` (s).
    rms_s : float
        RMS of the residuals (s).
    dof : int
        n − k.
    t_free_s, t_free_lo_s, t_free_hi_s : float
        The straight line's free-flow time (s) and its two-sided :data:`LEVEL` interval (rule R2).
    physical : bool
        Rule R1.
    loo_residuals_s : list of float
        Held-out errors (s), one per cell left out (rule R4).
    loo_rms_s : float
    """

    form: str
    p: float
    columns: list[str]
    coef: list[float]
    cov: list[list[float]]
    v0: float
    kappa: float
    mu: float
    delay_s: float
    v0_read: float
    predicted_s: list[float]
    residuals_s: list[float]
    rms_s: float
    dof: int
    t_free_s: float
    t_free_lo_s: float
    t_free_hi_s: float
    physical: bool
    loo_residuals_s: list[float] = field(default_factory=list)
    loo_rms_s: float = math.nan

    def time(self, features: Mapping[str, Any] | NDArray[np.float64], coef: ArrayLike1 | None = None) -> Any:
        """Travel time(s) (s) of paths with ``features`` (a mapping of :data:`FEATURES` names to numbers
        or arrays), under θ = ``coef`` (default the fit's)."""
        th = np.asarray(self.coef if coef is None else coef, dtype=float)
        return sum(th[j] * _column(features, c) for j, c in enumerate(self.columns))


def _column(features: Mapping[str, Any] | NDArray[np.float64], name: str) -> Any:
    if isinstance(features, Mapping):
        if name == "one":
            ref = np.asarray(features["length_m"], dtype=float)
            return np.ones_like(ref) if ref.ndim else 1.0
        return np.asarray(features[name], dtype=float)
    f = np.asarray(features, dtype=float)
    return np.ones(f.shape[:-1]) if name == "one" else f[..., FEATURES.index(name)]


def _design(features: NDArray[np.float64], columns: Sequence[str]) -> NDArray[np.float64]:
    return np.column_stack([_column(features, c) for c in columns])


def _ls(X: NDArray[np.float64], T: NDArray[np.float64]) -> NDArray[np.float64]:
    theta, *_ = np.linalg.lstsq(X, T, rcond=None)
    return theta


def _sse(features: NDArray[np.float64], columns: Sequence[str], T: NDArray[np.float64]) -> float:
    X = _design(features, columns)
    r = X @ _ls(X, T) - T
    return float(r @ r)


def fit_form(
    form: str,
    features: Mapping[str, NDArray[np.float64]],
    targets: ArrayLike1,
    v0_read: Mapping[str, float] | None = None,
    straight_m: float | None = None,
    level: float = LEVEL,
    loo: bool = True,
) -> FormFit:
    """Least squares of one form on the cells (rules R1, R2 and the held-out score of R4).

    Parameters
    ----------
    form : str
        One of :data:`FORMS`.
    features : mapping
        Per variant of the form (``linear``, ``power-0.5``, …) the cells' :data:`FEATURES` at that
        variant's reading, shape (cells, len(FEATURES)).
    targets : array_like, shape (cells,)
        The paper's times (s).
    v0_read : mapping, optional
        Per variant, the speed its features were read at (m/s), recorded only.
    straight_m : float, optional
        The straight start–goal length (m); default :func:`straight_line_m` of ``case2``.
    level : float
        Two-sided confidence level of ``T_free``.
    loo : bool
        Also score the form by leaving each cell out.

    Raises
    ------
    ValueError
        On an unknown form, a missing variant, or fewer cells than the form has parameters + 1.
    """
    if form not in FORMS:
        raise ValueError(f"form: unknown {form!r}; known: {', '.join(FORMS)}")
    T = np.asarray(targets, dtype=float)
    k = _n_params(form)
    if T.size <= k:
        raise ValueError(f"targets: {form} has {k} parameters and needs more than {k} cells, got {T.size}")
    variants = _variants(form)
    missing = [v for v in variants if v not in features]
    if missing:
        raise ValueError(f"features: no reading for {', '.join(missing)}")
    best = min(variants, key=lambda v: _sse(np.asarray(features[v], dtype=float), _COLUMNS[v], T))
    cols = _COLUMNS[best]
    X = _design(np.asarray(features[best], dtype=float), cols)
    theta = _ls(X, T)
    pred = X @ theta
    res = pred - T
    dof = T.size - k
    s2 = float(res @ res) / dof
    cov = s2 * np.linalg.pinv(X.T @ X)
    j_len = cols.index("length_m")
    a = float(theta[j_len])
    v0 = 1.0 / a if a > 0 else math.nan
    get = {c: float(theta[j]) for j, c in enumerate(cols)}
    load = cols[j_len + 1]
    p = float(load.removeprefix("load_p"))
    L0 = straight_line_m() if straight_m is None else float(straight_m)
    x0 = np.array([1.0 if c == "one" else (L0 if c == "length_m" else 0.0) for c in cols])
    t_free = float(x0 @ theta)
    half = float(stats.t.ppf(0.5 + level / 2, dof) * math.sqrt(max(float(x0 @ cov @ x0), 0.0)))
    physical = a > 0 and all(v >= 0 for c, v in get.items() if c != "length_m")
    loo_res: list[float] = []
    if loo:
        for i in range(T.size):
            keep = np.arange(T.size) != i
            sub = {v: np.asarray(features[v], dtype=float)[keep] for v in variants}
            f = fit_form(form, sub, T[keep], straight_m=L0, level=level, loo=False)
            xi = np.asarray(features[_variant_of(f)], dtype=float)[i]
            loo_res.append(float(f.time(xi) - T[i]))
    return FormFit(
        form=form,
        p=p,
        columns=list(cols),
        coef=[float(x) for x in theta],
        cov=cov.tolist(),
        v0=v0,
        kappa=get[load] / a if a > 0 else math.nan,
        mu=get.get("load_p2", 0.0) / a if form == "quadratic" and a > 0 else 0.0,
        delay_s=get.get("one", 0.0),
        v0_read=float((v0_read or {}).get(best, math.nan)),
        predicted_s=[float(x) for x in pred],
        residuals_s=[float(x) for x in res],
        rms_s=float(np.sqrt(np.mean(res**2))),
        dof=dof,
        t_free_s=t_free,
        t_free_lo_s=t_free - half,
        t_free_hi_s=t_free + half,
        physical=bool(physical),
        loo_residuals_s=loo_res,
        loo_rms_s=float(np.sqrt(np.mean(np.square(loo_res)))) if loo_res else math.nan,
    )


def _variant_of(fit: FormFit) -> str:
    return f"power-{fit.p:g}" if fit.form == "power" else fit.form


@lru_cache(maxsize=8)
def straight_line_m(scenario: str = CALIBRATION_SCENARIO) -> float:
    """Length (m) of the straight line from the scenario's robot start to its goal."""
    scn = load_scenario(scenario)
    return float(np.linalg.norm(np.subtract(scn.robot.goal, scn.robot.start)))


def _choose(fits: Mapping[str, FormFit], limit: float) -> tuple[str, str]:
    """Rules R3–R5: the chosen form and why."""
    others = [f for f in FORMS if f != "linear"]

    def by_score(names: list[str]) -> str:
        return min(names, key=lambda n: (round(fits[n].loo_rms_s, 2), _n_params(n), FORMS.index(n)))

    for bound, tag in ((lambda f: f.t_free_hi_s, "upper 95 % bound"), (lambda f: f.t_free_s, "point value")):
        lin = fits["linear"]
        if lin.physical and bound(lin) < limit:
            rule = "R3" if tag.startswith("upper") else "R5 (the upper bound was not met by any form)"
            return "linear", f"{rule}: linear's {tag} of T_free {bound(lin):.2f} s < {limit} s"
        ok = [n for n in others if fits[n].physical and bound(fits[n]) < limit]
        if ok:
            win = by_score(ok)
            rule = "R4" if tag.startswith("upper") else "R5 (the upper bound was not met by any form)"
            return win, (
                f"{rule}: linear's {tag} of T_free {bound(lin):.2f} s >= {limit} s; among "
                + ", ".join(f"{n} (LOO RMS {fits[n].loo_rms_s:.2f} s)" for n in ok)
                + f", {win} has the lowest held-out residual"
            )
    return "linear", (
        f"R5: no form puts the straight line's free-flow time below {limit} s; the paper's RHO column "
        "stays impossible under every form tried"
    )


@dataclass(frozen=True)
class NineCellFit:
    """Every form fitted on a record and the rule's choice.

    Attributes
    ----------
    chosen : str
        The form rules R3–R5 chose.
    reason : str
    fits : dict of str to FormFit
    cells : list of (planner, memory, crowd)
    targets_s : list of float
    straight_m : float
    astar_only_predicted_s : list of float
        The A*-only fit's time (s) of every cell (its reading of the record), if recorded.
    """

    chosen: str
    reason: str
    fits: dict[str, FormFit]
    cells: list[tuple[str, str, int]]
    targets_s: list[float]
    straight_m: float
    astar_only_predicted_s: list[float]

    @property
    def fit(self) -> FormFit:
        """The chosen form's fit."""
        return self.fits[self.chosen]


# ---------------------------------------------------------------------------------------------
# the fixed point and the record


@dataclass(frozen=True)
class Reading:
    """A form variant's reading at its fixed point (:func:`read_fixed_point`).

    Attributes
    ----------
    v0 : float
        The speed (m/s) the features were read at.
    features : ndarray, shape (cells, len(FEATURES))
    runs : ndarray, shape (paths, len(FEATURES))
    iterations : int
        Readings taken (iterations and bisection steps).
    converged : bool
        False if the fit left the physical range (1/v0 <= 0) or no fixed point was bracketed.
    gap : float
        ``|v0 of the least squares on these features − v0|`` (m/s): at most ``tol`` at a fixed point;
        at a jump of the reading (see :func:`read_fixed_point`), the jump's height.
    """

    v0: float
    features: NDArray[np.float64]
    runs: NDArray[np.float64]
    iterations: int
    converged: bool
    gap: float


def read_fixed_point(
    readers: Sequence[CorridorReader],
    variant: str,
    v0_start: float,
    tol: float = 1e-9,
    max_iter: int = 60,
) -> Reading:
    """The reading of one form variant at its fixed point in ``v0``.

    ``g(v)`` is the free speed of the variant's least squares on the loads read at ``v``. Iterating
    ``v ← g(v)`` stops when ``|g(v) − v| <= tol``. The reading is piecewise constant in ``v`` (arrival
    times round to the crowd's frames), so ``g`` jumps, and the iteration can cycle around a jump
    that steps over ``g(v) = v``: then (or after ``max_iter`` iterations) ``h = g − v`` is bisected
    between the two nearest speeds read with ``h > 0`` below and ``h < 0`` above, down to ``tol``,
    and the end with the smaller ``|h|`` is returned (``gap`` = its ``|h|``).
    """
    cols = _COLUMNS[variant]
    seen: dict[float, tuple[float, NDArray[np.float64], NDArray[np.float64]]] = {}

    def read(v: float) -> float:
        keys, F, runs = cell_features(readers, v)
        a = float(_ls(_design(F, cols), _targets(keys))[cols.index("length_m")])
        h = 1.0 / a - v if (math.isfinite(a) and a > 0) else math.nan
        seen[v] = (h, F, runs)
        return h

    def result(v: float, ok: bool) -> Reading:
        h, F, runs = seen[v]
        return Reading(v, F, runs, len(seen), ok, abs(h))

    v = float(v0_start)
    for _ in range(max_iter):
        h = read(v)
        if not math.isfinite(h):
            return result(v, False)
        if abs(h) <= tol:
            return result(v, True)
        if (v + h) in seen:  # a cycle
            break
        v = v + h
    pos = [u for u, (hu, *_) in seen.items() if hu > 0]
    neg = [u for u, (hu, *_) in seen.items() if hu < 0]
    below = [u for u in pos if any(w > u for w in neg)]
    if not below:
        return result(min(seen, key=lambda u: abs(seen[u][0])), False)
    lo = max(below)
    hi = min(w for w in neg if w > lo)
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        h = read(mid)
        if not math.isfinite(h):
            return result(mid, False)
        if abs(h) <= tol:
            return result(mid, True)
        lo, hi = (mid, hi) if h > 0 else (lo, mid)
    return result(min((lo, hi), key=lambda u: abs(seen[u][0])), True)


def record_cells(
    cases: Sequence[PathCase],
    astar_only_v0: float | None = None,
    v0_start: float = 0.3,
    tol: float = 1e-9,
    scenario: str = CALIBRATION_SCENARIO,
    progress: Callable[[str], None] | None = _log,
) -> dict[str, Any]:
    """Read every form variant at its fixed point: the record :func:`fit_record` refits.

    ``astar_only_v0`` (m/s): also read the cells at the A*-only fit's speed (to score that fit on them).
    """
    readers = [CorridorReader(c) for c in cases]
    keys = _cell_keys(cases)
    variants: dict[str, Any] = {}
    start = v0_start
    for v in _COLUMNS:
        t1 = time.perf_counter()
        rd = read_fixed_point(readers, v, start, tol=tol)
        variants[v] = {
            "v0_read": rd.v0,
            "readings": rd.iterations,
            "converged": rd.converged,
            "gap": rd.gap,
            "features": rd.features.tolist(),
        }
        if v == "linear":
            start = rd.v0
            per_run = rd.runs
        if progress is not None:
            state = "converged" if rd.converged else "NOT converged"
            progress(
                f"{v}: read at v0 = {rd.v0:.7f} m/s ({rd.iterations} readings, {state}, gap "
                f"{rd.gap:.1e} m/s, {time.perf_counter() - t1:.1f} s)"
            )
    out: dict[str, Any] = {
        "scenario": scenario,
        "seeds": sorted({c.seed for c in cases}),
        "crowds": sorted({c.crowd for c in cases}),
        "features": list(FEATURES),
        "straight_m": straight_line_m(scenario),
        "cells": [
            {
                "planner": p,
                "memory": m,
                "crowd": c,
                "paper_s": PAPER_TABLE_II[p][c],
                "paths": sum((x.planner, x.memory, x.crowd) == (p, m, c) for x in cases),
                "reached": sum(
                    (x.planner, x.memory, x.crowd) == (p, m, c) and x.status == "reached" for x in cases
                ),
            }
            for p, m, c in keys
        ],
        "variants": variants,
        "runs_linear": [
            {
                "planner": c.planner,
                "crowd": c.crowd,
                "seed": c.seed,
                "status": c.status,
                "length_m": None if not np.isfinite(r[0]) else float(r[0]),
                "load_p1": None if not np.isfinite(r[0]) else float(r[FEATURES.index("load_p1")]),
            }
            for c, r in zip(cases, per_run, strict=True)
        ],
    }
    if astar_only_v0 is not None:
        _, F, _ = cell_features(readers, float(astar_only_v0))
        out["astar_only"] = {"v0_read": float(astar_only_v0), "features": F.tolist()}
    return out


def fit_record(record: Mapping[str, Any], level: float = LEVEL) -> NineCellFit:
    """Fit every form on a record of :func:`record_cells` and apply rules R3–R5.

    Raises
    ------
    ValueError
        On a record without its ``cells``, ``variants`` or ``straight_m``, or with other features.
    """
    missing = [k for k in ("cells", "variants", "straight_m") if k not in record]
    if missing:
        raise ValueError(f"record: no {', '.join(missing)} (not a record of this command)")
    cells = [(str(c["planner"]), str(c["memory"]), int(c["crowd"])) for c in record["cells"]]
    if list(record.get("features", FEATURES)) != list(FEATURES):
        raise ValueError(f"record: features {record.get('features')} are not {list(FEATURES)}")
    T = np.array([float(c["paper_s"]) for c in record["cells"]])
    feats = {v: np.asarray(d["features"], dtype=float) for v, d in record["variants"].items()}
    reads = {v: float(d["v0_read"]) for v, d in record["variants"].items()}
    L0 = float(record["straight_m"])
    fits = {f: fit_form(f, feats, T, reads, L0, level) for f in FORMS}
    chosen, reason = _choose(fits, PAPER_RHO_30_S)
    astar_pred: list[float] = []
    if "astar_only" in record:
        F = np.asarray(record["astar_only"]["features"], dtype=float)
        astar_pred = [float(x) for x in _astar_only_fit().time(F)]
    return NineCellFit(chosen, reason, fits, cells, [float(x) for x in T], L0, astar_pred)


def load_record(path: str | Path = CELLS_FILE) -> dict[str, Any]:
    """A record written by the command (``--out``)."""
    with open(path, encoding="utf-8") as fh:
        return json.load(fh)


@lru_cache(maxsize=1)
def nine_cell_fit() -> NineCellFit:
    """The frozen record (:data:`CELLS_FILE`) refitted: what ``robot-crowd``'s constants come from."""
    return fit_record(load_record(CELLS_FILE))


# ---------------------------------------------------------------------------------------------
# sensitivity: T_s under the A*-only fit, the nine-cell fit and its confidence region


def region_boundary(fit: FormFit, level: float = LEVEL, n: int = 720) -> NDArray[np.float64]:
    """Points θ on the boundary of the fit's joint ``level`` confidence region, shape (m, k).

    ``(θ − θ̂)ᵀ C⁻¹ (θ − θ̂) = k F(k, dof; level)``, ``C`` the covariance (module docstring); ``n``
    angles on a 2-D boundary, about ``n`` points on a 3-D one (a Fibonacci sphere). Points outside
    the physical range (1/v0 <= 0 or a negative load, delay coefficient) are left out.
    """
    th = np.asarray(fit.coef, dtype=float)
    cov = np.asarray(fit.cov, dtype=float)
    k = th.size
    r = math.sqrt(k * float(stats.f.ppf(level, k, fit.dof)))
    w, V = np.linalg.eigh(cov)
    Lh = V * np.sqrt(np.maximum(w, 0.0))
    if k == 2:
        a = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
        u = np.column_stack([np.cos(a), np.sin(a)])
    else:
        i = np.arange(n) + 0.5
        z = 1 - 2 * i / n
        phi = math.pi * (1 + math.sqrt(5)) * i
        rr = np.sqrt(1 - z**2)
        u = np.column_stack([rr * np.cos(phi), rr * np.sin(phi), z])
        if k > 3:
            raise ValueError(f"fit: regions of more than 3 coefficients are not drawn, got {k}")
    pts = th + r * u @ Lh.T
    j = fit.columns.index("length_m")
    ok = (pts[:, j] > 0) & np.all(np.delete(pts, j, axis=1) >= 0, axis=1)
    return pts[ok]


def _astar_only_fit() -> FormFit:
    """The A*-only constants as a ``linear`` :class:`FormFit` (no region: three cells, one dof)."""
    a = 1.0 / ROBOT_CROWD_ASTAR_V0
    L0 = straight_line_m()
    return FormFit(
        "linear",
        1.0,
        ["length_m", "load_p1"],
        [a, ROBOT_CROWD_ASTAR_KAPPA * a],
        [[0.0, 0.0], [0.0, 0.0]],
        ROBOT_CROWD_ASTAR_V0,
        ROBOT_CROWD_ASTAR_KAPPA,
        0.0,
        0.0,
        ROBOT_CROWD_ASTAR_V0,
        [],
        [],
        math.nan,
        1,
        L0 * a,
        L0 * a,
        L0 * a,
        True,
    )


def run_time(run: Mapping[str, Any], fit: FormFit, coef: ArrayLike1 | None = None) -> float:
    """Travel time (s) of one stored run under ``fit`` (θ = ``coef``), from its corridor columns.

    The run needs ``corridor_length_m`` and ``corridor_load`` (``S_1``), the columns
    :func:`~rho_bench.evaluation.scoring.score_plan` stores.

    Raises
    ------
    ValueError
        If ``fit`` reads a load other than ``S_1`` (a ``power`` or ``quadratic`` form: rows do not
        carry it).
    """
    extra = [c for c in fit.columns if c not in ("one", "length_m", "load_p1")]
    if extra:
        raise ValueError(f"fit: a stored row carries L and S_1 only, the {fit.form} form reads {extra}")
    feats = {"length_m": float(run["corridor_length_m"]), "load_p1": float(run["corridor_load"])}
    return float(fit.time(feats, coef))


def _mean_ts(
    bench: Sequence[Mapping[str, Any]],
    mine: Sequence[Mapping[str, Any]],
    fit: FormFit,
    coef: ArrayLike1 | None = None,
) -> float:
    """Mean over pairs of (T_ben − T_RHO) / T_ben under ``fit`` (θ = ``coef``)."""
    tb = np.array([run_time(r, fit, coef) for r in bench])
    tr = np.array([run_time(r, fit, coef) for r in mine])
    return float(np.mean((tb - tr) / tb))


def ts_sensitivity(
    runs: Sequence[Mapping[str, Any]], rho: str = "rho", nine: NineCellFit | None = None
) -> list[dict[str, Any]]:
    """T_s of ``rho`` against every other planner per crowd, under the A*-only fit, the nine-cell fit
    and the bounds of the nine-cell fit's 95 % confidence region.

    Parameters
    ----------
    runs : sequence of mappings
        Stored plan rows of one block: ``planner``, ``crowd``, ``seed``, ``success`` and the corridor
        columns :func:`run_time` reads. T_s pairs per seed (both successful), mean over seeds, as
        Table II does; each run's corridor was read once, at its row's yardstick speed, and is
        re-weighed by every fit.
    rho : str
        The planner whose savings are reported.
    nine : NineCellFit, optional
        Default :func:`nine_cell_fit`.

    Returns
    -------
    list of dict
        One per (benchmark, crowd): ``benchmark``, ``crowd``, ``pairs``, ``ts_astar_only``,
        ``ts_nine_cell``, ``ts_low``, ``ts_high`` (fractions).
    """
    nine = nine_cell_fit() if nine is None else nine
    fit = nine.fit
    region = region_boundary(fit)
    a_fit = _astar_only_fit()
    by: dict[tuple[str, int], dict[int, Mapping[str, Any]]] = {}
    for r in runs:
        if bool(r.get("success")) and r.get("corridor_length_m") is not None:
            by.setdefault((str(r["planner"]), int(r["crowd"])), {})[int(r["seed"])] = r
    out = []
    for (planner, crowd), per_seed in sorted(by.items()):
        if planner == rho or (rho, crowd) not in by:
            continue
        ref = by[(rho, crowd)]
        seeds = sorted(set(per_seed) & set(ref))
        if not seeds:
            continue
        bench = [per_seed[s] for s in seeds]
        mine = [ref[s] for s in seeds]
        at_region = [_mean_ts(bench, mine, fit, th) for th in region]
        out.append(
            {
                "benchmark": planner,
                "crowd": crowd,
                "pairs": len(seeds),
                "ts_astar_only": _mean_ts(bench, mine, a_fit),
                "ts_nine_cell": _mean_ts(bench, mine, fit),
                "ts_low": min(at_region, default=math.nan),
                "ts_high": max(at_region, default=math.nan),
            }
        )
    return out


def paper_reading(nine: NineCellFit | None = None) -> list[dict[str, Any]]:
    """How the paper's own Table II reads under the A*-only fit, the nine-cell fit and its bounds.

    For every benchmark cell: the paper's T_s of RHO, and under each fit the straight line's
    free-flow time ``T_free`` (s) — nothing can be faster — the largest T_s any path could have,
    ``(T_ben − T_free) / T_ben``, and the share of it the paper claims, ``T_s / T_s,max`` (above 1:
    impossible under that fit); plus RHO's time above free flow, ``T_RHO − T_free`` (s; the crowd
    and detour time its path would have to make do with, below 0: impossible). The bounds use the
    ends of ``T_free``'s 95 % interval.
    """
    nine = nine_cell_fit() if nine is None else nine
    fit = nine.fit
    frees = {
        "astar_only": _astar_only_fit().t_free_s,
        "nine_cell": fit.t_free_s,
        "nine_low": fit.t_free_lo_s,
        "nine_high": fit.t_free_hi_s,
    }
    out = []
    for crowd in (30, 60, 100):
        t_rho = PAPER_TABLE_II["rho"][crowd]
        for bench in ("astar", "cg1", "cg2"):
            tb = PAPER_TABLE_II[bench][crowd]
            ts = (tb - t_rho) / tb
            row: dict[str, Any] = {"benchmark": bench, "crowd": crowd, "paper_ts": ts}
            for name, tf in frees.items():
                cap = (tb - tf) / tb
                row[f"t_free_{name}_s"] = tf
                row[f"ts_max_{name}"] = cap
                row[f"share_{name}"] = ts / cap if cap > 0 else math.inf
                row[f"rho_above_free_{name}_s"] = t_rho - tf
            out.append(row)
    return out


# ---------------------------------------------------------------------------------------------
# command line


def _seeds(text: str) -> list[int]:
    try:
        if "-" in text:
            a, b = text.split("-", 1)
            seeds = list(range(int(a), int(b) + 1))
        else:
            seeds = [int(x) for x in text.split(",")]
    except ValueError:
        raise ValueError(f"--seeds: expected '100-109' or '100,101', got {text!r}") from None
    if not seeds:
        raise ValueError(f"--seeds: no seed in {text!r}")
    if any(s < 100 for s in seeds):
        raise ValueError(f"--seeds: calibration uses development seeds (>= 100) only, got {text!r}")
    return seeds


def _print_fit(nine: NineCellFit) -> None:
    heads = "cell                paper (s)  " + "  ".join(f"{f:>10}" for f in FORMS)
    print(heads)
    for i, (p, m, c) in enumerate(nine.cells):
        vals = "  ".join(f"{nine.fits[f].residuals_s[i]:+10.2f}" for f in FORMS)
        print(f"{p + '+' + m:<12} {c:>4}  {nine.targets_s[i]:9.2f}  {vals}")
    for f in FORMS:
        ff = nine.fits[f]
        extra = f", p = {ff.p:g}" if f == "power" else ""
        extra += f", mu = {ff.mu:.4g} m4" if f == "quadratic" else ""
        extra += f", t_d = {ff.delay_s:.3f} s" if f == "trip-delay" else ""
        print(
            f"{f}: v0 = {ff.v0:.5f} m/s, kappa = {ff.kappa:.5g}{extra}; RMS {ff.rms_s:.2f} s, LOO RMS "
            f"{ff.loo_rms_s:.2f} s; T_free(straight) = {ff.t_free_s:.2f} s "
            f"[{ff.t_free_lo_s:.2f}, {ff.t_free_hi_s:.2f}]; physical: {ff.physical}"
        )
    print(f"chosen: {nine.chosen} ({nine.reason})")
    print("the paper's RHO T_s against the largest any path could have (T_ben - T_free) / T_ben:")
    print("benchmark crowd  paper T_s   max A*-only   max nine-cell [95 % bounds]")
    for r in paper_reading(nine):
        print(
            f"{r['benchmark']:<9} {r['crowd']:>5}  {100 * r['paper_ts']:8.2f} %  "
            f"{100 * r['ts_max_astar_only']:9.2f} %  {100 * r['ts_max_nine_cell']:9.2f} % "
            f"[{100 * r['ts_max_nine_high']:.2f}, "
            f"{100 * r['ts_max_nine_low']:.2f}] %"
        )


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: the nine-cell calibration (default) or the A*-only fit (``--cells astar``)."""
    ap = argparse.ArgumentParser(
        prog="python -m rho_bench.evaluation.calibration",
        description="Calibrate the robot-crowd yardstick on the paper's Table II (module docstring).",
    )
    ap.add_argument(
        "--cells",
        choices=("nine", "astar"),
        default="nine",
        help="nine: A*, CG1, CG2 x 3 crowds (robot-crowd); astar: the A*-only fit",
    )
    ap.add_argument("--scenario", default=CALIBRATION_SCENARIO)
    ap.add_argument("--seeds", default="100-109", help="development seeds: '100-109' or '100,101'")
    ap.add_argument("--out", help="write the nine-cell record (JSON) here")
    ap.add_argument("--from", dest="record", help="refit a recorded nine-cell record instead of simulating")
    ap.add_argument("--json", action="store_true", help="print the result as one JSON object")
    args = ap.parse_args(argv)
    try:
        seeds = _seeds(args.seeds)
        if args.cells == "astar":
            fit = calibrate(args.scenario, seeds=seeds)
            if args.json:
                print(json.dumps(asdict(fit), indent=1))
                return 0
            print(f"v0 = {fit.v0:.6f} m/s, kappa = {fit.kappa:.6f} m2 ({fit.iterations} iterations)")
            for k, t, lv, dv, p, r in zip(
                fit.crowds,
                fit.targets_s,
                fit.mean_length_m,
                fit.mean_load,
                fit.predicted_s,
                fit.residuals_s,
                strict=True,
            ):
                print(f"crowd {k}: L = {lv:.3f} m, D = {dv:.4f} /m, T = {p:.2f} s vs {t:.2f} s ({r:+.2f} s)")
            return 0
        if args.record:
            record = load_record(args.record)
        else:
            t0 = time.perf_counter()
            cases = planner_cases(args.scenario, seeds=seeds)
            _log(f"planned {len(cases)} paths in {time.perf_counter() - t0:.0f} s; reading the corridors")
            record = record_cells(cases, astar_only_v0=ROBOT_CROWD_ASTAR_V0, scenario=args.scenario)
            _log(f"done in {time.perf_counter() - t0:.0f} s")
            if args.out:
                Path(args.out).write_text(json.dumps(record, indent=1) + "\n", encoding="utf-8")
                _log(f"record written to {args.out}")
        nine = fit_record(record)
    except (ValueError, OSError) as exc:
        print(f"calibration: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(
            json.dumps(
                {
                    "chosen": nine.chosen,
                    "reason": nine.reason,
                    "fits": {k: asdict(v) for k, v in nine.fits.items()},
                },
                indent=1,
            )
        )
    else:
        _print_fit(nine)
    return 0


if __name__ == "__main__":
    sys.exit(main())
