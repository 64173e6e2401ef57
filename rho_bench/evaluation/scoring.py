"""Score one plan: the one place a :class:`~rho_bench.planners.result.PlanResult` becomes the
measured columns of a row (path metrics, travel time under a yardstick, the closed loop) and its
final status.

:class:`Scoring` is everything a path is judged against — the same for every planner of a run.
:func:`scoring_for_instance` builds it for a simulated instance (ground truth over time, the replayed
crowd for the closed loop), :func:`scoring_for_static` for a world whose crowd field does not change
(the random maps). :func:`score_plan` applies it.

**The status rule.** A planner's ``reached`` stands only if the exact check of the evaluation agrees
(the path ends at the goal and every segment clears every obstacle by ``d_safe``); otherwise the
status becomes ``infeasible`` with a message saying so. Every other status is kept as it is.
"""

from __future__ import annotations

import json
import weakref
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from formulations.obstacles import Obstacles, outside_bounds
from memory.grid import DensityMap
from rho_bench.evaluation.closed_loop import ClosedLoopConfig, CrowdReplay, run_closed_loop
from rho_bench.evaluation.metrics import density_integral, path_metrics, weighted_length
from rho_bench.evaluation.social import (
    encounters,
    encounters_at_samples,
    open_loop_trajectory,
    path_efficiency,
    path_irregularity,
    zone_columns,
)
from rho_bench.evaluation.travel_time import travel_time, travel_time_static
from rho_bench.evaluation.yardsticks import DEFAULT_YARDSTICK, make_yardstick
from rho_bench.planners.result import PlanResult
from rho_bench.planners.rho_config import RHOConfig
from rho_bench.worlds.instances import Instance
from rho_bench.worlds.snapshot import World

__all__ = ["Scoring", "scoring_for_instance", "scoring_for_static", "score_plan", "METRIC_ALPHA"]

#: α of the cost metrics (eq. 31, weighted length): RHO's default, so they weigh density as RHO does.
METRIC_ALPHA: float = float(RHOConfig().alpha)
#: The message of a ``reached`` plan that the exact check of the evaluation rejected.
REJECTED = "the exact check of the evaluation (clearance, map bounds) rejected the path"


@dataclass(frozen=True)
class Scoring:
    """Everything a path is scored against (the same for every planner of a run).

    Parameters
    ----------
    truth : callable
        ``truth(t) -> DensityMap``: ground truth in people/m² at time ``t`` (s).
    t0 : float
        Planning / departure time (s).
    obstacles : Obstacles
        What the exact clearance check uses.
    d_safe : float
        Clearance (m) the exact check requires.
    yardstick : str
        Name of the travel-time model (:data:`~rho_bench.evaluation.yardsticks.YARDSTICKS`).
    travel : object
        That model at the robot's speed.
    crowd : CrowdReplay or None
        The replayed crowd for the closed loop (None: no closed loop).
    closed_loop : ClosedLoopConfig
    time_step : float
        Arrival-time rounding (s) of the space–time estimate (the crowd table's sample period).
    alpha : float
        α of the cost metrics.
    """

    truth: Callable[[float], DensityMap]
    t0: float
    obstacles: Obstacles
    d_safe: float
    yardstick: str
    travel: Any
    crowd: CrowdReplay | None
    closed_loop: ClosedLoopConfig
    time_step: float = 0.0
    alpha: float = METRIC_ALPHA


class _TruthMemo:
    """``truth(t)`` remembered per instant: the same map for every planner of an instance.

    The truth of an instance is a pure function of ``t`` (the rasterised true positions), and the
    space–time estimate rounds its instants to the crowd table's sample period, so the planners of
    one instance ask for mostly the same instants. Maps are kept up to ``max_bytes`` of density
    values (least recently used out; 64 MB is 200 maps of a 200 × 200 grid) and handed out
    read-only, so no caller can change what the next one reads.
    """

    def __init__(self, truth: Callable[[float], DensityMap], max_bytes: int = 64 * 2**20) -> None:
        self._truth, self._max_bytes = truth, int(max_bytes)
        self._maps: OrderedDict[float, DensityMap] = OrderedDict()
        self._bytes = 0

    def __call__(self, t: float) -> DensityMap:
        key = float(t)
        dm = self._maps.get(key)
        if dm is not None:
            self._maps.move_to_end(key)
            return dm
        dm = self._truth(key)
        dm.values.flags.writeable = False
        self._maps[key] = dm
        self._bytes += dm.values.nbytes
        while self._bytes > self._max_bytes and len(self._maps) > 1:
            self._bytes -= self._maps.popitem(last=False)[1].values.nbytes
        return dm


