"""How far the implementation follows the paper: every element of eq. 10–37 and Algorithms 1–2.

Each :class:`Element` says what the paper prints, whether we implement it **as printed**, as **our
reading** (the paper is silent or ambiguous there: the choice is ours and labelled so), or as **our
addition** (something the paper does not have), and which registered variants test the other
reading. Each :class:`Parameter` is one value the paper does not give, with the value the code uses
(read from the code, so it cannot drift) and where it was chosen. The report's "Fidelity to the
paper" section is :func:`fidelity_tables`; ``tests/test_fidelity.py`` checks that every variant
named here is registered.

A variant is written ``kind:name`` with kind one of ``planner``, ``memory``, ``olm``, ``yardstick``,
``scenario`` (the registries of ``rho-bench list``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import pandas as pd

from rho_bench.report.provenance import source_of
from rho_bench.report.tables import Table, run_options

__all__ = ["Element", "Parameter", "ELEMENTS", "PARAMETERS", "missing_variants", "fidelity_tables"]

AS_PRINTED = "as printed"
OUR_READING = "our reading"
OUR_ADDITION = "our addition"
#: Where we run something else than the paper prints (the printed form kept as a registered variant).
OUR_DEPARTURE = "ours, not as printed"
STATUSES = (AS_PRINTED, OUR_READING, OUR_ADDITION, OUR_DEPARTURE)


@dataclass(frozen=True)
class Element:
    """One element of the paper's method.

    Attributes
    ----------
    where : str
        Equation, remark or algorithm line (``"eq. 14"``).
    paper : str
        What the paper prints, in a few words.
    status : str
        One of :data:`STATUSES`.
    ours : str
        What the code does, and why where it is a reading or an addition.
    variants : tuple of str
        Registered ``kind:name`` entries that run the other reading(s).
    """

    where: str
    paper: str
    status: str
    ours: str
    variants: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if self.status not in STATUSES:
            raise ValueError(f"status: must be one of {STATUSES}, got {self.status!r}")


@dataclass(frozen=True)
class Parameter:
    """A value the paper does not give.

    Attributes
    ----------
    name : str
    value : callable
        Returns the value the code uses, as text (read from the code at report time).
    chosen : str
        Where and how it was chosen.
    """

    name: str
    value: Callable[[], str]
    chosen: str


ELEMENTS: tuple[Element, ...] = (
    # ---- PPUM: the working memory (Section II-A)
    Element("eq. 10–12", "WM: Kalman-filtered pedestrians as a GMM, weights w_i = 1/n_p, covariance P_k",
            AS_PRINTED, "constant-velocity Kalman filter per person (x, y, vx, vy), position block of P_k "
            "as each component's covariance, equal weights"),
    Element("eq. 10–12 (tracking)", "“the sensor tracking each pedestrian's movements independently”",
            OUR_ADDITION, "data association (gated Hungarian), track birth and death (memory/tracker.py: "
            "birth_hits, death_misses); the paper gives no tracker"),
    # ---- OLM (Section II-B)
    Element("Section II-B", "the OLM predicts by Warped Hypertime (Vintr 2019)", OUR_READING,
            "FreMEn per cell by default (hours of history cannot fit hypertime's weekly periods; see "
            "memory/hypertime.py); Warped Hypertime and the per-cell mean are registered OLMs",
            ("olm:whyte", "olm:mean")),
    # ---- Remark 1 / eq. 14
    Element("eq. 14 (Remark 1)", "each map normalised on its own over the grid: p̂ = p / Σ p", AS_PRINTED,
            "memory `ppum`: the OLM's map and the WM's GMM (weights 1/n_p) each divided by its own sum, "
            "then eq. 19–30 and nothing after",
            ("memory:ppum-shared", "memory:ppum-shared-eq26-g1-fresh")),
    # ---- eq. 19
    Element("eq. 19", "BPA m(C) = p̂ (the normalised map itself)", AS_PRINTED,
            "`normalized` BPA; masses ~1/cells, so eq. 30 returns about their product on observed cells",
            ("memory:ppum-occ-eq26-g1-fresh", "memory:ppum-peak-eq26-g1-fresh")),
    # ---- eq. 25–26
    Element("eq. 25–26", "m̄ = w_s m_s + w_f m_f; m_s' = m_s, m_f' = 2 m̄ − m_f", AS_PRINTED,
            "as printed; m_f' can leave [0, 1] and is clipped (the paper does not say)",
            ("memory:ppum-norm-mean-g1-fresh",)),
    # ---- eq. 29
    Element("eq. 29 (Remark 2)", "w_s = (e^{Σγ} + 1)/2, Σ the mean covariance; γ a scale factor",
            OUR_READING, "Σ = mean position variance of the tracks (m²); γ is not given: γ = −1 /m² "
            "by our unit rule (no scale of ours; w_s ≈ 0.995 for Kalman tracks); γ = −100 /m² by our "
            "median-Σ rule (e^{γ Σ_med} = e^{−1} on development seeds)",
            ("memory:ppum-norm-eq26-g100-fresh",)),
    # ---- eq. 30
    Element("eq. 30", "Dempster's rule on {C, NC}", AS_PRINTED,
            "as printed; total conflict (denominator 0, possible after clipping) trusts the sensor (ours)"),
    # ---- Algorithm 1 over time
    Element("Algorithm 1", "fuse “the overlaying area of m_s and m_f” while m_s is not empty", OUR_READING,
            "each cell keeps its latest WM evidence, replaced when seen again; estimate(t) fuses it with the "
            "OLM at t; never-seen cells return the OLM. Evidence ageing (τ = 30 s) is ours",
            ("memory:ppum-norm-eq26-g1-aged", "memory:ppum-chosen")),
    Element("PUM (baseline)", "the predecessor (Ge 2023); no public formula", OUR_READING,
            "OLM + e^{−age/τ}(WM − OLM) on seen cells, τ = 20 s", ("memory:pum",)),
    # ---- RHO (Section III)
    Element("eq. 31", "Σ‖wp_i − goal‖ + p(d_e2g) Σ P(wp_i)", AS_PRINTED,
            "as printed; P is divided by its map maximum so α means the same on every memory (ours; "
            "`density_scale = \"none\"` keeps the raw values)"),
    Element("Remark 3", "p(d_e2g) = α d_e2g, α a weighting factor", AS_PRINTED,
            "as printed; d_e2g is the previous sub-path's end-to-goal distance; α is not given "
            "(parameters below)"),
    Element("eq. 33–34",
            "step ≤ d_I (d_I/n near the goal); sub-path length ≤ d_l (≤ d_e2g near the goal)", AS_PRINTED,
            "as printed, as second-order-cone / polygonal constraints per back-end"),
    Element("eq. 36", "‖wp_i − O_j‖ ≥ r_j + d_safe", AS_PRINTED,
            "as printed; walls as chains of circles (ours)"),
    Element("eq. 37–38", "no segment crosses an inflated obstacle (law of cosines)", OUR_READING,
            "the exact segment–circle clearance, an exact equivalent of eq. 37–38"),
    Element("Algorithm 2, line 5", "“Create series of random waypoints” for every sub-problem",
            AS_PRINTED, "`rho`: K random feasible sub-paths per sub-problem from the run seed, plus the "
            "warm start as one more candidate; the lowest eq. 31 cost that is exactly feasible wins. K and "
            "the sampling rule (straight sub-paths at random headings) are ours "
            "(planners/random_starts.py)", ("planner:rho-warm",)),
    Element("Algorithm 2, lines 8–12", "keep wp_2 of each sub-path; stop when ‖wp_n − goal‖ ≤ d_s",
            AS_PRINTED,
            "as printed; at the stop the rest of the sub-path and the goal are appended (ours: the paper's "
            "path ends within d_s of the goal)"),
    Element("Algorithm 2 (loop safety)", "a while loop with no other exit", OUR_ADDITION,
            "iteration cap, stall rule (d_e2g must improve by 0.05 m per 20 iterations), restart from the "
            "straight guess after 3 stalled iterations, the failed-sub-problem safeguard (cold retry, then a "
            "feasible tail), a bounds box on the waypoints, a final exact check of the whole path"),
    Element("Section III-C (solver)", "CasADi", OUR_READING,
            "one formulation compiled to CasADi (IPOPT, sqpmethod), CVXPY SCP and a sequential QP; the "
            "SQP families project the density Hessian onto PSD (QP) or clip it (CasADi sqpmethod), which "
            "removes the lateral push on a patch's centreline; IPOPT uses the exact Hessian",
            ("planner:rho",)),
    Element("Section III-C", "“RHO … plans on PPUM”; a guide route is not in the paper", OUR_ADDITION,
            "`rho-guided`: each sub-problem aims at a carrot on a congestion-aware grid route",
            ("planner:rho-guided",)),
    # ---- Baselines and evaluation (Section IV)
    Element("CG1 (Zhang 2020)", "congestion-aware A*; no cost given", OUR_READING,
            "8-connected grid search, edge cost d (1 + β ρ) on the OLM", ("planner:cg1",)),
    Element("CG2 (Ge 2023)", "congestion-aware A* on PUM; no cost given", OUR_READING,
            "CG1's search on the PUM map", ("planner:cg2",)),
    Element("Section IV-B (travel time)", "a 1 m corridor along the path and a travel-time model (Trautman "
            "2015); no formula", OUR_READING,
            "1 m pieces, the truth's density in each piece's corridor when the robot gets there; v(ρ) from "
            "a yardstick: `robot-crowd` (fitted on the paper's Table II benchmark cells, RHO held out), "
            "Weidmann's pedestrian curve, and the A*-only fit",
            ("yardstick:robot-crowd", "yardstick:weidmann", "yardstick:robot-crowd-astar")),
    Element("eq. (T_s)", "T_s = (T_ben − T_RHO) / T_ben", AS_PRINTED,
            "as printed, on mean travel times (the paper's ratio of means); the paired per-seed mean with "
            "its 95 % CI beside it"),
    Element("Section IV-A (Case 1 feed)", "PUM fed the exact anomalous coordinates, PPUM the noisy ones",
            AS_PRINTED,
            "protocol `paper`; the symmetric feed (both noisy) and the robot's own sensor are ours",
            ("scenario:case1-anomaly1-paper", "scenario:case1-anomaly1-paper-symmetric",
             "scenario:case1-anomaly1")),
    Element("Section IV-B (Case 2 room)", "20 m × 20 m, 15 random obstacles, 30/60/100 people, 30 tests",
            OUR_READING, "as printed where given; how the crowd moves (groups gathering at 3–6 spots), the "
            "obstacle radii, start (1, 1) and goal (19, 19) are ours (worlds/scenarios/case2.toml)",
            ("scenario:case2", "scenario:case2-roaming")),
    Element("Section IV-C (Case 3.1 corridor)", "a path every minute for 20 min; no seed count given",
            OUR_READING, "10 seeds (15 before 2026-12-18: cut for the committed report's sweep budget, "
            "`--seeds 15` restores them); start and goal drawn per (seed, minute) on the corridor's ends"),
    Element("Section IV-C (Case 3.2 city)",
            "four attractors at the map's cross points; N_a = 0, 5, 10, 15, 20",
            OUR_DEPARTURE, "`case3-city`: three attractors on the start–goal line where flows cross it, so "
            "the anomalies' crowd meets the routes (issue 23; at the cross points the line saw 0.02 "
            "people/m²); N_a ∈ {0, 20} (the grid's ends, for the sweep budget), 10 seeds, no closed loop. "
            "The printed placement is `case3-city-sparse` (3 seeds)",
            ("scenario:case3-city-sparse",)),
    Element("Section IV (evaluation)", "travel time only", OUR_ADDITION,
            "the ORCA closed loop (tethered and strict replay: arrival, collision, timeout rates) and the "
            "social-navigation metrics (Vintr's encounters within 0.45 / 1.2 m, minimum distance, path "
            "efficiency and irregularity; rho_bench/evaluation/social.py), and the plans through recorded "
            "crowds (experiment real-crowds)"),
)


def _rho(field: str) -> Callable[[], str]:
    def value() -> str:
        from rho_bench.planners.rho_config import RHOConfig

        return f"{getattr(RHOConfig(), field):g}"

    return value


def _const(module: str, name: str, fmt: str = "{:g}") -> Callable[[], str]:
    def value() -> str:
        import importlib

        return fmt.format(getattr(importlib.import_module(module), name))

    return value


PARAMETERS: tuple[Parameter, ...] = (
    Parameter("RHO α (Remark 3)", _rho("alpha"),
              "rule of case2-fidelity-dev.toml on development seeds 100–109, per memory the planner plans on "
              "(the values each stored row used are in the next table)"),
    Parameter("RHO n (waypoints per sub-path)", _rho("n"), "as α (horizon grid)"),
    Parameter("RHO d_l (look-ahead, m)", _rho("d_l"),
              "as α (horizon grid, d_I = d_l / n as the paper suggests)"),
    Parameter("RHO d_I (step, m)", _rho("d_I"), "d_l / n (paper, Section III-C, item 3)"),
    Parameter("RHO d_r (m)", _rho("d_r"), "ours, fixed"),
    Parameter("RHO d_s (m)", _rho("d_s"), "ours, fixed"),
    Parameter("RHO K (random initial sub-paths)", _const("rho_bench.planners.registry", "RHO_INIT_SAMPLES"),
              "rule of case2-fidelity-dev.toml"),
    Parameter("CG1 β", _const("rho_bench.planners.cg1", "DEFAULT_BETA"),
              "rule of case2-dev.toml / case2-fidelity-dev.toml (grid extended past its edge)"),
    Parameter("PPUM γ (1/m²)", _const("rho_bench.memory_lineup", "GAMMA_UNIT"),
              "ours (eq. 29 row above)"),
    Parameter("PUM τ (s)", _const("rho_bench.memory_lineup", "PUM_TAU"), "ours"),
    Parameter("evidence ageing τ (s)", _const("rho_bench.memory_lineup", "AGEING_TAU"), "ours"),
)


def _registered() -> dict[str, set[str]]:
    from rho_bench.evaluation.yardsticks import YARDSTICKS
    from rho_bench.experiments.scenarios import SCENARIOS
    from rho_bench.memory_lineup import MEMORIES, OLMS
    from rho_bench.planners.registry import PLANNERS

    return {
        "planner": set(PLANNERS.names()),
        "memory": set(MEMORIES.names()),
        "olm": set(OLMS.names()),
        "yardstick": set(YARDSTICKS.names()),
        "scenario": set(SCENARIOS.names()),
    }


def missing_variants(elements: tuple[Element, ...] = ELEMENTS) -> list[str]:
    """Every ``kind:name`` named by ``elements`` that no registry holds (empty when all are)."""
    reg = _registered()
    out = []
    for e in elements:
        for v in e.variants:
            kind, _, name = v.partition(":")
            if name not in reg.get(kind, set()):
                out.append(f"{e.where}: {v}")
    return out


#: Options of a stored plan row that are the paper's open parameters.
ROW_PARAMETERS: tuple[str, ...] = ("alpha", "n", "d_l", "d_I", "init_samples", "rho_init", "beta")


def used_parameters(df: pd.DataFrame) -> pd.DataFrame:
    """The open parameters each planner × memory actually ran with, from the stored rows' options."""
    need = {"planner", "memory", "options"}
    if not len(df) or not need <= set(df.columns):
        return pd.DataFrame()
    rows = []
    for (planner, memory), g in df[df["task"].eq("plan")].groupby(["planner", "memory"], dropna=False):
        vals: dict[str, set[str]] = {}
        for raw in g["options"]:
            for k, v in run_options(raw).items():
                if k in ROW_PARAMETERS:
                    vals.setdefault(k, set()).add(f"{v:g}" if isinstance(v, float) else str(v))
        if vals:
            rows.append({"planner": planner, "memory": memory,
                         **{k: ", ".join(sorted(vals[k])) for k in ROW_PARAMETERS if k in vals}})  # fmt: skip
    return pd.DataFrame(rows).fillna("")


def fidelity_tables(df: pd.DataFrame | None = None) -> list[Table]:
    """The report's fidelity section: the elements, the open parameters, and what the rows used."""
    el = pd.DataFrame(
        [{"where": e.where, "paper": e.paper, "ours": e.status, "what the code does": e.ours,
          "variants that test another reading": ", ".join(e.variants) or "–"} for e in ELEMENTS]  # fmt: skip
    )
    par = pd.DataFrame([{"parameter": p.name, "default in the code": p.value(), "chosen": p.chosen}
                        for p in PARAMETERS])  # fmt: skip
    out = [
        Table("Every element of the method: as printed, our reading, or our addition", el,
              "Generated from rho_bench/report/fidelity.py; every variant named is a registered name."),
        Table("Every parameter the paper does not give", par),
    ]
    used = used_parameters(df) if df is not None else pd.DataFrame()
    if len(used):
        out.append(Table("The open parameters each planner ran with (from the stored rows' options; blank "
                         "= the code's default above)", used,
                         source=source_of(df[df["task"].eq("plan")])))  # fmt: skip
    return out
