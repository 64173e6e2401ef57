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

else a prior (ours): for a run with a back-end, :data:`BACKEND_PRIOR_S` of its back-end (full name,
else its family, the name's part before the first ``-``); otherwise :data:`PRIOR_S` of its task kind,
and :data:`DEFAULT_PRIOR_S` for a task kind not listed. The priors are the mean time per run measured
on ``quick`` (2 workers, warm cache, a shared machine at load 6-14, rounded); what matters is their
order: IPOPT and CVXPY runs take 5-10x a qpsolvers run, A* and the CG planners less than a second on a
random map. A stored row's time includes the instance build its run happened to do, so the mean over
a kind spreads the builds over its runs.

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

__all__ = ["PRIOR_S", "DEFAULT_PRIOR_S", "BACKEND_PRIOR_S", "prior_s", "expected_durations", "longest_first"]

#: Prior duration (s) of one run without a back-end per task kind (module docstring).
PRIOR_S: dict[str, float] = {
    "plan": 2.5,
    "random-map": 0.2,
    "memory-eval": 1.0,
    "real-olm": 25.0,
}
#: Prior duration (s) of a run of a task kind :data:`PRIOR_S` does not list.
DEFAULT_PRIOR_S: float = 2.5
#: Prior duration (s) of one run with a back-end, by back-end name or family (module docstring).
BACKEND_PRIOR_S: dict[str, float] = {
    "casadi-ipopt": 40.0,
    "casadi-sqp": 10.0,
    "casadi": 10.0,
    "cvxpy": 25.0,
    "cvxpygen": 25.0,
    "qp": 4.0,
}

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


def prior_s(spec: RunSpec) -> float:
    """The prior duration (s) of ``spec`` (module docstring)."""
    if spec.backend:
        for name in (spec.backend, spec.backend.split("-", 1)[0]):
            if name in BACKEND_PRIOR_S:
                return BACKEND_PRIOR_S[name]
    return PRIOR_S.get(spec.task, DEFAULT_PRIOR_S)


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
        out.append(found if found is not None else prior_s(spec))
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
