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
from typing import TypeVar

import pandas as pd

from rho_bench.experiments.store import read_results
from rho_bench.report.tables import run_options

__all__ = [
    "Candidate",
    "JointCandidate",
    "PARAMETERS",
    "select",
    "select_all",
    "select_joint",
    "on_edge",
    "select_fidelity",
]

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


#: A candidate of either rule (:class:`Candidate`, :class:`JointCandidate`).
C = TypeVar("C", "Candidate", "JointCandidate")


def _tied(cands: list[C]) -> list[C]:
    """Rules 1–3 up to the tie-break: the admissible candidates (if none, those with the most plans
    reached) whose mean travel time is within 1 % of the lowest."""
    pool = [c for c in cands if c.admissible]
    if not pool:
        most = max(c.reached for c in cands)
        pool = [c for c in cands if c.reached == most]
    pool = [c for c in pool if math.isfinite(c.mean_travel_time_s)] or pool
    best = min(c.mean_travel_time_s for c in pool)
    return [c for c in pool if c.mean_travel_time_s <= best * 1.01]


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
    tied = _tied(cands)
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


@dataclass(frozen=True)
class JointCandidate:
    """One candidate setting of several options (e.g. α and the horizon) and its development score.

    Attributes
    ----------
    values : dict of str to float
    plans, reached : int
    mean_travel_time_s : float
        Over the reached plans (s); NaN if none reached.
    mean_solves : float
        Mean sub-problem solves per plan (the cost in solves); NaN where rows carry none.
    admissible : bool
    """

    values: dict[str, float]
    plans: int
    reached: int
    mean_travel_time_s: float
    mean_solves: float
    admissible: bool


def select_joint(
    rows: pd.DataFrame,
    planner: str,
    memory: str,
    keys: tuple[str, ...],
    defaults: dict[str, float],
    tie_keys: tuple[str, ...] = (),
) -> tuple[dict[str, float], list[JointCandidate]]:
    """The rule of ``case2-fidelity-dev.toml`` for one planner on one memory, over a joint grid.

    Rules 1–2 as :func:`select`; rule 3: candidates within 1 % of the lowest mean are tied, and the
    tie goes to the fewest mean sub-problem solves, then to the values nearest (log scale, summed over
    ``tie_keys``, default ``keys``) to ``defaults``.

    Parameters
    ----------
    rows : pandas.DataFrame
        Development rows (``planner``, ``memory``, ``options``, ``status``, ``travel_time_s``, and
        ``subproblem_solves`` where the planner reports it).
    planner, memory : str
    keys : tuple of str
        The options that make a candidate (missing in a row: the planner's default, taken from
        ``defaults``).
    defaults : dict
        The previous default of every key (> 0), for ties and for rows that leave a key out.

    Raises
    ------
    ValueError
        If the store holds no rows of ``planner`` on ``memory``.
    """
    sub = rows[(rows["planner"] == planner) & (rows["memory"] == memory)].copy()
    if sub.empty:
        raise ValueError(f"selection: no {planner!r} rows on memory {memory!r} in the store")
    opts = [run_options(o) for o in sub["options"]]
    for k in keys:
        sub[f"_{k}"] = [float(o.get(k, defaults[k])) for o in opts]
    cols = [f"_{k}" for k in keys]
    cands: list[JointCandidate] = []
    for vals, g in sub.groupby(cols):
        vals = vals if isinstance(vals, tuple) else (vals,)
        ok = g["status"] == "reached"
        mean = float(g.loc[ok, "travel_time_s"].mean()) if ok.any() else float("nan")
        solves = (
            float(pd.to_numeric(g["subproblem_solves"], errors="coerce").mean())
            if "subproblem_solves" in g
            else float("nan")
        )
        allowed = math.ceil(0.01 * len(g))
        cands.append(JointCandidate(dict(zip(keys, map(float, vals), strict=True)), len(g), int(ok.sum()),
                                    mean, solves, len(g) - int(ok.sum()) <= allowed))  # fmt: skip
    tied = _tied(cands)
    near = tie_keys or keys

    def tie(c: JointCandidate) -> tuple[float, float, float]:
        solves = c.mean_solves if math.isfinite(c.mean_solves) else 0.0
        dist = sum(abs(math.log(c.values[k] / defaults[k])) for k in near)
        return (solves, dist, c.mean_travel_time_s)

    chosen = min(tied, key=tie)
    return chosen.values, sorted(cands, key=lambda c: tuple(c.values[k] for k in keys))


def on_edge(chosen: dict[str, float], candidates: list[JointCandidate], key: str) -> str | None:
    """``"low"`` / ``"high"`` if ``chosen[key]`` is the grid's smallest / largest value of ``key``
    (the rule then extends the grid past that edge), else None."""
    vals = sorted({c.values[key] for c in candidates})
    if len(vals) < 2:
        return None
    if chosen[key] == vals[0]:
        return "low"
    if chosen[key] == vals[-1]:
        return "high"
    return None


