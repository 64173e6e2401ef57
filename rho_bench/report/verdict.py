"""The verdict on the paper's Case 2 claim, on the paper's own method (issue 20).

The comparisons that decide whether RHO beats the benchmarks, each on one yardstick
(``robot-crowd``: the nine-cell fit) and one Case 2 room, per crowd size:

- **the oracle**: ``rho`` (Algorithm 2 as printed, random initial waypoints), its warm-start variant
  ``rho-warm`` and ``rho-guided`` (ours), each on the ground truth at planning time, against CG1 on the
  truth; the planners' parameters are those the development-seed rule chose on the truth;
- **the frameworks**: each RHO form on PPUM as printed (``ppum``) and on the fusion the development
  seeds chose (``ppum-chosen``), against A*, CG1 + OLM and CG2 + PUM.

For every comparison: the pairs (seeds where both reached), both mean travel times ± 95 % CI over
seeds, T_s as the paper computes it (a ratio of mean travel times, (T̄_ben − T̄_RHO) / T̄_ben) and the
paired per-seed mean T_s ± 95 % CI, the share of seeds on which RHO was faster, the plans that did
not reach, RHO's mean sub-problem solves per plan, and the paper's T_s where the paper has one. CIs
are over seeds and are not corrected for multiple comparisons.

:func:`oracle_seeds` lists the per-seed evidence of the headline comparison: both travel times, both
lengths, and how far CG1's path strays from the straight start–goal line (its detour, m) against the
look-ahead ``d_l`` RHO planned with — a detour longer than the horizon is one no sub-problem sees.
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
import pandas as pd

from rho_bench.report.paper import CASE2_SCENARIO, TABLE_II_TS
from rho_bench.report.provenance import source_of
from rho_bench.report.stats import fmt_ci, mean_ci
from rho_bench.report.table_kit import memory_text, yardstick_note
from rho_bench.report.tables import Table, run_options
from solvers import DEFAULT_BACKEND

__all__ = [
    "YARDSTICK",
    "ORACLE",
    "FRAMEWORKS",
    "ORACLE_TITLE",
    "FRAMEWORKS_TITLE",
    "verdict_rows",
    "verdict_tables",
    "comparison",
    "oracle_seeds",
    "sensitivity_table",
    "pair_label",
]

#: Yardstick of every verdict table.
YARDSTICK = "robot-crowd"
#: (RHO, benchmark) pairs as (planner, memory): the oracle rows.
ORACLE: tuple[tuple[tuple[str, str], tuple[str, str]], ...] = tuple(
    ((rho, "truth"), ("cg1", "truth")) for rho in ("rho", "rho-warm", "rho-guided")
)
#: The framework rows.
FRAMEWORKS: tuple[tuple[tuple[str, str], tuple[str, str]], ...] = tuple(
    ((rho, mem), bench)
    for rho in ("rho", "rho-warm")
    for mem in ("ppum", "ppum-chosen")
    for bench in (("astar", "truth"), ("cg1", "olm"), ("cg2", "pum"))
)


#: Titles of the two comparison tables (the findings name the table they come from).
ORACLE_TITLE = f"The oracle: RHO forms vs CG1, all on the truth at planning time ({YARDSTICK})"
FRAMEWORKS_TITLE = (
    "The frameworks: RHO on PPUM (as printed, and the chosen fusion) vs A*, CG1 + OLM, CG2 + PUM "
    f"({YARDSTICK})"
)


def pair_label(pm: tuple[str, str]) -> str:
    """The label of a (planner, memory) pair: ``rho+ppum``; A* reads no memory: ``astar``."""
    return _label(pm)


def _label(pm: tuple[str, str]) -> str:
    planner, memory = pm
    return planner if planner == "astar" else f"{planner}+{memory}"


def verdict_rows(df: pd.DataFrame) -> pd.DataFrame:
    """The rows every verdict comparison reads: Case 2, yardstick robot-crowd, default back-end."""
    return _rows(df)


def _rows(df: pd.DataFrame) -> pd.DataFrame:
    need = {"planner", "memory", "crowd", "seed", "travel_time_s", "status", "yardstick", "scenario"}
    if not len(df) or not need <= set(df.columns):
        return df.iloc[0:0]
    r = df[
        (df["yardstick"] == YARDSTICK) & df["scenario"].astype(str).eq(CASE2_SCENARIO) & df["planner"].notna()
    ]
    if "backend" in r:  # one back-end per RHO row: the default
        r = r[r["backend"].isna() | r["backend"].eq(DEFAULT_BACKEND)]
    return r


def _one(rows: pd.DataFrame, pm: tuple[str, str], crowd: int) -> pd.DataFrame:
    planner, memory = pm
    g = rows[(rows["planner"] == planner) & (rows["crowd"] == crowd)]
    if planner != "astar":  # A* reads no memory: any row of it
        g = g[g["memory"] == memory]
    return g.drop_duplicates("seed").set_index("seed")


def comparison(
    rows: pd.DataFrame, rho: tuple[str, str], bench: tuple[str, str], crowd: int
) -> dict[str, Any]:
    """One comparison at one crowd (see the module docstring); empty if either side has no rows."""
    a, b = _one(rows, rho, crowd), _one(rows, bench, crowd)
    if not len(a) or not len(b):
        return {}
    seeds = sorted(set(a.index) & set(b.index))
    ok = [s for s in seeds if a.at[s, "status"] == "reached" and b.at[s, "status"] == "reached"]
    ta = a.loc[ok, "travel_time_s"].to_numpy(float)
    tb = b.loc[ok, "travel_time_s"].to_numpy(float)
    solves = pd.to_numeric(a.get("subproblem_solves"), errors="coerce") if "subproblem_solves" in a else None
    out: dict[str, Any] = {
        "rho": _label(rho), "benchmark": _label(bench), "crowd": crowd, "pairs": len(ok),
        "rho_not_reached": int((a.loc[seeds, "status"] != "reached").sum()),
        "bench_not_reached": int((b.loc[seeds, "status"] != "reached").sum()),
        "t_rho": mean_ci(ta), "t_bench": mean_ci(tb),
        "ts_ratio": (tb.mean() - ta.mean()) / tb.mean() if len(ok) else math.nan,
        "ts_paired": mean_ci((tb - ta) / tb) if len(ok) else (math.nan, math.nan, 0),
        "ts_per_seed": ((tb - ta) / tb).tolist() if len(ok) else [],
        "seeds": ok,
        "wins": float(np.mean(ta < tb)) if len(ok) else math.nan,
        "solves": float(solves.mean()) if solves is not None and solves.notna().any() else math.nan,
    }  # fmt: skip
    return out


def _paper_ts(rho: tuple[str, str], bench: tuple[str, str], crowd: int) -> float:
    if rho[0] != "rho" or rho[1] == "truth":
        return math.nan
    return TABLE_II_TS.get(bench[0], {}).get(crowd, math.nan)


def _table(rows: pd.DataFrame, pairs, title: str, note: str) -> Table | None:
    recs = []
    for crowd in sorted(rows["crowd"].dropna().unique()):
        for rho, bench in pairs:
            c = comparison(rows, rho, bench, int(crowd))
            if not c:
                continue
            p = _paper_ts(rho, bench, int(crowd))
            recs.append({
                "crowd": int(crowd), "RHO": c["rho"], "benchmark": c["benchmark"], "pairs": c["pairs"],
                "RHO T (s)": fmt_ci(c["t_rho"][0], c["t_rho"][1], 1),
                "benchmark T (s)": fmt_ci(c["t_bench"][0], c["t_bench"][1], 1),
                "T_s ratio of means %": fmt_ci(c["ts_ratio"], math.nan, 1, 100),
                "T_s paired %": fmt_ci(c["ts_paired"][0], c["ts_paired"][1], 1, 100),
                "RHO faster %": fmt_ci(c["wins"], math.nan, 0, 100),
                "not reached (RHO / bench)": f"{c['rho_not_reached']} / {c['bench_not_reached']}",
                "RHO solves / plan": fmt_ci(c["solves"], math.nan, 0),
                "paper T_s %": fmt_ci(p, math.nan, 1, 100),
            })  # fmt: skip
    if not recs:
        return None
    mems = sorted({m for pair in pairs for _, m in pair if m != "truth" and (rows["memory"] == m).any()})
    said = "; ".join(f"{m} = {memory_text(m)}" for m in mems)
    extra = f" {yardstick_note(YARDSTICK)}" + (
        f" Memories: {said}; truth = {memory_text('truth')}." if said else ""
    )
    return Table(title, pd.DataFrame(recs), note + extra, source_of(rows))


def verdict_sentences(rows: pd.DataFrame, pairs, crowds: list[int]) -> str:
    """One generated sentence per comparison of ``pairs`` at each crowd: faster or slower by the
    paper's estimator, the paired mean with its CI, and whether that CI excludes 0."""
    out = []
    for rho, bench in pairs:
        parts = []
        for crowd in crowds:
            c = comparison(rows, rho, bench, crowd)
            if not c or not c["pairs"]:
                continue
            m, h, n = c["ts_paired"]
            word = "faster" if c["ts_ratio"] > 0 else "slower"
            sure = ("the uncorrected 95 % CI excludes 0" if math.isfinite(h) and abs(m) > h
                    else "the uncorrected 95 % CI includes 0")  # fmt: skip
            parts.append(f"at crowd {crowd} {abs(100 * c['ts_ratio']):.1f} % {word} (paired "
                         f"{100 * m:+.1f} ± {100 * h:.1f} %, {n} seeds; {sure})")  # fmt: skip
        if parts:
            out.append(f"{_label(rho)} against {_label(bench)}: " + "; ".join(parts) + ".")
    return " ".join(out)


