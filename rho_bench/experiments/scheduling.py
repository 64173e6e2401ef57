"""The order a sweep hands its pending runs out in: the longest instances first.

A sweep on ``w`` workers ends when its last run ends; runs handed out in the experiment file's order
put whatever block comes last (often the slow one) at the tail, where one worker works and the others
idle. :func:`longest_first` orders the pending runs by their expected duration, longest first (the
LPT rule), using the times the store already holds, so the tail is made of short runs.

**Groups, not single runs.** Runs sharing an instance (:func:`~rho_bench.experiments.tasks.affinity_key`:
task, scenario, crowd, N_a, seed) stay together and in the experiment's order inside their group: a
worker's warm caches (the simulated crowd, the memory fed in increasing planning time) are what the
runner's affinity rule (``runner._pick``) keeps, and the groups are what is ordered, by the sum of
their runs' expected durations. Ties keep the experiment's order (the sort is stable).

**Expected duration of a run** (s): the mean ``finished_at - started_at`` of the stored rows of the
same experiment and run kind, the first level that has rows of:

1. task, scenario, crowd, planner, back-end and options (the yardstick, the closed loop);
2. task, scenario, crowd, planner, back-end;
3. task and scenario;

else the prior of its task kind, :data:`PRIOR_S` (ours: the mean wall time per run of each task kind
in the committed report's sweeps, ``reports/results.csv`` at commit bf84362, rounded), and
:data:`DEFAULT_PRIOR_S` for a task kind it does not list. A stored row's time includes the instance
build its run happened to do, so the mean over a kind spreads the builds over its runs.

The order changes no number of any row: every run is seeded by its own spec and executed alone.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

from rho_bench.experiments.spec import RunSpec
from rho_bench.experiments.tasks import affinity_key

__all__ = ["PRIOR_S", "DEFAULT_PRIOR_S", "expected_durations", "longest_first"]

#: Prior duration (s) of one run per task kind, used when the store holds no row of the run's kind.
PRIOR_S: dict[str, float] = {
    "plan": 2.6,
    "random-map": 0.5,
    "memory-eval": 8.0,
    "real-olm": 25.0,
}
#: Prior duration (s) of a run of a task kind :data:`PRIOR_S` does not list.
DEFAULT_PRIOR_S: float = 2.6

_LEVELS: tuple[tuple[str, ...], ...] = (
    ("task", "scenario", "crowd", "planner", "backend", "options"),
    ("task", "scenario", "crowd", "planner", "backend"),
    ("task", "scenario"),
)


def _cell(v: Any) -> Any:
    """A hashable, NaN-free key part (stored NaN / None -> None, numbers as float)."""
    if v is None or (isinstance(v, float) and np.isnan(v)):
        return None
    if isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool):
        return float(v)
    return str(v)


def _spec_part(spec: RunSpec, name: str) -> Any:
    if name == "options":
        return json.dumps(spec.options_dict(), sort_keys=True)
    return _cell(getattr(spec, name))


def expected_durations(specs: Sequence[RunSpec], rows: pd.DataFrame | None) -> list[float]:
    """Expected duration (s) of each spec, by the rule of the module docstring.

    Parameters
    ----------
    specs : sequence of RunSpec
    rows : DataFrame or None
        Stored rows (``experiment``, ``task``, ``scenario``, ``crowd``, ``planner``, ``backend``,
        ``options``, ``started_at``, ``finished_at``); rows of other experiments are ignored.

    Returns
    -------
    list of float
        One duration (s) per spec, in the specs' order.
    """
    tables: dict[str, list[dict[tuple, float]]] = {}
    if rows is not None and len(rows) and {"started_at", "finished_at", "experiment"} <= set(rows.columns):
        df = rows.copy()
        df["_d"] = pd.to_numeric(df["finished_at"], errors="coerce") - pd.to_numeric(
            df["started_at"], errors="coerce"
        )
        df = df[np.isfinite(df["_d"]) & (df["_d"] >= 0)]
        for exp, part in df.groupby("experiment", sort=False):
            levels = []
            for cols in _LEVELS:
                have = [c for c in cols if c in part.columns]
                keys = [tuple(_cell(v) for v in r) for r in part[have].itertuples(index=False, name=None)]
                sums: dict[tuple, list[float]] = {}
                for k, d in zip(keys, part["_d"].to_numpy(dtype=float), strict=True):
                    sums.setdefault(k, []).append(d)
                levels.append({k: float(np.mean(v)) for k, v in sums.items()})
            tables[str(exp)] = levels
    out: list[float] = []
    for spec in specs:
        found = None
        for cols, table in zip(_LEVELS, tables.get(spec.experiment, [{}] * len(_LEVELS)), strict=True):
            hit = table.get(tuple(_spec_part(spec, c) for c in cols))
            if hit is not None:
                found = hit
                break
        out.append(found if found is not None else PRIOR_S.get(spec.task, DEFAULT_PRIOR_S))
    return out


def longest_first(specs: Sequence[RunSpec], rows: pd.DataFrame | None = None) -> list[RunSpec]:
    """The specs grouped by instance, the groups longest first (module docstring).

    Parameters
    ----------
    specs : sequence of RunSpec
        The pending runs, in the experiment's order.
    rows : DataFrame, optional
        The store's rows (the times it holds); None or empty: priors only.

    Returns
    -------
    list of RunSpec
        The same specs, each group's runs contiguous and in their original order, groups by
        descending expected total duration, ties in the order their first run had.
    """
    durations = expected_durations(specs, rows)
    groups: dict[tuple, list[int]] = {}
    for i, spec in enumerate(specs):
        groups.setdefault(affinity_key(spec), []).append(i)
    order = sorted(groups.values(), key=lambda idx: -sum(durations[i] for i in idx))  # stable
    return [specs[i] for idx in order for i in idx]
