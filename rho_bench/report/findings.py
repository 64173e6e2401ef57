"""What this benchmark found: one generated sentence per finding, at the top of the report.

Every finding is computed from the stored rows by the same functions as the table it names, so each
of its numbers stands in that table (and in the findings' own test table right under the list):

- **Case 1** (Table I): PPUM as printed against the OLM and PUM, per protocol (robot, the paper's
  feed) and anomaly, the paired per-seed difference of the average RMSE (the paper: PPUM < PUM < OLM).
- **Case 2, the paper's method** (table "The frameworks", yardstick ``robot-crowd``, the one
  calibrated on the paper): RHO on PPUM as printed (``rho+ppum``) against A*, CG1 + OLM and CG2 + PUM
  at each crowd size; **the oracle** (table "The oracle"): ``rho+truth`` against ``cg1+truth``.
- **Case 3.1** (Table III, ``robot-crowd``, the 20 min): ``rho`` against each benchmark.
- **Case 3.2** (Table IV, ``robot-crowd``, the largest N_a: where the paper's T_s is largest).
- **The closed loop** (the outcome tables): per scenario, the range of collision and timeout rates
  over the planners; the paper has no closed loop, so these carry no test.

The number of a comparison is the paper's estimator, T_s as a ratio of means; its CI is that of the
paired per-seed T_s over n seeds; its p-value that of a one-sample t-test of the per-seed T_s, and
the p-values of all findings are adjusted together by Holm's step-down rule
(:func:`rho_bench.report.stats.holm`). A finding *resolves* at Holm-adjusted p < 0.05. Benchmarks
whose plans are identical on every seed (:mod:`rho_bench.report.identical_plans`) are one finding.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import pandas as pd

from rho_bench.memory_lineup import PRINTED_READING
from rho_bench.report import paper
from rho_bench.report.fusion import DEV_EXPERIMENTS, case1_cells
from rho_bench.report.identical_plans import SEP, identical_groups
from rho_bench.report.outcomes import ARRIVED, COLLISION, TIMEOUT, closed_loop_outcome
from rho_bench.report.provenance import source_of
from rho_bench.report.stats import fmt_ci, holm, mean_ci, one_sample_p
from rho_bench.report.table_kit import PLAN_TASKS, Table, label_key, plan_runs, planner_of, row_yardsticks
from rho_bench.report.tables_case3 import paired_seed_times
from rho_bench.report.verdict import (
    FRAMEWORKS_TITLE,
    ORACLE_TITLE,
    YARDSTICK,
    comparison,
    pair_label,
    verdict_rows,
)

__all__ = ["ALPHA", "Finding", "findings", "findings_section"]

#: Family-wise error level of the findings (Holm).
ALPHA = 0.05
#: The Case 2 comparisons: (RHO, [benchmarks]) as (planner, memory).
_CASE2 = (
    (("rho", "ppum"), (("astar", "truth"), ("cg1", "olm"), ("cg2", "pum")), FRAMEWORKS_TITLE),
    (("rho", "truth"), (("cg1", "truth"),), ORACLE_TITLE),
)


@dataclass
class Finding:
    """One comparison of the findings list.

    Attributes
    ----------
    what : str
        Which comparison, in words.
    table : str
        The title (or its start) of the table it comes from.
    ts_ratio : float
        T_s as the paper computes it (ratio of means), fraction.
    ts_mean, ts_half : float
        The paired per-seed T_s, mean and 95 % CI half-width (fractions).
    n : int
        Paired seeds.
    p : float
        Two-sided p of the paired per-seed T_s (one-sample t-test); ``p_holm`` after Holm.
    paper_ts : float
        The paper's T_s (NaN where it has none).
    """

    what: str
    table: str
    ts_ratio: float
    ts_mean: float
    ts_half: float
    n: int
    p: float
    paper_ts: float = math.nan
    p_holm: float = math.nan
    kind: str = "ts"
    """``ts`` (a T_s of RHO) or ``rmse`` (a paired RMSE difference of PPUM, ``ts_mean`` in RMSE units,
    negative = PPUM lower; ``paper_ts`` the paper's difference)."""

    def verdict(self) -> str:
        """Whether it agrees with the paper (after Holm)."""
        resolved = math.isfinite(self.p_holm) and self.p_holm < ALPHA
        if self.kind == "rmse":
            return self._rmse_verdict(resolved)
        side = "faster" if self.ts_mean > 0 else "slower"
        lo, hi = self.ts_mean - self.ts_half, self.ts_mean + self.ts_half
        if not math.isfinite(self.paper_ts):
            return (
                f"RHO {side}, resolved" if resolved else "not resolved"
            ) + "; the paper has no such comparison"
        inside = math.isfinite(self.ts_half) and lo <= self.paper_ts <= hi
        where = "inside" if inside else "outside"
        pv = f"{100 * self.paper_ts:.2f} %"
        if not resolved:
            return f"not resolved; the paper's {pv} lies {where} our 95 % CI"
        if (self.ts_mean > 0) == (self.paper_ts > 0):
            return f"agrees with the paper in sign (RHO {side}); the paper's {pv} lies {where} our 95 % CI"
        return f"contradicts the paper (RHO {side}, the paper's {pv})"

    def _rmse_verdict(self, resolved: bool) -> str:
        side = "PPUM lower" if self.ts_mean < 0 else "PPUM higher"
        lo, hi = self.ts_mean - self.ts_half, self.ts_mean + self.ts_half
        pv = f"{_RMSE_SCALE * self.paper_ts:+.3f} ×10⁻³"
        where = "inside" if math.isfinite(self.ts_half) and lo <= self.paper_ts <= hi else "outside"
        if not resolved:
            return f"not resolved; the paper's {pv} lies {where} our 95 % CI"
        if (self.ts_mean < 0) == (self.paper_ts < 0):
            return f"agrees with the paper in sign ({side}); the paper's {pv} lies {where} our 95 % CI"
        return f"contradicts the paper ({side}; the paper's {pv})"

    def sentence(self) -> str:
        """The finding as one sentence."""
        if self.kind == "rmse":
            return (
                f"{self.what}: {_rmse(self.ts_mean, self.ts_half)} ×10⁻³ (paired by seed, n = {self.n} "
                f"seeds, Holm-adjusted p {_p_rel(self.p_holm)}) — {self.verdict()}. [{self.table}]"
            )
        return (
            f"{self.what}: T_s {100 * self.ts_ratio:.1f} % (the paper's ratio of means; paired per-seed "
            f"{fmt_ci(self.ts_mean, self.ts_half, 1, 100.0, ' %')}, n = {self.n} seeds, Holm-adjusted "
            f"p {_p_rel(self.p_holm)}) — {self.verdict()}. [{self.table}]"
        )


#: RMSE differences are shown ×10⁻³, as Table I shows them.
_RMSE_SCALE = 1e3


def _rmse(mean: float, half: float) -> str:
    """As Table I prints a paired difference: ``+1.234 ± 0.567`` (×10⁻³)."""
    if not math.isfinite(mean):
        return "–"
    return f"{mean * _RMSE_SCALE:+.3f}" + (f" ± {half * _RMSE_SCALE:.3f}" if math.isfinite(half) else "")


def _case1(df: pd.DataFrame) -> list[Finding]:
    """Table I: PPUM as printed against the OLM and PUM, per experiment, protocol (robot, paper) and
    anomaly: the paired per-seed difference of the average RMSE."""
    runs = case1_cells(df)
    if not len(runs):
        return []
    ppum = next((c for c in (f"rmse_{PRINTED_READING.name}", "rmse_ppum") if c in runs), None)
    if ppum is None:
        return []
    out = []
    for exp in sorted(set(runs["experiment"].astype(str)) - DEV_EXPERIMENTS):
        for protocol in ("robot", "paper"):
            for anomaly in ("Anomaly 1", "Anomaly 2"):
                g = runs[
                    (runs["experiment"] == exp)
                    & (runs["protocol"] == protocol)
                    & (runs["anomaly"] == anomaly)
                ]
                for ref in ("olm", "pum"):
                    if not len(g) or f"rmse_{ref}" not in g:
                        continue
                    d = pd.to_numeric(g[ppum], errors="coerce") - pd.to_numeric(
                        g[f"rmse_{ref}"], errors="coerce"
                    )
                    d = d.dropna().to_numpy(float)
                    if not d.size:
                        continue
                    m, h, n = mean_ci(d)
                    scen = paper.CASE1_SCENARIOS[("robot", anomaly)]
                    pv = paper.TABLE_I["ppum"][scen] - paper.TABLE_I[ref][scen]
                    out.append(Finding(
                        f"Case 1, {exp}, protocol {protocol}, {anomaly}: PPUM − {ref.upper()} average RMSE",
                        f"Table I, {exp}, protocol {protocol}", math.nan, m, h, n, one_sample_p(d), pv,
                        kind="rmse",
                    ))  # fmt: skip
    return out


def _p_rel(p: float) -> str:
    text = _p(p)
    return text if text.startswith("<") else f"= {text}"


def _p(p: float) -> str:
    if not math.isfinite(p):
        return "–"
    return f"{p:.3f}" if p >= 0.001 else "< 0.001"


def _merge_benches(
    rows: pd.DataFrame, rho: tuple[str, str], benches, crowd: int
) -> list[list[tuple[str, str]]]:
    """The benchmarks of one comparison, those with identical plans on every seed grouped."""
    g = rows[rows["crowd"] == crowd]
    parts = []
    for pm in benches:
        h = g[g["planner"] == pm[0]]
        h = h if pm[0] == "astar" else h[h["memory"] == pm[1]]
        parts.append(
            h.drop_duplicates("seed").assign(label=pair_label(pm), success=h["status"].eq("reached"))
        )
    frame = pd.concat(parts, ignore_index=True) if parts else g.iloc[0:0]
    same = identical_groups(frame.drop(columns=["yardstick"], errors="ignore")) if len(frame) else []
    by_label = {pair_label(pm): pm for pm in benches}
    out, done = [], set()
    for pm in benches:
        lab = pair_label(pm)
        if lab in done:
            continue
        grp = next((x for x in same if lab in x), [lab])
        done.update(grp)
        out.append([by_label[x] for x in grp if x in by_label])
    return out


def _case2(df: pd.DataFrame) -> list[Finding]:
    rows = verdict_rows(df)
    if not len(rows):
        return []
    out = []
    for exp, g in rows.groupby("experiment", sort=True) if "experiment" in rows else [(None, rows)]:
        prefix = f"{exp}: " if "experiment" in rows and rows["experiment"].nunique() > 1 else ""
        for crowd in sorted(int(c) for c in g["crowd"].dropna().unique()):
            for rho, benches, title in _CASE2:
                for grp in _merge_benches(g, rho, benches, crowd):
                    c = comparison(g, rho, grp[0], crowd)
                    if not c or not c["pairs"]:
                        continue
                    names = SEP.join(pair_label(pm) for pm in grp)
                    pv = (
                        paper.TABLE_II_TS.get(grp[0][0], {}).get(crowd, math.nan)
                        if rho[1] == "ppum"
                        else math.nan
                    )
                    m, h, n = c["ts_paired"]
                    out.append(Finding(
                        f"Case 2, crowd {crowd}, {YARDSTICK}: {pair_label(rho)} vs {names}",
                        prefix + title, c["ts_ratio"], m, h, n, one_sample_p(c["ts_per_seed"]), pv,
                    ))  # fmt: skip
    return out


def _case3(df: pd.DataFrame, scenario: str, table: str) -> list[Finding]:
    runs = plan_runs(df)
    if not len(runs):
        return []
    runs = runs[(runs["scenario"] == scenario)]
    runs = runs[row_yardsticks(runs) == YARDSTICK] if len(runs) else runs
    if not len(runs) or runs["travel_time_s"].notna().sum() == 0:
        return []
    runs = runs.assign(t_plan_s=runs["t_plan_s"].astype(float).fillna(-1.0))
    refs = sorted(
        (lab for lab in runs["label"].unique() if planner_of(lab) == "rho" and "+" not in lab), key=label_key
    )
    if not refs:
        return []
    ref = refs[0]
    if scenario == paper.CASE3_CITY:
        level = int(runs["n_a"].max()) if runs["n_a"].notna().any() else None
        runs = runs[runs["n_a"] == level] if level is not None else runs
        where, key = f"Case 3.2 city, N_a = {level}", level
        table_ts = paper.TABLE_IV_TS
    else:
        where, key, table_ts = "Case 3.1 corridor, the 20 min", 0, paper.TABLE_III_TS
    out = []
    for label in sorted(runs["label"].unique(), key=label_key):
        if planner_of(label).startswith("rho"):
            continue
        per = paired_seed_times(runs[runs["label"] == label], runs[runs["label"] == ref])
        if not len(per):
            continue
        m, h, n = mean_ci(per["ts"].to_numpy())
        b, r = per["t_ben"].to_numpy(), per["t_rho"].to_numpy()
        ratio = float((b.mean() - r.mean()) / b.mean())
        pv = table_ts.get(planner_of(label), {}).get(key, math.nan) if key is not None else math.nan
        out.append(Finding(
            f"{where}, {YARDSTICK}: {ref} vs {label}", table, ratio, m, h, n, one_sample_p(per["ts"]), pv
        ))  # fmt: skip
    return out


def _closed_loop(df: pd.DataFrame) -> list[str]:
    """Per scenario with closed-loop endings (Case 2: per crowd, as its outcome tables): the range of
    collision and timeout rates over the planners whose closed loop ran, each rate a share of all
    the planner's runs (per seed, then mean ± 95 % CI over seeds), as the outcome tables give it."""
    runs = plan_runs(df)
    if not len(runs) or "closed_loop_status" not in runs:
        return []
    out = []
    runs = runs.assign(
        _crowd=runs["crowd"].where(runs["scenario"].astype(str).str.startswith(paper.CASE2_PREFIX))
    )
    for (scenario, crowd), g in runs.groupby(["scenario", "_crowd"], sort=True, dropna=False):
        g = g.drop_duplicates(["label", "crowd", "seed", "n_a", "t_plan_s"])
        outcome = closed_loop_outcome(g)
        ran = outcome.isin([ARRIVED, COLLISION, TIMEOUT])
        if not ran.any():
            continue
        rates: dict[str, list[tuple[tuple[float, float, int], str]]] = {}
        for label, h in g.groupby("label"):
            o = outcome[h.index]
            if not ran[h.index].any():
                continue
            for what in (COLLISION, TIMEOUT):
                per = (o == what).astype(float).groupby(h["seed"].to_numpy()).mean()
                rates.setdefault(what, []).append((mean_ci(per.to_numpy()), str(label)))
        parts = []
        for what, vals in rates.items():
            lo, hi = min(vals), max(vals)
            if lo[0][0] == hi[0][0]:
                parts.append(f"{what} {100 * lo[0][0]:.1f} % for every planner")
                continue
            parts.append(
                f"{what} {fmt_ci(lo[0][0], lo[0][1], 1, 100.0, ' %')} ({lo[1]}) to "
                f"{fmt_ci(hi[0][0], hi[0][1], 1, 100.0, ' %')} ({hi[1]})"
            )
        n = int(g["seed"].nunique())
        where = f"{scenario}, crowd {int(crowd)}" if pd.notna(crowd) else f"{scenario} (every planning time)"
        out.append(
            f"Closed loop on {where}, ORCA replay, of all runs: "
            + "; ".join(parts)
            + f" (per seed, mean ± 95 % CI over {n} seeds); a collision or a timeout is never counted as an "
            "arrival — the paper reports no closed loop. [Outcomes tables]"
        )
    return out


def findings(df: pd.DataFrame) -> list[Finding]:
    """Every tested finding, with Holm-adjusted p-values over the whole list."""
    found = _case1(df)
    found += _case2(df)
    found += _case3(df, paper.CASE3_CORRIDOR, "Table III, Case 3.1 corridor, yardstick robot-crowd")
    found += _case3(df, paper.CASE3_CITY, "Table IV, Case 3.2 city, yardstick robot-crowd")
    for f, p in zip(found, holm([f.p for f in found]), strict=True):
        f.p_holm = p
    return found


def _paired_cell(f: Finding) -> str:
    if f.kind == "rmse":
        return _rmse(f.ts_mean, f.ts_half) + " ×10⁻³"
    return fmt_ci(f.ts_mean, f.ts_half, 1, 100.0, " %")


def _paper_cell(f: Finding) -> str:
    if f.kind == "rmse":
        return _rmse(f.paper_ts, math.nan) + " ×10⁻³" if math.isfinite(f.paper_ts) else "–"
    return fmt_ci(f.paper_ts, math.nan, 2, 100.0, " %")


def findings_section(df: pd.DataFrame) -> tuple[list[str], list[Table]]:
    """The generated sentences (a numbered list) and the table of the findings' tests."""
    found = findings(df)
    lines = [f"{i}. {f.sentence()}" for i, f in enumerate(found, 1)]
    lines += [f"{len(found) + i}. {s}" for i, s in enumerate(_closed_loop(df), 1)]
    if not found:
        return lines, []
    recs = [
        {
            "#": i, "comparison": f.what, "pairs (seeds)": f.n,
            "T_s ratio of means %": fmt_ci(f.ts_ratio, math.nan, 1, 100.0),
            "paired mean ± 95 % CI": _paired_cell(f),
            "p": _p(f.p), "p (Holm)": _p(f.p_holm),
            "resolved (Holm p < 0.05)": "yes" if f.p_holm < ALPHA else "no",
            "paper": _paper_cell(f),
            "table": f.table,
        }
        for i, f in enumerate(found, 1)
    ]  # fmt: skip
    note = (
        f"Holm's step-down correction over the {len(found)} tests above (family-wise α = {ALPHA}); the "
        "95 % CIs are per comparison, not corrected. p: two-sided one-sample t-test of the per-seed T_s."
    )
    src = source_of(df[df["task"].isin([*PLAN_TASKS, "memory-eval"])]) if "task" in df else None
    return lines, [Table("The findings' paired tests", pd.DataFrame(recs), note, src)]
