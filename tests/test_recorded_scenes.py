"""Recorded scenes as scenarios: ``rho-bench memory-eval --scenario recorded:<dataset>/<scene>``.

A user's own scene file (synthetic, in a temporary data folder named by ``RHO_BENCH_DATA``) runs
end to end; the shipped ``eth_ucy/biwi_hotel`` gives finite RMSEs (skipped when the data folder is
absent); an unknown dataset folder or scene ends with exit code 2 and one line naming it.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from rho_bench.cli import main
from rho_bench.evaluation.real_crowds import evaluate_recorded_errors, recorded_grid
from rho_bench.experiments.scenarios import all_scenarios, parse_recorded, scenario_kind
from rho_bench.worlds import datasets


def _write_eth_ucy(path: Path, seconds: float = 240.0, people: int = 60, seed: int = 0) -> None:
    """A synthetic ETH/UCY file: people crossing a 12 m × 8 m plaza on two lanes, 2.5 Hz frames."""
    rng = np.random.default_rng(seed)
    rows = []
    for pid in range(people):
        start = rng.uniform(0.0, seconds - 20.0)
        lane = pid % 2
        y = 2.0 + 4.0 * lane + rng.normal(0.0, 0.3)
        x0, vx = (0.0, 0.8) if lane == 0 else (12.0, -0.8)
        for k in range(int(15.0 / 0.4)):
            t = start + 0.4 * k
            frame = int(round(t / 0.4)) * 10
            rows.append(f"{frame}\t{pid + 1}.0\t{x0 + vx * 0.4 * k:.3f}\t{y:.3f}")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(rows) + "\n", encoding="utf-8")


@pytest.fixture
def user_data(tmp_path, monkeypatch):
    """A data folder holding only a user's scene ``eth_ucy/my_plaza.txt``."""
    _write_eth_ucy(tmp_path / "eth_ucy" / "my_plaza.txt")
    monkeypatch.setenv("RHO_BENCH_DATA", str(tmp_path))
    return tmp_path


def test_user_dropped_scene_end_to_end(user_data, capsys):
    assert scenario_kind("recorded:eth_ucy/my_plaza") == "recorded"
    assert parse_recorded("recorded:eth_ucy/my_plaza") == ("eth_ucy", "my_plaza")
    assert main(["list", "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)["scenarios"]
    assert "recorded:eth_ucy/my_plaza" in listed and "real-atc" in listed
    argv = ["memory-eval", "--scenario", "recorded:eth_ucy/my_plaza", "--memories", "olm,ppum", "--json"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) == {"olm", "ppum"}
    assert all(np.isfinite(v) and v > 0 for v in out.values())


def test_split_and_window(user_data):
    df = datasets.load_scene("eth_ucy", "my_plaza")
    res = evaluate_recorded_errors("eth_ucy", "my_plaza", memories=("olm",), minutes=0.5, step=5.0)
    t_first, t_last = float(np.ceil(df["t"].min())), float(np.floor(df["t"].max()))
    assert res.observe_at == pytest.approx(t_first + 0.6 * (t_last - t_first))
    assert res.times.size == 7 and res.times[0] == res.observe_at  # 30 s at 5 s steps
    mean0 = evaluate_recorded_errors("eth_ucy", "my_plaza", memories=("olm",), minutes=0.5, fremen_order=0)
    assert np.isfinite(mean0.mean()["olm"])
    with pytest.raises(ValueError, match="fit_fraction"):
        evaluate_recorded_errors("eth_ucy", "my_plaza", fit_fraction=1.0)


def test_grid_rule():
    small = recorded_grid(pd.DataFrame({"x": [0.0, 12.0], "y": [0.0, 8.0]}))
    assert small.cell == pytest.approx(0.5) and small.shape == (20, 28)  # padded 14 m × 10 m
    big = recorded_grid(pd.DataFrame({"x": [-150.0, 150.0], "y": [0.0, 10.0]}))
    assert max(big.shape) <= 200 and big.cell == pytest.approx(1.55)  # 302 m / 200 → 1.51 → 1.55


def test_loaders_take_a_path(tmp_path):
    atc_csv = tmp_path / "mine.csv"
    atc_csv.write_text("100.0,7,1.0,2.0,1.0,0.0\n101.0,7,2.0,2.0,1.0,0.0\n", encoding="utf-8")
    a = datasets.load_atc_file(atc_csv)
    assert list(a["t"]) == [100.0, 101.0] and np.allclose(a["vx"], 1.0)
    edi = tmp_path / "tracks.mine.txt"
    edi.write_text(
        "% Total number of trajectories in file are 1\nProperties.R3=[2 0 9 1 1 1];\n"
        "TRACK.R3=[[100 480 0];[140 480 9]];\n",
        encoding="utf-8",
    )
    e = datasets.load_edinburgh(edi)
    assert list(e["id"]) == [3, 3] and np.allclose(e["y"], 0.0) and np.allclose(e["vx"], 40 * 0.0247)
    eth = tmp_path / "scene.txt"
    _write_eth_ucy(eth, seconds=40.0, people=2)
    assert datasets.load_eth_ucy(eth)["id"].nunique() == 2
    bad = tmp_path / "bad.txt"
    bad.write_text("1 2 3\n", encoding="utf-8")
    with pytest.raises(ValueError, match="bad.txt"):
        datasets.load_eth_ucy(bad)


@pytest.mark.parametrize(
    ("scenario", "names"),
    [
        ("recorded:no_such_set/biwi_hotel", ["'no_such_set'", "eth_ucy"]),
        ("recorded:eth_ucy/no_such_scene", ["no_such_scene.txt", "my_plaza"]),
        ("recorded:eth_ucy", ["recorded:<dataset>/<scene>"]),
    ],
)
def test_unknown_dataset_or_scene_exits_2(user_data, capsys, scenario, names):
    assert main(["memory-eval", "--scenario", scenario, "--json"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    for n in names:
        assert n in err


@pytest.mark.data("eth_ucy/biwi_hotel.txt")
def test_biwi_hotel_cli(capsys):
    scn = "recorded:eth_ucy/biwi_hotel"
    argv = ["memory-eval", "--scenario", scn, "--memories", "olm,pum,ppum", "--json"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) == {"olm", "pum", "ppum"}
    assert all(np.isfinite(v) and v > 0 for v in out.values())
    assert "recorded:eth_ucy/biwi_hotel" in all_scenarios()
