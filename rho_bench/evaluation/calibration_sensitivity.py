"""Sensitivity of T_s to the yardstick: the A*-only fit, the nine-cell fit and its confidence region.

:func:`ts_sensitivity` re-weighs stored runs' corridors under each fit; :func:`paper_reading` reads
the paper's own Table II under them (the region: :mod:`rho_bench.evaluation.calibration`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import stats

from rho_bench.evaluation.calibration_data import PAPER_TABLE_II, ArrayLike1
from rho_bench.evaluation.calibration_forms import LEVEL, FormFit, NineCellFit, astar_only_fit
from rho_bench.evaluation.calibration_record import nine_cell_fit

__all__ = ["region_boundary", "run_time", "ts_sensitivity", "paper_reading"]


def region_boundary(fit: FormFit, level: float = LEVEL, n: int = 720) -> NDArray[np.float64]:
    """Points θ on the boundary of the fit's joint ``level`` confidence region, shape (m, k).

    ``(θ − θ̂)ᵀ C⁻¹ (θ − θ̂) = k F(k, dof; level)``, ``C`` the covariance
    (:mod:`rho_bench.evaluation.calibration`); ``n`` angles on a 2-D boundary, about ``n`` points on a
    3-D one (a Fibonacci sphere). Points outside the physical range (1/v0 <= 0 or a negative load,
    delay coefficient) are left out.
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
    a_fit = astar_only_fit()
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
        "astar_only": astar_only_fit().t_free_s,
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
