"""Catch OSQP refusing a warm-start data update, which its Python wrapper lets pass in silence.

CVXPY's OSQP interface (``cvxpy/reductions/solvers/qp_solvers/osqp_qpif.py``) warm-starts a solve by
handing the changed vectors and matrices to the cached ``osqp.OSQP`` object's ``update(...)``, then
solves. ``osqp.OSQP.update`` (osqp 1.x, ``osqp/interface.py``) calls the C object's
``update_data_vec`` and ``update_data_mat`` and drops their return codes; the C function
``osqp_update_data_vec`` validates the new bounds *before* it stores anything and, on failure,
prints ``ERROR in osqp_update_data_vec: Problem data validation.`` and returns 1 with ``q``, ``l``
and ``u`` all left as they were. The solve that follows then answers the stale vectors (and any
matrices that did update): a silent answer to a question nobody asked.

Why valid data is refused (measured with osqp 1.1.3, cvxpy 1.9.4): with scaling on, OSQP stores
``E·l`` and ``E·u``. A matrix update unscales and rescales the stored data with the new ``E``, so the
stored lower bound of an equality row (``l == u``, the rows CVXPY's canonical form introduces)
becomes ``(b·E₀)·E₀⁻¹·E₁``, while an update of ``u`` alone is scaled afresh, ``b·E₁``. The two differ
in the last bit; when the stored ``l`` is the larger, the check ``l ≤ u`` fails on data that is valid
as given (in 64 of 200 random small QPs set up, matrix-updated, then given a looser ``u``; in none
with ``scaling=0``, nor when ``l`` is passed with ``u``). CVXPY passes ``u`` alone when only the
inequality right-hand sides changed, which an SCP iteration after a matrix update often does.

:class:`RefusalWatch` stands in for the C object (``osqp.OSQP._solver``), forwards every call and
records the non-zero return codes of the two update functions, so the family can discard such an
answer and solve again cold (:mod:`solvers.cvxpy.scp`).
"""

from __future__ import annotations

from typing import Any

__all__ = ["RefusalWatch", "watch"]

#: osqp's error codes (``osqp.interface.SolverError``, osqp 1.x) by value, for messages.
_ERRORS = {
    1: "data validation",
    2: "settings validation",
    3: "linear system solver initialisation",
    4: "non-convex problem",
    5: "memory allocation",
    6: "workspace not initialised",
}


class RefusalWatch:
    """A proxy of one OSQP C solver object that records refused data updates.

    Parameters
    ----------
    inner : object
        The ``osqp.OSQP`` instance's C solver (``osqp.ext_builtin.OSQPSolver``).

    Attributes
    ----------
    refused : list of str
        One line per refused update since the last :meth:`take`, e.g.
        ``"osqp_update_data_vec: error 1 (data validation)"``.
    """

    def __init__(self, inner: Any) -> None:
        object.__setattr__(self, "_inner", inner)
        object.__setattr__(self, "refused", [])

    def _record(self, what: str, code: Any) -> Any:
        if isinstance(code, int) and code != 0:
            self.refused.append(f"{what}: error {code} ({_ERRORS.get(code, 'unknown')})")
        return code

    def update_data_vec(self, *args: Any, **kwargs: Any) -> Any:
        """``osqp_update_data_vec`` (q, l, u), its return code recorded."""
        return self._record("osqp_update_data_vec", self._inner.update_data_vec(*args, **kwargs))

    def update_data_mat(self, *args: Any, **kwargs: Any) -> Any:
        """``osqp_update_data_mat`` (P, A values), its return code recorded."""
        return self._record("osqp_update_data_mat", self._inner.update_data_mat(*args, **kwargs))

    def take(self) -> list[str]:
        """The refusals recorded since the last call, and forget them."""
        out = list(self.refused)
        self.refused.clear()
        return out

    def __getattr__(self, name: str) -> Any:
        return getattr(self._inner, name)

    def __setattr__(self, name: str, value: Any) -> None:
        setattr(self._inner, name, value)


def watch(solver: Any) -> RefusalWatch | None:
    """Put a :class:`RefusalWatch` around ``solver._solver`` (an ``osqp.OSQP`` instance), once.

    Returns the watch, or None when ``solver`` does not have the layout of osqp 1.x (no C solver
    object under ``_solver``): the caller must then not trust a warm update.
    """
    inner = getattr(solver, "_solver", None)
    if isinstance(inner, RefusalWatch):
        return inner
    if inner is None or not callable(getattr(inner, "update_data_vec", None)):
        return None
    w = RefusalWatch(inner)
    solver._solver = w
    return w
