"""Report tables computed from the long-format result table.

Each builder returns a list of :class:`Table` (a one-line title and a DataFrame of display strings);
an empty list means the data is absent.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from rho_bench.report import paper
from rho_bench.report.fusion import table_i_fusion
from rho_bench.report.paper import CASE1_SCENARIOS
from rho_bench.report.stats import charged_times, fmt_ci, mean_ci, paired_ts, shifted_geometric_mean

__all__ = [
    "Table",
    "PLAN_TASKS",
    "plan_runs",
    "row_yardsticks",
    "UNNAMED_YARDSTICK",
    "run_overview",
    "solver_summary",
    "reference_rho",
    "table_i",
    "table_ii",
    "table_iii",
    "table_iv",
    "case3_crowd_met",
    "crowd_met",
    "run_options",
    "memory_tables",
    "real_olm_tables",
    "rmse_columns",
    "to_markdown",
    "benchmark_tables",
]

#: Tasks whose rows are plans.
PLAN_TASKS = ("plan", "random-map", "benchmark")
_PLANNER_ORDER = {"cg1": 0, "cg2": 1, "astar": 2, "rho": 3, "rho-warm": 4, "rho-guided": 5}
_MEMORY_ORDER = {"olm": 0, "pum": 1, "ppum": 2}


@dataclass
class Table:
    """A titled table of display strings."""

    title: str
    frame: pd.DataFrame
    note: str = ""
    """A plain sentence printed under the table (empty: none)."""


def to_markdown(frame: pd.DataFrame) -> str:
    """A GitHub pipe table of a DataFrame (its index dropped)."""
    cols = [str(c) for c in frame.columns]
    lines = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    for row in frame.itertuples(index=False):
        lines.append("| " + " | ".join(str(v).replace("|", "\\|") for v in row) + " |")
    return "\n".join(lines)


def _label_key(label: str) -> tuple[int, str]:
    return (_PLANNER_ORDER.get(label.split("/")[0].split("+")[0], 9), label)


#: The memory a planner's label leaves unsaid (its own in the planner registry, or none).
_OWN_MEMORY = {"rho": "ppum", "rho-warm": "ppum", "rho-guided": "ppum", "astar": "truth"}


def plan_runs(df: pd.DataFrame) -> pd.DataFrame:
    """Rows of plan runs (a planner set); a baseline's label names its memory (``cg1+olm``).

    CG1 and CG2 are one search on two memories, so their rows are told apart by memory; RHO's label
    names a memory only when it is not PPUM.
    """
    if not len(df) or "planner" not in df:
        return df.iloc[0:0]
    runs = df[df["planner"].notna() & df["task"].isin(PLAN_TASKS)]
    if "memory" not in runs or not len(runs):
        return runs
    mem = runs["memory"]
    named = mem.notna() & ~mem.isin(["map", "none"]) & (mem != runs["planner"].map(_OWN_MEMORY))
    runs = runs.copy()
    runs.loc[named, "label"] = runs.loc[named, "label"] + "+" + mem[named].astype(str)
    return runs


def run_overview(df: pd.DataFrame) -> list[Table]:
    """Runs per experiment and status."""
    if not len(df):
        return []
    counts = df.groupby(["experiment", "status"]).size().unstack(fill_value=0)
    counts = counts.reindex(sorted(counts.columns), axis=1)
    out = counts.reset_index()
    out.insert(1, "runs", counts.sum(axis=1).to_numpy())
    return [Table("Runs per experiment and status", out.astype(str))]


def _fmt(v: float, digits: int) -> str:
    return "–" if v is None or not math.isfinite(v) else f"{v:.{digits}f}"


def _success(g: pd.DataFrame) -> np.ndarray:
    return g["success"].fillna(False).astype(bool).to_numpy()


def _sgm(g: pd.DataFrame) -> float:
    return shifted_geometric_mean(charged_times(g["plan_time_s"], _success(g), g["time_limit_s"]))


def _group_name(experiment: str, scenario: object, crowd: object) -> str:
    s = f"{experiment} / {scenario}"
    if crowd is not None and not (isinstance(crowd, float) and math.isnan(crowd)):
        s += f" / crowd {int(crowd)}"
    return s


def solver_summary(df: pd.DataFrame) -> list[Table]:
    """Per planner/back-end: success rate, SGM plan time (normalised, failures charged the limit),
    mean eq. 31 cost, length and travel times over successful runs; one table per experiment, scenario
    and crowd size."""
    runs = plan_runs(df)
    tables: list[Table] = []
    if not len(runs):
        return tables
    keys = ["experiment", "scenario", "crowd"]
    for (exp, scen, crowd), g in runs.groupby(keys, dropna=False, sort=True):
        rows = []
        sgms = {label: _sgm(h) for label, h in g.groupby("label")}
        best = min((v for v in sgms.values() if math.isfinite(v)), default=math.nan)
        for label in sorted(sgms, key=_label_key):
            h = g[g["label"] == label]
            ok = _success(h)
            good = h[ok]
            rows.append(
                {
                    "solver": label,
                    "runs": len(h),
                    "success %": _fmt(100.0 * ok.mean(), 1),
                    "SGM plan time (s)": _fmt(sgms[label], 4),
                    "SGM normalised": _fmt(sgms[label] / best if best > 0 else math.nan, 2),
                    "eq. 31 cost": _fmt(good["eq31_cost"].mean(), 2),
                    "length (m)": _fmt(good["path_length_m"].mean(), 2),
                    "travel time (s)": _fmt(good["travel_time_s"].mean(), 2),
                    "closed loop (s)": _fmt(good["closed_loop_time_s"].mean(), 2),
                }
            )
        title = (
            f"Solvers on {_group_name(exp, scen, crowd)}: success, shifted geometric mean of plan time "
            f"(shift 10 ms, failures charged the time limit, best = 1.00), means over successful runs"
        )
        tables.append(Table(title, pd.DataFrame(rows)))
    return tables


def reference_rho(g: pd.DataFrame, planner: str = "rho") -> str | None:
    """The ``planner`` label (RHO's paper form, or ``rho-guided``) to compare against: most
    successes, then the lowest SGM plan time."""
    rho = g[g["planner"] == planner]
    if not len(rho):
        return None
    best = None
    for label, h in rho.groupby("label"):
        score = (-int(_success(h).sum()), _sgm(h), label)
        if best is None or score < best:
            best = score
    return None if best is None else str(best[2])


def _tt(h: pd.DataFrame, index: list[str]) -> pd.Series:
    """Travel time of successful runs (NaN otherwise), indexed for pairing."""
    t = h["travel_time_s"].astype(float).where(_success(h))
    return pd.Series(
        t.to_numpy(), index=pd.MultiIndex.from_frame(h[index]) if len(index) > 1 else h[index[0]]
    )


#: The yardstick name of Table II's closed-loop rows (ORCA replay, ``closed_loop_time_s``).
CLOSED_LOOP = "closed-loop"
#: The two forms of RHO each baseline is paired with in Table II.
RHO_FORMS = ("rho", "rho-guided")

#: The yardstick of a row that names none: rows written before the yardstick was a run option were
#: all scored with the Weidmann speed-density curve.
UNNAMED_YARDSTICK = "weidmann"


def row_yardsticks(runs: pd.DataFrame) -> pd.Series:
    """Each row's yardstick name (column ``yardstick``), :data:`UNNAMED_YARDSTICK` where it names none."""
    if "yardstick" not in runs:
        return pd.Series(UNNAMED_YARDSTICK, runs.index)
    return runs["yardstick"].fillna(UNNAMED_YARDSTICK)


def _case2_by_yardstick(runs: pd.DataFrame) -> pd.DataFrame:
    """Case 2 plan rows, one per (scenario, yardstick, label, crowd, seed), with the closed loop as a
    third yardstick (its arrival time as ``travel_time_s``; a plan that did not arrive counts as failed)."""
    yard = row_yardsticks(runs)
    runs = runs.assign(yardstick=yard)
    parts = [runs]
    if "closed_loop_time_s" in runs:
        opts = runs["options"] if "options" in runs else [None] * len(runs)
        ran = [run_options(o).get("closed_loop", True) is not False for o in opts]
        cl = runs[np.asarray(ran, dtype=bool)].copy()
        if len(cl) and cl["closed_loop_time_s"].notna().any():
            cl["travel_time_s"] = cl["closed_loop_time_s"].astype(float)
            cl["success"] = cl["success"].fillna(False).astype(bool) & cl["travel_time_s"].notna()
            cl["yardstick"] = CLOSED_LOOP
            parts.append(cl)
    out = pd.concat(parts, ignore_index=True)
    # the same plan stored by two blocks (A* on its own memory and on the truth) counts once
    return out.drop_duplicates(["scenario", "yardstick", "label", "crowd", "seed"], keep="first")


def run_options(o: object) -> dict:
    """A stored row's ``options`` (a JSON object string, a dict, or empty) as a dict."""
    if isinstance(o, dict):
        return o
    if isinstance(o, str) and o:
        try:
            d = json.loads(o)
        except ValueError:
            return {}
        return d if isinstance(d, dict) else {}
    return {}


def table_ii(df: pd.DataFrame) -> list[Table]:
    """Paper Table II (Case 2): mean travel time ± 95 % CI per planner and crowd, paired T_s.

    One table per Case 2 room (``case2``, ``case2-roaming``) and yardstick (column ``yardstick``;
    rows without one were scored with ``weidmann``; ``closed-loop`` is the ORCA replay of the same
    plans). T_s pairs, per seed, each baseline with the label of each RHO form (the paper's ``rho``
    and ``rho-guided``) that succeeded most (ties: fastest), among its rows on PPUM; a baseline on
    another memory (``cg1+truth``) pairs with that RHO label on the same memory when there is one.
    ``wins`` is the share of paired seeds on which RHO was faster. The last table of a room carries
    one sentence on which comparisons keep their sign under every yardstick.
    """
    runs = plan_runs(df)
    if not len(runs):
        return []
    runs = runs[runs["scenario"].astype(str).str.startswith(paper.CASE2_PREFIX)]
    if not len(runs) or runs["travel_time_s"].notna().sum() == 0:
        return []
    runs = _case2_by_yardstick(runs)
    tables = []
    for scenario, gs in runs.groupby("scenario", sort=True):
        signs: dict[tuple[str, str], set[str]] = {}
        ysticks = sorted(gs["yardstick"].unique())
        for ystick in ysticks:
            tables += _table_ii_one(gs[gs["yardstick"] == ystick], str(scenario), str(ystick), signs)
        if tables and len(ysticks) > 1:
            tables[-1].note = _sign_sentence(signs, ysticks)
    return tables


def _sign_sentence(signs: dict[tuple[str, str], set[str]], ysticks: list[str]) -> str:
    """One sentence: which (RHO form, baseline) comparisons keep one sign under every yardstick."""
    held, mixed = [], []
    for (form, base), s in sorted(signs.items()):
        if len(s) == 1 and "tie" not in s:
            held.append(f"{form} {next(iter(s))} than {base}")
        else:
            mixed.append(f"{form} vs {base}")
    head = (
        f"Under all {len(ysticks)} yardsticks ({', '.join(ysticks)}), with every crowd size's 95 % CI "
        f"of T_s on one side of 0: " + ("; ".join(held) if held else "no comparison")
    )
    tail = ". A CI across 0 or a change of sign under some yardstick or crowd: " + "; ".join(mixed)
    return head + (tail if mixed else "") + "."


def _table_ii_one(
    runs: pd.DataFrame, scenario: str, yardstick: str, signs: dict[tuple[str, str], set[str]]
) -> list[Table]:
    crowds = sorted(int(c) for c in runs["crowd"].dropna().unique())
    own = runs[~runs["label"].str.contains("+", regex=False)]
    refs = {form: reference_rho(own, form) for form in RHO_FORMS}
    labels = sorted(runs["label"].unique(), key=_label_key)
    rows = []
    for label in labels:
        planner = label.split("/")[0].split("+")[0]
        row = {"planner": label}
        for c in crowds:
            h = runs[(runs["label"] == label) & (runs["crowd"] == c)]
            m, half, n = mean_ci(_tt(h, ["seed"]))
            row[f"{c}: ours (s)"] = fmt_ci(m, half) + f" (n={n})"
            pv = paper.TABLE_II.get(planner, {}).get(c)
            row[f"{c}: paper (s)"] = _fmt(pv, 2) if pv is not None else "–"
            for form, ref in refs.items():
                col = f"{c}: T_s {form}"
                if ref is None or planner in RHO_FORMS:
                    row[col] = "–"
                    continue
                mem = label.split("+", 1)[1] if "+" in label else None
                same = f"{ref}+{mem}" if mem and mem != "ppum" else ref  # the oracle pairs with the oracle
                pair = same if (runs["label"] == same).any() else ref
                r = runs[(runs["label"] == pair) & (runs["crowd"] == c)]
                tb, tr = _tt(h, ["seed"]), _tt(r, ["seed"])
                tb, tr = tb.align(tr, join="inner")
                ok = np.isfinite(tb.to_numpy()) & np.isfinite(tr.to_numpy())
                tm, th, tn = paired_ts(tb.to_numpy(), tr.to_numpy())
                wins = int((tr.to_numpy()[ok] < tb.to_numpy()[ok]).sum())
                row[col] = fmt_ci(tm, th, 1, 100.0, " %") + f" (wins {wins}/{int(ok.sum())})"
                side = "faster" if tm - th > 0 else ("slower" if tm + th < 0 else "tie")
                signs.setdefault((form, label), set()).add(side if math.isfinite(th) else "tie")
            ps = paper.TABLE_II_TS.get(planner, {}).get(c)
            row[f"{c}: T_s paper"] = f"{100 * ps:.2f} %" if ps is not None else "–"
        rows.append(row)
    named = ", ".join(f"{form} = {ref}" for form, ref in refs.items() if ref)
    title = (
        f"Table II, {scenario}, yardstick {yardstick}: travel time (s), mean ± 95 % CI over seeds; paired "
        f"T_s of each RHO form ({named}) vs each, with the seeds it won (a label's +memory: the memory "
        f"it planned on)"
    )
    return [Table(title, pd.DataFrame(rows))]


def crowd_met(df: pd.DataFrame) -> list[Table]:
    """How crowded the rooms were and how much crowd each planner's path met, per scenario and crowd.

    Room rows: the instance's ground truth at planning time (columns ``room_*`` of the plan rows, one
    instance per seed): share of the room above 0.5 / 1 / 2 people/m², area above 1.5 people/m²,
    peak, and the mean along the straight start–goal line. Planner rows: the mean true density along
    the path at planning time, ``density_integral / path_length_m`` (people/m²), over its reached
    plans, mean ± 95 % CI over seeds.
    """
    runs = plan_runs(df)
    if not len(runs) or "room_peak" not in runs:
        return []
    runs = runs[
        runs["scenario"].astype(str).str.startswith(paper.PLANNING_PREFIXES) & runs["room_peak"].notna()
    ]
    tables: list[Table] = []
    for scenario, g in runs.groupby("scenario", sort=True):
        crowds = sorted(int(c) for c in g["crowd"].dropna().unique()) or [None]
        rows = []
        room = g.drop_duplicates(["crowd", "seed", "n_a", "t_plan_s"])
        stats = (
            ("room: share > 0.5 /m²", "room_frac_above_0.5", 100.0, " %"),
            ("room: share > 1 /m²", "room_frac_above_1", 100.0, " %"),
            ("room: share > 2 /m²", "room_frac_above_2", 100.0, " %"),
            ("room: m² > 1.5 /m²", "room_area_above_1.5_m2", 1.0, ""),
            ("room: peak (/m²)", "room_peak", 1.0, ""),
            ("straight line: mean (/m²)", "room_line_mean", 1.0, ""),
        )
        for name, col, scale, unit in stats:
            row = {"what": name}
            for c in crowds:
                h = room if c is None else room[room["crowd"] == c]
                m, half, n = mean_ci(h[col].astype(float) * scale) if col in h else (math.nan, math.nan, 0)
                row["all" if c is None else f"crowd {c}"] = fmt_ci(m, half, 2) + unit
            rows.append(row)
        dedup = g.drop_duplicates(["label", "crowd", "seed", "n_a", "t_plan_s"])
        for label in sorted(dedup["label"].unique(), key=_label_key):
            row = {"what": f"path: {label}"}
            for c in crowds:
                h = dedup[dedup["label"] == label]
                h = h if c is None else h[h["crowd"] == c]
                ok = _success(h)
                met = (h["density_integral"].astype(float) / h["path_length_m"].astype(float))[ok]
                m, half, n = mean_ci(met)
                row["all" if c is None else f"crowd {c}"] = fmt_ci(m, half, 3) + f" (n={n})"
            rows.append(row)
        title = (
            f"Crowd met, {scenario}: the room's ground truth at planning time (mean ± 95 % CI over seeds) "
            f"and the mean true density along each planner's path (people/m²)"
        )
        tables.append(Table(title, pd.DataFrame(rows)))
    return tables


def _period_min(t_plan_s: pd.Series) -> pd.Series:
    return (np.ceil(t_plan_s.astype(float) / 300.0) * 5).astype(int)


def _planner_of(label: str) -> str:
    return label.split("/")[0].split("+")[0]


def _with_yardstick(runs: pd.DataFrame) -> pd.DataFrame:
    yard = row_yardsticks(runs)
    return runs.assign(yardstick=yard)


def _rho_refs(runs: pd.DataFrame) -> list[str]:
    """The RHO labels on their own memory (PPUM): ``rho`` (the paper's form) and named variants
    (``rho-guided``), each compared with every benchmark."""
    labels = runs.loc[runs["planner"].astype(str).str.startswith("rho"), "label"].unique()
    return sorted((str(v) for v in labels if "+" not in str(v)), key=_label_key)


def _per_seed(h: pd.DataFrame) -> pd.Series:
    """Per seed: the mean travel time (s) of its successful runs (NaN when none succeeded)."""
    t = h["travel_time_s"].astype(float).where(_success(h))
    return t.groupby(h["seed"].to_numpy()).mean()


def _paired_seed_ts(b: pd.DataFrame, r: pd.DataFrame) -> tuple[float, float, int]:
    """T_s = (T_ben − T_RHO) / T_ben per (seed, planning time) where both succeeded, averaged per seed,
    then mean ± 95 % CI over seeds (fractions) and the number of seeds."""
    tb, tr = _tt(b, ["seed", "t_plan_s"]).align(_tt(r, ["seed", "t_plan_s"]), join="inner")
    ok = np.isfinite(tb.to_numpy()) & np.isfinite(tr.to_numpy()) & (tb.to_numpy() > 0)
    if not ok.any():
        return math.nan, math.nan, 0
    ts = pd.Series((tb.to_numpy() - tr.to_numpy())[ok] / tb.to_numpy()[ok], index=tb.index[ok])
    return mean_ci(ts.groupby(level="seed").mean())


def _case3_runs(df: pd.DataFrame, scenario: str) -> pd.DataFrame:
    runs = plan_runs(df)
    runs = runs[runs["scenario"] == scenario] if len(runs) else runs
    if not len(runs) or runs["travel_time_s"].notna().sum() == 0:
        return runs.iloc[0:0]
    runs = _with_yardstick(runs)
    return runs.assign(t_plan_s=runs["t_plan_s"].astype(float).fillna(-1.0))


def table_iii(df: pd.DataFrame) -> list[Table]:
    """Paper Table III (Case 3.1): travel time per 5-min period and framework, paired T_s.

    One table per yardstick. A row is a 5-min period of planning times (a path every minute; ``all``
    is the 20 min). Travel time: per seed the mean over the period's successful paths, then mean ±
    95 % CI over seeds. T_s of each RHO label (``rho``, ``rho-guided``) vs each benchmark: per (seed,
    minute) where both succeeded, averaged per seed, mean ± 95 % CI over seeds. Paper numbers beside.
    """
    runs = _case3_runs(df, paper.CASE3_CORRIDOR)
    if not len(runs):
        return []
    runs = runs.assign(period=_period_min(runs["t_plan_s"].clip(lower=0)))
    tables = []
    for ystick, g in runs.groupby("yardstick", sort=True):
        refs = _rho_refs(g)
        labels = sorted(g["label"].unique(), key=_label_key)
        rows = []
        for period in [*sorted(g["period"].unique()), 0]:
            row = {"time (min)": "all" if period == 0 else str(int(period))}
            sel = g if period == 0 else g[g["period"] == period]
            for label in labels:
                planner = _planner_of(label)
                m, half, n = mean_ci(_per_seed(sel[sel["label"] == label]))
                row[f"{label} (s)"] = fmt_ci(m, half) + f" (n={n})"
                pv = paper.TABLE_III.get(planner, {}).get(int(period))
                if planner in paper.TABLE_III:
                    row[f"{planner} paper (s)"] = _fmt(pv, 2) if pv is not None else "–"
            for ref in refs:
                for label in labels:
                    planner = _planner_of(label)
                    if planner.startswith("rho"):
                        continue
                    tm, th, _ = _paired_seed_ts(sel[sel["label"] == label], sel[sel["label"] == ref])
                    row[f"T_s {_planner_of(ref)} vs {label}"] = fmt_ci(tm, th, 1, 100.0, " %")
                    if _planner_of(ref) == "rho":
                        ps = paper.TABLE_III_TS.get(planner, {}).get(int(period))
                        row[f"T_s vs {planner} paper"] = f"{100 * ps:.2f} %" if ps is not None else "–"
            rows.append(row)
        title = (
            f"Table III, Case 3.1 corridor, yardstick {ystick}: travel time (s) per 5-min period of "
            f"planning times, mean ± 95 % CI over seeds (n = seeds); paired T_s of {', '.join(refs) or '–'} "
            "vs each, mean ± 95 % CI over seeds; each framework on its own memory"
        )
        tables.append(Table(title, pd.DataFrame(rows)))
    return tables


def table_iv(df: pd.DataFrame) -> list[Table]:
    """Paper Table IV (Case 3.2): average T_s of each RHO label vs each benchmark per N_a.

    One table per yardstick; T_s per (seed, path sample) where both succeeded, averaged per seed
    (the paper's "mean value calculated from three path samples"), mean ± 95 % CI over seeds.
    """
    runs = _case3_runs(df, paper.CASE3_CITY)
    if not len(runs):
        return []
    tables = []
    for ystick, g in runs.groupby("yardstick", sort=True):
        refs = _rho_refs(g)
        levels = sorted(int(v) for v in g["n_a"].dropna().unique())
        rows = []
        for ref in refs:
            for label in sorted(g["label"].unique(), key=_label_key):
                planner = _planner_of(label)
                if planner.startswith("rho"):
                    continue
                row = {"RHO": ref, "benchmark": label}
                for na in levels:
                    at = g[g["n_a"] == na]
                    tm, th, tn = _paired_seed_ts(at[at["label"] == label], at[at["label"] == ref])
                    row[f"N_a={na}: ours"] = fmt_ci(tm, th, 1, 100.0, " %") + f" (n={tn})"
                    ps = paper.TABLE_IV_TS.get(planner, {}).get(na) if _planner_of(ref) == "rho" else None
                    row[f"N_a={na}: paper"] = f"{100 * ps:.2f} %" if ps is not None else "–"
                rows.append(row)
        if not rows:
            continue
        title = (
            f"Table IV, Case 3.2 city, yardstick {ystick}: average T_s of each RHO label vs each benchmark "
            "per N_a (T_s per path sample, averaged per seed), mean ± 95 % CI over seeds (n = seeds)"
        )
        tables.append(Table(title, pd.DataFrame(rows)))
    return tables


def case3_crowd_met(df: pd.DataFrame) -> list[Table]:
    """The crowd each framework's paths met in Case 3 (per scenario, yardstick, N_a).

    Per label: runs, success %, and over successful paths (per seed means, then mean ± 95 % CI over
    seeds): the density integral ∫ρ ds of the ground truth at the planning time along the path
    (people/m), the travel time above the free time (s, the crowd's delay under the yardstick), and the
    ORCA closed loop's arrival time (s) where it ran.
    """
    tables = []
    for scenario in (paper.CASE3_CORRIDOR, paper.CASE3_CITY):
        runs = _case3_runs(df, scenario)
        if not len(runs):
            continue
        na = runs["n_a"] if "n_a" in runs else pd.Series(np.nan, runs.index)
        runs = runs.assign(n_a=na.fillna(-1).astype(int))
        for (ystick, level), g in runs.groupby(["yardstick", "n_a"], sort=True):
            rows = []
            for label in sorted(g["label"].unique(), key=_label_key):
                h = g[g["label"] == label]
                ok = _success(h)
                good = h[ok]
                row = {"framework": label, "runs": len(h), "success %": _fmt(100.0 * ok.mean(), 1)}
                for col, name in (
                    ("density_integral", "density met ∫ρ ds (people/m)"),
                    ("_delay", "crowd delay (s)"),
                    ("closed_loop_time_s", "closed loop (s)"),
                ):
                    if col == "_delay" and "free_time_s" in good:
                        v = good["travel_time_s"].astype(float) - good["free_time_s"].astype(float)
                    elif col in good:
                        v = good[col].astype(float)
                    else:
                        v = pd.Series(np.nan, good.index)
                    m, half, _ = mean_ci(v.groupby(good["seed"].to_numpy()).mean())
                    row[name] = fmt_ci(m, half, 3 if col == "density_integral" else 2)
                rows.append(row)
            where = f"{scenario}" + (f", N_a = {level}" if level >= 0 else "")
            title = (
                f"Crowd met on {where}, yardstick {ystick}: per framework, means over successful paths "
                "(per seed, then mean ± 95 % CI over seeds)"
            )
            tables.append(Table(title, pd.DataFrame(rows)))
    return tables


def rmse_columns(df: pd.DataFrame) -> list[str]:
    """The ``rmse_<memory>`` columns holding at least one value, in paper order then by name."""
    cols = [c for c in df.columns if c.startswith("rmse_") and df[c].notna().any()]
    return sorted(cols, key=lambda c: (_MEMORY_ORDER.get(c[5:], 9), c))


def _memory_eval_runs(df: pd.DataFrame) -> pd.DataFrame:
    if not len(df):
        return df
    return df[df["task"] == "memory-eval"]


def table_i(df: pd.DataFrame) -> list[Table]:
    """Paper Table I (Case 1) per experiment and protocol (robot, paper): every memory's average RMSE
    ± 95 % CI over seeds, paired differences to the OLM and PUM, the paper's values, and a sentence on
    whether PPUM < PUM < OLM holds (see :func:`rho_bench.report.fusion.table_i_fusion`)."""
    return [Table(title, frame, note) for title, frame, note in table_i_fusion(df)]


def memory_tables(df: pd.DataFrame) -> list[Table]:
    """RMSE per memory for memory evaluations outside Case 1 (e.g. real crowds)."""
    runs = _memory_eval_runs(df)
    if not len(runs):
        return []
    runs = runs[~runs["scenario"].isin(list(CASE1_SCENARIOS.values()))]
    tables = []
    for scen, g in runs.groupby("scenario", sort=True):
        cols = rmse_columns(g)
        if not cols:
            continue
        rows = []
        for col in cols:
            m, half, n = mean_ci(g[col])
            rows.append({"memory": col[5:], "RMSE": fmt_ci(m, half, 4), "runs": n})
        tables.append(Table(f"Memory RMSE on {scen}, mean ± 95 % CI over seeds", pd.DataFrame(rows)))
    return tables


def real_olm_tables(df: pd.DataFrame) -> list[Table]:
    """The "real crowds" table: RMSE (×10⁻³) per OLM per evaluated hour or day, beside the per-cell
    mean (OLM ``mean``), from stored ``real-olm`` rows (:mod:`rho_bench.evaluation.real_olms`)."""
    if not len(df) or "units_json" not in df:
        return []
    runs = df[(df["task"] == "real-olm") & (df["status"] == "ok")]
    tables = []
    for _, r in runs.sort_values(["scenario", "experiment"]).iterrows():
        units = json.loads(r["units_json"])
        olms = [c[5:] for c in r.index if c.startswith("rmse_") and pd.notna(r[c])]
        olms = sorted(olms, key=lambda o: (o == "mean", o))  # the per-cell mean last, as the yardstick
        rows = []
        for unit, v in units.items():
            row = {"evaluated": unit}
            for o in olms:
                row[f"{o} RMSE"] = _fmt(1e3 * v[o], 3) if o in v and v[o] is not None else "–"
                if o != "mean" and "mean" in v and v.get(o) is not None and v["mean"]:
                    row[f"{o} / mean"] = f"{v[o] / v['mean']:.3f}"
            row["bins (60 s)"] = v.get("bins", "–")
            row["empty bins"] = v.get("empty_bins", "–")
            rows.append(row)
        missing = json.loads(r.get("missing_json") or "[]") if "missing_json" in r else []
        note = "Absent from the data folder: " + ", ".join(missing) + "." if missing else ""
        title = paper.REAL_OLM_TITLES.get(str(r["scenario"]), str(r["scenario"])) + (
            "; RMSE ×10⁻³ of the normalised maps, mean over the unit's 60 s bins"
        )
        tables.append(Table(title, pd.DataFrame(rows), note))
    return tables


def benchmark_tables(df: pd.DataFrame) -> list[Table]:
    """pytest-benchmark rows (see :mod:`rho_bench.report.benchmark_json`): one table per group."""
    if not len(df) or "bench_rounds" not in df:
        return []
    runs = df[df["task"] == "benchmark"]
    tables = []
    for group, g in runs.groupby("scenario", sort=True):
        rows = []
        for _, r in g.sort_values(["label", "run_key"]).iterrows():
            rows.append(
                {
                    "benchmark": r["run_key"].rsplit("::", 1)[-1],
                    "label": r["label"],
                    "median (ms)": _fmt(1e3 * r["plan_time_s"], 3),
                    "mean (ms)": _fmt(1e3 * r["bench_mean_s"], 3),
                    "stddev (ms)": _fmt(1e3 * r["bench_stddev_s"], 3),
                    "rounds": int(r["bench_rounds"]),
                    "status": r["status"],
                    "cost": _fmt(r["eq31_cost"], 3) if r["eq31_cost"] is not None else "–",
                    "length (m)": _fmt(r["path_length_m"], 3) if r["path_length_m"] is not None else "–",
                }
            )
        tables.append(
            Table(f"pytest-benchmark group {group}: round times and extra_info", pd.DataFrame(rows))
        )
    return tables
