"""Solver back-ends that compile a :mod:`formulations` sub-problem (CasADi, CVXPY SCP, qpsolvers QP).

How to add a back-end
---------------------
One module, one registry line, nothing else:

1. Write ``solvers/<family>_<route>.py`` (or a module in your own package) in the shape of
   :mod:`solvers.qp_sqp`. It holds a frozen ``XOptions`` dataclass (validate
   each field in ``__post_init__`` with the ``solvers.base.check_*`` helpers), an
   ``XCompiled(solvers.base.CompiledBase)`` with ``_build()`` (once per shape, untimed) and
   ``_solve(params, warm_start, t0)`` ending in ``solvers.base.finish(...)`` (which takes cost and
   violation from the formulation), an ``XBackend(solvers.base.BackendBase)`` with ``family``,
   ``Options``, ``Compiled`` and ``check_solver``, and ``backends() -> {name: factory}`` listing the
   names that work on this machine. Map your solver's outcomes onto
   :data:`solvers.base.STATUS_MEANINGS` (iteration cap → ``max_iterations``, time cap →
   ``timeout``; a cap at an exactly feasible point → ``feasible``). Import only
   :mod:`solvers.base` (and your own family's helpers), never another family's module.
2. Register it: a built-in family adds one line ``"<prefix>-": "solvers.<module>"`` to
   :data:`solvers.registry.BUILTIN` (the prefix lets ``get`` import only that family); a third
   party adds an entry point instead::

       [project.entry-points."rho_bench.backends"]
       mysolver = "my_package.rho_backend:backends"

3. Nothing else: ``tests/test_backend_conformance.py`` runs over ``solvers.available()``, so the
   new names get the conformance checks (honest statuses, cost within 1 % of the best back-end
   on convex-like cases, determinism, bad input, ``solver_error``, strict options) automatically.

Use
---
>>> import solvers
>>> backend = solvers.get("qp-daqp")          # doctest: +SKIP
>>> compiled = backend.compile(subproblem)    # doctest: +SKIP
>>> sol = compiled.solve(params, warm_start)  # doctest: +SKIP

Families: ``qp-*`` (:mod:`solvers.qp_sqp`), ``casadi-*`` (:mod:`solvers.casadi_backend`, with its
internal :mod:`solvers.casadi_nlp` and :mod:`solvers.casadi_density`), ``cvxpy-*``
(:mod:`solvers.cvxpy_scp`, with its internal :mod:`solvers.cvxpy_model`). Importing
:mod:`solvers` imports no family; :func:`get` imports the one that owns the name's prefix.
"""

from solvers.base import (
    STATUS_MEANINGS,
    SUB_STATUSES,
    Backend,
    BackendBase,
    Compiled,
    CompiledBase,
    SubSolution,
    failed,
    finish,
    guarded_solve,
    prepare_warm_start,
)
from solvers.registry import ENTRY_POINT_GROUP, available, excluded, get, load_errors, refresh

__all__ = [
    "ENTRY_POINT_GROUP",
    "STATUS_MEANINGS",
    "SUB_STATUSES",
    "Backend",
    "BackendBase",
    "Compiled",
    "CompiledBase",
    "SubSolution",
    "available",
    "excluded",
    "failed",
    "finish",
    "get",
    "guarded_solve",
    "load_errors",
    "prepare_warm_start",
    "refresh",
]
