"""The A*-only fit of the ``robot-crowd-astar`` yardstick: ``(v0, κ)`` on Table II's three A* cells.

The ``linear`` form (:mod:`rho_bench.evaluation.calibration`) fitted on A*'s per-crowd mean length
``L̄_c`` (m) and load ``D̄_c = Σ ℓ_k ρ_k`` (people/m) against the paper's A* times, iterated to a
fixed point in ``v0``; ``python -m rho_bench.evaluation.calibration --cells astar``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rho_bench.evaluation.calibration_data import (
    DEV_SEEDS,
    PAPER_ASTAR_S,
    ArrayLike1,
    PathCase,
    plan_case,
)
from rho_bench.evaluation.travel_time import LinearCrowdModel, travel_time
from rho_bench.evaluation.yardsticks import CALIBRATION_SCENARIO
from rho_bench.worlds.instances import make_instance

__all__ = ["CalibrationFit", "path_load", "fit_linear", "astar_cases", "calibrate_cases", "calibrate"]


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


def astar_cases(scenario: str, crowds: Sequence[int], seeds: Sequence[int]) -> list[PathCase]:
    """A*'s path on every (crowd, seed) instance of ``scenario`` (ground truth memory: A* reads none)."""
    out = []
    for crowd in crowds:
        for seed in seeds:
            inst = make_instance(scenario, int(seed), crowd=int(crowd), memory="truth")
            out.append(plan_case(inst, "astar", "truth", int(crowd), int(seed)))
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
