"""The closed loop of two trees side by side in one process: same paths, interleaved, best of N (CPU s).

    python tests/benchmarks/closed_loop_side_by_side.py --before /work/main --cache-dir /tmp/x-cache \
        --cases case2,corridor,atc --rounds 3

For each case (case2 crowd 100 on the truth, the corridor at t = 600 s, ATC 14 Oct; seed 0) the
paths of A*, CG1 and CG2 are driven by ``--before``'s ``rho_bench/evaluation/closed_loop.py`` and by
this tree's, tethered and strict, alternately; every pair must give the same summary, trajectory and
placed people to the bit (else it stops), and the best CPU time of each is printed.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import time
from dataclasses import replace
from pathlib import Path

from rho_bench.evaluation import closed_loop as new
from rho_bench.evaluation.scoring import scoring_for_instance
from rho_bench.experiments import tasks
from rho_bench.experiments.spec import RunSpec
from rho_bench.planners.registry import run_planner
from rho_bench.worlds.disk_cache import settings as cache_settings

CASES = {
    "case2": dict(scenario="case2", crowd=100, memory="truth", options=(("yardstick", "robot-crowd"),)),
    "corridor": dict(scenario="case3-corridor", t_plan_s=600.0, options=()),
    "atc": dict(scenario="recorded:atc_20121024/atc-1024-14_test", options=(("yardstick", "robot-crowd"),)),
}


def _load_old(tree: Path):
    spec = importlib.util.spec_from_file_location(
        "old_closed_loop", tree / "rho_bench/evaluation/closed_loop.py"
    )
    mod = importlib.util.module_from_spec(spec)
    sys.modules["old_closed_loop"] = mod
    spec.loader.exec_module(mod)
    return mod


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", type=Path, required=True, help="the other tree (its closed_loop.py)")
    ap.add_argument("--cases", default="case2,corridor,atc")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--cache-dir", default=None)
    args = ap.parse_args()
    old = _load_old(args.before)
    with cache_settings(args.cache_dir, False):
        for case in args.cases.split(","):
            tot = {"old": 0.0, "new": 0.0}
            for planner in ("astar", "cg1", "cg2"):
                spec = RunSpec(experiment="sbs", task="plan", planner=planner, seed=0, **CASES[case])
                inst, _ = tasks.instance_for(spec)
                path = run_planner(planner, inst.world, None, seed=0).path
                sc = scoring_for_instance(inst, "robot-crowd")
                for mode in ("tethered", "positions"):
                    cfg = replace(sc.closed_loop, crowd_mode=mode)
                    best: dict[str, float] = {}
                    outs: dict[str, tuple] = {}
                    for _ in range(args.rounds):
                        for name, mod in (("old", old), ("new", new)):
                            replay = mod.CrowdReplay.__new__(mod.CrowdReplay)
                            replay.__dict__.update(sc.crowd.__dict__)
                            t = time.process_time()
                            r = mod.run_closed_loop(path, sc.obstacles, replay, sc.t0, cfg)
                            best[name] = min(best.get(name, float("inf")), time.process_time() - t)
                            out = (repr(r.to_dict()), r.trajectory.tobytes(), r.people_placed.tobytes())
                            if outs.setdefault(name, out) != out or (
                                "old" in outs and "new" in outs and outs["old"] != outs["new"]
                            ):
                                raise SystemExit(f"{case} {planner} {mode}: the two trees differ")
                    tot["old"] += best["old"]
                    tot["new"] += best["new"]
                    print(
                        f"{case} {planner:5s} {mode:9s} steps {r.trajectory.shape[0]:4d}"
                        f" before {best['old']:.3f} s"
                        f" after {best['new']:.3f} s ({best['new'] / best['old']:.2f}x), bit-equal",
                        flush=True,
                    )
            print(
                f"== {case}: before {tot['old']:.3f} s, after {tot['new']:.3f} s"
                f" ({tot['new'] / tot['old']:.2f}x)"
            )


if __name__ == "__main__":
    main()
