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

**Where the parts live** (each re-exported here, so ``from rho_bench.evaluation.calibration import
ts_sensitivity, nine_cell_fit, ...`` keeps working): :mod:`~rho_bench.evaluation.calibration_data`
(Table II, seeds, paths and their corridor reading), :mod:`~rho_bench.evaluation.calibration_astar`
(the A*-only fit), :mod:`~rho_bench.evaluation.calibration_forms` (the forms, their least squares
and rules R1–R5), :mod:`~rho_bench.evaluation.calibration_record` (the fixed point, the record and
its refit), :mod:`~rho_bench.evaluation.calibration_sensitivity` (T_s under the fits, the paper's
reading); this module holds the command.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path

from rho_bench.evaluation.calibration_astar import (
    CalibrationFit,
    astar_cases,
    calibrate,
    calibrate_cases,
    fit_linear,
    path_load,
)
from rho_bench.evaluation.calibration_data import (
    BENCHMARKS,
    DEV_SEEDS,
    FEATURES,
    PAPER_ASTAR_S,
    PAPER_RHO_30_S,
    PAPER_TABLE_II,
    POWERS,
    CorridorReader,
    PathCase,
    cell_features,
    log_progress,
    planner_cases,
    straight_line_m,
)
from rho_bench.evaluation.calibration_forms import FORMS, LEVEL, FormFit, NineCellFit, fit_form
from rho_bench.evaluation.calibration_record import (
    CELLS_FILE,
    Reading,
    fit_record,
    load_record,
    nine_cell_fit,
    read_fixed_point,
    record_cells,
)
from rho_bench.evaluation.calibration_sensitivity import (
    paper_reading,
    region_boundary,
    run_time,
    ts_sensitivity,
)
from rho_bench.evaluation.yardsticks import CALIBRATION_SCENARIO, ROBOT_CROWD_ASTAR_V0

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
            log_progress(
                f"planned {len(cases)} paths in {time.perf_counter() - t0:.0f} s; reading the corridors"
            )
            record = record_cells(cases, astar_only_v0=ROBOT_CROWD_ASTAR_V0, scenario=args.scenario)
            log_progress(f"done in {time.perf_counter() - t0:.0f} s")
            if args.out:
                Path(args.out).write_text(json.dumps(record, indent=1) + "\n", encoding="utf-8")
                log_progress(f"record written to {args.out}")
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
