"""The ``qp-*`` family: a sequential QP over :mod:`qpsolvers` (``qp-daqp``, ``qp-quadprog``, ...).

* :mod:`solvers.qp.sqp` — the back-end (``backends()``, options, the SQP loop); the family's face
  in :data:`solvers.registry.BUILTIN`.
* :mod:`solvers.qp.kernels` — the per-iteration model (geometry, cost model, rows) in C
  (``kernels.c``, beside it) or numpy.
* :mod:`solvers.qp.recording` — ``with recording(callback)``: every QP as its solver saw it
  (``rho-bench export-qps``).

Importing this package imports none of them (nor :mod:`qpsolvers`).
"""