#: Memories ``rho`` plans on in Cases 2–3, each with its own parameters (``case2-fidelity-dev.toml``).
FIDELITY_MEMORIES: tuple[str, ...] = ("truth", "ppum", "ppum-chosen")
#: (planner, memory) of the baselines whose β the fidelity rule chooses.
FIDELITY_BASELINES: tuple[tuple[str, str], ...] = (("cg1", "olm"), ("cg1", "truth"), ("cg2", "pum"))
#: Previous defaults (ties): α, d_l (m), K, β.
FIDELITY_DEFAULTS: dict[str, float] = {"alpha": 0.3, "d_l": 5.0, "init_samples": 4.0, "beta": 8.0}
#: K of stage 1.
STAGE1_K: float = 4.0


#: The smallest value each key can take: a winner there is on the domain's edge, not the grid's.
DOMAIN_MIN: dict[str, float] = {"init_samples": 1.0}


def _edges(chosen: dict[str, float], cands: list[JointCandidate]) -> dict[str, str]:
    """The grid edges the winner sits on (rule 4), leaving out the lower bounds of the domain."""
    return {
        k: e
        for k in chosen
        if (e := on_edge(chosen, cands, k)) is not None
        and not (e == "low" and chosen[k] <= DOMAIN_MIN.get(k, -1))
    }


def select_fidelity(rows: pd.DataFrame) -> dict[str, dict]:
    """The rule of ``case2-fidelity-dev.toml`` on a store of it: ``{"rho@truth": {...}, ...}``.

    Per memory of :data:`FIDELITY_MEMORIES`, stage 1 chooses ``rho``'s (α, d_l) among the rows with
    K = 4, stage 2 its K among the rows at stage 1's (α, d_l); per baseline, β. Each entry holds the
    chosen values, every candidate, and the grid edges the winner sits on (rule 4: extend the grid).
    """
    out: dict[str, dict] = {}
    opts = [run_options(o) for o in rows["options"]]
    rows = rows.assign(
        _k=[float(o.get("init_samples", STAGE1_K)) for o in opts],
        _alpha=[float(o.get("alpha", FIDELITY_DEFAULTS["alpha"])) for o in opts],
        _d_l=[float(o.get("d_l", FIDELITY_DEFAULTS["d_l"])) for o in opts],
    )
    for mem in FIDELITY_MEMORIES:
        r1 = rows[rows["_k"] == STAGE1_K]
        try:
            chosen, cands = select_joint(r1, "rho", mem, ("alpha", "d_l"), FIDELITY_DEFAULTS)
        except ValueError:
            continue
        entry = {"chosen": dict(chosen), "candidates": [asdict(c) for c in cands],
                 "edges": _edges(chosen, cands)}  # fmt: skip
        r2 = rows[(rows["_alpha"] == chosen["alpha"]) & (rows["_d_l"] == chosen["d_l"])]
        ks, kc = select_joint(r2, "rho", mem, ("init_samples",), FIDELITY_DEFAULTS)
        entry["chosen"]["init_samples"] = ks["init_samples"]
        entry["k_candidates"] = [asdict(c) for c in kc]
        entry["k_edges"] = _edges(ks, kc)
        out[f"rho@{mem}"] = entry
    for planner, mem in FIDELITY_BASELINES:
        try:
            chosen, cands = select_joint(rows, planner, mem, ("beta",), FIDELITY_DEFAULTS)
        except ValueError:
            continue
        out[f"{planner}@{mem}"] = {"chosen": chosen, "candidates": [asdict(c) for c in cands],
                                   "edges": _edges(chosen, cands)}  # fmt: skip
    return out


def _print_fidelity(res: dict[str, dict]) -> None:
    for key, r in res.items():
        chosen = ", ".join(f"{k} {v:g}" for k, v in r["chosen"].items())
        edges = r.get("edges", {}) | r.get("k_edges", {})
        print(
            f"{key}: chosen {chosen}"
            + (f"  (on the grid's edge: {edges}; rule 4 extends it)" if edges else "")
        )
        for c in r["candidates"] + r.get("k_candidates", []):
            vals = " ".join(f"{k}={v:g}" for k, v in c["values"].items())
            solves = f"  solves {c['mean_solves']:.0f}" if math.isfinite(c["mean_solves"]) else ""
            print(f"  {vals:<28} reached {c['reached']}/{c['plans']}  mean T {c['mean_travel_time_s']:.2f} s"
                  + solves + ("" if c["admissible"] else "  (not admissible)"))  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    """Print the candidates and the choice for a development store."""
    ap = argparse.ArgumentParser(
        prog="python -m rho_bench.report.selection", description=__doc__.split("\n")[0]
    )
    ap.add_argument("store", help="result store of the case2-dev experiment")
    ap.add_argument("--json", action="store_true", help="print JSON")
    ap.add_argument("--fidelity", action="store_true", help="the rule of case2-fidelity-dev.toml")
    a = ap.parse_args(argv)
    if a.fidelity:
        res = select_fidelity(read_results(a.store))
        if a.json:
            print(json.dumps(res, indent=1))
        else:
            _print_fidelity(res)
        return 0
    res = select_all(read_results(a.store))
    if a.json:
        print(json.dumps(res, indent=1))
        return 0
    for key, r in res.items():
        print(f"{key}: chosen {r['chosen']:g}")
        for c in r["candidates"]:
            print(
                f"  {c['value']:>6g}  reached {c['reached']}/{c['plans']}  "
                f"mean T {c['mean_travel_time_s']:.1f} s" + ("" if c["admissible"] else "  (not admissible)")
            )
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
