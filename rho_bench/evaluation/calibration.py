"""Calibrating the ``robot-crowd`` yardstick on A* (the paper's Table II, A* column), once.

The yardstick is ``v(ρ) = v0 / (1 + κ ρ)`` over the estimator's 1 m corridor
(:class:`~rho_bench.evaluation.travel_time.LinearCrowdModel`). A path cut into pieces of length
``ℓ_k`` (m) with corridor densities ``ρ_k`` (people/m²) then takes

    T = Σ_k ℓ_k (1 + κ ρ_k) / v0 = a · L + b · D,   L = Σ_k ℓ_k (m),  D = Σ_k ℓ_k ρ_k (people/m),

linear in ``a = 1 / v0`` (s/m) and ``b = κ / v0`` (s·m). With the per-crowd means ``L̄_c``, ``D̄_c`` of
**our A*** paths on the development seeds and the paper's A* times ``T_c`` (118.52 / 153.63 /
212.22 s for 30 / 60 / 100 people), ``(a, b)`` is a 3 × 2 linear least-squares problem.

ρ_k is read as the estimator reads it (space–time: at ``t_plan + s_k / v0``, ``s_k`` the arc length
to the piece's middle, times rounded to the crowd table's frame interval), so ``D`` depends on
``v0`` itself: the fit is iterated to a fixed point (``D`` re-read at the new ``v0``) until ``v0``
moves by less than ``tol``.

Development seeds 100–109 are used for nothing else (never reported). Run once with

    python -m rho_bench.evaluation.calibration --json

and freeze the constants in :mod:`rho_bench.evaluation.yardsticks` (``ROBOT_CROWD_V0``,
``ROBOT_CROWD_KAPPA``), recording the fit in its docstring.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import NDArray

from memory.grid import DensityMap
from rho_bench.evaluation.closed_loop import CrowdReplay
from rho_bench.evaluation.travel_time import LinearCrowdModel, travel_time
from rho_bench.planners.registry import run_planner
from rho_bench.worlds.instances import make_instance

__all__ = [
    "PAPER_ASTAR_S",
    "DEV_SEEDS",
    "PathCase",
    "CalibrationFit",
    "path_load",
    "fit_linear",
    "astar_cases",
    "calibrate_cases",
    "calibrate",
    "main",
]

#: A 1-D array of numbers.
ArrayLike1 = Sequence[float] | NDArray[np.float64]

#: The paper's Table II, A* column: mean estimated travel time (s) per crowd size.
PAPER_ASTAR_S: dict[int, float] = {30: 118.52, 60: 153.63, 100: 212.22}
#: Development seeds of the calibration (never reported).
DEV_SEEDS: tuple[int, ...] = tuple(range(100, 110))


@dataclass(frozen=True, eq=False)
class PathCase:
    """One calibration path: A*'s path on one instance and how to read its crowd.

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
    """

    crowd: int
    seed: int
    path: NDArray[np.float64]
    truth: Callable[[float], DensityMap]
    t0: float
    time_step: float
    status: str


@dataclass(frozen=True)
class CalibrationFit:
    """The result of :func:`calibrate`.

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
            r = run_planner("astar", inst.world)
            replay = CrowdReplay(inst.trajectories)
            step = replay.frame_dt if np.isfinite(replay.frame_dt) else 0.0
            out.append(PathCase(int(crowd), int(seed), r.path, inst.truth, inst.t_plan, step, r.status))
    return out


def calibrate_cases(
    cases: Sequence[PathCase],
    targets: Mapping[int, float] = PAPER_ASTAR_S,
    v0_start: float = 0.3,
    tol: float = 1e-6,
    max_iter: int = 50,
    scenario: str = "",
) -> CalibrationFit:
    """Fit ``(v0, κ)`` on ready paths (see the module docstring); per-crowd means over ``cases``."""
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
    scenario: str = "case2",
    crowds: Sequence[int] = (30, 60, 100),
    seeds: Sequence[int] = DEV_SEEDS,
    targets: Mapping[int, float] = PAPER_ASTAR_S,
) -> CalibrationFit:
    """Plan A* on every (crowd, seed) of ``scenario`` and fit the ``robot-crowd`` constants."""
    return calibrate_cases(astar_cases(scenario, crowds, seeds), targets, scenario=scenario)


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: run :func:`calibrate` and print the fit (``--json``: as one JSON object)."""
    ap = argparse.ArgumentParser(prog="python -m rho_bench.evaluation.calibration", description=__doc__)
    ap.add_argument("--scenario", default="case2")
    ap.add_argument("--seeds", default="100-109", help="'100-109' or '100,101'")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    if "-" in args.seeds:
        a, b = args.seeds.split("-", 1)
        seeds = list(range(int(a), int(b) + 1))
    else:
        seeds = [int(x) for x in args.seeds.split(",")]
    fit = calibrate(args.scenario, seeds=seeds)
    if args.json:
        print(json.dumps(asdict(fit), indent=1))
    else:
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


if __name__ == "__main__":
    sys.exit(main())
