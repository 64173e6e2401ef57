"""The "Real crowds" section: plans through recorded crowds scored against the people who walked there.

Rows: ``plan`` runs whose scenario is a recorded scene (``recorded:<dataset>/<scene>``, experiment
``real-crowds``). A row's **dataset** is the scene's folder (``atc_20121024`` → ATC, ``edinburgh_forum``
→ Edinburgh, ``eth_ucy`` → ETH/UCY, any other folder by its name); its **label** is the planner's
(:func:`~rho_bench.report.table_kit.plan_runs`: a baseline names its memory), with ``[whyte]`` /
``[mean]`` appended when the run's OLM is not FreMEn.

Encounters (Vintr et al. 2020): the distinct recorded people within 0.45 m (intimate) and 1.2 m
(personal) of the robot along its planned path at the yardstick's speeds (``social_*`` columns of
:mod:`rho_bench.evaluation.social`), mean ± 95 % CI over the plans that reached; where a store lacks
those columns the strict replay's (``replay_*``, the driven trajectory among people who never saw the
robot) stand in and the table says so. Closed-loop rates: arrival without collision, tethered
(``closed_loop_status == "reached"``) and strict replay (``replay_success``), over the plans that ran it.

The sentences (one per comparison, generated): per dataset and memory-aware planner, the paired
difference (same scene and seed) in personal-zone people against A* with its 95 % CI — "fewer" only
when the whole interval is below zero, "more" only when above, else "no difference at 95 %" — and
the paired T_s against A*; then CG1 on FreMEn and on WHyTe against CG1 on the time-averaged mean.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from rho_bench.report.provenance import source_of
from rho_bench.report.stats import fmt_ci, mean_ci, paired_ts
from rho_bench.report.table_kit import Table, label_key, plan_runs, run_options

__all__ = ["RECORDED_PREFIX", "DATASET_NAMES", "real_runs", "real_crowd_tables", "real_crowd_sentences"]

RECORDED_PREFIX = "recorded:"
#: Display names of the shipped dataset folders.
DATASET_NAMES = {"atc_20121024": "ATC", "edinburgh_forum": "Edinburgh", "eth_ucy": "ETH/UCY"}
#: Planners that read the crowd on their own memory (compared with A*), by label without a back-end.
_MEMORY_AWARE = ("rho", "rho-guided", "cg1+olm", "cg2+pum")


def _own_labels(labels: set[str], base: str) -> list[str]:
    """The labels of planner ``base`` on its own memory: ``rho`` → ``rho/qp-daqp`` (any back-end)."""
    return sorted(lab for lab in labels if lab == base or (lab.startswith(base + "/") and "+" not in lab))


def _dataset(scenario: str) -> str:
    folder = str(scenario)[len(RECORDED_PREFIX) :].split("/", 1)[0]
    return DATASET_NAMES.get(folder, folder)


def real_runs(df: pd.DataFrame) -> pd.DataFrame:
    """The plan rows on recorded scenes, with columns ``dataset`` and ``label`` (module docstring)."""
    runs = plan_runs(df)
    if not len(runs) or "scenario" not in runs:
        return runs.iloc[0:0]
    runs = runs[runs["scenario"].astype(str).str.startswith(RECORDED_PREFIX)].copy()
    if not len(runs):
        return runs
    runs["dataset"] = runs["scenario"].map(_dataset)
    olm = (
        runs["options"].map(lambda o: run_options(o).get("olm", "fremen")) if "options" in runs else "fremen"
    )
    runs["label"] = [
        lab if o == "fremen" else f"{lab}[{o}]" for lab, o in zip(runs["label"], olm, strict=True)
    ]
    return runs


def _col(runs: pd.DataFrame, name: str) -> pd.Series:
    return pd.to_numeric(runs[name], errors="coerce") if name in runs else pd.Series(np.nan, runs.index)


def _encounter_source(runs: pd.DataFrame) -> str:
    """``social`` when the rows hold the open-loop encounter columns, else ``replay``."""
    return (
        "social"
        if "social_personal_people" in runs and runs["social_personal_people"].notna().any()
        else "replay"
    )


def _rate(v: pd.Series) -> str:
    v = v.dropna()
    return "–" if not len(v) else f"{100.0 * float(v.astype(bool).mean()):.0f} % ({len(v)})"


def real_crowd_tables(df: pd.DataFrame) -> list[Table]:
    """The "Real crowds" table (per dataset × planner) and its sentences as the table's note."""
    runs = real_runs(df)
    if not len(runs):
        return []
    src = _encounter_source(runs)
    ok = runs["success"].fillna(False).astype(bool)
    rows = []
    for (ds, label), g in sorted(
        runs.groupby(["dataset", "label"]), key=lambda kv: (kv[0][0], label_key(kv[0][1]))
    ):
        r = g[ok[g.index]]
        if "closed_loop_success" in g and g["closed_loop_success"].notna().any():
            cl = g["closed_loop_success"]
        elif "closed_loop_status" in g:
            cl = g["closed_loop_status"].map(lambda s: s == "reached", na_action="ignore")
        else:
            cl = pd.Series(dtype=object)
        rows.append(
            {
                "dataset": ds,
                "planner": label,
                "plans": len(g),
                "reached": f"{100.0 * len(r) / len(g):.0f} %",
                "intimate people": fmt_ci(*mean_ci(_col(r, f"{src}_intimate_people"))[:2]),
                "personal people": fmt_ci(*mean_ci(_col(r, f"{src}_personal_people"))[:2]),
                "personal zone (s)": fmt_ci(*mean_ci(_col(r, f"{src}_personal_s"))[:2], digits=1),
                "min distance (m)": fmt_ci(*mean_ci(_col(r, f"{src}_min_distance_m"))[:2]),
                "travel time (s)": fmt_ci(*mean_ci(_col(r, "travel_time_s"))[:2], digits=1),
                "closed loop ok (tethered)": _rate(cl),
                "closed loop ok (replay)": _rate(g["replay_success"]) if "replay_success" in g else "–",
            }
        )
    where = (
        "along the planned path at the yardstick's speeds (social_*)"
        if src == "social"
        else "along the strictly replayed closed-loop drive (replay_*; these rows hold no social_* columns)"
    )
    note = (
        f"Encounters: distinct recorded people within 0.45 m / 1.2 m of the robot {where}; mean ± 95 % CI "
        "over the plans that reached. Closed loop ok: arrived without any collision (plans that ran it, "
        "count in brackets). " + " ".join(real_crowd_sentences(runs))
    )
    ysticks = sorted(map(str, runs["yardstick"].dropna().unique())) if "yardstick" in runs else ["–"]
    return [
        Table(
            f"Real crowds: plans scored against the recorded people (yardstick {', '.join(ysticks)})",
            pd.DataFrame(rows),
            note,
            source_of(runs),
        )
    ]


