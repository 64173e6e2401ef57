"""The rule that chooses α (RHO, RHO-guided) and β (CG1) on Case 2's development seeds.

The rule is written in ``rho_bench/experiments/builtin/case2-dev.toml`` (before any of its runs was
looked at) and applied here to a store of that experiment:

1. a candidate value is admissible if at most 1 % of its plans (rounded up) do not reach;
2. among admissible candidates (if none, those with the most plans reached) the lowest mean travel
   time over its reached plans wins;
3. candidates within 1 % of that mean are tied, and the tie goes to the value nearest on a log
   scale to the previous default.

``python -m rho_bench.report.selection STORE [--json]`` prints every candidate and the choice.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import asdict, dataclass

import pandas as pd

from rho_bench.experiments.store import read_results
from rho_bench.report.tables import run_options

__all__ = ["Candidate", "PARAMETERS", "select", "select_all"]

#: (planner, option, previous default) of every parameter the rule chooses.
PARAMETERS: tuple[tuple[str, str, float], ...] = (
    ("cg1", "beta", 2.0),
    ("rho", "alpha", 0.3),
    ("rho-guided", "alpha", 0.3),
)


@dataclass(frozen=True)
class Candidate:
    """One candidate value and its development-seed score.

    Attributes
    ----------
    value : float
    plans : int
    reached : int
    mean_travel_time_s : float
        Over the reached plans (s); NaN if none reached.
    admissible : bool
    """

    value: float
    plans: int
    reached: int
    mean_travel_time_s: float
    admissible: bool


def _option(options: object, key: str) -> float | None:
    v = run_options(options).get(key)
    return None if v is None else float(v)


def select(
    rows: pd.DataFrame, planner: str, option: str, default: float, where: dict[str, float] | None = None
) -> tuple[float, list[Candidate]]:
    """Apply the rule to the ``planner`` rows of a development store.

    Parameters
    ----------
    rows : pandas.DataFrame
        Rows of the ``case2-dev`` experiment (``planner``, ``options``, ``status``, ``travel_time_s``).
    planner, option : str
        The planner and the option the rule chooses (``"cg1"``, ``"beta"``).
    default : float
        The previous default (> 0), for ties.
    where : dict, optional
        Other options the rows must have (e.g. ``{"guide_beta": 8.0}``).

    Returns
    -------
    (float, list of Candidate)
        The chosen value and every candidate, in increasing value.

    Raises
    ------
    ValueError
        If the store holds no rows of ``planner`` with ``option`` set.
    """
    sub = rows[rows["planner"] == planner].copy()
    sub["_value"] = [_option(o, option) for o in sub["options"]]
    for key, want in (where or {}).items():
        sub = sub[[_option(o, key) == float(want) for o in sub["options"]]]
    sub = sub[sub["_value"].notna()]
    if sub.empty:
        raise ValueError(f"selection: no {planner!r} rows with option {option!r} in the store")
    cands: list[Candidate] = []
    for v, g in sub.groupby("_value"):
        ok = g["status"] == "reached"
        allowed = math.ceil(0.01 * len(g))
        mean = float(g.loc[ok, "travel_time_s"].mean()) if ok.any() else float("nan")
        cands.append(Candidate(float(v), len(g), int(ok.sum()), mean, len(g) - int(ok.sum()) <= allowed))
    pool = [c for c in cands if c.admissible]
    if not pool:
        most = max(c.reached for c in cands)
        pool = [c for c in cands if c.reached == most]
    pool = [c for c in pool if math.isfinite(c.mean_travel_time_s)] or pool
    best = min(c.mean_travel_time_s for c in pool)
    tied = [c for c in pool if c.mean_travel_time_s <= best * 1.01]
    chosen = min(tied, key=lambda c: (abs(math.log(c.value / default)), c.mean_travel_time_s))
    return chosen.value, sorted(cands, key=lambda c: c.value)


def select_all(rows: pd.DataFrame) -> dict[str, dict]:
    """The rule for every entry of :data:`PARAMETERS` present in ``rows``: ``{"planner.option":
    {"chosen": value, "candidates": [...]}}``."""
    out: dict[str, dict] = {}
    for planner, option, default in PARAMETERS:
        # stage 2: the guide route's beta_g is CG1's chosen beta
        where = None
        if planner == "rho-guided" and "cg1.beta" in out:
            where = {"guide_beta": out["cg1.beta"]["chosen"]}
        try:
            v, cands = select(rows, planner, option, default, where)
        except ValueError:
            continue
        out[f"{planner}.{option}"] = {"chosen": v, "candidates": [asdict(c) for c in cands], "where": where}
    return out


def main(argv: list[str] | None = None) -> int:
    """Print the candidates and the choice for a development store."""
    ap = argparse.ArgumentParser(
        prog="python -m rho_bench.report.selection", description=__doc__.split("\n")[0]
    )
    ap.add_argument("store", help="result store of the case2-dev experiment")
    ap.add_argument("--json", action="store_true", help="print JSON")
    a = ap.parse_args(argv)
    res = select_all(read_results(a.store))
    if a.json:
        print(json.dumps(res, indent=1))
        return 0
    for key, r in res.items():
        print(f"{key}: chosen {r['chosen']:g}")
        for c in r["candidates"]:
            print(
                f"  {c['value']:>6g}  reached {c['reached']}/{c['plans']}  "
                f"mean T {c['mean_travel_time_s']:.1f} s"
                + ("" if c["admissible"] else "  (not admissible)")
            )
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
