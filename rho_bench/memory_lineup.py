"""The memory line-up: every crowd memory and OLM kind by name, PPUM's readings, a planner's memories.

Where a reader looks for "which memories are there": the classes live in :mod:`memory` (they know
nothing of planning), the names in this module, one registry line each. It imports only
:mod:`memory` and :mod:`rho_bench.registry`, so every floor of :mod:`rho_bench` (worlds, planners,
evaluation, experiments, report, commands) may read it without importing a world.

- :data:`MEMORIES` — every crowd memory a planning instance or a memory evaluation can use (name →
  :class:`MemoryKind`, entry-point group ``rho_bench.memories``). :func:`build_memories` makes
  fresh ones on an OLM; :data:`MEMORY_NAMES` is the line-up scored in Case 1: ``olm``, ``pum``,
  ``ppum`` (eq. 14 + eq. 25–30 as printed), ``ppum-occupancy`` (occupancy BPA), ``ppum-ageing``
  (evidence ageing). Several names are **aliases** (``MEMORIES.alias(name, target)``): the same
  memory under a shorter or older name, e.g. ``ppum`` = ``ppum-norm-eq26-g1-fresh``, ``ppum-chosen``
  = ``ppum-peak-eq26-g1-aged``; ``rho-bench list`` shows them as "alias of ...".
- :data:`PPUM_READINGS` — the fusion's readings as a grid (:class:`PPUMReading`, each a registered
  memory ``ppum-<bpa>-<balance>-g<|γ|>-<ageing>``): BPA ``norm`` (eq. 19 on eq. 14 as printed: each
  source normalised on its own, nothing after eq. 30), ``shared`` (ours: eq. 19 on one shared
  normaliser, the fused cells rescaled to eq. 25's mass), ``occ`` (occupancy), ``peak``
  (peak-scaled); balance ``eq26`` (printed) or ``mean``; γ = :data:`GAMMA_UNIT` (−1 /m², ours: the
  unit rule) or :data:`GAMMA_SIGMA` (−100 /m², ours: the median-Σ rule) — the paper gives no γ;
  evidence ``fresh`` (no ageing) or ``aged`` (τ = :data:`AGEING_TAU`). :data:`PRINTED_READING` is
  the paper's (with γ ours); :data:`CHOSEN_READING` the one the rule picked (memory ``ppum-chosen``).
- :data:`OLMS` — the OLM registry (name → :class:`OLMKind`, entry-point group ``rho_bench.olms``):
  ``fremen`` (FreMEn, the default), ``whyte`` (:class:`memory.WarpedHypertime`, Vintr et al. 2019),
  ``mean`` (the per-cell mean, FreMEn of order 0). :func:`make_olm_model` makes an unfitted model;
  fitting one on a simulated world is :func:`rho_bench.worlds.olm_fitting.fit_olm`.

A new memory: its class in :mod:`memory` (if it is new) and one line here,
``MEMORIES.add(name, MemoryKind(name, build, description))``; a new OLM kind: one ``OLMS.add(name,
OLMKind(...))`` line. Plug-ins return ``{name: MemoryKind}`` / ``{name: OLMKind}`` from an entry point.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from memory import (
    PPUM,
    PUM,
    CountModel,
    FreMEn,
    OfflineMemory,
    OfflineOnly,
    WarpedHypertime,
    WorkingMemory,
)
from rho_bench.registry import Registry

__all__ = [
    "MEMORY_NAMES",
    "MEMORIES",
    "MemoryKind",
    "OLMS",
    "OLMKind",
    "DEFAULT_OLM",
    "FREMEN_ORDER",
    "PPUMReading",
    "PPUM_READINGS",
    "PRINTED_READING",
    "SHARED_READING",
    "CHOSEN_READING",
    "GAMMA_UNIT",
    "GAMMA_SIGMA",
    "PUM_TAU",
    "AGEING_TAU",
    "make_olm_model",
    "build_memories",
]


#: The memories of the Case 1 table, in order.
MEMORY_NAMES = ("olm", "pum", "ppum", "ppum-occupancy", "ppum-ageing")

#: FreMEn settings for the simulated OLM.
FREMEN_ORDER = 3
FREMEN_PERIODS = 24
#: Warped Hypertime settings for the simulated OLM (``whyte``): latent classes, most periods, seed.
WHYTE_COMPONENTS = 4
WHYTE_MAX_PERIODS = 3
WHYTE_SEED = 0
#: The OLM kind used when none is named.
DEFAULT_OLM = "fremen"

#: PUM decay time constant (s) and PPUM ageing time constant (s).
PUM_TAU = 20.0
AGEING_TAU = 30.0
#: γ of eq. 29 (1/m²) by *our* unit rule — the paper gives no value and no rule for γ: γ = −1 in the
#: unit Σ is measured in (m²), a value that adds no scale of ours; w_s = (e^{−Σ / 1 m²} + 1)/2, so the
#: sensor's extra trust w_s − ½ falls by e at Σ = 1 m². With Kalman tracks (Σ ≈ 0.01 m²) it gives
#: w_s ≈ 0.995 whatever Σ is.
GAMMA_UNIT = -1.0
#: γ at which Σ moves w_s (1/m²), by *our* median-Σ rule (the paper gives no γ), fixed before any
#: RMSE was seen: e^{γ Σ_med} = e^{−1}, Σ_med
#: the median Σ (the tracks' mean position variance) over every sensor step of development seeds
#: 0–9 in the four Case 1 scenarios, rounded to one significant figure. Measured: robot protocol
#: 0.010 m² (5–95 %: 0.0089–0.023), paper protocol 0.0090 m² (0.0089–0.047) → γ = −100 /m², so
#: w_s = 0.70 at Σ = 0.009 m², 0.59 at 0.017 m², 0.505 at 0.047 m².
GAMMA_SIGMA = -100.0


# ---- OLM kinds ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class OLMKind:
    """One registered off-line memory model (an OLM kind).

    Attributes
    ----------
    name : str
    make : callable
        ``make(t_max, order) -> model``: an unfitted count model with ``fit(times (T,), counts (T, ny,
        nx)) -> model`` and ``predict(t) -> (ny, nx)`` expected people per cell; ``t_max`` (s, or
        ``None`` for the series' span) is the longest candidate period, ``order`` the FreMEn order the
        caller would use (kinds that are no FreMEn of that order ignore it).
    settings : callable
        ``settings(order) -> dict``: the JSON-able settings of the model ``make(·, order)`` makes; with
        the kind's name, part of the fit's disk-cache key.
    restore : callable or None
        ``restore(params, arrays) -> model``, the inverse of the fitted model's ``to_arrays()`` (no
        pickle), or ``None``: the kind's fits are never cached on disk.
    description : str
        One line for ``rho-bench list``.
    """

    name: str
    make: Callable[[float | None, int], CountModel]
    settings: Callable[[int], dict]
    restore: Callable[[dict, dict], CountModel] | None
    description: str


#: Every OLM model (entry-point group ``rho_bench.olms`` for plug-ins: a callable returning
#: ``{name: OLMKind}``).
OLMS: Registry[OLMKind] = Registry("olm", "rho_bench.olms")
OLMS.add(
    "fremen",
    OLMKind(
        "fremen",
        lambda t_max, order: FreMEn(order=order, n_periods=FREMEN_PERIODS, t_max=t_max),
        lambda order: {"order": int(order), "n_periods": FREMEN_PERIODS},
        FreMEn.from_arrays,
        "FreMEn per cell (the k strongest of the periods t_max / i; the default)",
    ),
)
OLMS.add(
    "whyte",
    OLMKind(
        "whyte",
        lambda t_max, order: WarpedHypertime(
            max_periods=WHYTE_MAX_PERIODS,
            n_components=WHYTE_COMPONENTS,
            n_periods=FREMEN_PERIODS,
            t_max=t_max,
            seed=WHYTE_SEED,
        ),
        lambda order: {
            "max_periods": WHYTE_MAX_PERIODS,
            "n_components": WHYTE_COMPONENTS,
            "n_periods": FREMEN_PERIODS,
            "seed": WHYTE_SEED,
        },
        WarpedHypertime.from_arrays,
        "Warped Hypertime (a latent-class mixture over warped time, Vintr et al. 2019)",
    ),
)
OLMS.add(
    "mean",
    OLMKind(
        "mean",
        lambda t_max, order: FreMEn(order=0, n_periods=FREMEN_PERIODS, t_max=t_max),
        lambda order: {"order": 0, "n_periods": FREMEN_PERIODS},
        FreMEn.from_arrays,
        "per-cell mean of the history (FreMEn of order 0)",
    ),
)


def make_olm_model(olm: str, t_max: float | None, order: int = FREMEN_ORDER) -> CountModel:
    """An unfitted count model of kind ``olm`` (:data:`OLMS`).

    Raises
    ------
    ValueError
        ``olm: unknown ...`` naming the known kinds.
    """
    return OLMS.get(str(olm)).make(t_max, int(order))


# ---- PPUM's readings ------------------------------------------------------------------------------
@dataclass(frozen=True)
class PPUMReading:
    """One reading of PPUM's fusion (see :mod:`memory.ppum` and :mod:`memory.fusion`).

    Attributes
    ----------
    bpa : {"normalized", "shared", "occupancy", "peak"}
        The basic probability assignment: ``normalized`` — eq. 19 on eq. 14 as printed (each source
        normalised on its own; eq. 25–30 and nothing after); ``shared`` — ours, eq. 19 on one shared
        normaliser with the fused cells rescaled to eq. 25's mass (``PPUM(normaliser="shared")``, the
        reading memory ``ppum`` had before); ``occupancy``; ``peak``.
    balance : {"paper", "mean"}
        Eq. 26 as printed, or the mean reading m_f' = 2 m̄ − m_s.
    gamma : float
        γ of eq. 29 (1/m²), < 0; the paper gives none, both grid values are ours
        (:data:`GAMMA_UNIT`, :data:`GAMMA_SIGMA`).
    ageing : bool
        Whether stale evidence relaxes to the OLM (τ = :data:`AGEING_TAU` s).
    """

    bpa: str
    balance: str
    gamma: float
    ageing: bool

    @property
    def name(self) -> str:
        """``ppum-<bpa>-<balance>-g<|γ|>-<fresh|aged>``; the printed one is ``ppum-norm-eq26-g1-fresh``."""
        bpa = {"normalized": "norm", "shared": "shared", "occupancy": "occ", "peak": "peak"}[self.bpa]
        bal = {"paper": "eq26", "mean": "mean"}[self.balance]
        return f"ppum-{bpa}-{bal}-g{abs(self.gamma):g}-{'aged' if self.ageing else 'fresh'}"

    def differs_from(self, other: PPUMReading) -> int:
        """How many of the four factors differ from ``other``'s."""
        return sum(
            a != b
            for a, b in zip(
                (self.bpa, self.balance, self.gamma, self.ageing),
                (other.bpa, other.balance, other.gamma, other.ageing),
                strict=True,
            )
        )

    def build(self, olm: OfflineMemory, wm: Callable[[], WorkingMemory]) -> PPUM:
        """A fresh :class:`memory.PPUM` of this reading on ``olm`` (named after the reading)."""
        return PPUM(
            olm,
            gamma=self.gamma,
            mode="normalized" if self.bpa == "shared" else self.bpa,
            normaliser="shared" if self.bpa == "shared" else "own",
            balance_rule=self.balance,
            ageing_tau=AGEING_TAU if self.ageing else None,
            working_memory=wm(),
            name=self.name,
        )


