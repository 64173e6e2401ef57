"""Two Case 1 protocols: ``robot`` (the robot's sensor sees everyone) and ``paper`` (Section IV-A:
the anomalous pedestrians' coordinates plus white noise are the tracking result)."""

from __future__ import annotations

import dataclasses
import json
import tomllib
from importlib import resources

import numpy as np
import pytest

from rho_bench.cli import main
from rho_bench.evaluation.memory_errors import memory_errors
from rho_bench.worlds import load_scenario
from rho_bench.worlds.crowd_sim import attracted_at
from rho_bench.worlds.memories import simulate_cached
from rho_bench.worlds.scenario import PROTOCOLS, parse_scenario


def _short(name: str):
    s = load_scenario(name)
    ev = dataclasses.replace(s.evaluation, window=12.0, step=2.0, train_runs=1, observe_for=12.0)
    return s.replace(duration=54.0, evaluation=ev)


def test_scenario_files_say_which_protocol():
    assert PROTOCOLS == ("robot", "paper")
    for a in (1, 2):
        robot = load_scenario(f"case1-anomaly{a}")
        paper = load_scenario(f"case1-anomaly{a}-paper")
        assert robot.evaluation.protocol == "robot" and paper.evaluation.protocol == "paper"
        assert paper.evaluation.observe_for == paper.evaluation.window == 80.0
        # the same world otherwise
        assert paper.attractors == robot.attractors and paper.flows == robot.flows
        assert paper.sensor == robot.sensor and paper.duration == robot.duration


def test_bad_protocol_names_the_key():
    text = (resources.files("rho_bench.worlds") / "scenarios" / "case1-anomaly1.toml").read_text()
    data = tomllib.loads(text)
    data["evaluation"]["protocol"] = "oracle"
    with pytest.raises(ValueError, match=r"evaluation\.protocol: must be one of robot, paper, got 'oracle'"):
        parse_scenario(data)


def test_simulation_records_who_the_attractor_holds():
    s = _short("case1-anomaly1")
    df = simulate_cached(s, 0, None, True, None)
    eps = df.attrs["attracted"]
    assert eps, "the attractor drew nobody in"
    a = s.attractors[0]
    for pid, i, t0, t1 in eps:
        assert i == 0 and a.on <= t0 < t1 <= s.duration
        rows = df[(df["id"] == pid) & (df["t"] >= t0 + 0.5) & (df["t"] < t1)]
        d = np.hypot(rows["x"] - a.position[0], rows["y"] - a.position[1])
        assert (d <= a.radius + 0.5).all()  # held people stay in the attractor's reach
    regular = simulate_cached(s, 0, None, False, None)
    assert regular.attrs["attracted"] == [] and attracted_at(regular, 45.0).size == 0


def test_paper_protocol_feeds_only_the_attracted_people():
    s = _short("case1-anomaly1-paper")
    log: list = []
    res = memory_errors(s, 0, ("olm", "pum", "ppum"), observed=log)
    df = simulate_cached(s, 0, None, True, None)
    ev = s.evaluation
    assert len(log) == int(ev.observe_for * s.sensor.rate) + 1  # every scan of the window
    assert log[0][0] == ev.observe_at
    fed = 0
    for t, det, ids in log:
        held = set(attracted_at(df, t).tolist())
        assert set(ids.tolist()) <= held
        truth = df[df["t"] == t].set_index("id").loc[ids, ["x", "y"]].to_numpy()
        assert np.all(np.abs(det - truth) < 6 * s.sensor.noise_sd)  # white noise, nothing else
        assert not np.array_equal(det, truth) or det.size == 0
        fed += len(ids)
    assert fed > 0
    # everyone else in the corridor is never reported
    everyone = set(df[(df["t"] >= ev.observe_at)]["id"].tolist())
    reported = {int(i) for _, _, ids in log for i in ids}
    assert reported < everyone
    # the feed changes the fused memories, not the OLM
    robot = memory_errors(
        s.replace(evaluation=dataclasses.replace(ev, protocol="robot")), 0, ("olm", "pum", "ppum")
    )
    assert np.array_equal(res.errors["olm"], robot.errors["olm"])
    assert not np.allclose(res.errors["ppum"], robot.errors["ppum"])


def test_cli_runs_the_paper_scenario(tmp_path, capsys):
    text = (resources.files("rho_bench.worlds") / "scenarios" / "case1-anomaly2-paper.toml").read_text()
    text = text.replace("duration = 120.0", "duration = 50.0").replace("window = 80.0 ", "window = 8.0 ")
    text = text.replace("train_runs = 4", "train_runs = 1").replace("observe_for = 80.0", "observe_for = 8.0")
    p = tmp_path / "paper.toml"
    p.write_text(text)
    assert main(["memory-eval", "--scenario", str(p), "--json", "--memories", "olm,ppum"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) == {"olm", "ppum"} and out["olm"] != out["ppum"]