def _max_detour(path_json: Any, start: np.ndarray, goal: np.ndarray) -> float:
    """Largest distance (m) of a stored path's vertices from the straight start–goal line."""
    try:
        p = np.asarray(json.loads(path_json), dtype=float)
    except (TypeError, ValueError):
        return math.nan
    if p.ndim != 2 or len(p) < 2:
        return math.nan
    d = goal - start
    n = np.array([-d[1], d[0]]) / np.linalg.norm(d)
    return float(np.abs((p - start) @ n).max())


def _t(g: pd.DataFrame, seed: int) -> str:
    """A reached plan's travel time (s); ``–`` for a plan that did not reach (its time is partial)."""
    if seed not in g.index or g.at[seed, "status"] != "reached":
        return "–"
    return f"{g.at[seed, 'travel_time_s']:.1f}"


def _dt(a: pd.DataFrame, b: pd.DataFrame, seed: int) -> str:
    if _t(a, seed) == "–" or _t(b, seed) == "–":
        return "–"
    return f"{a.at[seed, 'travel_time_s'] - b.at[seed, 'travel_time_s']:+.1f}"


def oracle_seeds(df: pd.DataFrame, crowd: int = 100) -> Table | None:
    """Per seed, ``rho+truth`` and ``rho-warm+truth`` against ``cg1+truth`` at ``crowd``: the evidence."""
    rows = _rows(df)
    if not len(rows):
        return None
    r, w, c = (_one(rows, pm, crowd) for pm in (("rho", "truth"), ("rho-warm", "truth"), ("cg1", "truth")))
    if not len(r) or not len(c):
        return None
    has_paths = "path" in r.columns and "path" in c.columns  # a results.csv export drops the paths
    recs = []
    for s in sorted(set(r.index) & set(c.index)):
        pr = json.loads(r.at[s, "path"]) if has_paths else [[math.nan] * 2]
        start, goal = np.asarray(pr[0], float), np.asarray(pr[-1], float)
        d_l = run_options(r.at[s, "options"]).get("d_l", math.nan)
        rec = {
            "seed": int(s), "rho status": r.at[s, "status"],
            "rho T (s)": _t(r, s),
            "rho-warm T (s)": _t(w, s),
            "cg1 T (s)": _t(c, s),
            "rho − cg1 (s)": _dt(r, c, s),
            "rho length (m)": f"{r.at[s, 'path_length_m']:.1f}",
            "cg1 length (m)": f"{c.at[s, 'path_length_m']:.1f}",
            "rho detour (m)": f"{_max_detour(r.at[s, 'path'], start, goal):.1f}" if has_paths else "–",
            "cg1 detour (m)": f"{_max_detour(c.at[s, 'path'], start, goal):.1f}" if has_paths else "–",
            "rho d_l (m)": f"{float(d_l):g}" if isinstance(d_l, int | float) else "–",
        }  # fmt: skip
        recs.append(rec)
    return Table(
        f"Per seed at crowd {crowd}, on the truth ({YARDSTICK}): the paper's RHO, its warm-start variant "
        "and CG1",
        pd.DataFrame(recs),
        "Detour: the largest distance of the path from the straight start–goal line. Where CG1's detour "
        "is far longer than RHO's look-ahead d_l, no sub-problem of RHO can see the way round. – : the plan "
        "did not reach (its status says why), so its travel time is not comparable.",
        source_of(rows[rows["crowd"] == crowd]),
    )


