"""Solver back-ends that compile a :mod:`formulations` sub-problem (CasADi, CVXPY SCP, qpsolvers QP).

Layout
------
One sub-package per family, each imported only when one of its names is asked for:

* :mod:`solvers.qp` — ``qp-*``: sequential QP over qpsolvers (face :mod:`solvers.qp.sqp`);
* :mod:`solvers.casadi` — ``casadi-*``: one CasADi NLP (face :mod:`solvers.casadi.backend`);
* :mod:`solvers.cvxpy` — ``cvxpy-*`` and ``cvxpygen-*``: sequential convex programming over one DPP
  model (faces :mod:`solvers.cvxpy.scp` and :mod:`solvers.cvxpy.cvxpygen_scp`).

Shared by all of them, at this level: :mod:`solvers.contract` (what a back-end returns and
promises: :class:`SubSolution`, the statuses, the ``Backend``/``Compiled`` protocols),
:mod:`solvers.family_kit` (the template kit: base classes, :func:`finish`, timing, option checkers,
warm-start replay), :mod:`solvers.registry` (names → back-ends, :data:`DEFAULT_BACKEND`),
:mod:`solvers.plugins` (entry-point loading, also used by :mod:`rho_bench.registry`),
:mod:`solvers.c_compiler` and :mod:`solvers.cache_location`. No family imports another
(``lint-imports``).

How to add a back-end
---------------------
One module, one registry line, nothing else:

1. Write a module (``solvers/<family>/<route>.py``, or one in your own package) in the shape of the
   template family, :mod:`solvers.qp.sqp`. It holds a frozen ``XOptions`` dataclass (validate each
   field in ``__post_init__`` with the ``solvers.family_kit.check_*`` helpers), an
   ``XCompiled(solvers.family_kit.CompiledBase)`` with ``_build()`` (once per shape, untimed) and
   ``_solve(params, warm_start, t0)`` ending in ``solvers.family_kit.finish(...)`` (which takes cost
   and violation from the formulation), an ``XBackend(solvers.family_kit.BackendBase)`` with
   ``family``, ``Options``, ``Compiled`` and ``check_solver``, and ``backends() -> {name: factory}``
   listing the names that work on this machine. Map your solver's outcomes onto
   :data:`solvers.contract.STATUS_MEANINGS` (iteration cap → ``max_iterations``, time cap →
   ``timeout``; a cap at an exactly feasible point → ``feasible``). Import only
   :mod:`solvers.contract`, :mod:`solvers.family_kit` and the shared modules above (and your own
   family's helpers), never another family's module.
2. Register it: a built-in family adds one line ``"<prefix>-": "solvers.<family>.<module>"`` to
   :data:`solvers.registry.BUILTIN` (the prefix lets ``get`` import only that family) and its
   sub-package to the independence contract in ``pyproject.toml``; a third party adds an entry
   point instead::

       [project.entry-points."rho_bench.backends"]
       mysolver = "my_package.rho_backend:backends"

3. Nothing else: ``tests/test_backend_conformance.py`` runs over ``solvers.available()``, so the
   new names get the conformance checks (honest statuses, cost within 1 % of the best back-end
   on convex-like cases, determinism, bad input, ``solver_error``, strict options) automatically.

Use
---
>>> import solvers
>>> backend = solvers.get(solvers.DEFAULT_BACKEND)  # "qp-daqp"; doctest: +SKIP
>>> compiled = backend.compile(subproblem)    # doctest: +SKIP
>>> sol = compiled.solve(params, warm_start)  # doctest: +SKIP

Importing :mod:`solvers` imports no family; :func:`get` imports the one that owns the name's prefix.
"""

from solvers.contract import STATUS_MEANINGS, SUB_STATUSES, Backend, Compiled, SubSolution
from solvers.family_kit import (
    BackendBase,
    CompiledBase,
    failed,
    finish,
    guarded_solve,
    prepare_warm_start,
)
from solvers.registry import (
    DEFAULT_BACKEND,
    ENTRY_POINT_GROUP,
    available,
    excluded,
    get,
    has,
    load_errors,
    refresh,
)

__all__ = [
    "DEFAULT_BACKEND",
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
    "has",
    "load_errors",
    "prepare_warm_start",
    "refresh",
]
