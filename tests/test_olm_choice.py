"""The OLM is a choice: ``--olm fremen|whyte|mean`` (the OLM registry), end to end and in the cache."""

from __future__ import annotations

import dataclasses
import json
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from memory import FreMEn, WarpedHypertime
from rho_bench import memory_lineup as lineup
from rho_bench.cli import main
from rho_bench.evaluation.memory_errors import memory_errors
from rho_bench.experiments.config import validate_specs
from rho_bench.experiments.spec import RunSpec
from rho_bench.experiments.tasks import RESERVED_OPTIONS, execute
from rho_bench.worlds import load_scenario, olm_fitting


@pytest.fixture(scope="module")
def short_case1():
    s = load_scenario("case1-anomaly1")
    ev = dataclasses.replace(s.evaluation, window=10.0, step=2.0, train_runs=2)
    return s.replace(duration=52.0, evaluation=ev)


def test_registry_lists_the_three_kinds(capsys):
    assert lineup.OLMS.names()[:3] == ["fremen", "whyte", "mean"]
    assert lineup.DEFAULT_OLM == "fremen"
    assert "olm" in RESERVED_OPTIONS
    assert main(["list", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["olms"][:3] == ["fremen", "whyte", "mean"]
    assert isinstance(lineup.make_olm_model("fremen", 10.0), FreMEn)
    assert lineup.make_olm_model("mean", 10.0).order == 0
    assert isinstance(lineup.make_olm_model("whyte", 10.0), WarpedHypertime)


@pytest.mark.slow  # simulates a crowd with JuPedSim
def test_the_olm_kind_changes_the_fit_and_the_result(short_case1):
    fits = {k: olm_fitting.fit_olm(short_case1, 0, sigma=0.5, olm=k) for k in ("fremen", "whyte", "mean")}
    t = 44.0
    c = {k: f.counts(t) for k, f in fits.items()}
    assert not np.allclose(c["fremen"], c["mean"]) and not np.allclose(c["fremen"], c["whyte"])
    # the mean does not depend on time
    assert np.allclose(fits["mean"].counts(41.0), fits["mean"].counts(47.0))
    names = ("olm", "ppum")
    e = {k: memory_errors(short_case1, 0, names, olm=k).mean() for k in ("fremen", "mean")}
    assert e["fremen"]["olm"] != e["mean"]["olm"]
    assert memory_errors(short_case1, 0, names).mean() == e["fremen"]  # fremen is the default


def test_unknown_olm_names_the_key(short_case1):
    with pytest.raises(ValueError, match=r"^olm: unknown 'bogus'; known: fremen, whyte, mean"):
        olm_fitting.fit_olm(short_case1, 0, olm="bogus")
    spec = RunSpec(
        experiment="t", task="memory-eval", scenario="case1-anomaly1", seed=0, options=(("olm", "bogus"),)
    )
    with pytest.raises(ValueError, match="^olm: unknown"):
        execute(spec, catch=False)
    assert main(["memory-eval", "--scenario", "case1-anomaly1", "--olm", "nope"]) == 2


@pytest.mark.slow  # simulates a crowd with JuPedSim
def test_the_kind_is_part_of_the_cache_key(short_case1, world_cache_dir: Path):
    olm_dir = world_cache_dir / "olm"

    def entries() -> set[str]:
        return {p.name for p in olm_dir.glob("*.npz")} if olm_dir.is_dir() else set()

    s = short_case1.replace(agent_radius=0.21)  # a world no other test fits
    before = entries()
    olm_fitting.fit_olm(s, 3, runs=1, olm="fremen")
    after_fremen = entries()
    olm_fitting.fit_olm(s, 3, runs=1, olm="mean")
    after_mean = entries()
    assert len(after_fremen - before) == 1 and len(after_mean - after_fremen) == 1  # two keys
    fresh = olm_fitting.fit_olm(s, 3, runs=1, olm="whyte")
    after_whyte = entries()
    assert len(after_whyte - after_mean) == 1  # stored too (no pickle: to_arrays / from_arrays)
    hit = olm_fitting.fit_olm(s, 3, runs=1, olm="whyte")
    assert entries() == after_whyte and isinstance(hit.model, WarpedHypertime)
    times = np.array([0.0, 11.3, 40.0, 51.5])
    assert np.array_equal(fresh.model.predict(times), hit.model.predict(times))  # bit-identical


@pytest.mark.slow  # simulates a crowd with JuPedSim
def test_cli_olm_whyte_end_to_end(tmp_path, capsys):
    text = (resources.files("rho_bench.worlds") / "scenarios" / "case1-anomaly1.toml").read_text()
    text = text.replace("duration = 120.0", "duration = 50.0").replace("window = 80.0 ", "window = 8.0 ")
    text = text.replace("train_runs = 4", "train_runs = 2")
    p = tmp_path / "short.toml"
    p.write_text(text)
    argv = ["memory-eval", "--scenario", str(p), "--seed", "1", "--json", "--memories", "olm,pum,ppum"]
    assert main([*argv, "--olm", "whyte"]) == 0
    whyte = json.loads(capsys.readouterr().out)
    assert set(whyte) == {"olm", "pum", "ppum"} and all(np.isfinite(v) and v > 0 for v in whyte.values())
    assert main(argv) == 0
    fremen = json.loads(capsys.readouterr().out)
    assert whyte["olm"] != fremen["olm"]


def test_an_experiment_with_an_unknown_olm_fails_before_running():
    spec = RunSpec(
        experiment="t", task="memory-eval", scenario="case1-anomaly1", seed=0, options=(("olm", "whte"),)
    )
    with pytest.raises(ValueError, match="^olm: unknown 'whte'"):
        validate_specs([spec])