#: The paper's reading (memory ``ppum``): eq. 19 masses of eq. 14 as printed (each source normalised on
#: its own), eq. 25–26 as printed, eq. 30, nothing after, no ageing; γ = :data:`GAMMA_UNIT`, which is
#: *ours* (the paper gives no γ).
PRINTED_READING = PPUMReading("normalized", "paper", GAMMA_UNIT, False)

#: Ours: the printed reading with the former ``normalized`` fusion — one shared normaliser and the
#: eq. 25 rescale (``ppum-shared-eq26-g1-fresh``, the same numbers as memory ``ppum-shared``).
SHARED_READING = PPUMReading("shared", "paper", GAMMA_UNIT, False)

#: Every reading of the grid (4 BPA × 2 balance rules × 2 γ × ageing on/off), printed one first.
PPUM_READINGS: tuple[PPUMReading, ...] = (PRINTED_READING,) + tuple(
    r
    for r in (
        PPUMReading(bpa, bal, g, age)
        for bpa in ("normalized", "shared", "occupancy", "peak")
        for bal in ("paper", "mean")
        for g in (GAMMA_UNIT, GAMMA_SIGMA)
        for age in (False, True)
    )
    if r != PRINTED_READING
)

#: The default reading, chosen on development seeds 0–9 by the rule written in
#: ``rho_bench/experiments/builtin/case1-fusion-dev.toml`` before any result was seen: lowest mean over
#: the four cells {Anomaly 1, 2} × {robot, paper} of the mean average-RMSE over seeds 0–9; within 1 %
#: of the lowest, the fewest factors changed from the printed reading, then the lower score
#: (``rho_bench.report.fusion.select_reading`` on ``rho-bench run case1-fusion-dev``). Scores (×10⁻³):
#: ppum-peak-eq26-g1-aged 6.351, ppum-peak-eq26-g100-aged 6.379, ppum-peak-mean-g1-aged 6.409 (the
#: three within 1 %; the first changes 2 factors, the others 3), next ppum-shared-mean-g100-aged 6.500;
#: the then-printed reading (now ppum-shared-eq26-g1-fresh) 8.166; for comparison OLM 7.207, PUM 6.183
#: (PUM beat every reading). That sweep predates the literal eq. 14 readings (``norm``) and the paper's
#: Case 1 feed (PUM fed the exact positions; PPUM's numbers do not depend on it, PUM's do): it is to be
#: re-run; until then this stays the default.
CHOSEN_READING = PPUMReading("peak", "paper", GAMMA_UNIT, True)


