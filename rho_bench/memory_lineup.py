"""Memories on a simulated world: the OLM from regular runs, the memory line-up, the sensor feed.

- :func:`fit_olm` — simulate ``evaluation.train_runs`` **regular** runs (anomaly off) of the
  scenario with training seeds :func:`training_seed` (never an evaluated seed), count people per
  cell in ``evaluation.train_bin`` s bins (:func:`~rho_bench.worlds.truth.count_series`),
  concatenate the runs back to back (run k shifted by k × duration, so every run starts at the
  same phase) and fit the OLM model of kind ``olm`` (:data:`OLMS`; default ``fremen``:
  :class:`memory.FreMEn` order 3) with ``t_max = duration`` (candidate periods
  duration / i: the run's own trend and the flows' release periods). With ``sigma > 0`` each
  sample's people are spread by the ground truth's kernel (:func:`~rho_bench.worlds.truth.
  density_from_points`) before averaging, so the OLM predicts the same smoothed quantity the
  truth scores (Case 1 uses the truth's σ); the default 0 counts people per cell.
- :func:`build_memories` — the line-up scored in Case 1: ``olm``, ``pum``, ``ppum`` (eq. 14 + eq.
  25–30 as printed), ``ppum-occupancy`` (occupancy BPA), ``ppum-ageing`` (evidence ageing);
  ``person_sigma`` (m) is the working memory's person extent
  (:class:`memory.WorkingMemory`; Case 1 uses the truth's σ, default 0).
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
  ``mean`` (the per-cell mean, FreMEn of order 0). :func:`make_olm_model` makes an unfitted model.
  Every kind's fit is cached on disk (no pickle: the model's ``to_arrays`` / ``from_arrays``), with
  the kind and its settings in the key.
- :func:`feed_sensor` — scans at given instants (:func:`scan_times`: ``sensor.rate`` Hz): the true
  positions at the scan time (nearest sample) go through :meth:`Sensor.detect`; detections outside
  the grid are dropped; every memory gets ``observe(detections, fov_mask, t)`` (protocol ``robot``).
- :func:`feed_anomalous` — the paper's Case 1 tracking result (protocols ``paper`` and
  ``paper-symmetric``, :data:`PAPER_PROTOCOLS`): at each instant the true positions of the people an
  attractor holds (:func:`~rho_bench.worlds.crowd_sim.attracted_at`). Protocol ``paper`` (as
  printed): PUM gets them exact, every other memory with white Gaussian noise; ``paper-symmetric``
  (ours): every memory gets the noisy ones. A memory's field of view is the cells whose centre lies
  within :data:`PAPER_FOV_RADIUS` of one of the positions it is given (only the anomaly's cells are
  updated, never a claim that a cell without anomalous people is empty).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
import pandas as pd

from memory import (
    PPUM,
    PUM,
    CountModel,
    FreMEn,
    Grid,
    OfflineMemory,
    OfflineOnly,
    WarpedHypertime,
    WorkingMemory,
)
from rho_bench.registry import Registry
from rho_bench.worlds.crowd_sim import attracted_at, simulate
from rho_bench.worlds.disk_cache import cached_olm, cached_simulation
from rho_bench.worlds.scenario import Scenario
from rho_bench.worlds.sensor import Sensor
from rho_bench.worlds.trajectories import SampleIndex
from rho_bench.worlds.truth import count_series, density_from_points

__all__ = [
    "MEMORY_NAMES",
    "MEMORIES",
    "MemoryKind",
    "OLMS",
    "OLMKind",
    "DEFAULT_OLM",
    "PAPER_FOV_RADIUS",
    "PPUMReading",
    "PPUM_READINGS",
    "PRINTED_READING",
    "SHARED_READING",
    "CHOSEN_READING",
    "GAMMA_UNIT",
    "GAMMA_SIGMA",
    "make_olm_model",
    "feed_anomalous",
    "anomalous_positions",
    "anomalous_detections",
    "exact_fed",
    "PAPER_PROTOCOLS",
    "AnomalousScan",
    "training_seed",
    "fit_olm",
    "build_memories",
    "feed_sensor",
    "scan_times",
    "simulate_cached",
    "kernel_count_series",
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
#: Paper protocol: a cell is "observed" if its centre lies within this distance (m) of a detection.
PAPER_FOV_RADIUS = 1.5
#: The Case 1 protocols fed by :func:`feed_anomalous`: the paper's (PUM exact, PPUM noisy) and our
#: symmetric variant (everyone noisy).
PAPER_PROTOCOLS = ("paper", "paper-symmetric")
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


def training_seed(seed: int, k: int) -> int:
    """Seed of the k-th regular (training) run for evaluated seed ``seed``: ``1_000_003 + 1000·seed + k``.

    Evaluated seeds are expected below 1,000,000, so a training run never reuses an evaluated run.
    """
    return 1_000_003 + 1000 * int(seed) + int(k)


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


@lru_cache(maxsize=16)
def simulate_cached(
    scenario: Scenario, seed: int, duration: float | None, anomaly: bool, layout_seed: int | None
) -> pd.DataFrame:
    """:func:`~rho_bench.worlds.crowd_sim.simulate`, memoised (16 runs) and cached on disk
    (:func:`~rho_bench.worlds.disk_cache.cached_simulation`). Do not modify the result."""
    return cached_simulation(
        scenario,
        seed,
        duration,
        anomaly,
        layout_seed,
        lambda: simulate(scenario, seed, duration=duration, anomaly=anomaly, layout_seed=layout_seed),
    )


def fit_olm(
    scenario: Scenario,
    seed: int,
    grid: Grid | None = None,
    runs: int | None = None,
    duration: float | None = None,
    layout_seed: int | None = None,
    sigma: float = 0.0,
    olm: str = DEFAULT_OLM,
) -> OfflineMemory:
    """The OLM for evaluated seed ``seed``, fitted on regular runs only (see the module docstring).

    Parameters
    ----------
    scenario : Scenario
    seed : int
        The evaluated run's seed; training runs use :func:`training_seed` (seed, k).
    grid : Grid, optional
        Default ``scenario.make_grid()``.
    runs : int, optional
        Number of regular runs; default ``scenario.evaluation.train_runs``.
    duration : float, optional
        Length of each run (s); default ``scenario.duration``.
    layout_seed : int, optional
        Obstacle layout (Case 2): default ``seed`` — the training runs share the test's layout.
    sigma : float
        Kernel (m) spreading each person before the per-cell averages, >= 0; default 0 (plain
        counts per cell). Give the ground truth's σ to predict what the truth scores.
    olm : str
        The model's kind (:data:`OLMS`): ``fremen`` (default), ``whyte``, ``mean``.

    Raises
    ------
    ValueError
        Bad ``runs`` or ``sigma``, or an unknown ``olm`` (the message names the key ``olm``).
    """
    kind = OLMS.get(str(olm))
    g = scenario.make_grid() if grid is None else grid
    n = scenario.evaluation.train_runs if runs is None else int(runs)
    if n < 1:
        raise ValueError(f"runs: need at least 1 regular run, got {n}")
    T = float(scenario.duration if duration is None else duration)
    lseed = int(seed if layout_seed is None else layout_seed)
    if not (np.isfinite(sigma) and sigma >= 0):
        raise ValueError(f"sigma: must be a finite length >= 0 m, got {sigma}")
    bin_dt = scenario.evaluation.train_bin

    def fit() -> CountModel:
        times, counts = [], []
        for k in range(n):
            df = simulate_cached(scenario, training_seed(seed, k), T, False, lseed)
            tk, ck = kernel_count_series(df, g, bin_dt, 0.0, T, sigma)
            times.append(tk + k * T)
            counts.append(ck)
        model = kind.make(T, FREMEN_ORDER)
        return model.fit(np.concatenate(times), np.concatenate(counts))

    if kind.restore is None:
        return OfflineMemory(g, fit())
    settings = kind.settings(FREMEN_ORDER)
    model = cached_olm(
        scenario, seed, g, n, T, lseed, float(sigma), kind.name, settings, fit, kind.restore, _FIT_CODE
    )
    return OfflineMemory(g, model)


def kernel_count_series(
    trajectories: pd.DataFrame, grid: Grid, bin_dt: float, t0: float, t1: float, sigma: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`~rho_bench.worlds.truth.count_series` with each person spread by a Gaussian of ``sigma`` m.

    ``sigma = 0`` is exactly ``count_series``. Otherwise each sample time's people become
    :func:`~rho_bench.worlds.truth.density_from_points` (the ground truth's kernel) times the cell
    area, and each bin holds the mean over its sample times: expected people per cell,
    ``(T, ny, nx)``, at bin centres ``(T,)`` s.
    """
    if not (np.isfinite(sigma) and sigma >= 0):
        raise ValueError(f"sigma: must be a finite length >= 0 m, got {sigma}")
    if sigma == 0:
        return count_series(trajectories, grid, bin_dt, t0, t1)
    if not bin_dt > 0:
        raise ValueError(f"bin_dt: must be > 0 s, got {bin_dt}")
    nb = max(1, int(np.ceil((t1 - t0) / bin_dt - 1e-9)))
    counts = np.zeros((nb, grid.ny, grid.nx))
    per_bin = np.zeros(nb)
    df = trajectories[(trajectories["t"] >= t0) & (trajectories["t"] < t0 + nb * bin_dt)]
    for t, rows in df.groupby("t", sort=True):
        k = min(int((float(t) - t0) // bin_dt), nb - 1)
        counts[k] += density_from_points(rows[["x", "y"]].to_numpy(float), grid, sigma).values
        per_bin[k] += 1
    counts *= grid.cell_area / np.maximum(per_bin, 1)[:, None, None]
    return t0 + (np.arange(nb) + 0.5) * bin_dt, counts


#: The functions whose source is part of the OLM cache's code version.
_FIT_CODE = (training_seed, fit_olm, kernel_count_series, make_olm_model)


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
_register(
    "ppum",
    lambda olm, wm: PPUM(olm, working_memory=wm()),
    "PPUM as printed: eq. 14 per source, eq. 25-30, nothing after (gamma -1 /m², ours: unit rule)",
)
_register(
    "ppum-shared",
    lambda olm, wm: PPUM(olm, normaliser="shared", working_memory=wm()),
    "PPUM, one shared normaliser + eq. 25 rescale (ours; memory ppum before eq. 14 was made literal)",
)
_register(
    "ppum-occupancy",
    lambda olm, wm: PPUM(olm, mode="occupancy", working_memory=wm()),
    "PPUM, occupancy BPA",
)
_register(
    "ppum-ageing",
    lambda olm, wm: PPUM(olm, ageing_tau=AGEING_TAU, working_memory=wm()),
    "PPUM with evidence ageing",
)
_register(
    "ppum-occupancy-ageing",
    lambda olm, wm: PPUM(olm, mode="occupancy", ageing_tau=AGEING_TAU, working_memory=wm()),
    "PPUM, occupancy BPA, evidence ageing",
)
_register(
    "ppum-mean-balance",
    lambda olm, wm: PPUM(olm, balance_rule="mean", working_memory=wm()),
    "PPUM with the mean reading of eq. 26",
)
_register(
    "ppum-occupancy-mean-balance",
    lambda olm, wm: PPUM(olm, mode="occupancy", balance_rule="mean", working_memory=wm()),
    "PPUM, occupancy BPA, mean reading of eq. 26",
)


@dataclass(frozen=True)
class PPUMReading:
    """One reading of PPUM's fusion (see :mod:`memory.memories` and :mod:`memory.fusion`).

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
_register("ppum-chosen", CHOSEN_READING.build, "PPUM, the reading chosen on development seeds")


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


def scan_times(sensor: Sensor, t0: float, t1: float) -> np.ndarray:
    """Scan instants (s) in ``[t0, t1]`` at the sensor's rate."""
    if t1 < t0:
        return np.zeros(0)
    dt = 1.0 / sensor.spec.rate
    return t0 + dt * np.arange(int(np.floor((t1 - t0) / dt + 1e-9)) + 1)


def feed_sensor(
    memories: Iterable,
    sensor: Sensor,
    trajectories: pd.DataFrame,
    grid: Grid,
    times: Sequence[float] | np.ndarray,
    rng: np.random.Generator,
) -> int:
    """Scan at each of ``times`` (s, increasing; see :func:`scan_times`) and let every memory
    observe each scan. Returns the number of scans. The same detections go to every memory."""
    mems = list(memories)
    fov_cache: dict[tuple, np.ndarray] = {}
    index = SampleIndex(trajectories)
    times = np.asarray(times, dtype=float).reshape(-1)
    for t in times:
        pose = sensor.pose_at(float(t))
        fov = fov_cache.get(pose)
        if fov is None:
            fov = sensor.fov_mask(grid, pose)
            if sensor.spec.path is None:
                fov_cache[pose] = fov
        det = sensor.detect(index.nearest(float(t)), pose, rng)
        det = det[grid.contains(det)] if det.shape[0] else det
        for m in mems:
            m.observe(det, fov, float(t))
    return int(times.size)


def anomalous_positions(trajectories: pd.DataFrame, t: float) -> tuple[np.ndarray, np.ndarray]:
    """The true positions at ``t`` (s, nearest sample) of the people an attractor holds.

    Returns
    -------
    positions : ndarray, shape (N, 2)
        Exact positions (m), in the table's row order.
    ids : ndarray, shape (N,)
        The person id of each position.
    """
    held = attracted_at(trajectories, float(t))
    times = np.unique(trajectories["t"].to_numpy(dtype=float))
    if held.size == 0 or times.size == 0:
        return np.zeros((0, 2)), np.zeros(0, dtype=np.int64)
    k = int(np.clip(np.searchsorted(times, t), 0, times.size - 1))
    if k > 0 and abs(times[k - 1] - t) <= abs(times[k] - t):
        k -= 1
    rows = trajectories[trajectories["t"].to_numpy() == times[k]]
    rows = rows[np.isin(rows["id"].to_numpy(), held)]
    return rows[["x", "y"]].to_numpy(dtype=float), rows["id"].to_numpy(dtype=np.int64)


def _check_noise(noise_sd: float) -> float:
    if not (np.isfinite(noise_sd) and noise_sd >= 0):
        raise ValueError(f"noise_sd: must be a finite length >= 0 m, got {noise_sd}")
    return float(noise_sd)


def _with_noise(pts: np.ndarray, noise_sd: float, rng: np.random.Generator) -> np.ndarray:
    """``pts`` plus N(0, noise_sd²) per coordinate (no draw for no points or no noise)."""
    if noise_sd > 0 and pts.shape[0]:
        return pts + rng.normal(0.0, noise_sd, pts.shape)
    return pts


def anomalous_detections(
    trajectories: pd.DataFrame, t: float, noise_sd: float, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """The paper's noisy tracking result at ``t`` (s): the people an attractor holds, with white noise.

    Parameters
    ----------
    trajectories : DataFrame
        A simulated run (its ``attrs["attracted"]``, :func:`~rho_bench.worlds.crowd_sim.simulate`).
    t : float
        Time (s); positions are the nearest sample's.
    noise_sd : float
        Standard deviation (m) of the white Gaussian noise on each coordinate, >= 0.
    rng : numpy.random.Generator

    Returns
    -------
    detections : ndarray, shape (N, 2)
        Noisy positions (m): :func:`anomalous_positions` plus the noise.
    ids : ndarray, shape (N,)
        The person id of each detection.
    """
    noise_sd = _check_noise(noise_sd)
    pts, ids = anomalous_positions(trajectories, t)
    return _with_noise(pts, noise_sd, rng), ids


def exact_fed(memory: object) -> bool:
    """Whether protocol ``paper`` feeds ``memory`` the exact anomalous coordinates: a :class:`memory.PUM`
    (any BPA). Every other memory (PPUM in any reading, the OLM) gets the noisy ones."""
    return isinstance(memory, PUM)


@dataclass(frozen=True)
class AnomalousScan:
    """What the paper protocol's feed gave the memories at one instant (the ``log`` of
    :func:`feed_anomalous`).

    Attributes
    ----------
    t : float
        Time (s).
    detections : ndarray, shape (N, 2)
        The noisy positions inside the grid (m): what PPUM (and, under ``paper-symmetric``, PUM) observed.
    ids : ndarray, shape (N,)
        Person id of each detection.
    exact : ndarray, shape (M, 2)
        The exact positions inside the grid (m): what PUM observed under ``paper``.
    exact_ids : ndarray, shape (M,)
        Person id of each exact position.
    protocol : str
        ``paper`` or ``paper-symmetric``.
    """

    t: float
    detections: np.ndarray
    ids: np.ndarray
    exact: np.ndarray
    exact_ids: np.ndarray
    protocol: str


def feed_anomalous(
    memories: Iterable,
    trajectories: pd.DataFrame,
    grid: Grid,
    times: Sequence[float] | np.ndarray,
    rng: np.random.Generator,
    noise_sd: float,
    fov_radius: float = PAPER_FOV_RADIUS,
    log: list | None = None,
    protocol: str = "paper",
) -> int:
    """The paper protocol's feed: at each of ``times`` (s) every memory observes the anomalous people.

    Section IV-A: "For simplicity, we extract the coordinates of anomalous pedestrians to represent
    sensor tracking results in the PUM model. In the case of the PPUM model, which requires a GMM
    input, we manually introduce some white noise."

    Parameters
    ----------
    memories : iterable
        Memories with ``observe(detections (N, 2) m, fov (ny, nx) bool, t s)``.
    trajectories : DataFrame
        The evaluated run (with ``attrs["attracted"]``).
    grid : Grid
    times : sequence of float
        Instants (s), increasing.
    rng : numpy.random.Generator
        Draws the noise: one N(0, noise_sd²) pair per anomalous person per instant, whichever
        protocol (so PPUM sees the same detections under both).
    noise_sd : float
        White noise (m) per coordinate, >= 0.
    fov_radius : float
        A memory's field of view is the cells whose centre lies within this distance (m) of one of
        the positions it is given; none given: nothing in view (the memory keeps what it had).
    log : list, optional
        One :class:`AnomalousScan` per instant is appended to it.
    protocol : {"paper", "paper-symmetric"}
        ``paper`` (as printed): memories for which :func:`exact_fed` holds (PUM) observe the exact
        positions, the rest the noisy ones. ``paper-symmetric`` (ours): every memory observes the
        same noisy positions.

    Returns
    -------
    int
        The number of instants.

    Raises
    ------
    ValueError
        A bad ``noise_sd``, ``fov_radius`` or ``protocol``, named in the message.
    """
    noise_sd = _check_noise(noise_sd)
    if not (np.isfinite(fov_radius) and fov_radius > 0):
        raise ValueError(f"fov_radius: must be a finite length > 0 m, got {fov_radius}")
    if protocol not in PAPER_PROTOCOLS:
        raise ValueError(f"protocol: must be one of {', '.join(PAPER_PROTOCOLS)}, got {protocol!r}")
    mems = list(memories)
    exact_of = [protocol == "paper" and exact_fed(m) for m in mems]
    xc, yc = np.meshgrid(grid.x_centers, grid.y_centers)

    def inside(pts: np.ndarray, ids: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        keep = grid.contains(pts) if pts.shape[0] else np.zeros(0, bool)
        pts, ids = pts[keep], ids[keep]
        fov = np.zeros(grid.shape, bool)
        for x, y in pts:
            fov |= (xc - x) ** 2 + (yc - y) ** 2 <= fov_radius**2
        return pts, ids, fov

    times = np.asarray(times, dtype=float).reshape(-1)
    for t in times:
        pos, ids = anomalous_positions(trajectories, float(t))
        det, det_ids, det_fov = inside(_with_noise(pos, noise_sd, rng), ids)
        ex, ex_ids, ex_fov = inside(pos, ids)
        if log is not None:
            scan = AnomalousScan(float(t), det.copy(), det_ids.copy(), ex.copy(), ex_ids.copy(), protocol)
            log.append(scan)
        for m, exact in zip(mems, exact_of, strict=True):
            if exact:
                m.observe(ex, ex_fov, float(t))
            else:
                m.observe(det, det_fov, float(t))
    return int(times.size)