#: Per-instance parts of the scoring (the crowd replay and the truth memo), by instance identity;
#: an entry goes when its instance is collected (weak keys), so it never outlives the runner's
#: instance cache.
_PER_INSTANCE: weakref.WeakKeyDictionary[Instance, tuple[CrowdReplay, _TruthMemo]] = (
    weakref.WeakKeyDictionary()
)


def _instance_parts(inst: Instance) -> tuple[CrowdReplay, _TruthMemo]:
    """The crowd replay and the truth memo of ``inst``, built on its first scoring and reused by every
    later planner of the same instance (both are deterministic functions of the instance)."""
    try:
        parts = _PER_INSTANCE.get(inst)
    except TypeError:  # an object that takes no weak reference: build afresh
        return CrowdReplay(inst.trajectories), _TruthMemo(inst.truth)
    if parts is None or parts[1]._truth is not inst.truth:
        parts = (CrowdReplay(inst.trajectories), _TruthMemo(inst.truth))
        _PER_INSTANCE[inst] = parts
    return parts


def scoring_for_instance(inst: Instance, yardstick: str = DEFAULT_YARDSTICK) -> Scoring:
    """The scoring of a simulated instance: its truth over time, its crowd replayed, its robot's speed.

    The replay and the truth's maps are built once per instance and shared by its planners
    (:func:`_instance_parts`).
    """
    replay, truth = _instance_parts(inst)
    return Scoring(
        truth=truth,
        t0=inst.t_plan,
        obstacles=inst.obstacles,
        d_safe=inst.world.d_safe,
        yardstick=yardstick,
        travel=make_yardstick(yardstick, inst.robot_speed),
        crowd=replay,
        closed_loop=ClosedLoopConfig(v0=inst.robot_speed, robot_radius=inst.scenario.robot.radius),
        time_step=replay.frame_dt if np.isfinite(replay.frame_dt) else 0.0,
    )


def scoring_for_static(world: World, yardstick: str = DEFAULT_YARDSTICK, v0: float = 1.0) -> Scoring:
    """The scoring of a world whose crowd field is static (``world.density`` at every time, people/m²).

    No closed loop (there is no crowd to replay); ``v0`` (m/s) is the robot's nominal speed.
    """
    density = world.density
    return Scoring(
        truth=lambda t: density,
        t0=world.t,
        obstacles=world.obstacles,
        d_safe=world.d_safe,
        yardstick=yardstick,
        travel=make_yardstick(yardstick, v0),
        crowd=None,
        closed_loop=ClosedLoopConfig(v0=v0),
    )


