"""What the social-navigation columns cost a plan's scoring, on one Case 2 instance.

Usage (from the project root)::

    PYTHONPATH=. OPENBLAS_NUM_THREADS=1 python tests/benchmarks/social_scoring.py --crowd 100 --seed 0

Plans once (``--planner``, default A*), then prints the best-of-``rounds`` **CPU** time (ms; process
time, so a loaded machine's waiting is not counted) of: ``score_plan`` without the closed loop, the
open-loop encounters and the path geometry it now contains, one closed loop, and the encounters of
the people the closed loop placed (``encounters_at_samples``), with the sizes behind them (robot
samples, people rows). Figures only; nothing is asserted.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np

from rho_bench.evaluation.closed_loop import run_closed_loop
from rho_bench.evaluation.scoring import score_plan, scoring_for_instance
from rho_bench.evaluation.social import (
    encounters,
    encounters_at_samples,
    open_loop_trajectory,
    path_efficiency,
    path_irregularity,
)
from rho_bench.evaluation.travel_time import travel_time
from rho_bench.planners.registry import run_planner
from rho_bench.worlds.instances import make_instance


def _best_ms(f: Callable[[], object], rounds: int) -> float:
    best = np.inf
    for _ in range(rounds):
        t = time.process_time()
        f()
        best = min(best, time.process_time() - t)
    return 1e3 * best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--crowd", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--planner", default="astar")
    ap.add_argument("--rounds", type=int, default=7)
    args = ap.parse_args()
    inst = make_instance("case2", seed=args.seed, crowd=args.crowd)
    res = run_planner(args.planner, inst.world, seed=args.seed)
    sc = scoring_for_instance(inst)
    tt = travel_time(res.path, sc.truth, sc.t0, sc.travel, time_step=sc.time_step)
    traj = open_loop_trajectory(res.path, tt, sc.t0)
    run = run_closed_loop(res.path, sc.obstacles, sc.crowd, sc.t0, sc.closed_loop)
    pp = run.people_placed
    r = args.rounds
    head = f"case2 crowd {args.crowd} seed {args.seed} {args.planner}: {res.status}"
    print(f"{head}, {len(inst.trajectories)} table rows")
    plain = _best_ms(lambda: score_plan(res, inst.world, sc, False), r)
    print(f"  score_plan, no closed loop:   {plain:8.2f} ms")
    print(f"  open-loop encounters:         {_best_ms(lambda: encounters(traj, sc.crowd), r):8.2f} ms "
          f"({traj.shape[0]} robot samples, travel {tt.total_s:.1f} s)")  # fmt: skip
    geom = _best_ms(lambda: (path_efficiency(res.path), path_irregularity(res.path)), r)
    print(f"  path geometry:                {geom:8.3f} ms")
    loop = _best_ms(
        lambda: run_closed_loop(res.path, sc.obstacles, sc.crowd, sc.t0, sc.closed_loop), max(r // 3, 1)
    )
    print(f"  closed loop:                  {loop:8.1f} ms ({run.trajectory.shape[0]} steps, {run.status})")
    met = _best_ms(lambda: encounters_at_samples(run.trajectory, pp[:, 0], pp[:, 1], pp[:, 2:]), r)
    print(f"  closed-loop encounters:       {met:8.2f} ms ({pp.shape[0]} placed people rows)")


if __name__ == "__main__":
    main()
