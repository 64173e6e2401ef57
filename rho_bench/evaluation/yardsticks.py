"""The yardstick registry: travel-time models a path is scored with, by name.

A yardstick turns the crowd along a path into a travel time (s): :func:`~rho_bench.evaluation.
travel_time.travel_time` cuts the path into pieces, reads the mean density ρ (people/m²) of a 1 m
corridor around each and divides each piece's length by the model's speed ``v(ρ)`` (m/s). Every
scored row names its yardstick (column ``yardstick``) next to ``travel_time_s``, and carries the
corridor's length and load (``corridor_length_m``, ``corridor_load``) so that another fit can
re-weigh it (:func:`~rho_bench.evaluation.calibration.ts_sensitivity`).

Built in:

- ``weidmann`` — Weidmann's pedestrian speed–density relation
  (:class:`~rho_bench.evaluation.travel_time.TravelTimeModel`), at the robot's nominal speed.
- ``robot-crowd`` — ``v(ρ) = v0 / (1 + κ ρ)`` over the 1 m corridor
  (:class:`~rho_bench.evaluation.travel_time.LinearCrowdModel`), a surrogate of the paper's travel-time
  model (which it does not give), with ``v0`` and ``κ`` fitted **once** on the nine benchmark cells
  of the paper's Table II (A*, CG1, CG2 × crowds 30 / 60 / 100, RHO held out), then frozen here.
- ``robot-crowd-astar`` — the same law fitted on A*'s three cells alone (the ``robot-crowd`` of
  before issue 20), kept so that both can be scored.

Both ignore the robot's nominal speed: their ``v0`` is part of the calibration.

**The nine-cell fit** (``robot-crowd``; :mod:`rho_bench.evaluation.calibration`, whose docstring
holds the candidate forms and the rule that chose among them, written before the fit was run;
``python -m rho_bench.evaluation.calibration --out rho_bench/evaluation/robot_crowd_cells.json``,
20 minutes on one core of this shared machine, 11 of them simulating the worlds and planning, 9
reading the corridors; ``--from`` refits the record in a second).
Scenario ``case2``, development seeds 100–109, every benchmark on its own memory (A* none, CG1 + OLM,
CG2 + PUM; all 90 plans reached); L = Σ ℓ_k (m), D = Σ ℓ_k ρ_k (people/m: people met in the 1 m
corridor), read at the fit's own ``v0`` (fixed point; the reading jumps with the 0.4 s frames, and
the fit sits on a jump: it was read at 0.298986 m/s and fits 0.298969 m/s on that reading). Per
cell (s): the fit, its residual, the held-out residual (the cell left out of the fit), and the
A*-only fit's residual on the same paths read at its own speed:

    cell          crowd  paper    mean L   mean D    fit     resid.  held out  A*-only
    A*              30   118.52   25.740   2.0096   110.09    -8.43   -11.23    -0.88
    A*              60   153.63   25.740   4.9851   145.63    -8.00    -8.99    +1.46
    A*             100   212.22   25.740   9.3059   197.23   -14.99   -25.96    -0.58
    CG1 + OLM       30   106.23   25.791   1.8462   108.31    +2.08    +2.84    +7.95
    CG1 + OLM       60   141.24   25.998   4.2841   138.12    -3.12    -3.55    +7.83
    CG1 + OLM      100   179.51   26.134   7.0147   171.19    -8.32   -10.14    +0.92
    CG2 + PUM       30   106.31   25.791   1.8874   108.81    +2.50    +3.39    +8.10
    CG2 + PUM       60   131.50   25.973   5.1387   148.24   +16.74   +18.86   +28.64
    CG2 + PUM      100   163.09   26.037   8.1475   184.39   +21.30   +29.39   +33.71

v0 = 0.298969 m/s, κ = 3.5703 m² (each person met adds κ / v0 = 11.94 s); RMS 11.47 s, held-out
RMS 15.76 s (the A*-only fit: RMS 15.46 s on the nine cells). The straight start–goal line
(25.456 m) runs free in **85.15 s** (95 % interval 63.46 – 106.83 s, Student t with 7 dof on the
least-squares covariance), 3.13 s below the paper's RHO at crowd 30 (88.28 s); the A*-only fit puts
it at 88.26 s. The other forms (calibration's rule R1–R2): ``power`` (p = 0.75 of the grid; v0 =
0.32561 m/s, κ = 4.2399) RMS 11.14 s, held out 16.29 s, T_free 78.18 s [52.48, 103.88];
``quadratic`` (v0 0.37551, κ 10.913, μ = −3.607: not physical) RMS 10.26 s, held out 17.41 s;
``trip-delay`` (1/v0 < 0: not physical) RMS 10.14 s, held out 17.20 s. No form's upper 95 % bound
is below 88.28 s, so rule R5 applied: ``linear``, on its point value. The cells say why the interval
is wide: our CG2 + PUM meets *more* crowd than CG1 + OLM at 60 and 100 people (D 5.14 / 8.15
against 4.28 / 7.01), while the paper's CG2 is 10–16 s *faster* than its CG1, so no speed law that
slows with the crowd fits both (residuals +17 / +21 s), and our CG1 meets only 8 % less crowd than
A* at 30 people where the paper's saves 12.3 s. The paper's RHO column is possible under this fit
(at crowd 30 its path would have 3.1 s for detours and crowd, about 0.26 people met) but not
required by it. The fit is recorded in :data:`ROBOT_CROWD_NINE_FIT` (the per-form data in
``robot_crowd_cells.json``) and checked by ``tests/test_yardstick_nine_cells.py``.

**The A*-only fit** (``robot-crowd-astar``; ``python -m rho_bench.evaluation.calibration --cells
astar``; the same scenario and seeds, A* only, the linear least squares of T = (L + κ D) / v0 on the
per-crowd means, iterated to a fixed point in v0, 25 iterations):

    crowd   mean L (m)   mean D (1/m)   paper A* (s)   fit (s)   residual (s)
    30      25.740       2.1052         118.52         117.64    -0.88
    60      25.740       4.8816         153.63         155.09    +1.46
    100     25.740       9.0732         212.22         211.64    -0.58

v0 = 0.28843 m/s (free time 89.2 s over A*'s 25.74 m), κ = 3.8909 m²: each person/m² in the corridor
adds 13.5 s per metre. A*'s path is the same at every crowd size (it ignores the crowd), so L is
too; the mean corridor density along it is D/L = 0.082 / 0.190 / 0.352 people/m². The residuals (RMS
1.04 s) say the paper's A* times are close to linear in our corridor load but not exactly. The fit is
recorded in :data:`ROBOT_CROWD_ASTAR_FIT` and checked by ``tests/test_yardstick_robot_crowd.py``.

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
    "ROBOT_CROWD_V0",
    "ROBOT_CROWD_KAPPA",
    "ROBOT_CROWD_NINE_FIT",
    "ROBOT_CROWD_ASTAR_V0",
    "ROBOT_CROWD_ASTAR_KAPPA",
    "ROBOT_CROWD_ASTAR_FIT",
]

#: ``robot-crowd`` free speed v0 (m/s), frozen from the nine-cell calibration (module docstring).
ROBOT_CROWD_V0: float = 0.2989685228468208
#: ``robot-crowd`` slow-down κ (m²), frozen from the nine-cell calibration (module docstring).
ROBOT_CROWD_KAPPA: float = 3.5702775284964665
#: The nine-cell result the constants come from (module docstring; the data: ``robot_crowd_cells.json``,
#: refitted by :func:`~rho_bench.evaluation.calibration.nine_cell_fit`; units there).
ROBOT_CROWD_NINE_FIT: dict[str, object] = {
    "form": "linear",
    "rule": "R5",
    "v0": ROBOT_CROWD_V0,
    "kappa": ROBOT_CROWD_KAPPA,
    "v0_read": 0.2989857752963485,
    "residuals_s": [-8.4259, -8.0027, -14.9930, 2.0833, -3.1214, -8.3247, 2.4955, 16.7430, 21.2979],
    "loo_residuals_s": [-11.2350, -8.9911, -25.9590, 2.8442, -3.5476, -10.1392, 3.3877, 18.8610, 29.3891],
    "t_free_straight_s": 85.14556609612792,
    "t_free_straight_95_s": [63.46161804733369, 106.82951414492216],
}
#: The scenario the robot-crowd yardsticks are calibrated on: the paper's Case 2 room (Table II).
CALIBRATION_SCENARIO = "case2"
#: ``robot-crowd-astar`` free speed v0 (m/s), frozen from the A*-only calibration (module docstring).
ROBOT_CROWD_ASTAR_V0: float = 0.2884308948185148
#: ``robot-crowd-astar`` slow-down κ (m²), frozen from the A*-only calibration (module docstring).
ROBOT_CROWD_ASTAR_KAPPA: float = 3.890863985101673
#: The A*-only calibration data and result its constants come from (module docstring; units in
#: :class:`~rho_bench.evaluation.calibration.CalibrationFit`).
ROBOT_CROWD_ASTAR_FIT: dict[str, object] = {
    "scenario": CALIBRATION_SCENARIO,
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
        lambda v0: LinearCrowdModel(v0=ROBOT_CROWD_V0, kappa=ROBOT_CROWD_KAPPA),
        "v0/(1+kappa*rho), fitted once on Table II's nine benchmark cells (A*, CG1, CG2; frozen)",
    ),
)
YARDSTICKS.add(
    "robot-crowd-astar",
    YardstickKind(
        "robot-crowd-astar",
        lambda v0: LinearCrowdModel(v0=ROBOT_CROWD_ASTAR_V0, kappa=ROBOT_CROWD_ASTAR_KAPPA),
        "v0/(1+kappa*rho), fitted once on Table II's A* column alone (frozen; robot-crowd before issue 20)",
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
