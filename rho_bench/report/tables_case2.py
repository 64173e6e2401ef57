"""Report tables of Case 2: the paper's Table II (travel time, paired T_s per yardstick) and the crowd met."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from rho_bench.report import paper
from rho_bench.report.identical_plans import SEP, merge_identical
from rho_bench.report.outcomes import (
    ARRIVED,
    COLLISION,
    TIMEOUT,
    UNKNOWN_CONTACT,
    closed_loop_arrival_s,
    closed_loop_outcome,
    outcome_table,
    per_seed_mean_ci,
)
from rho_bench.report.provenance import source_of
from rho_bench.report.stats import fmt_ci, mean_ci, paired_ts, ratio_of_means_ts
from rho_bench.report.table_kit import (
    Table,
    fmt_num,
    label_key,
    memory_note,
    memory_of,
    plan_runs,
    planner_of,
    reference_rho,
    row_yardsticks,
    succeeded,
    travel_times,
    yardstick_note,
)

__all__ = ["CLOSED_LOOP", "RHO_FORMS", "PAPER_YARDSTICK", "case2_plan_rows", "table_ii", "crowd_met"]

#: The yardstick name of Table II's closed-loop rows (ORCA replay, ``closed_loop_time_s``).
CLOSED_LOOP = "closed-loop"
#: The two forms of RHO each baseline is paired with in Table II.
RHO_FORMS = ("rho", "rho-guided")
#: The yardstick whose times are compared with the paper's (calibrated on its Table II).
PAPER_YARDSTICK = "robot-crowd"
_DEDUP = ["scenario", "yardstick", "label", "crowd", "seed"]


def _case2_by_yardstick(runs: pd.DataFrame) -> pd.DataFrame:
    """Case 2 plan rows, one per (scenario, yardstick, label, crowd, seed), with the closed loop as a
    third yardstick: its time is the arrival of runs that arrived without contact; a collision, a
    timeout or a run whose contacts were not stored is a failure there, never an arrival."""
    runs = runs.assign(yardstick=row_yardsticks(runs))
    parts = [runs]
    if "closed_loop_time_s" in runs:
        outcome = closed_loop_outcome(runs)
        ran = outcome.isin([ARRIVED, COLLISION, TIMEOUT, UNKNOWN_CONTACT]).to_numpy()
        cl = runs[ran].copy()
        if len(cl):
            t = closed_loop_arrival_s(runs)[ran]
            cl["travel_time_s"] = t.to_numpy()
            cl["success"] = t.notna().to_numpy()
            cl["yardstick"] = CLOSED_LOOP
            parts.append(cl)
    out = pd.concat(parts, ignore_index=True)
    # the same plan stored by two blocks (A* on its own memory and on the truth) counts once
    return out.drop_duplicates(_DEDUP, keep="first")


def case2_plan_rows(df: pd.DataFrame) -> pd.DataFrame:
    """The Case 2 plan rows (scenarios ``case2*``) with a travel time; empty if none."""
    runs = plan_runs(df)
    if not len(runs):
        return runs
    runs = runs[runs["scenario"].astype(str).str.startswith(paper.CASE2_PREFIX)]
    if not len(runs) or runs["travel_time_s"].notna().sum() == 0:
        return runs.iloc[0:0]
    return runs


def table_ii(df: pd.DataFrame) -> list[Table]:
    """Paper Table II (Case 2): mean travel time ± 95 % CI per planner and crowd, both T_s estimators.

    One table per Case 2 room (``case2``, ``case2-roaming``) and yardstick (column ``yardstick``;
    rows without one were scored with ``weidmann``; ``closed-loop`` is the ORCA replay of the same
    plans, clean arrivals only), then one table of how the room's runs ended (rates and the social
    metrics, :func:`rho_bench.report.outcomes.outcome_table`). Labels whose plans are identical are
    shown once (:mod:`rho_bench.report.identical_plans`). The paper's times stand only beside the
    yardstick calibrated on them (``robot-crowd``). T_s pairs, per seed, each baseline with the
    label of each RHO form (``rho``, ``rho-guided``) that succeeded most (ties: fastest) among its
    rows on PPUM; a baseline on another memory (``cg1+truth``) pairs with that RHO label on the same
    memory when there is one. Both estimators: the paper's ratio of means over the paired seeds
    (compared with the paper) and the paired per-seed mean ± 95 % CI, with the seeds RHO won. The
    last table of a room carries one sentence on which comparisons keep their sign, naming the
    yardsticks each was measured under.
    """
    runs = case2_plan_rows(df)
    if not len(runs):
        return []
    base = runs.assign(yardstick=row_yardsticks(runs))
    runs = _case2_by_yardstick(runs)
    tables = []
    for scenario, gs in runs.groupby("scenario", sort=True):
        signs: dict[tuple[str, str], dict[str, set[str]]] = {}
        ysticks = sorted(gs["yardstick"].unique())
        mine = base[base["scenario"] == scenario]
        for ystick in ysticks:
            g, groups = merge_identical(gs[gs["yardstick"] == ystick])
            tables += _table_ii_one(g, str(scenario), str(ystick), signs, groups)
            # beside it, how the same rows ended (the closed loop's endings are in every yardstick's)
            own, _ = merge_identical(mine[mine["yardstick"] == ystick].drop_duplicates(_DEDUP))
            t = outcome_table(own, ["crowd"], f"Outcomes, {scenario}, yardstick {ystick}")
            if t is not None:
                tables.append(t)
        ii = [t for t in tables if t.title.startswith(f"Table II, {scenario},")]
        if ii and signs:
            ii[-1].note = (ii[-1].note + " " if ii[-1].note else "") + _sign_sentence(signs)
    return tables


def _sign_sentence(signs: dict[tuple[str, str], dict[str, set[str]]]) -> str:
    """One sentence: which (RHO form, baseline) comparisons keep one sign at every crowd under the
    yardsticks they were measured under (named per comparison)."""
    held, mixed = [], []
    for (form, base), by in sorted(signs.items()):
        sides = set().union(*by.values())
        where = ", ".join(sorted(by))
        if len(sides) == 1 and "tie" not in sides:
            held.append(f"{form} {next(iter(sides))} than {base} (under {where})")
        else:
            mixed.append(f"{form} vs {base} (under {where})")
    head = "With every crowd size's 95 % CI of the paired T_s on one side of 0: " + (
        "; ".join(held) if held else "no comparison"
    )
    tail = ". A CI across 0 or a change of sign with the crowd or yardstick: " + "; ".join(mixed)
    return head + (tail if mixed else "") + "."


def _pair_label(runs: pd.DataFrame, label: str, ref: str) -> str:
    """The RHO label a baseline pairs with: the oracle pairs with the oracle (same memory)."""
    mem = memory_of(label)
    same = f"{ref}+{mem}" if mem and mem != "ppum" else ref
    return same if (runs["label"] == same).any() else ref


def _table_ii_one(
    runs: pd.DataFrame,
    scenario: str,
    yardstick: str,
    signs: dict[tuple[str, str], dict[str, set[str]]],
    groups: list[list[str]],
) -> list[Table]:
    crowds = sorted(int(c) for c in runs["crowd"].dropna().unique())
    own = runs[~runs["label"].str.contains("+", regex=False)]
    refs = {form: reference_rho(own, form) for form in RHO_FORMS}
    labels = sorted(runs["label"].unique(), key=label_key)
    with_paper = yardstick == PAPER_YARDSTICK
    rows = []
    for label in labels:
        planner = planner_of(label)
        for c in crowds:
            h = runs[(runs["label"] == label) & (runs["crowd"] == c)]
            if not len(h):
                continue
            m, half, n = mean_ci(travel_times(h, ["seed"]))
            row = {"planner": label, "crowd": c, "travel time (s)": fmt_ci(m, half) + f" (n={n})"}
            if with_paper:
                pv = paper.TABLE_II.get(planner, {}).get(c)
                row["paper (s)"] = fmt_num(pv, 2) if pv is not None else "–"
            for form, ref in refs.items():
                ratio_col, paired_col = f"T_s {form}: ratio of means", f"T_s {form}: paired per seed"
                if ref is None or planner in RHO_FORMS:
                    row[ratio_col] = row[paired_col] = "–"
                    continue
                r = runs[(runs["label"] == _pair_label(runs, label, ref)) & (runs["crowd"] == c)]
                tb, tr = travel_times(h, ["seed"]).align(travel_times(r, ["seed"]), join="inner")
                b, a = tb.to_numpy(), tr.to_numpy()
                ok = np.isfinite(b) & np.isfinite(a)
                tm, th, _ = paired_ts(b, a)
                wins = int((a[ok] < b[ok]).sum())
                row[ratio_col] = fmt_ci(ratio_of_means_ts(b, a), math.nan, 1, 100.0, " %")
                row[paired_col] = fmt_ci(tm, th, 1, 100.0, " %") + f" (wins {wins}/{int(ok.sum())})"
                side = "faster" if tm - th > 0 else ("slower" if tm + th < 0 else "tie")
                signs.setdefault((form, label), {}).setdefault(yardstick, set()).add(
                    side if math.isfinite(th) else "tie"
                )
            ps = paper.TABLE_II_TS.get(planner, {}).get(c)  # a ratio: beside every yardstick's T_s
            row["T_s paper"] = f"{100 * ps:.2f} %" if ps is not None else "–"
            rows.append(row)
    named = ", ".join(f"{form} = {ref}" for form, ref in refs.items() if ref)
    what = (
        "closed-loop arrival time (s) of the runs that arrived without contact"
        if yardstick == CLOSED_LOOP
        else "travel time (s) of the plans that reached"
    )
    title = (
        f"Table II, {scenario}, yardstick {yardstick}: {what}, mean ± 95 % CI over seeds; T_s of each "
        f"RHO form ({named}) vs each: the paper's ratio of means over the paired seeds, and the paired "
        f"per-seed mean ± 95 % CI with the seeds RHO won (a label's +memory: the memory it planned on)"
    )
    notes = [yardstick_note(yardstick)]
    if not with_paper:
        notes.append(
            f"The paper's times (s) are not shown here: they stand beside the yardstick calibrated on "
            f"them ({PAPER_YARDSTICK}); its T_s, a ratio, stands beside every yardstick's."
        )
    if groups:
        notes.append(
            "Identical plans on every seed, shown once: " + "; ".join(SEP.join(g) for g in groups) + "."
        )
    notes.append(memory_note(runs))
    return [Table(title, pd.DataFrame(rows), " ".join(n for n in notes if n), source_of(runs))]


def crowd_met(df: pd.DataFrame) -> list[Table]:
    """How crowded the rooms were and how much crowd each planner's path met, per scenario and crowd.

    Room rows: the instance's ground truth at planning time (columns ``room_*`` of the plan rows, one
    instance per seed): share of the room above 0.5 / 1 / 2 people/m², area above 1.5 people/m²,
    peak, and the mean along the straight start–goal line. Planner rows: the mean true density along
    the path at planning time, ``density_integral / path_length_m`` (people/m²), over its reached
    plans. Case 3 has several instances per seed (planning times, N_a): they are averaged within
    their seed first, then mean ± 95 % CI over seeds.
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
                m, half, n = (
                    per_seed_mean_ci(h[col].astype(float) * scale, h["seed"])
                    if col in h
                    else (math.nan, math.nan, 0)
                )
                row["all" if c is None else f"crowd {c}"] = fmt_ci(m, half, 2) + unit
            rows.append(row)
        dedup = g.drop_duplicates(["label", "crowd", "seed", "n_a", "t_plan_s"])
        for label in sorted(dedup["label"].unique(), key=label_key):
            row = {"what": f"path: {label}"}
            for c in crowds:
                h = dedup[dedup["label"] == label]
                h = h if c is None else h[h["crowd"] == c]
                ok = succeeded(h)
                met = (h["density_integral"].astype(float) / h["path_length_m"].astype(float)).where(ok)
                m, half, n = per_seed_mean_ci(met, h["seed"])
                row["all" if c is None else f"crowd {c}"] = fmt_ci(m, half, 3) + f" (n={n})"
            rows.append(row)
        title = (
            f"Crowd met, {scenario}: the room's ground truth at planning time and the mean true density "
            f"along each planner's path (people/m²); each instance's value averaged within its seed first, "
            f"then mean ± 95 % CI over seeds (n = seeds)"
        )
        tables.append(Table(title, pd.DataFrame(rows), source=source_of(g)))
    return tables