def verdict_tables(df: pd.DataFrame) -> list[Table]:
    """The oracle and framework comparisons (see the module docstring), their sensitivity to the
    yardstick and the per-seed evidence, per experiment (one parameter set per planner and memory)."""
    rows = _rows(df)
    if not len(rows):
        return []
    if "experiment" in rows and rows["experiment"].nunique() > 1:
        out = []
        for exp, g in rows.groupby("experiment", sort=True):
            for t in verdict_tables(g):
                out.append(Table(f"{exp}: {t.title}", t.frame, t.note, t.source))
        return out
    out = []
    crowds = [int(c) for c in sorted(rows["crowd"].dropna().unique())]
    t = _table(
        rows,
        ORACLE,
        ORACLE_TITLE,
        "rho is Algorithm 2 as printed (random initial waypoints); rho-warm and rho-guided are ours. "
        + verdict_sentences(rows, ORACLE[:2], crowds),
    )
    if t is not None:
        out.append(t)
    t = _table(
        rows,
        FRAMEWORKS,
        FRAMEWORKS_TITLE,
        "The paper's T_s (Table II) is its RHO + PPUM against each benchmark on its own memory. "
        + verdict_sentences(
            rows, [p for p in FRAMEWORKS if p[0] in (("rho", "ppum"), ("rho", "ppum-chosen"))], crowds
        ),
    )
    if t is not None:
        out.append(t)
    for t in (sensitivity_table(df), oracle_seeds(df)):
        if t is not None:
            out.append(t)
    return out