def score_plan(
    result: PlanResult, world: World, scoring: Scoring, closed_loop: bool = True
) -> dict[str, Any]:
    """The scored columns of one plan (travel times are computed for failed plans' partial paths too).

    Parameters
    ----------
    result : PlanResult
    world : World
        The snapshot the planner saw (its density weighs the cost metrics).
    scoring : Scoring
    closed_loop : bool
        Run the ORCA closed loop (only for a successful plan and when there is a crowd to replay).

    Returns
    -------
    dict
        ``status`` and ``message`` (after the status rule of the module docstring), ``success``,
        ``eq31_cost`` (m), ``weighted_length_m``, ``density_integral`` (truth at t0, people/m),
        ``min_clearance_m``, ``max_turn_deg``, ``yardstick``, ``travel_time_s`` (space–time),
        ``travel_time_static_s``, ``free_time_s`` (length / v0), ``corridor_length_m`` (m) and
        ``corridor_load`` (``Σ ℓ_k ρ_k`` over the yardstick's corridor pieces, people/m, read
        space–time at the yardstick's speed: what :func:`~rho_bench.evaluation.calibration.run_time`
        re-weighs under another fit), ``closed_loop_time_s`` (None unless the robot arrived) and
        ``closed_loop_*`` summary columns when the closed loop ran.

        Social-navigation columns (:mod:`rho_bench.evaluation.social`; zones are centre distances
        robot–person, intimate < 0.45 m, personal < 1.2 m; "people" are distinct people met):

        - every plan: ``path_efficiency`` (straight line between the path's ends / path length, 1 for
          a straight path, NaN without length) and ``path_irregularity_rad`` (total absolute heading
          change, rad);
        - with a crowd table (``scoring.crowd``), **open loop** — the planned path driven at the speeds
          of the row's yardstick from ``t0`` (the pieces of ``travel_time_s``), among the people as
          the table has them (they do not react): ``social_min_distance_m`` (smallest centre
          distance, m; inf if nobody was present), ``social_intimate_people``,
          ``social_personal_people``, ``social_intimate_s``, ``social_personal_s`` (time, s, with at
          least one person in the zone);
        - when the closed loop ran, against the people **where the loop placed them** (tethered:
          moved by ORCA): ``closed_loop_success`` (arrived with zero collisions),
          ``closed_loop_intimate_people``, ``closed_loop_personal_people``, ``closed_loop_intimate_s``,
          ``closed_loop_personal_s`` over the robot's whole run (to arrival or timeout).
    """
    path = result.path
    truth0 = scoring.truth(scoring.t0)
    m = path_metrics(
        path,
        status=result.status,
        goal=world.goal,
        obstacles=scoring.obstacles,
        d_safe=scoring.d_safe,
        density=world.density,
        alpha=scoring.alpha,
    )
    tt = travel_time(path, scoring.truth, scoring.t0, scoring.travel, time_step=scoring.time_step)
    out: dict[str, Any] = {
        "status": result.status,
        "message": result.message or "",
        "success": bool(m["success"]),
        "eq31_cost": m["eq31_cost"],
        "weighted_length_m": weighted_length(path, world.density, scoring.alpha),
        "density_integral": density_integral(path, truth0),
        "min_clearance_m": m["min_clearance_m"],
        "max_turn_deg": m["max_turn_deg"],
        "yardstick": scoring.yardstick,
        "travel_time_s": tt.total_s,
        "travel_time_static_s": travel_time_static(path, truth0, scoring.travel).total_s,
        "free_time_s": tt.free_s,
        "corridor_length_m": tt.length_m,
        "corridor_load": float(np.sum(tt.lengths * tt.rho)),
        "path_efficiency": path_efficiency(path),
        "path_irregularity_rad": path_irregularity(path),
        "closed_loop_time_s": None,
    }
    if scoring.crowd is not None:
        enc = encounters(open_loop_trajectory(path, tt, scoring.t0), scoring.crowd)
        out["social_min_distance_m"] = enc.min_distance_m
        out.update(zone_columns(enc, "social"))
    if out["success"] and outside_bounds(path, world.bounds) > 1e-6:  # a path must stay on the map
        out["success"] = False
    if result.status == "reached" and not out["success"]:
        out["status"], out["message"] = "infeasible", REJECTED
    if closed_loop and out["success"] and scoring.crowd is not None:
        run = run_closed_loop(path, scoring.obstacles, scoring.crowd, scoring.t0, scoring.closed_loop)
        placed = run.people_placed
        met = encounters_at_samples(run.trajectory, placed[:, 0], placed[:, 1], placed[:, 2:])
        cl = run.to_dict()
        out["closed_loop_time_s"] = cl.get("arrival_time_s")
        out["closed_loop_success"] = bool(run.success)
        out.update(zone_columns(met, "closed_loop"))
        for k in ("status", "collisions", "min_person_gap_m", "time_stalled_s", "crowd_ended"):
            if k in cl:
                out[f"closed_loop_{k}"] = cl[k] if not isinstance(cl[k], dict | list) else json.dumps(cl[k])
    return out
