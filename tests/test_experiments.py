"""Experiment files: validation on load, deterministic expansion, stable run keys, built-ins."""

from __future__ import annotations

import pytest

from rho_bench.cli import main
from rho_bench.experiments import RunSpec, builtin_experiments, load_experiment, parse_experiment

BASE = {
    "name": "t",
    "seeds": 2,
    "runs": [
        {"scenario": "case2", "crowd": [30, 60], "planner": ["rho", "astar"], "backend": ["qp-a", "qp-b"]}
    ],
}


def test_bad_experiment_file_names_the_wrong_key(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text('seeds = 2\n[[runs]]\nscenario = "case2"\nplaner = "rho"\n')
    with pytest.raises(
        ValueError, match=r"runs\[0\]: unknown key 'planer'; allowed keys: task, scenario"
    ) as e:
        load_experiment(p)
    assert "planner" in str(e.value) and "backend" in str(e.value)
    p.write_text('seed = 2\n[[runs]]\nscenario = "case2"\n')
    with pytest.raises(
        ValueError, match=r"unknown key 'seed'; allowed keys: name, description, time_limit_s"
    ):
        load_experiment(p)


def test_bad_experiment_file_cli_prints_one_line(tmp_path, capsys):
    p = tmp_path / "bad.toml"
    p.write_text("[[runs]]\ncrowds = 30\n")
    assert main(["run", str(p), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "unknown key 'crowds'" in err
    assert not (tmp_path / "o" / "parts").exists()


@pytest.mark.parametrize(
    ("patch", "message"),
    [
        ({"seeds": 0}, r"seeds: must be a count in \[1, 10000\]"),
        ({"time_limit_s": -1}, r"time_limit_s: must be a number in \(0, 86400\] s"),
        ({"runs": [{"planner": "dijkstra"}]}, "planner: unknown 'dijkstra'"),
        ({"runs": [{"crowd": "many"}]}, "crowd: expected int"),
        ({"runs": [{"task": "nothing"}]}, "task: must be one of plan, random-map, memory-eval"),
        ({"runs": [{"crowd": [30, 30]}]}, "crowd: duplicate values"),
        ({"runs": []}, "runs: needs at least one"),
    ],
)
def test_bad_values_are_named(patch, message):
    with pytest.raises(ValueError, match=message):
        parse_experiment({**BASE, **patch})


def test_expansion_is_deterministic_and_backends_multiply_rho_only():
    exp = parse_experiment(BASE)
    specs = exp.expand()
    # (2 crowds) x (rho x 2 back-ends + astar) x 2 seeds
    assert len(specs) == 12 and len({s.key for s in specs}) == 12
    assert [s.key for s in specs] == [s.key for s in parse_experiment(BASE).expand()]
    assert {s.backend for s in specs if s.planner == "astar"} == {None}
    assert {s.backend for s in specs if s.planner == "rho"} == {"qp-a", "qp-b"}
    assert specs[0].key == "t|plan|scenario=case2|crowd=30|planner=rho|backend=qp-a|seed=0"
    more = exp.expand(seeds=5)
    assert len(more) == 30 and {s.seed for s in more} == set(range(5))
    assert {s.key for s in specs} <= {s.key for s in more}
    spec = specs[3]
    assert RunSpec.from_dict(spec.to_dict()) == spec


def test_block_seeds_options_and_limits():
    exp = parse_experiment(
        {
            "time_limit_s": 5,
            "seeds": [3, 7],
            "runs": [
                {"task": "memory-eval", "scenario": "case1-anomaly1", "options": {"fast": True}},
                {"task": "memory-eval", "scenario": "case1-anomaly2", "seeds": 1, "time_limit_s": 9},
            ],
        }
    )
    a, b, c = exp.expand()
    assert (a.seed, b.seed, c.seed) == (3, 7, 0)
    assert a.time_limit_s == 5 and c.time_limit_s == 9
    assert a.options == (("fast", True),) and 'options={"fast":true}' in a.key


def test_builtins_load_and_expand():
    names = builtin_experiments()
    assert {"quick", "case1", "case2", "case3-corridor", "case3-city", "real-atc", "solvers"} <= set(names)
    for name in names:
        exp = load_experiment(name)
        assert exp.name == name and exp.description
    quick = load_experiment("quick").expand()
    assert {s.task for s in quick} == {"plan", "random-map", "memory-eval"}
    with pytest.raises(ValueError, match="unknown name 'nope'; built-in experiments are case1"):
        load_experiment("nope")


def test_help_everywhere(capsys):
    for cmd in (["run", "--help"], ["report", "--help"]):
        with pytest.raises(SystemExit) as e:
            main(cmd)
        assert e.value.code == 0
    out = capsys.readouterr().out
    assert "--executor" in out and "--from-benchmark-json" in out


def test_unknown_backend_or_scenario_stops_the_sweep_before_it_starts(tmp_path):
    from rho_bench.experiments import run_experiment

    p = tmp_path / "e.toml"
    p.write_text('[[runs]]\ntask = "random-map"\nscenario = "random"\nplanner = "rho"\nbackend = "qp-nope"\n')
    with pytest.raises(ValueError, match="backend: 'qp-nope' .* is not available here; available: qp-daqp"):
        run_experiment(p, out=tmp_path / "o", progress=False)
    p.write_text('[[runs]]\nscenario = "case9"\nplanner = "astar"\n')
    with pytest.raises(ValueError, match="scenario: unknown 'case9'; known: case1-anomaly1"):
        run_experiment(p, out=tmp_path / "o", progress=False)
    assert not (tmp_path / "o" / "parts").exists()


def test_list_has_the_harness_sections(capsys):
    import json

    assert main(["list", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert "quick" in data["experiments"] and "case2" in data["scenarios"]
    assert data["planners"] == ["rho", "rho-warm", "rho-guided", "astar", "cg1", "cg2"]
    assert "ppum" in data["memories"]
    assert data["backends"]


def test_a_task_named_by_import_path_is_rejected_and_never_runs(tmp_path, capsys):
    """An experiment file names registered tasks only: ``builtins:print`` is not imported or called."""
    from rho_bench.experiments import parse_experiment

    with pytest.raises(ValueError, match=r"runs\[0\]: task: must be one of plan, random-map, memory-eval"):
        parse_experiment({"runs": [{"task": "builtins:print", "scenario": "random"}]})
    assert capsys.readouterr().out == ""
