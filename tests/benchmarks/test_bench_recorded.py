"""One recorded-scene plan with all five planners (RHO, RHO-guided, A*, CG1, CG2), on the task road.

Each benchmark times :func:`rho_bench.experiments.tasks.execute` on the five run specs of one seed of
a recorded scene — what ``rho-bench plan --scenario recorded:... --planner rho,rho-guided,astar,cg1,cg2``
does — **after the first**: a warm-up round builds the place (resampled recording, fitted OLM, from the
disk cache or anew) and the instance, so the rounds time the plans, their scoring, both closed loops
(tethered and strict replay) and the encounters. The issue's budget is 10 s per scene on 2 cores
(a figure, never asserted). Run with
``pytest tests/benchmarks/test_bench_recorded.py --benchmark-only --benchmark-enable``; skipped with the
fetch command when the scene's files are absent.

Measured (2026-12-18, shared 2-core machine, load 7-9, min of 3 rounds, seed 0, all five reached):
ETH/UCY biwi_hotel 2.19 s, Edinburgh 24 Aug 2.40 s, ATC 14 h 25.7 s — that seed's person walked 50 m
among the 125 obstacle circles: plans 10.6 s (RHO 6.3 s), scoring 15.1 s, of which pyrvo's obstacle
pre-processing is 0.77 s per closed loop (two per plan: tethered and strict replay).
"""

from __future__ import annotations

import pytest

from rho_bench.experiments.spec import RunSpec
from rho_bench.experiments.tasks import execute

PLANNERS = (("rho", "qp-daqp"), ("rho-guided", "qp-daqp"), ("astar", None), ("cg1", None), ("cg2", None))
SCENES = [
    pytest.param(
        "recorded:edinburgh_forum/tracks.24Aug",
        marks=pytest.mark.data(
            "edinburgh_forum/tracks.24Aug.txt",
            "edinburgh_forum/tracks.01Jul.txt",
            "edinburgh_forum/tracks.01Aug.txt",
        ),
        id="edinburgh-24Aug",
    ),
    pytest.param(
        "recorded:atc_20121024/atc-1024-14_test",
        marks=pytest.mark.data(
            "atc_20121024/atc-1024-13_test.csv",
            "atc_20121024/atc-1024-13_train.csv",
            "atc_20121024/atc-1024-14_test.csv",
            "atc_20121024/atc-1024-14_train.csv",
        ),
        id="atc-14h",
    ),
    pytest.param(
        "recorded:eth_ucy/biwi_hotel", marks=pytest.mark.data("eth_ucy/biwi_hotel.txt"), id="eth-hotel"
    ),
]


def _five(scene: str) -> list[dict]:
    rows = []
    for planner, backend in PLANNERS:
        spec = RunSpec("bench", "plan", scenario=scene, planner=planner, backend=backend, seed=0)
        rows.append(execute(spec, catch=False))
    return rows


@pytest.mark.parametrize("scene", SCENES)
def test_recorded_five_planners(benchmark, scene):
    rows = benchmark.pedantic(_five, args=(scene,), rounds=3, iterations=1, warmup_rounds=1)
    assert [r["status"] for r in rows if r["status"] not in ("reached", "max_iterations", "stalled")] == []
    benchmark.extra_info["statuses"] = [r["status"] for r in rows]
    benchmark.extra_info["plan_time_s"] = [r.get("plan_time_s") for r in rows]
    benchmark.extra_info["evaluation_time_s"] = [r.get("evaluation_time_s") for r in rows]