# ---- memories ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class MemoryKind:
    """One registered crowd memory.

    Attributes
    ----------
    name : str
    build : callable or None
        ``build(olm, working_memory) -> memory``: a fresh memory on the off-line memory ``olm``
        (:class:`memory.OfflineMemory`), ``working_memory()`` making its
        :class:`memory.WorkingMemory`. ``None`` for ``truth``, which is the ground truth itself
        (no OLM, no sensor).
    description : str
        One line for ``rho-bench list``.
    """

    name: str
    build: Callable[[OfflineMemory, Callable[[], WorkingMemory]], Any] | None
    description: str


#: Every crowd memory a planning instance or a memory evaluation can use (entry-point group
#: ``rho_bench.memories`` for plug-ins: a callable returning ``{name: MemoryKind}``).
MEMORIES: Registry[MemoryKind] = Registry("memory", "rho_bench.memories")


def _register(name: str, build: Callable[..., Any] | None, description: str) -> None:
    MEMORIES.add(name, MemoryKind(name, build, description))


_register("truth", None, "ground truth at planning time (people/m²): the oracle, no memory")
_register("olm", lambda olm, wm: OfflineOnly(olm), "off-line memory alone (FreMEn on regular runs)")
_register("pum", lambda olm, wm: PUM(olm, tau=PUM_TAU, working_memory=wm()), "PUM, normalized BPA")
_register(
    "pum-occupancy",
    lambda olm, wm: PUM(olm, tau=PUM_TAU, mode="occupancy", working_memory=wm()),
    "PUM, occupancy BPA",
)

