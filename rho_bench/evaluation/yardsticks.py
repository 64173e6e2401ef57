"""The yardstick registry: travel-time models a path is scored with, by name.

A yardstick turns the crowd along a path into a travel time (s): :func:`~rho_bench.evaluation.
travel_time.travel_time` cuts the path into pieces, reads the mean density ρ (people/m²) of a 1 m
corridor around each and divides each piece's length by the model's speed ``v(ρ)`` (m/s). Every
scored row names its yardstick (column ``yardstick``) next to ``travel_time_s``.

Built in:

- ``weidmann`` — Weidmann's pedestrian speed–density relation
  (:class:`~rho_bench.evaluation.travel_time.TravelTimeModel`), at the robot's nominal speed.
- ``robot-crowd`` — ``v(ρ) = v0 / (1 + κ ρ)`` over the 1 m corridor
  (:class:`~rho_bench.evaluation.travel_time.LinearCrowdModel`), a surrogate of the paper's travel-time
  model (which it does not give), with ``v0`` and ``κ`` calibrated **once** so that our A* reproduces
  the paper's Table II A* column on the Case 2 rooms, then frozen here. It ignores the robot's
  nominal speed: its ``v0`` is part of the calibration.

**The robot-crowd fit** (:mod:`rho_bench.evaluation.calibration`, ``python -m
rho_bench.evaluation.calibration --json``; scenario ``case2`` with per-seed gatherings, development
seeds 100–109, never reported; A* on every (crowd, seed), its path's length L = Σ ℓ_k and load
D = Σ ℓ_k ρ_k, ρ_k read space–time at ``t_plan + s_k / v0`` as the estimator reads it, times rounded
to the 0.5 s crowd frames; linear least squares of T = (L + κ D) / v0 on the per-crowd means, iterated
to a fixed point in v0, 25 iterations):

    crowd   mean L (m)   mean D (1/m)   paper A* (s)   fit (s)   residual (s)
    30      25.740       2.1052         118.52         117.64    -0.88
    60      25.740       4.8816         153.63         155.09    +1.46
    100     25.740       9.0732         212.22         211.64    -0.58

v0 = 0.28843 m/s (free time 89.2 s over A*'s 25.74 m), κ = 3.8909 m²: each person/m² in the corridor
adds 13.5 s per metre. A*'s path is the same at every crowd size (it ignores the crowd), so L is
too; the mean corridor density along it is D/L = 0.082 / 0.190 / 0.352 people/m². The residuals (RMS
1.04 s) say the paper's A* times are close to linear in our corridor load but not exactly. The fit is
recorded in :data:`ROBOT_CROWD_FIT` and checked by ``tests/test_yardstick_robot_crowd.py``.

The closed loop (ORCA through the replayed crowd, column ``closed_loop_time_s``) is measured beside
every yardstick when a run has a crowd table. A new yardstick is a model with ``v0``, ``piece``,
``width``, ``quad_step`` and ``speed(rho)`` plus one ``YARDSTICKS.add`` line (or an entry point in the
group ``rho_bench.yardsticks``: a callable returning ``{name: YardstickKind}``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from rho_bench.evaluation.travel_time import LinearCrowdModel, TravelTimeModel
from rho_bench.registry import Registry

__all__ = [
    "YARDSTICKS",
    "DEFAULT_YARDSTICK",
    "YardstickKind",
    "make_yardstick",
    "ROBOT_CROWD_ASTAR_V0",
    "ROBOT_CROWD_ASTAR_KAPPA",
    "ROBOT_CROWD_ASTAR_FIT",
]

#: ``robot-crowd-astar`` free speed v0 (m/s), frozen from the A*-only calibration (module docstring).
ROBOT_CROWD_ASTAR_V0: float = 0.2884308948185148
#: ``robot-crowd-astar`` slow-down κ (m²), frozen from the A*-only calibration (module docstring).
ROBOT_CROWD_ASTAR_KAPPA: float = 3.890863985101673
#: The A*-only calibration data and result its constants come from (module docstring; units in
#: :class:`~rho_bench.evaluation.calibration.CalibrationFit`).
ROBOT_CROWD_ASTAR_FIT: dict[str, object] = {
    "scenario": "case2",
    "seeds": list(range(100, 110)),
    "crowds": [30, 60, 100],
    "targets_s": [118.52, 153.63, 212.22],
    "mean_length_m": [25.739955023374364, 25.739955023374364, 25.739955023374364],
    "mean_load": [2.1051739410953916, 4.881644189065119, 9.07321575752835],
    "predicted_s": [117.63961871874656, 155.09354022160448, 211.6368410596492],
    "residuals_s": [-0.8803812812534346, 1.4635402216044895, -0.5831589403507849],
    "iterations": 25,
}


@dataclass(frozen=True)
class YardstickKind:
    """One registered yardstick.

    Attributes
    ----------
    name : str
    make : callable
        ``make(v0) -> model``: the model at the robot's nominal speed ``v0`` (m/s).
    description : str
    """

    name: str
    make: Callable[[float], Any]
    description: str


#: Every yardstick, built-ins first.
YARDSTICKS: Registry[YardstickKind] = Registry("yardstick", "rho_bench.yardsticks")
YARDSTICKS.add(
    "weidmann",
    YardstickKind("weidmann", lambda v0: TravelTimeModel(v0=v0), "Weidmann pedestrian speed-density curve"),
)
YARDSTICKS.add(
    "robot-crowd",
    YardstickKind(
        "robot-crowd",
        lambda v0: LinearCrowdModel(v0=ROBOT_CROWD_ASTAR_V0, kappa=ROBOT_CROWD_ASTAR_KAPPA),
        "v0/(1+kappa*rho), calibrated once on A* vs the paper's Table II (frozen)",
    ),
)
#: The yardstick of a run that names none.
DEFAULT_YARDSTICK = "weidmann"


def make_yardstick(name: str, v0: float) -> Any:
    """The model of yardstick ``name`` at nominal speed ``v0`` (m/s).

    Raises
    ------
    ValueError
        On an unknown name or a bad speed.
    """
    return YARDSTICKS.get(name).make(float(v0))
