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

from rho_bench.memory_lineup import CHOSEN_READING, PRINTED_READING
from rho_bench.report.provenance import Source
from rho_bench.report.stats import charged_times, shifted_geometric_mean

__all__ = [
    "Table",
    "PLAN_TASKS",
    "UNNAMED_YARDSTICK",
    "to_markdown",
    "label_key",
    "planner_of",
    "memory_of",
    "YARDSTICK_CALIBRATION",
    "yardstick_note",
    "memory_note",
    "memory_text",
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
    source: Source | None = None
    """Where its rows come from (seeds, experiments, code commits), printed as its caption line."""


def to_markdown(frame: pd.DataFrame) -> str:
    """A GitHub pipe table of a DataFrame (its index dropped)."""
    cols = [str(c) for c in frame.columns]
    lines = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    for row in frame.itertuples(index=False):
        lines.append("| " + " | ".join(str(v).replace("|", "\\|") for v in row) + " |")
    return "\n".join(lines)


def planner_of(label: str) -> str:
    """The planner of a row label (``cg1+olm`` → ``cg1``; a merged ``astar = astar+ppum`` → ``astar``)."""
    return label.split(" = ")[0].split("/")[0].split("+")[0]


def memory_of(label: str) -> str | None:
    """The memory a label names (``cg1+olm`` → ``olm``), None where it names none."""
    first = label.split(" = ")[0]
    return first.split("+", 1)[1] if "+" in first else None


def label_key(label: str) -> tuple[int, str]:
    """The sort key of a row label: the paper's planner order (CG1, CG2, A*, RHO, ...), then the label."""
    return (_PLANNER_ORDER.get(planner_of(label), 9), label)


#: How each yardstick is calibrated, stated under every table that uses it.
YARDSTICK_CALIBRATION: dict[str, str] = {
    "robot-crowd": (
        "robot-crowd: v0/(1+κρ) fitted once on the nine benchmark cells of the paper's Table II "
        "(A*, CG1 + OLM, "
        "CG2 + PUM × crowds 30/60/100, development seeds 100–109, RHO held out): the benchmarks' "
        "closeness to the paper's times is partly by construction, RHO's is a prediction"
    ),
    "robot-crowd-astar": (
        "robot-crowd-astar: the same law fitted on Table II's A* column alone: A*'s agreement with the "
        "paper is by construction"
    ),
    "weidmann": (
        "weidmann: Weidmann's pedestrian speed–density curve at the robot's speed, not fitted to the paper"
    ),
    "closed-loop": (
        "closed-loop: ORCA replay of the planned path through the recorded crowd, not fitted; its time "
        "is the arrival time of runs that arrived without contact (collisions and timeouts excluded)"
    ),
}


def yardstick_note(yardstick: str) -> str:
    """One sentence on how ``yardstick`` is calibrated (or that the report does not know)."""
    text = YARDSTICK_CALIBRATION.get(yardstick, f"{yardstick}: calibration not described in the report")
    return "Yardstick " + text + "."


#: The memory each planner reads, when the label names none.
_MEMORY_TEXT = {
    "truth": "the ground truth at planning time",
    "map": "the scenario's fixed map",
    "ppum": f"PPUM as printed ({PRINTED_READING.name})",
    "ppum-chosen": f"PPUM on the reading the Case 1 development seeds chose ({CHOSEN_READING.name})",
    "olm": "the OLM alone (FreMEn per cell)",
    "pum": "PUM (our reading of Ge 2023)",
}


def memory_text(memory: str) -> str:
    """What a stored memory name is, in words (the name itself where the report has no words)."""
    return _MEMORY_TEXT.get(memory, memory)


def memory_note(runs: pd.DataFrame) -> str:
    """One sentence: the memory (PPUM reading, OLM, ...) each label of ``runs`` planned on."""
    if "memory" not in runs or not len(runs):
        return ""
    parts = []
    for label, g in sorted(runs.groupby("label"), key=lambda kv: label_key(str(kv[0]))):
        mems = sorted(str(m) for m in g["memory"].dropna().unique())
        if planner_of(str(label)) == "astar":
            parts.append(f"{label}: none (A* reads no memory; stored as {', '.join(mems) or '–'})")
            continue
        parts.append(f"{label}: " + ", ".join(memory_text(m) for m in mems))
    return "Memory each row planned on — " + "; ".join(parts) + "."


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
