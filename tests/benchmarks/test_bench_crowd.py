"""JuPedSim's throughput: agent-steps per second per operational model and crowd size (pytest-benchmark).

Run: ``.venv/bin/pytest tests/benchmarks/test_bench_crowd.py --benchmark-only --benchmark-enable``.
Figures go in reports and notes, never asserted (``extra_info["agent_steps_per_s"]``: agents × JuPedSim
iterations of one timed round / its time; ``extra_info["load_avg"]``: the machine's 1, 5, 15 min load
averages when the case started). ``rho-bench report RESULTS --benchmark-json FILE`` tabulates them in
the section "Crowd simulator throughput".

- group ``jupedsim-models``: the bare simulator on the Case 2 room of seed 0 (20 m × 20 m, 15 random
  obstacles; :func:`rho_bench.worlds.geometry.walkable_polygon`), ``n`` agents at random free spots
  walking a round of six waypoints (round-robin transitions, as ``[roam]`` crowds do in
  :mod:`rho_bench.worlds.crowd_run`), radius 0.2 m, desired speed 1.2 m/s, step 0.1 s (the scenarios'
  ``sim_dt``), each model at its default parameters. The project simulates with
  ``CollisionFreeSpeedModel`` (label ``cfsm``, the one every sweep pays for); the others are
  labelled cases. One round = 100 iterations (10 s simulated) after 20 warm-up iterations. A model
  that stops (JuPedSim raises when an agent leaves the walkable area: measured, the generalized
  centrifugal force model at 30, 100 and 300 agents and the social force model at 100 and 300 did so
  within the 520 iterations, pushed through the obstacles' polygons) is skipped with JuPedSim's
  message.
- group ``jupedsim-scenario``: :func:`rho_bench.worlds.crowd_sim.simulate` as the sweeps call it
  (control steps every 0.25 s, attractors, sampling, the table), Case 2 with 100 people for 60 s and
  the city (``case3-city``, N_a = 20) for its first 300 s; agent-steps counted from the table
  (people per sample × iterations per sample).

Measured (issue 24, shared 2-core machine at load ~9, min of 5 rounds, agent-steps/s): cfsm 27,300 /
14,100 / 4,020 at 30 / 100 / 300 agents; cfsm-v2 15,300 / 8,700 / 4,130; avm 20,900 / 9,000 / 4,160;
sfm 15,000 at 30. ``simulate`` as the sweeps call it: Case 2 (100 people, 60 s) 5,070, the city
(N_a = 20, 300 s) 12,300 agent-steps/s: against the bare model at 100 agents, Case 2 spends more
than half its time outside JuPedSim's iterations (the Python control every 0.25 s, sampling, table).
"""

from __future__ import annotations

import os
import time

import jupedsim as jps
import numpy as np
import pytest
import shapely

from rho_bench.worlds.crowd_sim import simulate
from rho_bench.worlds.geometry import walkable_polygon
from rho_bench.worlds.scenario import load_scenario

DT = 0.1  # s
ROUND = 100  # iterations per timed round
WARM = 20

MODELS = {
    "cfsm": (jps.CollisionFreeSpeedModel, jps.CollisionFreeSpeedModelAgentParameters),
    "cfsm-v2": (jps.CollisionFreeSpeedModelV2, jps.CollisionFreeSpeedModelV2AgentParameters),
    "gcfm": (jps.GeneralizedCentrifugalForceModel, jps.GeneralizedCentrifugalForceModelAgentParameters),
    "sfm": (jps.SocialForceModel, jps.SocialForceModelAgentParameters),
    "avm": (jps.AnticipationVelocityModel, jps.AnticipationVelocityModelAgentParameters),
}
SIZES = (30, 100, 300)


def _agent(params: type, model: str, p: tuple[float, float], journey: int, stage: int):
    kw = {"position": p, "journey_id": journey, "stage_id": stage, "desired_speed": 1.2}
    if model == "gcfm":  # its body is an ellipse (a_min, b_min, b_max at their defaults), no radius
        return params(**kw)
    return params(**kw, radius=0.2)


def _room(model: str, n: int) -> jps.Simulation:
    """``n`` agents of ``model`` walking a waypoint round in the Case 2 room of seed 0."""
    poly = walkable_polygon(load_scenario("case2"), 0)
    free = poly.buffer(-0.3)
    cls, params = MODELS[model]
    sim = jps.Simulation(model=cls(), geometry=poly, dt=DT)
    rng = np.random.default_rng(0)
    points: list[tuple[float, float]] = []
    while len(points) < 6:
        q = tuple(rng.uniform(2.0, 18.0, 2))
        if free.buffer(-0.5).contains(shapely.Point(q)):
            points.append((float(q[0]), float(q[1])))
    stages = [sim.add_waypoint_stage(q, 1.0) for q in points]
    jd = jps.JourneyDescription(stages)
    for s in stages:
        jd.set_transition_for_stage(
            s, jps.Transition.create_round_robin_transition([(o, 1) for o in stages if o != s])
        )
    journey = sim.add_journey(jd)
    placed: list[np.ndarray] = []
    tries = 0
    while len(placed) < n and tries < 100 * n:
        tries += 1
        q = rng.uniform(0.5, 19.5, 2)
        if free.contains(shapely.Point(q)) and all(np.hypot(*(q - r)) > 0.5 for r in placed):
            placed.append(q)
            sim.add_agent(_agent(params, model, (float(q[0]), float(q[1])), journey, stages[len(placed) % 6]))
    assert len(placed) == n, f"placed {len(placed)} of {n} agents"
    sim.iterate(WARM)
    return sim


@pytest.mark.parametrize("n", SIZES)
@pytest.mark.parametrize("model", list(MODELS))
def test_jupedsim_model_throughput(benchmark, model, n):
    benchmark.group = "jupedsim-models"
    benchmark.extra_info.update(model=model, agents=n, dt_s=DT, iterations=ROUND, load_avg=os.getloadavg())
    try:
        sim = _room(model, n)
        benchmark.pedantic(sim.iterate, args=(ROUND,), rounds=5, iterations=1)
    except RuntimeError as exc:  # a force model pushing someone through a wall: no figure, say why
        pytest.skip(f"{model} with {n} agents stopped: {exc}")
    agents = sim.agent_count()
    benchmark.extra_info["agents_at_end"] = int(agents)
    if benchmark.stats is not None:
        benchmark.extra_info["agent_steps_per_s"] = n * ROUND / benchmark.stats.stats.min
    assert agents == n  # nobody leaves a round of waypoints


@pytest.mark.parametrize(
    ("name", "kw", "seconds"),
    [("case2", {"crowd": 100}, 60.0), ("case3-city", {"n_a": 20}, 300.0)],
)
def test_scenario_simulation_throughput(benchmark, name, kw, seconds):
    benchmark.group = "jupedsim-scenario"
    scn = load_scenario(name)
    scn = scn.with_crowd(kw.get("crowd")).with_anomaly_events(kw.get("n_a"))
    out = {}

    def run():
        t0 = time.perf_counter()
        df = simulate(scn, 0, duration=seconds)
        out["s"], out["df"] = time.perf_counter() - t0, df

    benchmark.pedantic(run, rounds=1, iterations=1)
    df = out["df"]
    per_sample = round(scn.sample_dt / df.attrs["sim_dt"])
    agent_steps = len(df) * per_sample
    benchmark.extra_info.update(
        load_avg=os.getloadavg(),
        scenario=name,
        simulated_s=seconds,
        agent_steps=int(agent_steps),
        agent_steps_per_s=agent_steps / out["s"],
    )
    assert len(df) > 0
