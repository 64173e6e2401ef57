"""Three Case 1 protocols: ``robot`` (the robot's sensor sees everyone), ``paper`` (Section IV-A as
printed: the anomalous pedestrians' coordinates are the tracking result, exact for PUM and with white
noise for PPUM) and ``paper-symmetric`` (ours: both fed the noisy coordinates)."""

from __future__ import annotations

import dataclasses
import json
import tomllib
from importlib import resources

import numpy as np
import pytest

from rho_bench.cli import main
from rho_bench.evaluation.memory_errors import memory_errors
from rho_bench.memory_lineup import build_memories
from rho_bench.worlds import load_scenario
from rho_bench.worlds.crowd_sim import attracted_at
from rho_bench.worlds.feeds import (
    PAPER_FOV_RADIUS,
    AnomalousScan,
    anomalous_positions,
    exact_fed,
    feed_anomalous,
)
from rho_bench.worlds.olm_fitting import fit_olm, simulate_cached
from rho_bench.worlds.scenario import PROTOCOLS, parse_scenario
from rho_bench.worlds.truth import DEFAULT_SIGMA

#: Average RMSE of the symmetric feed, shortened Anomaly 1, seed 0 (``_short``), computed on the code
#: *before* the paper protocol followed the text (then protocol ``paper``, memory ``ppum`` the
#: shared-normaliser reading and ``ppum-ageing`` its aged form): the variant must keep these numbers.
SYMMETRIC_PINNED = {
    "olm": 0.00995539460372851,
    "pum": 0.008188317203968063,
    "ppum-shared": 0.008655097619092689,
    "ppum-occupancy": 0.011943299320185686,
    "ppum-shared-eq26-g1-aged": 0.008636693876515932,
}


def _short(name: str):
    s = load_scenario(name)
    ev = dataclasses.replace(s.evaluation, window=12.0, step=2.0, train_runs=1, observe_for=12.0)
    return s.replace(duration=54.0, evaluation=ev)


def test_scenario_files_say_which_protocol():
    assert PROTOCOLS == ("robot", "paper", "paper-symmetric")
    for a in (1, 2):
        robot = load_scenario(f"case1-anomaly{a}")
        for protocol in ("paper", "paper-symmetric"):
            paper = load_scenario(f"case1-anomaly{a}-{protocol}")
            assert robot.evaluation.protocol == "robot" and paper.evaluation.protocol == protocol
            assert paper.evaluation.observe_for == paper.evaluation.window == 80.0
            # the same world otherwise
            assert paper.attractors == robot.attractors and paper.flows == robot.flows
            assert paper.sensor == robot.sensor and paper.duration == robot.duration
            same = dataclasses.replace(paper.evaluation, protocol="robot", observe_for=2.0)
            assert same == robot.evaluation


def test_bad_protocol_names_the_key():
    text = (resources.files("rho_bench.worlds") / "scenarios" / "case1-anomaly1.toml").read_text()
    data = tomllib.loads(text)
    data["evaluation"]["protocol"] = "oracle"
    with pytest.raises(
        ValueError, match=r"evaluation\.protocol: must be one of robot, paper, paper-symmetric, got 'oracle'"
    ):
        parse_scenario(data)


@pytest.mark.slow  # simulates a crowd with JuPedSim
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


@pytest.mark.slow  # simulates a crowd with JuPedSim
def test_paper_protocol_feeds_only_the_attracted_people():
    s = _short("case1-anomaly1-paper")
    log: list = []
    res = memory_errors(s, 0, ("olm", "pum", "ppum"), observed=log)
    df = simulate_cached(s, 0, None, True, None)
    ev = s.evaluation
    assert len(log) == int(ev.observe_for * s.sensor.rate) + 1  # every scan of the window
    assert all(isinstance(x, AnomalousScan) and x.protocol == "paper" for x in log)
    assert log[0].t == ev.observe_at
    fed = 0
    for x in log:
        held = set(attracted_at(df, x.t).tolist())
        assert set(x.ids.tolist()) <= held and set(x.exact_ids.tolist()) == held
        rows = df[df["t"] == x.t].set_index("id")
        np.testing.assert_array_equal(x.exact, rows.loc[x.exact_ids, ["x", "y"]].to_numpy())
        truth = rows.loc[x.ids, ["x", "y"]].to_numpy()
        assert np.all(np.abs(x.detections - truth) < 6 * s.sensor.noise_sd)  # white noise, nothing else
        assert not np.array_equal(x.detections, truth) or x.detections.size == 0
        fed += len(x.ids)
    assert fed > 0
    # everyone else in the corridor is never reported
    everyone = set(df[(df["t"] >= ev.observe_at)]["id"].tolist())
    reported = {int(i) for x in log for i in x.ids}
    assert reported < everyone
    # the feed changes the fused memories, not the OLM
    robot = memory_errors(
        s.replace(evaluation=dataclasses.replace(ev, protocol="robot")), 0, ("olm", "pum", "ppum")
    )
    assert np.array_equal(res.errors["olm"], robot.errors["olm"])
    assert not np.allclose(res.errors["ppum"], robot.errors["ppum"])


