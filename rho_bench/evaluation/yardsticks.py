"""The yardstick registry: travel-time models a path is scored with, by name.

A yardstick turns the crowd along a path into a travel time (s): :func:`~rho_bench.evaluation.
travel_time.travel_time` cuts the path into pieces, reads the mean density ρ (people/m²) of a 1 m
corridor around each and divides each piece's length by the model's speed ``v(ρ)`` (m/s). Every
scored row names its yardstick (column ``yardstick``) next to ``travel_time_s``.

Built in:

- ``weidmann`` — Weidmann's pedestrian speed–density relation
  (:class:`~rho_bench.evaluation.travel_time.TravelTimeModel`), at the robot's nominal speed.

The closed loop (ORCA through the replayed crowd, column ``closed_loop_time_s``) is measured beside
every yardstick when a run has a crowd table. A new yardstick is a model with ``v0``, ``piece``,
``width``, ``quad_step`` and ``speed(rho)`` plus one ``YARDSTICKS.add`` line (or an entry point in the
group ``rho_bench.yardsticks``: a callable returning ``{name: YardstickKind}``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from rho_bench.evaluation.travel_time import TravelTimeModel
from rho_bench.registry import Registry

__all__ = ["YARDSTICKS", "DEFAULT_YARDSTICK", "YardstickKind", "make_yardstick"]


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
