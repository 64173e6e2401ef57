"""Case 1 end to end: the memory line-up scored against ground truth, and the CLI."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from rho_bench.cli import main
from rho_bench.evaluation.memory_errors import memory_errors, rmse
from rho_bench.worlds import load_scenario


@pytest.fixture(scope="module")
def short_case1():
    s = load_scenario("case1-anomaly2")
    ev = dataclasses.replace(s.evaluation, window=20.0, step=2.0, train_runs=1)
    return s.replace(duration=62.0, evaluation=ev)


@pytest.mark.slow  # simulates a crowd with JuPedSim
def test_memory_errors_line_up(short_case1):
    res = memory_errors(short_case1, 0)
    means = res.mean()
    assert set(means) == {"olm", "pum", "ppum", "ppum-occupancy", "ppum-ageing"}
    assert all(np.isfinite(v) and 0 < v < 0.1 for v in means.values())
    assert res.times[0] == short_case1.evaluation.observe_at and res.times[-1] <= 62.0
    # observing the anomaly changes the PPUM estimate relative to the OLM
    assert not np.allclose(res.errors["ppum"], res.errors["olm"])


def test_rmse_shapes():
    assert rmse(np.zeros((2, 2)), np.ones((2, 2))) == 1.0
    with pytest.raises(ValueError, match="shapes"):
        rmse(np.zeros((2, 2)), np.zeros((3, 2)))


@pytest.mark.slow  # simulates a crowd with JuPedSim
def test_cli_json(short_case1, tmp_path, capfd):
    p = tmp_path / "short.toml"
    import tomllib  # noqa: F401  (the file is written from the built-in text)
    from importlib import resources

    text = (resources.files("rho_bench.worlds") / "scenarios" / "case1-anomaly1.toml").read_text()
    text = text.replace("duration = 120.0", "duration = 50.0").replace("window = 80.0 ", "window = 8.0 ")
    text = text.replace("train_runs = 4", "train_runs = 1")
    p.write_text(text)
    fig = tmp_path / "fig.png"
    assert (
        main(
            [
                "memory-eval",
                "--scenario",
                str(p),
                "--seed",
                "1",
                "--json",
                "--memories",
                "olm,ppum",
                "--plot",
                str(fig),
            ]
        )
        == 0
    )
    out = json.loads(capfd.readouterr().out)
    assert set(out) == {"olm", "ppum"} and all(v > 0 for v in out.values())
    assert fig.stat().st_size > 1000
    assert main(["memory-eval", "--scenario", str(p), "--memories", "oracle"]) == 2


@pytest.mark.data(
    *(f"atc_20121024/atc-1024-{h}.csv" for h in ("14_test", "14_train", "15_test", "15_train", "9_test"))
)
def test_real_atc_world():
    from rho_bench.evaluation.real_crowds import evaluate_real_atc_errors, resample
    from rho_bench.worlds import datasets

    res = evaluate_real_atc_errors(0, fit_hours=(14,), eval_hour=15, memories=("olm", "ppum"), minutes=1.0)
    assert res.times.size == 7 and all(np.all(np.isfinite(v)) and np.all(v > 0) for v in res.errors.values())
    with pytest.raises(ValueError, match="eval_hour"):
        evaluate_real_atc_errors(0, fit_hours=(14, 15), eval_hour=15)
    r = resample(datasets.load_atc(9, "test"))
    assert np.allclose(r["t"] % 1.0, 0.0) and r["id"].nunique() <= 57
