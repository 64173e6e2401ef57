"""Labels whose plans are identical by construction, found from the rows and shown once.

A* reads no memory, so ``astar`` and ``astar+ppum`` plan the same path; CG1 and CG2 run one search,
so ``cg1+ppum`` and ``cg2+ppum`` do too. Such pairs are detected, never assumed: two labels share
their plans when, on every instance (scenario, crowd, seed, N_a, planning time) both have, their
stored paths are identical (``path``; where a table lacks the paths, e.g. a ``results.csv``, the
path's length, its true-density integral and its sharpest turn must all agree to 1e-9) and so are
their travel times and closed-loop endings (one yardstick: the same path scores the same). The report
then shows one row labelled ``astar = astar+ppum`` and a finding counts it once. Labels of two
back-ends (``rho/qp-daqp``, ``rho/qp-quadprog``) are never merged: reaching one optimum is what a
solver comparison measures, not one plan by construction.
"""

from __future__ import annotations

import math

import pandas as pd

from rho_bench.report.table_kit import label_key

__all__ = ["INSTANCE", "SEP", "fingerprints", "identical_groups", "merge_identical"]

#: The columns that name one planning instance.
INSTANCE: tuple[str, ...] = ("scenario", "crowd", "seed", "n_a", "t_plan_s")
#: Separator of merged labels.
SEP = " = "
_TOL_DIGITS = 9
#: Scores an identical plan shares (one yardstick; the closed loop replays the same path).
_SCORES = ("travel_time_s", "closed_loop_time_s", "closed_loop_status")


def _num(v: object) -> object:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return None
    return round(float(v), 6) if isinstance(v, int | float) else v


def fingerprints(rows: pd.DataFrame) -> pd.Series:
    """Per row, what identifies its plan: its success, travel time and stored path, else (length,
    ∫ρ ds, max turn); None where neither a path nor those summaries are stored."""
    ok = rows["success"].fillna(False).astype(bool) if "success" in rows else pd.Series(True, rows.index)
    out: list[object] = []
    has_path = "path" in rows
    cols = [c for c in ("path_length_m", "density_integral", "max_turn_deg") if c in rows]
    for i, (_, r) in enumerate(rows.iterrows()):
        tt = (bool(ok.iloc[i]), *(_num(r[c]) if c in rows else None for c in _SCORES))
        p = r["path"] if has_path else None
        if isinstance(p, str) and p:
            out.append(("path", p, tt))
            continue
        vals = [r[c] for c in cols]
        if not vals or any(v is None or not math.isfinite(float(v)) for v in vals):
            out.append(None)
            continue
        out.append(("summary", tt, *(round(float(v), _TOL_DIGITS) for v in vals)))
    return pd.Series(out, index=rows.index, dtype=object)


def _backend(label: str) -> str:
    """The back-end a label names (``rho/qp-daqp+truth`` → ``qp-daqp``; none: empty)."""
    head = label.split("+", 1)[0]
    return head.split("/", 1)[1] if "/" in head else ""


def _keyed(rows: pd.DataFrame) -> dict[str, dict[tuple, object]]:
    inst = [c for c in INSTANCE if c in rows]
    fp = fingerprints(rows)
    out: dict[str, dict[tuple, object]] = {}
    for idx, r in rows.iterrows():
        key = tuple("–" if pd.isna(r[c]) else r[c] for c in inst)
        out.setdefault(str(r["label"]), {})[key] = fp[idx]
    return out


def identical_groups(rows: pd.DataFrame) -> list[list[str]]:
    """Groups (≥ 2 labels, in the paper's order) whose plans are identical on every shared instance
    (the same instances, and on each the same fingerprint: a failure only matches a failure of the
    same path); rows of one yardstick."""
    if not len(rows) or "label" not in rows:
        return []
    keyed = _keyed(rows)
    labels = sorted(keyed, key=label_key)
    parent = {lab: lab for lab in labels}
    for i, a in enumerate(labels):
        for b in labels[i + 1 :]:
            if _backend(a) != _backend(b):  # two back-ends reaching one optimum are two solvers
                continue
            shared = set(keyed[a]) & set(keyed[b])
            if not shared or set(keyed[a]) != set(keyed[b]):
                continue
            fa, fb = keyed[a], keyed[b]
            if all(fa[k] is not None and fa[k] == fb[k] for k in shared):  # None: nothing to compare
                ra, rb = parent[a], parent[b]
                while parent[ra] != ra:
                    ra = parent[ra]
                while parent[rb] != rb:
                    rb = parent[rb]
                if ra != rb:
                    parent[rb] = ra
    groups: dict[str, list[str]] = {}
    for lab in labels:
        root = lab
        while parent[root] != root:
            root = parent[root]
        groups.setdefault(root, []).append(lab)
    return [g for g in groups.values() if len(g) > 1]


def merge_identical(rows: pd.DataFrame) -> tuple[pd.DataFrame, list[list[str]]]:
    """Keep each identical group's first label's rows, relabelled ``a = b``; returns the rows and
    the groups (rows of one yardstick)."""
    groups = identical_groups(rows)
    if not groups:
        return rows, []
    rows = rows.copy()
    for g in groups:
        rows = rows[~rows["label"].isin(g[1:])]
        rows.loc[rows["label"] == g[0], "label"] = SEP.join(g)
    return rows, groups
