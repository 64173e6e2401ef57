"""Case 1 with every reading of the fusion: Table I per protocol, the paper's ordering, the selection rule.

Reads stored ``memory-eval`` rows (``rmse_<memory>`` columns, one row per scenario and seed) of the
six Case 1 scenarios: ``case1-anomaly{1,2}`` (protocol ``robot``), ``case1-anomaly{1,2}-paper``
(protocol ``paper``, the paper's feed: PUM the exact anomalous positions, PPUM noisy ones) and
``case1-anomaly{1,2}-paper-symmetric`` (protocol ``paper-symmetric``, ours: both fed the noisy ones).
The selection rule scores the four cells of :data:`SELECTION_SCENARIOS` (robot and paper).

- :func:`table_i_fusion` — per experiment and protocol: each memory's mean average-RMSE ± 95 % CI
  over seeds, and the paired differences (same seed) against the OLM and PUM with their 95 % CIs;
  the paper's printed reading and the chosen default are named as such.
- :func:`ordering_sentence` — one plain sentence per protocol: does PPUM < PUM < OLM hold?
- :func:`select_reading` — the selection rule of ``case1-fusion-dev.toml`` on a set of rows.

Experiments in :data:`DEV_EXPERIMENTS` (development seeds) are never rendered.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pandas as pd

from rho_bench.memory_lineup import (
    CHOSEN_READING,
    PPUM_READINGS,
    PRINTED_READING,
    SHARED_READING,
    PPUMReading,
)
from rho_bench.report import paper
from rho_bench.report.paper import CASE1_SCENARIOS
from rho_bench.report.stats import mean_ci

__all__ = [
    "CASE1_SCENARIOS",
    "PROTOCOL_ORDER",
    "SELECTION_SCENARIOS",
    "DEV_EXPERIMENTS",
    "TIE_TOLERANCE",
    "case1_cells",
    "paired_difference",
    "ordering_verdict",
    "ordering_sentence",
    "table_i_fusion",
    "reading_scores",
    "select_reading",
]

#: The protocols in the order Table I shows them.
PROTOCOL_ORDER: tuple[str, ...] = ("robot", "paper", "paper-symmetric")
#: The four cells the selection rule of ``case1-fusion-dev.toml`` averages: {Anomaly 1, 2} × {robot,
#: paper}. (PPUM is fed the same noisy positions under ``paper`` and ``paper-symmetric``, so a
#: reading's score would not change with the symmetric cells; only PUM's does.)
SELECTION_SCENARIOS: tuple[str, ...] = tuple(
    CASE1_SCENARIOS[(p, a)] for p in ("robot", "paper") for a in ("Anomaly 1", "Anomaly 2")
)
#: Experiments run on development seeds: used to choose, never shown.
DEV_EXPERIMENTS: frozenset[str] = frozenset({"case1-fusion-dev"})
#: Readings within this share of the lowest score are tied (the selection rule).
TIE_TOLERANCE = 0.01
#: What each protocol feeds, for the table titles.
_FEED_TEXT = {
    "paper": " (the paper's feed: PUM the exact anomalous positions, PPUM noisy ones)",
    "paper-symmetric": " (ours: PUM and PPUM both fed the noisy anomalous positions)",
}
#: RMSE values are shown in units of 1e-3.
_SCALE = 1e3


def case1_cells(df: pd.DataFrame) -> pd.DataFrame:
    """The stored Case 1 ``memory-eval`` rows, with ``protocol`` and ``anomaly`` columns added."""
    if not len(df) or "task" not in df:
        return df.iloc[0:0]
    inv = {s: k for k, s in CASE1_SCENARIOS.items()}
    runs = df[(df["task"] == "memory-eval") & df["scenario"].isin(list(inv))].copy()
    if "status" in runs:
        runs = runs[runs["status"] == "ok"]
    runs["protocol"] = [inv[s][0] for s in runs["scenario"]]
    runs["anomaly"] = [inv[s][1] for s in runs["scenario"]]
    return runs


def paired_difference(g: pd.DataFrame, col: str, ref: str) -> tuple[float, float, int]:
    """Mean ± 95 % CI half-width of ``col − ref`` paired by seed (rows missing either are left out)."""
    if col not in g or ref not in g:
        return math.nan, math.nan, 0
    a = pd.to_numeric(g[col], errors="coerce").to_numpy(float)
    b = pd.to_numeric(g[ref], errors="coerce").to_numpy(float)
    return mean_ci(a - b)


def _fmt(mean: float, half: float, signed: bool = False) -> str:
    if not math.isfinite(mean):
        return "–"
    s = f"{mean * _SCALE:+.3f}" if signed else f"{mean * _SCALE:.3f}"
    return s + (f" ± {half * _SCALE:.3f}" if math.isfinite(half) else "")


def _memory_order(cols: Sequence[str]) -> list[str]:
    names = [c[5:] for c in cols]
    grid = [r.name for r in PPUM_READINGS]
    first = [n for n in ("olm", "pum") if n in names]
    readings = [n for n in grid if n in names]
    rest = sorted(n for n in names if n not in first and n not in readings)
    return first + readings + rest


def _label(name: str) -> str:
    tags = []
    if name in ("ppum", PRINTED_READING.name):
        tags.append("paper's printed reading (eq. 14 per source; γ ours)")
    if name in ("ppum-shared", SHARED_READING.name):
        tags.append("ours: shared normaliser + eq. 25 rescale (the former ppum)")
    if name in ("ppum-chosen", CHOSEN_READING.name):
        tags.append("chosen default")
    return ", ".join(tags)


def ordering_verdict(g: pd.DataFrame, ppum: str) -> str:
    """``holds``, ``reversed`` or ``not shown`` for PPUM < PUM < OLM in the rows ``g`` of one cell.

    ``holds``: both paired differences (PPUM − PUM, PUM − OLM) have 95 % CIs entirely below 0;
    ``reversed``: at least one has its CI entirely above 0; ``not shown`` otherwise (or no data).
    """
    d1 = paired_difference(g, f"rmse_{ppum}", "rmse_pum")
    d2 = paired_difference(g, "rmse_pum", "rmse_olm")
    if d1[2] < 2 or d2[2] < 2:
        return "not shown"
    hi = [m + h for m, h, _ in (d1, d2)]
    lo = [m - h for m, h, _ in (d1, d2)]
    if all(v < 0 for v in hi):
        return "holds"
    if any(v > 0 for v in lo):
        return "reversed"
    return "not shown"


def ordering_sentence(runs: pd.DataFrame, protocol: str) -> str:
    """One plain sentence: does PPUM < PUM < OLM hold under ``protocol`` (printed and chosen PPUM)?"""
    parts = []
    for label, names in (
        ("printed", (PRINTED_READING.name, "ppum")),
        ("chosen", (CHOSEN_READING.name, "ppum-chosen")),
    ):
        if label == "chosen" and CHOSEN_READING == PRINTED_READING:
            continue
        name = next((n for n in names if f"rmse_{n}" in runs and runs[f"rmse_{n}"].notna().any()), names[0])
        per = []
        for anomaly in ("Anomaly 1", "Anomaly 2"):
            g = runs[(runs["protocol"] == protocol) & (runs["anomaly"] == anomaly)]
            if f"rmse_{name}" not in g:
                continue
            per.append(f"{anomaly} {ordering_verdict(g, name)}")
        if per:
            parts.append(f"{label} PPUM ({name}): " + ", ".join(per))
    if not parts:
        return f"Protocol {protocol}: no PPUM, PUM and OLM rows to compare."
    return (
        f"Protocol {protocol}: does the paper's ordering PPUM < PUM < OLM hold (both paired differences' "
        f"95 % CIs below 0)? " + "; ".join(parts) + "."
    )


def table_i_fusion(df: pd.DataFrame) -> list[tuple[str, pd.DataFrame, str]]:
    """Table I per (experiment, protocol): ``[(title, frame of display strings, sentence)]``.

    Columns per anomaly: the mean average-RMSE ± 95 % CI (×10⁻³, n seeds), the paired difference to
    the OLM and to PUM (×10⁻³, ± 95 % CI; negative = better), and the paper's printed value where it
    has one. Development experiments (:data:`DEV_EXPERIMENTS`) are skipped.
    """
    runs = case1_cells(df)
    if not len(runs):
        return []
    out = []
    for exp in sorted(set(runs["experiment"]) - DEV_EXPERIMENTS):
        re_ = runs[runs["experiment"] == exp]
        for protocol in PROTOCOL_ORDER:
            rp = re_[re_["protocol"] == protocol]
            cols = [c for c in rp.columns if c.startswith("rmse_") and rp[c].notna().any()]
            if not len(rp) or not cols:
                continue
            rows = []
            for mem in _memory_order(cols):
                row = {"memory": mem, "note": _label(mem)}
                for anomaly in ("Anomaly 1", "Anomaly 2"):
                    g = rp[rp["anomaly"] == anomaly]
                    m, h, n = mean_ci(pd.to_numeric(g.get(f"rmse_{mem}"), errors="coerce"))
                    row[f"{anomaly}: RMSE"] = _fmt(m, h) + (f" (n={n})" if n else "")
                    for ref in ("olm", "pum"):
                        if mem == ref:
                            row[f"{anomaly}: − {ref.upper()}"] = "–"
                            continue
                        dm, dh, _ = paired_difference(g, f"rmse_{mem}", f"rmse_{ref}")
                        row[f"{anomaly}: − {ref.upper()}"] = _fmt(dm, dh, signed=True)
                    key = "ppum" if mem == PRINTED_READING.name else mem
                    pv = paper.TABLE_I.get(key, {}).get(CASE1_SCENARIOS[("robot", anomaly)])
                    row[f"{anomaly}: paper"] = f"{pv * _SCALE:.1f}" if pv is not None else "–"
                rows.append(row)
            seeds = sorted(int(s) for s in rp["seed"].dropna().unique())
            span = f"seeds {seeds[0]}–{seeds[-1]}" if seeds else "no seeds"
            feed = _FEED_TEXT.get(protocol, "")
            title = (
                f"Table I, {exp}, protocol {protocol}{feed}: average RMSE vs ground truth (×10⁻³), "
                f"mean ± 95 % CI over {span}; paired differences (same seed) to the OLM and PUM, "
                f"×10⁻³ ± 95 % CI (negative = lower error)"
            )
            out.append((title, pd.DataFrame(rows), ordering_sentence(rp, protocol)))
    return out


def reading_scores(df: pd.DataFrame, readings: Sequence[PPUMReading] = PPUM_READINGS) -> pd.Series:
    """The selection rule's score of each reading: the mean over the four Case 1 cells of
    :data:`SELECTION_SCENARIOS` of the reading's mean average-RMSE over the rows' seeds (NaN if a cell
    lacks it). Index: reading names."""
    runs = case1_cells(df)
    out = {}
    for r in readings:
        col = f"rmse_{r.name}"
        cells = []
        for scen in SELECTION_SCENARIOS:
            g = runs[runs["scenario"] == scen]
            v = pd.to_numeric(g[col], errors="coerce").dropna() if col in g else pd.Series(dtype=float)
            cells.append(float(v.mean()) if len(v) else math.nan)
        out[r.name] = float(np.mean(cells)) if all(math.isfinite(c) for c in cells) else math.nan
    return pd.Series(out, dtype=float)


def select_reading(
    df: pd.DataFrame, readings: Sequence[PPUMReading] = PPUM_READINGS, tolerance: float = TIE_TOLERANCE
) -> tuple[PPUMReading, pd.Series]:
    """Apply the selection rule (``case1-fusion-dev.toml``) to the rows ``df``.

    Lowest :func:`reading_scores` wins; readings within ``tolerance`` (a share, default 1 %) of the
    lowest are tied, and among them the fewest factors changed from :data:`PRINTED_READING` wins,
    then the lower score.

    Returns
    -------
    (reading, scores) : the chosen reading and every reading's score.

    Raises
    ------
    ValueError
        If ``tolerance`` is negative or no reading has a score in all four cells.
    """
    if not (math.isfinite(tolerance) and tolerance >= 0):
        raise ValueError(f"tolerance: must be a finite share >= 0, got {tolerance}")
    scores = reading_scores(df, readings)
    ok = scores.dropna()
    if not len(ok):
        raise ValueError("rows: no reading has an RMSE in all four Case 1 cells")
    best = float(ok.min())
    by_name = {r.name: r for r in readings}
    tied = [by_name[n] for n, v in ok.items() if v <= best * (1.0 + tolerance)]
    chosen = min(tied, key=lambda r: (r.differs_from(PRINTED_READING), float(ok[r.name])))
    return chosen, scores
