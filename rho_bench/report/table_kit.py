"""The pieces every report table is built from: the :class:`Table`, plan rows and their labels.

:func:`plan_runs` picks the plan rows and labels a baseline by its memory; :func:`label_key` orders
labels as the paper does; :func:`row_yardsticks` and :func:`run_options` read a stored row's
yardstick and options; :func:`succeeded`, :func:`sgm_plan_time`, :func:`travel_times` and
:func:`fmt_num` are the shared column reads and formatting; :func:`reference_rho` picks the RHO label
a table compares against.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from rho_bench.report.stats import charged_times, shifted_geometric_mean

__all__ = [
    "Table",
    "PLAN_TASKS",
    "UNNAMED_YARDSTICK",
    "to_markdown",
    "label_key",
    "plan_runs",
    "fmt_num",
    "succeeded",
    "sgm_plan_time",
    "reference_rho",
    "travel_times",
    "row_yardsticks",
    "run_options",
]

#: Tasks whose rows are plans.
PLAN_TASKS = ("plan", "random-map", "benchmark")
_PLANNER_ORDER = {"cg1": 0, "cg2": 1, "astar": 2, "rho": 3, "rho-warm": 4, "rho-guided": 5}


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


def label_key(label: str) -> tuple[int, str]:
    """The sort key of a row label: the paper's planner order (CG1, CG2, A*, RHO, ...), then the label."""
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


def fmt_num(v: float, digits: int) -> str:
    """``v`` with ``digits`` decimals, ``–`` when it is missing or not finite."""
    return "–" if v is None or not math.isfinite(v) else f"{v:.{digits}f}"


def succeeded(g: pd.DataFrame) -> np.ndarray:
    """Per row: did the run succeed (a missing ``success`` counts as failed), shape (rows,)."""
    return g["success"].fillna(False).astype(bool).to_numpy()


def sgm_plan_time(g: pd.DataFrame) -> float:
    """Shifted geometric mean of the rows' plan time (s), failures charged the time limit."""
    return shifted_geometric_mean(charged_times(g["plan_time_s"], succeeded(g), g["time_limit_s"]))


def reference_rho(g: pd.DataFrame, planner: str = "rho") -> str | None:
    """The ``planner`` label (RHO's paper form, or ``rho-guided``) to compare against: most
    successes, then the lowest SGM plan time."""
    rho = g[g["planner"] == planner]
    if not len(rho):
        return None
    best = None
    for label, h in rho.groupby("label"):
        score = (-int(succeeded(h).sum()), sgm_plan_time(h), label)
        if best is None or score < best:
            best = score
    return None if best is None else str(best[2])


def travel_times(h: pd.DataFrame, index: list[str]) -> pd.Series:
    """Travel time of successful runs (NaN otherwise), indexed for pairing."""
    t = h["travel_time_s"].astype(float).where(succeeded(h))
    return pd.Series(
        t.to_numpy(), index=pd.MultiIndex.from_frame(h[index]) if len(index) > 1 else h[index[0]]
    )


#: The yardstick of a row that names none: rows written before the yardstick was a run option were
#: all scored with the Weidmann speed-density curve.
UNNAMED_YARDSTICK = "weidmann"


def row_yardsticks(runs: pd.DataFrame) -> pd.Series:
    """Each row's yardstick name (column ``yardstick``), :data:`UNNAMED_YARDSTICK` where it names none."""
    if "yardstick" not in runs:
        return pd.Series(UNNAMED_YARDSTICK, runs.index)
    return runs["yardstick"].fillna(UNNAMED_YARDSTICK)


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