# The older names of readings: the same memory (same class, same settings, same numbers), declared as
# aliases so that `rho-bench list` shows each memory once.
MEMORIES.alias("ppum", PRINTED_READING.name, "PPUM as printed")
MEMORIES.alias("ppum-shared", SHARED_READING.name, "memory ppum before eq. 14 was made literal")
MEMORIES.alias("ppum-occupancy", "ppum-occ-eq26-g1-fresh")
MEMORIES.alias("ppum-ageing", "ppum-norm-eq26-g1-aged")
MEMORIES.alias("ppum-occupancy-ageing", "ppum-occ-eq26-g1-aged")
MEMORIES.alias("ppum-mean-balance", "ppum-norm-mean-g1-fresh")
MEMORIES.alias("ppum-occupancy-mean-balance", "ppum-occ-mean-g1-fresh")

_BPA_TEXT = {
    "normalized": "normalized (eq. 14 per source, nothing after eq. 30)",
    "shared": "normalized on one shared normaliser + eq. 25 rescale (ours)",
    "occupancy": "occupancy (ours)",
    "peak": "peak-scaled (ours)",
}
_GAMMA_TEXT = {GAMMA_UNIT: "ours, unit rule", GAMMA_SIGMA: "ours, median-Sigma rule"}

for _r in PPUM_READINGS:
    _register(
        _r.name,
        _r.build,
        f"PPUM reading: BPA {_BPA_TEXT[_r.bpa]}, eq. 26 {_r.balance}, "
        f"gamma {_r.gamma:g} /m² ({_GAMMA_TEXT[_r.gamma]}), "
        f"{'evidence ageing' if _r.ageing else 'no ageing'}"
        + (" (the paper's printed reading; gamma ours)" if _r == PRINTED_READING else ""),
    )

MEMORIES.alias("ppum-chosen", CHOSEN_READING.name, "the reading chosen on development seeds")


def build_memories(
    olm: OfflineMemory, names: Sequence[str] = MEMORY_NAMES, person_sigma: float = 0.0
) -> dict:
    """Fresh memories on ``olm`` by name (any :data:`MEMORIES` name but ``truth``).

    ``person_sigma`` (m, >= 0): the extent of a person in each observing memory's
    :class:`memory.WorkingMemory` (default 0, the Kalman covariance alone).

    Raises
    ------
    ValueError
        On an unknown name, or ``truth`` (which is no memory).
    """

    def wm() -> WorkingMemory:
        return WorkingMemory(olm.grid, person_sigma=person_sigma)

    out = {}
    for name in names:
        kind = MEMORIES.get(name)
        if kind.build is None:
            raise ValueError(f"memory: {name!r} is not a memory that observes (it is the ground truth)")
        out[name] = kind.build(olm, wm)
    return out