@pytest.mark.slow  # simulates a crowd with JuPedSim
def test_cli_runs_the_paper_scenario(tmp_path, capsys):
    text = (resources.files("rho_bench.worlds") / "scenarios" / "case1-anomaly2-paper.toml").read_text()
    text = text.replace("duration = 120.0", "duration = 50.0").replace("window = 80.0 ", "window = 8.0 ")
    text = text.replace("train_runs = 4", "train_runs = 1").replace("observe_for = 80.0", "observe_for = 8.0")
    p = tmp_path / "paper.toml"
    p.write_text(text)
    assert main(["memory-eval", "--scenario", str(p), "--json", "--memories", "olm,ppum"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) == {"olm", "ppum"} and out["olm"] != out["ppum"]


class _Recorder:
    """Wraps a real memory's ``observe`` and keeps what it was given (the memory still observes)."""

    def __init__(self, memory):
        self.memory, self.seen = memory, []
        original = memory.observe

        def observe(detections, fov, t):
            self.seen.append((float(t), np.array(detections, dtype=float).reshape(-1, 2), np.array(fov)))
            original(detections, fov, t)

        memory.observe = observe


def _fed(protocol: str, names=("pum", "ppum", "pum-occupancy", "ppum-chosen")):
    s = _short("case1-anomaly1-paper")
    df = simulate_cached(s, 0, None, True, None)
    mems = build_memories(fit_olm(s, 0, sigma=DEFAULT_SIGMA), names, person_sigma=DEFAULT_SIGMA)
    rec = {k: _Recorder(m) for k, m in mems.items()}
    ev = s.evaluation
    times = ev.observe_at + np.arange(0.0, 6.0, 1.0 / s.sensor.rate)
    log: list = []
    grid = mems["pum"].grid
    feed_anomalous(mems.values(), df, grid, times, np.random.default_rng(5), 0.1, log=log, protocol=protocol)
    return df, rec, log, grid


@pytest.mark.slow  # simulates a crowd with JuPedSim
def test_paper_feed_gives_pum_the_exact_positions_and_ppum_noisy_ones():
    df, rec, log, grid = _fed("paper")
    xc, yc = np.meshgrid(grid.x_centers, grid.y_centers)
    assert exact_fed(rec["pum"].memory) and exact_fed(rec["pum-occupancy"].memory)
    assert not exact_fed(rec["ppum"].memory) and not exact_fed(rec["ppum-chosen"].memory)
    n = 0
    for k, x in enumerate(log):
        exact, _ = anomalous_positions(df, x.t)  # the true positions of the people the attractor holds
        for name in ("pum", "pum-occupancy"):
            t, det, fov = rec[name].seen[k]
            assert t == x.t
            np.testing.assert_array_equal(det, exact)  # exactly the anomalous coordinates
            near = np.zeros(grid.shape, bool)  # its view: the cells within 1.5 m of those positions
            for px, py in exact:
                near |= (xc - px) ** 2 + (yc - py) ** 2 <= PAPER_FOV_RADIUS**2
            np.testing.assert_array_equal(fov, near)
        for name in ("ppum", "ppum-chosen"):
            t, det, _ = rec[name].seen[k]
            np.testing.assert_array_equal(det, x.detections)
            if len(exact):
                assert det.shape == exact.shape and not np.array_equal(det, exact)  # noisy
                assert np.abs(det - exact).max() < 0.6  # N(0, 0.1 m): white noise, nothing else
        n += len(exact)
    assert n > 0


@pytest.mark.slow  # simulates a crowd with JuPedSim
def test_symmetric_feed_gives_everyone_the_noisy_positions_and_ppum_the_same_as_the_paper_feed():
    _, paper, _, _ = _fed("paper")
    _, sym, log, _ = _fed("paper-symmetric")
    assert {x.protocol for x in log} == {"paper-symmetric"}
    for k, x in enumerate(log):
        for name in ("pum", "ppum", "pum-occupancy", "ppum-chosen"):
            np.testing.assert_array_equal(sym[name].seen[k][1], x.detections)
        # the same noise draws under both protocols: PPUM observes the same detections
        np.testing.assert_array_equal(sym["ppum"].seen[k][1], paper["ppum"].seen[k][1])
    with pytest.raises(ValueError, match="protocol: must be one of paper, paper-symmetric"):
        feed_anomalous([], None, None, [], np.random.default_rng(0), 0.1, protocol="robot")


@pytest.mark.slow  # simulates a crowd with JuPedSim
def test_symmetric_protocol_keeps_the_former_numbers_and_the_paper_feed_moves_only_pum():
    names = tuple(SYMMETRIC_PINNED)
    sym = memory_errors(_short("case1-anomaly1-paper-symmetric"), 0, names).mean()
    # The pins were written on one CPU. The OLM's fit (FreMEn keeps the strongest spectral components: a
    # thresholded choice) moves with BLAS round-off: measured with OPENBLAS_CORETYPE=Sandybridge and 2
    # threads, every pinned mean moved by <= 9.1e-4 relative, so they hold to 5e-3 on any CPU. The
    # comparisons below are within one process and stay exact.
    for k, v in SYMMETRIC_PINNED.items():
        assert sym[k] == pytest.approx(v, rel=5e-3), k
    paper = memory_errors(_short("case1-anomaly1-paper"), 0, names).mean()
    for k in names:
        if k == "pum":
            assert paper[k] != pytest.approx(sym[k], rel=1e-6)  # PUM now sees the exact positions
        else:
            assert paper[k] == pytest.approx(sym[k], rel=1e-12), k
