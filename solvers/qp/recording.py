"""Recording the QPs of the sequential-QP family (:mod:`solvers.qp.sqp`) as its solvers saw them.

``with recording(callback): ...`` calls ``callback(QPRecord)`` after every QP the ``qp-*`` family
hands to ``qpsolvers`` in the current thread or task (a :class:`contextvars.ContextVar`), with the
problem exactly as the solver saw it (dense, in scaled units) and the solver's answer; see
:class:`QPRecord`. It is read-only (copies are passed) and changes no number; unused, it costs one
context-variable lookup per QP. ``rho-bench export-qps`` uses it to write a QP test set.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from contextvars import ContextVar
from dataclasses import dataclass

import qpsolvers

__all__ = ["QPRecord", "recording", "current_recorder"]


@dataclass(frozen=True)
class QPRecord:
    """One QP of the sequential QP as its solver saw it, and the answer (what :func:`recording` reports).

    Variables are ``z = [Δ_2, ..., Δ_n, t_1, ..., t_k, σ] / scale`` (step of the free waypoints, the
    length gauges when the length row is active, the slack), all divided by ``scale``.

    Attributes
    ----------
    solver : str
        The qpsolvers solver name.
    iteration : int
        Outer SQP iteration within the sub-problem (1 = the first QP of a sub-problem).
    problem : qpsolvers.Problem
        ``min ½ zᵀPz + qᵀz  s.t.  Gz ≤ h, lb ≤ z ≤ ub`` with dense ``P`` (nv × nv), ``q`` (nv,),
        ``G`` (m × nv), ``h`` (m,), ``lb``/``ub`` (nv,), ``A``/``b`` None; copies.
    solution : qpsolvers.Solution
        The solver's answer (``found``, ``x`` in the scaled variables, ``obj``, duals).
    accepted : bool
        Whether the back-end used the answer (found, finite, and within its row tolerance).
    scale : float
        Unit of the variables (m): the step is ``scale · z``.
    """

    solver: str
    iteration: int
    problem: qpsolvers.Problem
    solution: qpsolvers.Solution
    accepted: bool
    scale: float


_RECORDER: ContextVar[Callable[[QPRecord], None] | None] = ContextVar("qp_sqp_recorder", default=None)


def current_recorder() -> Callable[[QPRecord], None] | None:
    """The recorder of the innermost active :func:`recording` block of this thread or task, or None."""
    return _RECORDER.get()


@contextlib.contextmanager
def recording(recorder: Callable[[QPRecord], None]) -> Iterator[None]:
    """Within the block, call ``recorder(record)`` after every QP solved by the ``qp-*`` family
    (:mod:`solvers.qp.sqp`).

    Parameters
    ----------
    recorder : callable
        Takes one :class:`QPRecord`; it must not raise (an exception would end the solve as a
        ``solver_error``). Its time counts in the sub-problem's ``solve_time_s``.

    Examples
    --------
    >>> records = []
    >>> with recording(records.append):                      # doctest: +SKIP
    ...     RHOPlanner("qp-daqp").plan(random_world(0))
    """
    if not callable(recorder):
        raise TypeError(f"recorder: must be callable, got {type(recorder).__name__}")
    token = _RECORDER.set(recorder)
    try:
        yield
    finally:
        _RECORDER.reset(token)