def _paired(runs: pd.DataFrame, a: str, b: str, column: str) -> tuple[pd.Series, pd.Series]:
    """Values of ``column`` of labels ``a`` and ``b`` on the same (scene, seed), both reached."""
    ok = runs["success"].fillna(False).astype(bool)
    key = ["scenario", "seed"]

    def side(label: str) -> pd.Series:
        g = runs[(runs["label"] == label) & ok]
        return (
            pd.Series(_col(g, column).to_numpy(), index=pd.MultiIndex.from_frame(g[key]))
            .groupby(level=[0, 1])
            .first()
        )

    sa, sb = side(a), side(b)
    both = sa.index.intersection(sb.index)
    return sa.loc[both], sb.loc[both]


def _verdict(mean: float, half: float) -> str:
    if not math.isfinite(mean) or not math.isfinite(half):
        return "too few paired plans to tell"
    if mean + half < 0:
        return "fewer"
    if mean - half > 0:
        return "more"
    return "no difference at 95 %"


def real_crowd_sentences(runs: pd.DataFrame) -> list[str]:
    """One generated sentence per comparison (module docstring); ``runs`` from :func:`real_runs`."""
    if not len(runs):
        return []
    src = _encounter_source(runs)
    col = f"{src}_personal_people"
    out = []
    for ds, g in sorted(runs.groupby("dataset")):
        labels = set(g["label"])
        for label in [lab for base in _MEMORY_AWARE for lab in _own_labels(labels, base)]:
            if "astar" not in labels:
                continue
            x, a = _paired(g, label, "astar", col)
            m, h, n = mean_ci((x - a).to_numpy(float))
            tx, ta = _paired(g, label, "astar", "travel_time_s")
            ts, tsh, _ = paired_ts(ta.to_numpy(float), tx.to_numpy(float))
            word = _verdict(m, h)
            t_s = fmt_ci(ts, tsh, 1, 100.0, " %")
            met = {"fewer": "fewer", "more": "more"}.get(word)
            said = f"met {met} real people than A*" if met else f"met as many real people as A* ({word})"
            out.append(
                f"{ds}: {label} {said} within 1.2 m: {fmt_ci(m, h)} people per plan against A*, "
                f"{n} paired plans; T_s against A* {t_s}."
            )
        for kind in ("fremen", "whyte"):
            lab = "cg1+olm" if kind == "fremen" else "cg1+olm[whyte]"
            if lab not in set(g["label"]) or "cg1+olm[mean]" not in set(g["label"]):
                continue
            x, a = _paired(g, lab, "cg1+olm[mean]", col)
            m, h, n = mean_ci((x - a).to_numpy(float))
            word = _verdict(m, h)
            beat = {"fewer": "beat", "more": "lost to"}.get(word, f"did not beat ({word})")
            out.append(
                f"{ds}: CG1 on the time-aware {kind} OLM {beat} the time-averaged mean: "
                f"{fmt_ci(m, h)} people within 1.2 m per plan against the mean's, {n} paired plans."
            )
    return out
