"""The ``casadi-*`` family: the sub-problem as one CasADi NLP (``casadi-ipopt``, ``casadi-sqp``, ...).

* :mod:`solvers.casadi.backend` — the back-end (``backends()``, options, statuses, warm starts);
  the family's face in :data:`solvers.registry.BUILTIN`.
* :mod:`solvers.casadi.nlp` — the symbolic NLP of one shape.
* :mod:`solvers.casadi.density` — the density field as CasADi operations.
* :mod:`solvers.casadi.codegen` — the NLP's functions compiled to C and cached (option ``compiled``).
* :mod:`solvers.casadi.hessian_clip` — ``casadi-sqp``'s Hessian eigen-clip as C over numpy's own
  LAPACK (option ``convexify="clip"``, bit-identical to the numpy callback).

Importing this package imports none of them (nor :mod:`casadi`).
"""
