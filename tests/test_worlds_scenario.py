"""Scenario files: every built-in loads; bad keys and values are named."""

from __future__ import annotations

import pytest

from rho_bench.worlds import list_scenarios, load_scenario
from rho_bench.worlds.scenario import parse_scenario

BUILTIN = ("case1-anomaly1", "case1-anomaly2", "case2", "case3-corridor", "case3-city", "case3-city-sparse")


def test_builtins_listed():
    assert set(BUILTIN) <= set(list_scenarios())


@pytest.mark.parametrize("name", BUILTIN)
def test_every_builtin_loads(name):
    s = load_scenario(name)
    assert s.name == name
    g = s.make_grid()
    assert g.nx >= 4 and g.ny >= 4
    assert s.flows or s.roam is not None


def test_case_specifics():
    a1, a2 = load_scenario("case1-anomaly1"), load_scenario("case1-anomaly2")
    assert a1.attractors[0].off == float("inf") and a2.attractors[0].off < a2.duration
    assert all(f.interval == 10.0 for f in a1.flows)
    c2 = load_scenario("case2")
    assert c2.geometry.random_obstacles.count == 15 and c2.geometry.bounds == (0.0, 20.0, 0.0, 20.0)
    assert c2.with_crowd(100).roam.count == 100
    with pytest.raises(ValueError, match="crowd"):
        c2.with_crowd(42)
    city = load_scenario("case3-city")
    assert len(city.gates) == 7 and len(city.flows) == 4 and len(city.attractors) == 3
    sparse = load_scenario("case3-city-sparse")  # the paper's placement: the four crossings
    assert sorted(a.position for a in sparse.attractors) == [
        (23.0, 23.0),
        (23.0, 47.0),
        (47.0, 23.0),
        (47.0, 47.0),
    ]
    assert sparse.flows == city.flows and sparse.geometry == city.geometry and sparse.robot == city.robot
    assert all(f.interval == 180.0 for f in city.flows)
    assert city.geometry.bounds == (0.0, 70.0, 0.0, 70.0)
    assert city.with_anomaly_events(10).n_anomaly_events == 10


def _toml_text(name: str) -> str:
    from importlib import resources

    return (resources.files("rho_bench.worlds") / "scenarios" / f"{name}.toml").read_text()


def test_misspelt_key_is_named(tmp_path):
    text = _toml_text("case1-anomaly1").replace("speed_mean = 1.2", "sped_mean = 1.2", 1)
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(ValueError, match=r"flows\[0\]\.sped_mean.*unknown key.*speed_mean"):
        load_scenario(p)


def test_bad_value_is_named(tmp_path):
    import tomllib

    data = tomllib.loads(_toml_text("case1-anomaly1"))
    data["flows"][1]["speed_mean"] = 9.0
    with pytest.raises(ValueError, match=r"flows\[1\]\.speed_mean.*\[0\.3, 2\.5\]"):
        parse_scenario(data)
    data = tomllib.loads(_toml_text("case1-anomaly1"))
    data["flows"][0]["exit"] = "north"
    with pytest.raises(ValueError, match=r"flows\[0\]\.exit.*unknown gate 'north'"):
        parse_scenario(data)
    data = tomllib.loads(_toml_text("case1-anomaly1"))
    data["sensor"]["miss_prob"] = "high"
    with pytest.raises(ValueError, match=r"sensor\.miss_prob.*number"):
        parse_scenario(data)
    data = tomllib.loads(_toml_text("case1-anomaly1"))
    del data["grid"]
    with pytest.raises(ValueError, match=r"grid.*required"):
        parse_scenario(data)


def test_unknown_scenario_name():
    with pytest.raises(ValueError, match="neither a built-in"):
        load_scenario("case9")