def sensitivity_table(df: pd.DataFrame) -> Table | None:
    """T_s (paired per-seed mean) of ``rho`` under the A*-only fit, the nine-cell fit and the bounds of
    the nine-cell fit's 95 % confidence region, re-weighing each stored run's corridor
    (:func:`rho_bench.evaluation.calibration.ts_sensitivity`)."""
    from rho_bench.evaluation.calibration import ts_sensitivity

    rows = _rows(df)
    if not len(rows) or "corridor_load" not in rows:
        return None
    recs = []
    blocks = (
        (("rho", "truth"), [("cg1", "truth")]),
        (("rho", "ppum"), [("astar", "truth"), ("cg1", "olm"), ("cg2", "pum")]),
    )
    for rho, benches in blocks:
        runs = []
        for pm in (rho, *benches):
            for crowd in sorted(rows["crowd"].dropna().unique()):
                g = _one(rows, pm, int(crowd)).reset_index()
                for r in g.to_dict("records"):
                    runs.append({**r, "planner": _label(pm)})
        try:
            res = ts_sensitivity(runs, rho=_label(rho))
        except ValueError:
            continue
        for x in res:
            recs.append({
                "RHO": _label(rho), "benchmark": x["benchmark"], "crowd": x["crowd"], "pairs": x["pairs"],
                "T_s A*-only fit %": fmt_ci(x["ts_astar_only"], math.nan, 1, 100),
                "T_s nine-cell fit %": fmt_ci(x["ts_nine_cell"], math.nan, 1, 100),
                "95 % region of the fit %": f"{100 * x['ts_low']:.1f} … {100 * x['ts_high']:.1f}",
            })  # fmt: skip
    if not recs:
        return None
    return Table(
        "How T_s moves with the yardstick's calibration (paired per-seed mean T_s)",
        pd.DataFrame(recs),
        "robot-crowd is fitted on the nine benchmark cells of the paper's Table II (RHO held out); "
        "the A*-only fit was the previous yardstick (rho_bench/evaluation/calibration.py).",
        source_of(rows),
    )
