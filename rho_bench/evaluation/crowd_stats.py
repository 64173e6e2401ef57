"""How crowded a planning instance is: area above density thresholds, peak, density on the direct line.

``python -m rho_bench.evaluation.crowd_stats --scenario case2 case2-roaming --crowd 30 60 100 --seeds 0-4``
prints one row per (scenario, crowd) with the means over the seeds (``--json`` for every instance).
Everything is read from the ground truth (:func:`~rho_bench.worlds.truth.truth_function`, σ = 0.5 m,
people/m²) at the planning time, on the scenario's grid (the whole room, obstacles included).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence

import numpy as np

from rho_bench.evaluation.travel_time import corridor_density, cut_path
from rho_bench.worlds.instances import Instance, make_instance
from rho_bench.worlds.scenario import list_scenarios, load_scenario

__all__ = ["THRESHOLDS", "density_statistics", "crowd_table", "main"]

#: Density thresholds (people/m²) of the area fractions.
THRESHOLDS: tuple[float, ...] = (0.5, 1.0, 2.0)


def density_statistics(inst: Instance, t: float | None = None) -> dict[str, float]:
    """Crowding of one instance at time ``t`` (s; default its planning time).

    Returns
    -------
    dict
        ``frac_above_<x>``: fraction of the grid's area (the room) whose density exceeds ``x``
        people/m², for ``x`` in :data:`THRESHOLDS`; ``area_above_1.5_m2``: that area (m²) above
        1.5 people/m²; ``peak``: the largest cell density (people/m²); ``line_mean``: the mean density
        (people/m²) of the 1 m corridor along the straight start–goal segment (the travel-time
        estimator's corridor, pieces of ≤ 1 m, length-weighted); ``line_peak``: its densest piece.
    """
    tt = float(inst.t_plan if t is None else t)
    dm = inst.truth(tt)
    v = dm.values
    out: dict[str, float] = {f"frac_above_{x:g}": float(np.mean(v > x)) for x in THRESHOLDS}
    out["area_above_1.5_m2"] = float(np.sum(v > 1.5) * inst.grid.cell_area)
    out["peak"] = float(v.max())
    a, b = cut_path(np.vstack([inst.start, inst.goal]), 1.0)
    rho = corridor_density(a, b, dm, 1.0, 0.1)
    ell = np.linalg.norm(b - a, axis=1)
    out["line_mean"] = float(np.sum(rho * ell) / np.sum(ell))
    out["line_peak"] = float(rho.max())
    return out


def crowd_table(
    scenarios: Sequence[str], crowds: Sequence[int], seeds: Sequence[int]
) -> list[dict[str, object]]:
    """One record per (scenario, crowd, seed): :func:`density_statistics` at the planning time."""
    rows: list[dict[str, object]] = []
    for scn in scenarios:
        for crowd in crowds:
            for seed in seeds:
                inst = make_instance(scn, int(seed), crowd=int(crowd), memory="truth")
                rows.append(
                    {"scenario": scn, "crowd": int(crowd), "seed": int(seed), **density_statistics(inst)}
                )
    return rows


def _seeds(text: str) -> list[int]:
    if "-" in text:
        a, b = text.split("-", 1)
        return list(range(int(a), int(b) + 1))
    return [int(x) for x in text.split(",")]


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: print the means over seeds per (scenario, crowd) as a Markdown table."""
    ap = argparse.ArgumentParser(prog="python -m rho_bench.evaluation.crowd_stats", description=__doc__)
    ap.add_argument(
        "--scenario", nargs="+", default=None, help="default: the built-in scenarios whose crowd size is set"
    )
    ap.add_argument("--crowd", nargs="+", type=int, default=[30, 60, 100])
    ap.add_argument("--seeds", default="0-4", help="'0-4' or '0,3,7'")
    ap.add_argument("--json", action="store_true", help="every instance as JSON lines")
    args = ap.parse_args(argv)
    scenarios = args.scenario or [
        n for n in list_scenarios() if (r := load_scenario(n).roam) is not None and r.count_choices
    ]
    rows = crowd_table(scenarios, args.crowd, _seeds(args.seeds))
    if args.json:
        for r in rows:
            print(json.dumps(r))
        return 0
    keys = [f"frac_above_{x:g}" for x in THRESHOLDS] + ["area_above_1.5_m2", "peak", "line_mean", "line_peak"]
    print("| scenario | crowd | " + " | ".join(keys) + " |")
    print("|---|---|" + "---|" * len(keys))
    for scn in args.scenario:
        for crowd in args.crowd:
            sel = [r for r in rows if r["scenario"] == scn and r["crowd"] == crowd]
            cells = []
            for k in keys:
                vals = np.array([float(r[k]) for r in sel])  # type: ignore[arg-type]
                cells.append(f"{vals.mean():.3f} ({vals.min():.2f}–{vals.max():.2f})")
            print(f"| {scn} | {crowd} | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
