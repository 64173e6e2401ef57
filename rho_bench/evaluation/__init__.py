"""Evaluation, the third floor of :mod:`rho_bench`: how a plan and a memory are scored.

- :mod:`~rho_bench.evaluation.scoring` — the one place a plan becomes scored columns and its final
  status (:func:`~rho_bench.evaluation.scoring.score_plan`);
- :mod:`~rho_bench.evaluation.yardsticks` — the yardstick registry (travel-time models);
- :mod:`~rho_bench.evaluation.travel_time` — the corridor travel-time estimator;
- :mod:`~rho_bench.evaluation.metrics` — path metrics (length, eq. 31 cost, clearance, ...);
- :mod:`~rho_bench.evaluation.closed_loop` — the ORCA closed loop through a replayed crowd;
- :mod:`~rho_bench.evaluation.social` — social-navigation metrics (people met in the intimate and
  personal zones, time in them, minimum distance; path efficiency and irregularity);
- :mod:`~rho_bench.evaluation.memory_errors` and :mod:`~rho_bench.evaluation.real_crowds` — memory
  errors against ground truth (Case 1, the recorded ATC crowd, any recorded scene
  ``recorded:<dataset>/<scene>``).

A new yardstick is one model plus one ``YARDSTICKS.add`` line. Imports worlds and planners only.
"""
