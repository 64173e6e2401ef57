"""Report tables of Case 2: the paper's Table II (travel time, paired T_s per yardstick) and the crowd met."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from rho_bench.report import paper
from rho_bench.report.stats import fmt_ci, mean_ci, paired_ts
from rho_bench.report.table_kit import (
    Table,
    fmt_num,
    label_key,
    plan_runs,
    reference_rho,
    row_yardsticks,
    run_options,
    succeeded,
    travel_times,
)

__all__ = ["CLOSED_LOOP", "RHO_FORMS", "table_ii", "crowd_met"]

#: The yardstick name of Table II's closed-loop rows (ORCA replay, ``closed_loop_time_s``).
CLOSED_LOOP = "closed-loop"
#: The two forms of RHO each baseline is paired with in Table II.
RHO_FORMS = ("rho", "rho-guided")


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
    labels = sorted(runs["label"].unique(), key=label_key)
    rows = []
    for label in labels:
        planner = label.split("/")[0].split("+")[0]
        row = {"planner": label}
        for c in crowds:
            h = runs[(runs["label"] == label) & (runs["crowd"] == c)]
            m, half, n = mean_ci(travel_times(h, ["seed"]))
            row[f"{c}: ours (s)"] = fmt_ci(m, half) + f" (n={n})"
            pv = paper.TABLE_II.get(planner, {}).get(c)
            row[f"{c}: paper (s)"] = fmt_num(pv, 2) if pv is not None else "–"
            for form, ref in refs.items():
                col = f"{c}: T_s {form}"
                if ref is None or planner in RHO_FORMS:
                    row[col] = "–"
                    continue
                mem = label.split("+", 1)[1] if "+" in label else None
                same = f"{ref}+{mem}" if mem and mem != "ppum" else ref  # the oracle pairs with the oracle
                pair = same if (runs["label"] == same).any() else ref
                r = runs[(runs["label"] == pair) & (runs["crowd"] == c)]
                tb, tr = travel_times(h, ["seed"]), travel_times(r, ["seed"])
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
        for label in sorted(dedup["label"].unique(), key=label_key):
            row = {"what": f"path: {label}"}
            for c in crowds:
                h = dedup[dedup["label"] == label]
                h = h if c is None else h[h["crowd"] == c]
                ok = succeeded(h)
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
