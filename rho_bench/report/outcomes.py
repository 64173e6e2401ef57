"""How every run ended, as rates over seeds, and the social-navigation metrics beside travel times.

A plan run ends in one of:

- ``no plan`` — the planner did not return a path that reached the goal (``success`` false);
- in the ORCA closed loop (where it ran): ``arrived`` (status ``reached``: at the goal, no contact),
  ``collision`` (at the goal after at least one contact with a person or an obstacle), ``timeout``
  (not at the goal in time); ``arrived, contacts not stored`` for rows written before
  ``closed_loop_status`` was stored (their arrival time cannot tell a clean run from a collision);
- ``not run`` — a plan whose closed loop was switched off (``closed_loop = false``) or not stored.

:func:`closed_loop_arrival_s` is the only closed-loop time any table averages: a collision, a timeout
or an unknown contact count is never an arrival. :func:`outcome_table` puts the rates (each run a
0/1 outcome, averaged per seed first, mean ± 95 % CI over seeds) and the social-navigation metrics
of :data:`SOCIAL_METRICS` beside a travel-time table; a store without those columns shows none.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pandas as pd

from rho_bench.report.provenance import source_of
from rho_bench.report.stats import fmt_ci, mean_ci
from rho_bench.report.table_kit import Table, label_key, run_options, succeeded

__all__ = [
    "NO_PLAN",
    "ARRIVED",
    "COLLISION",
    "TIMEOUT",
    "UNKNOWN_CONTACT",
    "NOT_RUN",
    "SOCIAL_METRICS",
    "closed_loop_outcome",
    "closed_loop_arrival_s",
    "per_seed_mean_ci",
    "outcome_cells",
    "outcome_table",
]

NO_PLAN, ARRIVED, COLLISION, TIMEOUT = "no plan", "arrived", "collision", "timeout"
UNKNOWN_CONTACT, NOT_RUN = "arrived, contacts not stored", "not run"

#: The social-navigation metrics shown beside travel times (:mod:`rho_bench.evaluation.social`:
#: Hall's zones as centre distances, intimate < 0.45 m and personal < 1.2 m; distinct people met and
#: time with at least one person in the zone; a minimum distance of inf, nobody present, is left
#: out): (column, heading with unit, digits, population). ``open loop``: the planned path driven at
#: the row's yardstick speeds among the recorded people; population ``plan``: over the plans that
#: reached; ``closed loop``: over the runs whose closed loop ran (any ending: a collision's time in
#: the intimate zone counts).
SOCIAL_METRICS: tuple[tuple[str, str, int, str], ...] = (
    ("social_min_distance_m", "open loop: min centre distance to people (m)", 2, "plan"),
    ("social_intimate_s", "open loop: time < 0.45 m (s)", 2, "plan"),
    ("social_personal_s", "open loop: time < 1.2 m (s)", 2, "plan"),
    ("social_intimate_people", "open loop: people < 0.45 m", 2, "plan"),
    ("social_personal_people", "open loop: people < 1.2 m", 2, "plan"),
    ("path_length_m", "path length (m)", 2, "plan"),
    ("path_efficiency", "path efficiency", 3, "plan"),
    ("path_irregularity_rad", "path irregularity (rad)", 2, "plan"),
    ("closed_loop_min_person_gap_m", "closed loop: min gap to people (m)", 2, "closed loop"),
    ("closed_loop_intimate_s", "closed loop: time < 0.45 m (s)", 2, "closed loop"),
    ("closed_loop_personal_s", "closed loop: time < 1.2 m (s)", 2, "closed loop"),
    ("closed_loop_intimate_people", "closed loop: people < 0.45 m", 2, "closed loop"),
    ("closed_loop_personal_people", "closed loop: people < 1.2 m", 2, "closed loop"),
)


def _ran_closed_loop(rows: pd.DataFrame) -> np.ndarray:
    opts = rows["options"] if "options" in rows else pd.Series([None] * len(rows), index=rows.index)
    return np.array([run_options(o).get("closed_loop", True) is not False for o in opts], dtype=bool)


def closed_loop_outcome(rows: pd.DataFrame) -> pd.Series:
    """Per row, how the run ended (see the module docstring), indexed like ``rows``."""
    out = pd.Series(NOT_RUN, index=rows.index, dtype=object)
    ok = succeeded(rows)
    out[~ok] = NO_PLAN
    ran = ok & _ran_closed_loop(rows)
    status = rows["closed_loop_status"] if "closed_loop_status" in rows else None
    t = rows["closed_loop_time_s"].astype(float) if "closed_loop_time_s" in rows else None
    clean = rows["closed_loop_success"] if "closed_loop_success" in rows else None
    for i, idx in enumerate(rows.index):
        if not ran[i]:
            continue
        s = status.iloc[i] if status is not None else None
        if isinstance(s, str) and s:
            if s == "reached":
                c = clean.iloc[i] if clean is not None else None
                out[idx] = COLLISION if (c is False or c == 0 or c == "False") else ARRIVED
            elif s == "collision":
                out[idx] = COLLISION
            elif s == "timeout":
                out[idx] = TIMEOUT
            continue
        # no status stored: an arrival time cannot tell a clean run from a collision; without one, a
        # run that timed out cannot be told from one whose loop never ran ("not run")
        if t is not None and math.isfinite(t.iloc[i]):
            out[idx] = UNKNOWN_CONTACT
    return out


def closed_loop_arrival_s(rows: pd.DataFrame) -> pd.Series:
    """Closed-loop arrival time (s) of the runs that arrived without contact; NaN for every other
    ending (collision, timeout, contacts not stored, no plan, not run)."""
    if "closed_loop_time_s" not in rows:
        return pd.Series(np.nan, index=rows.index)
    t = rows["closed_loop_time_s"].astype(float)
    return t.where(closed_loop_outcome(rows) == ARRIVED)


def per_seed_mean_ci(values: pd.Series, seeds: pd.Series) -> tuple[float, float, int]:
    """Average ``values`` within each seed first (NaN left out), then mean ± 95 % CI over seeds."""
    v = pd.Series(np.asarray(values, dtype=float), index=range(len(values)))
    per = v.groupby(np.asarray(seeds)).mean()
    return mean_ci(per.to_numpy())


def _rate(flags: np.ndarray, seeds: pd.Series) -> str:
    m, h, _ = per_seed_mean_ci(pd.Series(flags.astype(float)), seeds)
    return fmt_ci(m, h, 1, 100.0, " %")


def outcome_cells(rows: pd.DataFrame) -> dict[str, str]:
    """The outcome and social-metric cells of one group of runs (see :func:`outcome_table`)."""
    seeds = rows["seed"].reset_index(drop=True)
    outcome = closed_loop_outcome(rows).to_numpy()
    ran = np.isin(outcome, [ARRIVED, COLLISION, TIMEOUT, UNKNOWN_CONTACT])
    cells = {
        "runs": str(len(rows)),
        "seeds": str(int(seeds.nunique())),
        "plan reached %": _rate(outcome != NO_PLAN, seeds),
    }
    if ran.any():
        for name, what in (
            ("closed loop: arrived %", ARRIVED),
            ("collision %", COLLISION),
            ("timeout %", TIMEOUT),
        ):
            cells[name] = _rate(outcome == what, seeds)
        if (outcome == UNKNOWN_CONTACT).any():
            cells["arrived, contacts not stored %"] = _rate(outcome == UNKNOWN_CONTACT, seeds)
        cells["closed loop not run"] = str(int((outcome == NOT_RUN).sum()))
        m, h, n = per_seed_mean_ci(closed_loop_arrival_s(rows).reset_index(drop=True), seeds)
        cells["closed-loop arrival (s), arrived only"] = fmt_ci(m, h, 2) + f" (n={n})"
    ok = succeeded(rows)
    for col, head, digits, population in SOCIAL_METRICS:
        if col not in rows or rows[col].isna().all():
            continue
        mask = ok if population == "plan" else ran
        v = pd.to_numeric(rows[col], errors="coerce").astype(float).where(mask).reset_index(drop=True)
        m, h, _ = per_seed_mean_ci(v, seeds)
        cells[head] = fmt_ci(m, h, digits)
    return cells


def outcome_table(
    runs: pd.DataFrame, by: Sequence[str], title: str, labels: Sequence[str] | None = None
) -> Table | None:
    """One row per label and value of ``by`` (e.g. ``crowd``): run and seed counts, plan-reached,
    closed-loop arrived / collision / timeout rates (mean ± 95 % CI over seeds of the per-seed
    share), the clean arrivals' mean closed-loop time, and each stored social metric."""
    if not len(runs):
        return None
    labels = list(labels) if labels is not None else sorted(runs["label"].unique(), key=label_key)
    recs = []
    keys = [k for k in by if k in runs]
    groups = runs.groupby(keys, sort=True, dropna=False) if keys else [((), runs)]
    for key, g in groups:
        key = key if isinstance(key, tuple) else (key,)
        for label in labels:
            h = g[g["label"] == label]
            if not len(h):
                continue
            rec = {"planner": label}
            for k, v in zip(keys, key, strict=True):
                rec[k] = "–" if pd.isna(v) else (int(v) if isinstance(v, float) and v == int(v) else v)
            rec.update(outcome_cells(h))
            recs.append(rec)
    if not recs:
        return None
    frame = pd.DataFrame(recs).fillna("–")
    return Table(
        title + ": how the runs ended (rates: per seed, then mean ± 95 % CI over seeds; a collision or "
        "a timeout is never an arrival) and the social-navigation metrics (per seed, then mean ± 95 % CI)",
        frame,
        source=source_of(runs),
    )
