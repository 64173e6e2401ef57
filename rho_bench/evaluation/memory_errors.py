"""Case 1 end to end: OLM, PUM and PPUM variants scored against ground truth (the paper's Table I).

For one scenario and seed:

1. the OLM is fitted on regular runs (anomaly off, training seeds,
   :func:`~rho_bench.worlds.olm_fitting.fit_olm`); the evaluated run (anomaly on, ``seed``) never trains it;
2. from ``evaluation.observe_at`` for ``observe_for`` s the memories are fed, by the scenario's
   ``evaluation.protocol``: ``robot`` — the robot's sensor (the scenario's ``[sensor]``: field of
   view, occlusion, noise, misses, false positives) observes everyone
   (:func:`~rho_bench.worlds.feeds.feed_sensor`), each memory of the line-up the same detections;
   ``paper`` — the paper's Section IV-A feed, as printed: "For simplicity, we extract the
   coordinates of anomalous pedestrians to represent sensor tracking results in the PUM model. In
   the case of the PPUM model, which requires a GMM input, we manually introduce some white noise."
   PUM observes the exact positions of the anomalous pedestrians (those an attractor holds), PPUM
   (every reading) the same positions plus white noise of ``sensor.noise_sd`` m; each memory's
   cells within 1.5 m of a position it is given are in view
   (:func:`~rho_bench.worlds.feeds.feed_anomalous`); ``paper-symmetric`` — ours: the same feed,
   but every memory observes the noisy positions (what the ``paper`` protocol was before it followed
   the text). The truth's kernel is used throughout: each working memory spreads a tracked person
   by it (``person_sigma = sigma``) and the OLM is fitted on counts smoothed by it
   (``fit_olm(sigma=sigma)``), so every map scored is the same smoothed quantity as the truth;
3. at every ``step`` s of the ``window`` s after ``observe_at``, each memory's
   ``distribution(t)`` and the ground truth (Gaussian σ = 0.5 m, people inside the map) are **both
   normalised to sum 1 over the grid (Remark 1)**, and their RMSE over the cells is taken:
   ``sqrt(mean_cells (p̂_mem − p̂_truth)²)``;
4. the average over the window is each memory's score.

The OLM's model is a choice (``olm``: :data:`~rho_bench.memory_lineup.OLMS`, ``fremen`` by
default, ``whyte``, ``mean``); every memory of the line-up is built on the same fitted OLM.

The real-data variants are in :mod:`rho_bench.evaluation.real_crowds`: ``real-atc``
(:func:`~rho_bench.evaluation.real_crowds.evaluate_real_atc_errors`) and any recorded scene
``recorded:<dataset>/<scene>`` (:func:`~rho_bench.evaluation.real_crowds.evaluate_recorded_errors`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from functools import partial

import numpy as np
from numpy.typing import NDArray

from memory import share_working_memories
from memory.grid import DensityMap
from rho_bench.memory_lineup import DEFAULT_OLM, MEMORY_NAMES, build_memories
from rho_bench.worlds.feeds import PAPER_PROTOCOLS, feed_anomalous, feed_sensor, scan_times
from rho_bench.worlds.geometry import scenario_obstacles
from rho_bench.worlds.olm_fitting import fit_olm, simulate_cached
from rho_bench.worlds.scenario import Scenario, load_scenario
from rho_bench.worlds.scenario_schema import Evaluation
from rho_bench.worlds.sensor import Sensor
from rho_bench.worlds.truth import DEFAULT_SIGMA, normalized, truth_function

__all__ = ["MemoryErrors", "memory_errors", "score_memories", "rmse", "crowd_world"]


def rmse(a: DensityMap | NDArray, b: DensityMap | NDArray) -> float:
    """Root mean square difference over the cells of two maps on the same grid."""
    va = a.values if isinstance(a, DensityMap) else np.asarray(a)
    vb = b.values if isinstance(b, DensityMap) else np.asarray(b)
    if va.shape != vb.shape:
        raise ValueError(f"maps: shapes differ, {va.shape} vs {vb.shape}")
    return float(np.sqrt(np.mean((va - vb) ** 2)))


@dataclass(frozen=True)
class MemoryErrors:
    """Error over time of each memory.

    Attributes
    ----------
    times : ndarray, shape (K,)
        Scored instants (s, scenario clock).
    errors : dict
        Memory name → RMSE at each instant, shape (K,).
    observe_at : float
        When the anomaly was observed (s); ``times - observe_at`` is the paper's Fig. 9 axis.
    scenario : str
    seed : int
    maps : dict
        ``"truth"`` and each memory name → its map normalised to sum 1 (Remark 1), shape (H, W), at
        ``maps_t`` (the scored instant nearest the scenario's planning time; paper Fig. 4).
    maps_t : float or None
        When ``maps`` were taken (s).
    """

    times: NDArray[np.float64]
    errors: dict
    observe_at: float
    scenario: str
    seed: int
    maps: dict = field(default_factory=dict)
    maps_t: float | None = None

    def mean(self) -> dict:
        """Memory name → average RMSE over the window."""
        return {k: float(np.mean(v)) for k, v in self.errors.items()}


def crowd_world(scenario: Scenario) -> Scenario:
    """The part of ``scenario`` the crowd simulation and the OLM's fit read, as a scenario.

    The simulated runs (evaluated and training) and the OLM fitted on them depend on the geometry,
    the crowd, the grid, the duration, the time steps and ``evaluation.train_runs`` /
    ``train_bin``, never on the scenario's name, texts or the rest of ``[evaluation]`` (when and how
    the memories are fed and scored). Case 1's protocol variants (``case1-anomaly1``,
    ``-paper``, ``-paper-symmetric``) are one world: simulated and fitted with this scenario, they
    share one disk-cache entry per run and OLM instead of one per variant (the same trajectories,
    the same OLM). The name is emptied (it names a variant, not a world); the trajectories'
    ``attrs["scenario"]`` is then ``""``.
    """
    ev = scenario.evaluation
    return replace(
        scenario,
        name="",
        description="",
        source="",
        evaluation=Evaluation(train_runs=ev.train_runs, train_bin=ev.train_bin),
    )


def memory_errors(
    scenario: Scenario | str,
    seed: int,
    memories: Sequence[str] = MEMORY_NAMES,
    sigma: float = DEFAULT_SIGMA,
    train_runs: int | None = None,
    olm: str = DEFAULT_OLM,
    observed: list | None = None,
) -> MemoryErrors:
    """RMSE over time of each memory in one evaluated run (see the module docstring).

    Parameters
    ----------
    scenario : Scenario or str
        A scenario or its name, e.g. ``case1-anomaly1``.
    seed : int
        Evaluated run's seed (the sensor uses ``default_rng([seed, 11])``).
    memories : sequence of str
        Names from :data:`~rho_bench.memory_lineup.MEMORY_NAMES` (and ``pum-occupancy``,
        ``ppum-occupancy-ageing``).
    sigma : float
        Ground-truth kernel σ (m).
    train_runs : int, optional
        Regular runs for the OLM; default ``scenario.evaluation.train_runs``.
    olm : str
        The OLM's model (:data:`~rho_bench.memory_lineup.OLMS`): ``fremen`` (default), ``whyte``,
        ``mean``.
    observed : list, optional
        Protocols ``paper`` and ``paper-symmetric`` only: one
        :class:`~rho_bench.worlds.feeds.AnomalousScan` per instant fed is appended to it (the
        noisy and the exact positions, and the protocol).

    Raises
    ------
    ValueError
        Unknown memory or OLM (``olm: ...``), bad scenario.
    """
    scn = load_scenario(scenario) if isinstance(scenario, str) else scenario
    seed = int(seed)
    # the truth's kernel everywhere: the OLM learns kernel-smoothed counts and the WM spreads each
    # tracked person by it (a WM of Kalman-sized spikes cannot match a truth smoothed by σ)
    world = crowd_world(scn)  # the protocol variants of a world share its runs and OLM (cached)
    olm_model = fit_olm(world, seed, runs=train_runs, sigma=sigma, olm=olm)
    mems = build_memories(olm_model, memories, person_sigma=sigma)  # validates names first
    # memories of one class get the same detections under every protocol: one tracker between them
    share_working_memories(mems.values())
    grid = next(iter(mems.values())).grid
    df = simulate_cached(world, seed, None, True, None)
    truth = truth_function(df, grid, sigma=sigma)
    ev = scn.evaluation
    sensor = Sensor(scn.sensor, scenario_obstacles(scn, seed))
    t_obs_end = min(ev.observe_at + ev.observe_for, scn.duration)
    rng = np.random.default_rng([seed, 11])
    times = ev.observe_at + ev.step * np.arange(int(np.floor(ev.window / ev.step + 1e-9)) + 1)
    times = times[times <= scn.duration + 1e-9]
    scans = scan_times(sensor, ev.observe_at, t_obs_end)
    maps_t = float(times[int(np.argmin(np.abs(times - ev.t_plan)))]) if len(times) else None
    maps: dict = {}
    feed = None
    if ev.protocol in PAPER_PROTOCOLS:
        feed = partial(
            _feed_paper,
            trajectories=df,
            grid=grid,
            rng=rng,
            noise_sd=scn.sensor.noise_sd,
            log=observed,
            protocol=ev.protocol,
        )
    errors = score_memories(
        mems, sensor, df, grid, truth, scans, times, rng, maps_at=maps_t, maps=maps, feed=feed
    )
    return MemoryErrors(times, errors, ev.observe_at, scn.name, seed, maps, maps_t)


def _feed_paper(
    mems,
    times: NDArray[np.float64],
    *,
    trajectories,
    grid,
    rng,
    noise_sd: float,
    log: list | None,
    protocol: str,
) -> None:
    feed_anomalous(mems, trajectories, grid, times, rng, noise_sd, log=log, protocol=protocol)


def score_memories(
    mems: dict,
    sensor: Sensor,
    trajectories,
    grid,
    truth,
    scans: NDArray[np.float64],
    times: NDArray[np.float64],
    rng: np.random.Generator,
    maps_at: float | None = None,
    maps: dict | None = None,
    feed: Callable[..., object] | None = None,
) -> dict:
    """Interleave sensor scans and scoring in time order; RMSE of each memory at each of ``times``.

    Before scoring at ``t``, every scan at or before ``t`` is fed to every memory (the same
    detections to all). Both the memory's ``distribution(t)`` and ``truth(t)`` are normalised to
    sum 1 (Remark 1). Returns name → RMSE array, shape ``(len(times),)``. With ``maps_at`` (s) and
    a dict ``maps``, the normalised truth and memory maps at that scored instant are put in ``maps``.
    ``feed(memories, scan_times)`` replaces the sensor feed (default :func:`~rho_bench.worlds.
    memories.feed_sensor` through ``sensor``), e.g. the paper protocol's.
    """
    errors = {k: np.zeros(len(times)) for k in mems}
    j = 0
    for i, t in enumerate(times):
        k = int(np.searchsorted(scans, t + 1e-9, side="right"))
        if k > j:
            if feed is None:
                feed_sensor(mems.values(), sensor, trajectories, grid, scans[j:k], rng)
            else:
                feed(mems.values(), scans[j:k])
            j = k
        q = normalized(truth(float(t)))
        keep = maps is not None and maps_at is not None and abs(float(t) - maps_at) < 1e-9
        if keep:
            maps["truth"] = q.values
        for name, m in mems.items():
            d = m.distribution(float(t))
            errors[name][i] = rmse(d, q)
            if keep:
                maps[name] = d.values
    return errors
