"""The nine-cell record: every form variant's reading at its fixed point, and its refit.

:func:`record_cells` reads the cells at each variant's fixed point in ``v0`` (:func:`read_fixed_point`)
and returns the record the command writes (``--out``); :func:`fit_record` fits every form on a record
and applies the rule; :func:`nine_cell_fit` refits the frozen one (:data:`CELLS_FILE`).
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rho_bench.evaluation.calibration_data import (
    FEATURES,
    PAPER_RHO_30_S,
    PAPER_TABLE_II,
    CorridorReader,
    PathCase,
    cell_features,
    cell_keys,
    log_progress,
    paper_targets,
    straight_line_m,
)
from rho_bench.evaluation.calibration_forms import (
    COLUMNS,
    FORMS,
    LEVEL,
    NineCellFit,
    astar_only_fit,
    choose_form,
    design_matrix,
    fit_form,
    least_squares,
)
from rho_bench.evaluation.yardsticks import CALIBRATION_SCENARIO

__all__ = [
    "CELLS_FILE",
    "Reading",
    "read_fixed_point",
    "record_cells",
    "fit_record",
    "load_record",
    "nine_cell_fit",
]

#: The frozen record of the nine-cell calibration (``--out`` of the command).
CELLS_FILE: Path = Path(__file__).with_name("robot_crowd_cells.json")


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
    cols = COLUMNS[variant]
    seen: dict[float, tuple[float, NDArray[np.float64], NDArray[np.float64]]] = {}

    def read(v: float) -> float:
        keys, F, runs = cell_features(readers, v)
        a = float(least_squares(design_matrix(F, cols), paper_targets(keys))[cols.index("length_m")])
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
    progress: Callable[[str], None] | None = log_progress,
) -> dict[str, Any]:
    """Read every form variant at its fixed point: the record :func:`fit_record` refits.

    ``astar_only_v0`` (m/s): also read the cells at the A*-only fit's speed (to score that fit on them).
    """
    readers = [CorridorReader(c) for c in cases]
    keys = cell_keys(cases)
    variants: dict[str, Any] = {}
    start = v0_start
    for v in COLUMNS:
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
    chosen, reason = choose_form(fits, PAPER_RHO_30_S)
    astar_pred: list[float] = []
    if "astar_only" in record:
        F = np.asarray(record["astar_only"]["features"], dtype=float)
        astar_pred = [float(x) for x in astar_only_fit().time(F)]
    return NineCellFit(chosen, reason, fits, cells, [float(x) for x in T], L0, astar_pred)


def load_record(path: str | Path = CELLS_FILE) -> dict[str, Any]:
    """A record written by the command (``--out``)."""
    with open(path, encoding="utf-8") as fh:
        return json.load(fh)


@lru_cache(maxsize=1)
def nine_cell_fit() -> NineCellFit:
    """The frozen record (:data:`CELLS_FILE`) refitted: what ``robot-crowd``'s constants come from."""
    return fit_record(load_record(CELLS_FILE))
