"""The CVXPY families: sequential convex programming over one DPP model (``cvxpy-*``, ``cvxpygen-*``).

* :mod:`solvers.cvxpy.scp` — the ``cvxpy-*`` back-ends (each convex solve through
  ``cvxpy.Problem.solve``); a face in :data:`solvers.registry.BUILTIN`.
* :mod:`solvers.cvxpy.cvxpygen_scp` — the ``cvxpygen-*`` back-ends (the same model compiled to C by
  cvxpygen); the other face.
* :mod:`solvers.cvxpy.loop` — the SCP loop both share.
* :mod:`solvers.cvxpy.model` — the convex model both share.
* :mod:`solvers.cvxpy.osqp_updates` — catches OSQP refusing a warm-start update (``cvxpy-osqp``).

Importing this package imports none of them (nor :mod:`cvxpy`).
"""
