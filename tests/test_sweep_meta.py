"""What a sweep cost: the record a sweep writes, the report header's table and goals, ``rho-bench merge``."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from rho_bench.cli import main as cli_main
from rho_bench.experiments import ResultStore, read_results, run_experiment
from rho_bench.experiments.environment import environment_info
from rho_bench.experiments.store_merge import MERGED_FROM, merge_stores
from rho_bench.experiments.sweep_meta import cache_census, read_sweeps, write_sweep
from rho_bench.report import write_report
from rho_bench.report.sweep_cost import sweep_cost_lines

ROOT = Path(__file__).resolve().parent.parent

TASKS = """
import os
from pathlib import Path

def cachewrite(spec):
    if spec.planner == "stop":
        raise KeyboardInterrupt
    d = Path(os.environ["RHO_BENCH_CACHE"]) / "sim"
    d.mkdir(parents=True, exist_ok=True)
    (d / f"{spec.seed}.npz").write_bytes(b"x")
    return {"status": "reached", "plan_time_s": 0.001}


def tasks():
    from rho_bench.experiments.tasks import TaskKind

    return {"cachewrite": TaskKind("cachewrite", cachewrite, False, "test task that writes a cache entry")}
"""


@pytest.fixture
def tasks(tmp_path, monkeypatch):
    """The plug-in task ``cachewrite`` (entry-point group ``rho_bench.tasks``), here and in children."""
    from rho_bench.experiments.tasks import TASKS as REGISTRY

    d = tmp_path / "mods"
    d.mkdir()
    (d / "sm_tasks.py").write_text(TASKS)
    info = d / "smplug-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: smplug\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[rho_bench.tasks]\nsm = sm_tasks:tasks\n")
    monkeypatch.syspath_prepend(str(d))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(d), str(ROOT)]))
    monkeypatch.setenv("RHO_BENCH_CACHE", str(tmp_path / "cache"))
    monkeypatch.delenv("RHO_BENCH_NO_CACHE", raising=False)
    REGISTRY.refresh()
    yield d
    REGISTRY.refresh()


def _exp(tmp_path: Path, planners: str = '["fine"]', seeds: int = 3) -> Path:
    p = tmp_path / "exp.toml"
    p.write_text(
        f'name = "tiny"\nseeds = {seeds}\ntime_limit_s = 30\n'
        f'[[runs]]\ntask = "cachewrite"\nplanner = {planners}\n'
    )
    return p


def test_a_sweep_records_its_cost_and_the_cache_it_started_from(tmp_path, tasks):
    exp, out = _exp(tmp_path), tmp_path / "res"
    run_experiment(exp, out=out, executor="serial", progress=False, command="rho-bench run tiny")
    (first,) = read_sweeps(out)
    assert (first["executed"], first["skipped"], first["failures"], first["runs"]) == (3, 0, 0, 3)
    assert first["cache_files_start"] == {} and first["cache_files_end"] == {"sim": 3}
    assert first["cache_dir"] == str(tmp_path / "cache")
    assert first["workers"] == 1 and first["executor"] == "serial" and first["interrupted"] is False
    assert len(first["load_avg_start"]) == 3 and len(first["load_avg_end"]) == 3
    assert first["git_commit"] == environment_info()["git_commit"]
    assert first["finished_at"] >= first["started_at"]
    assert first["wall_time_s"] == pytest.approx(first["finished_at"] - first["started_at"], abs=0.05)
    assert first["started_utc"].endswith("Z") and first["started_utc"][:2] == "20"

    run_experiment(exp, out=out, executor="process", workers=2, progress=False)  # all stored already
    sweeps = read_sweeps(out)
    assert len(sweeps) == 2 and sweeps[0]["sweep_id"] == first["sweep_id"]
    second = sweeps[1]
    assert (second["executed"], second["skipped"]) == (0, 3) and second["workers"] == 2
    assert second["cache_files_start"] == {"sim": 3}
    last = json.loads((out / "meta" / "tiny.json").read_text())
    assert last["sweep_id"] == second["sweep_id"]  # the experiment's last sweep, for the commands

    lines = "\n".join(sweep_cost_lines(sweeps))
    assert lines.count("| tiny |") == 2 and "| empty |" in lines and "| 3 files (sim 3) |" in lines
    assert "sim +3" in lines and "on 1 worker (tiny)" in lines  # the first sweep ran serially


def test_an_interrupted_sweep_is_recorded_too(tmp_path, tasks):
    exp, out = _exp(tmp_path, '["fine", "stop"]', seeds=1), tmp_path / "res"
    with pytest.raises(KeyboardInterrupt):
        run_experiment(exp, out=out, executor="serial", progress=False, order="file")
    (rec,) = read_sweeps(out)
    assert rec["interrupted"] is True and rec["executed"] == 1 and rec["runs"] == 2
    assert "(interrupted)" in "\n".join(sweep_cost_lines([rec]))

    killed = {**_rec("case2", 0.0, 0.0), "finished_at": None, "wall_time_s": None}  # what SIGKILL leaves
    text = "\n".join(sweep_cost_lines([killed]))
    assert "? of 10 (no end recorded: killed, or still running)" in text
    assert "no end recorded (case2: its cost is missing)" in text and "**met**" not in text


def _rec(exp: str, start: float, wall: float, **kw) -> dict:
    rec = {
        "experiment": exp,
        "sweep_id": f"{exp}-{start:g}",
        "command": f"rho-bench run {exp}",
        "executor": "process",
        "workers": 2,
        "started_at": start,
        "finished_at": start + wall,
        "wall_time_s": wall,
        "runs": 10,
        "executed": 10,
        "skipped": 0,
        "failures": 0,
        "load_avg_start": [0.2, 0.3, 0.3],
        "load_avg_end": [2.1, 1.8, 1.0],
        "cache_dir": "/c",
        "cache_files_start": {},
        "cache_files_end": {"sim": 4},
        "git_commit": "abcdef1234567890",
        "git_dirty": False,
    }
    rec.update(kw)
    return rec


def test_goals_are_called_met_only_when_measured_as_stated():
    quiet = [
        _rec("case2", 0.0, 600.0),
        _rec("case3-city", 700.0, 1500.0, cache_files_start={"sim": 4}, cache_files_end={"sim": 9}),
    ]
    text = "\n".join(sweep_cost_lines(quiet))
    assert "**What the sweeps cost**" in text
    assert "Total: 2 sweeps, 20 runs executed, 2100.0 s of sweep wall time (35.0 min) summed" in text
    assert "first start to last end 36.7 min" in text
    assert "every sweep above) on 2 workers from an empty cache ≤ 60 min: **met**, 35.0 min" in text
    assert "`case2` alone on 2 workers from an empty cache ≤ 15 min: **met**, 10.0 min" in text
    assert "| 1970-01-01 00:10:00 |" in text and "| 0.2 → 2.1 |" in text and "abcdef1234" in text

    loaded = [_rec("case2", 0.0, 1200.0, load_avg_start=[8.04, 7.0, 6.0])]
    text = "\n".join(sweep_cost_lines(loaded))
    assert "machine loaded (load avg up to 8.0" in text and "**met**" not in text
    assert (
        "≤ 15 min: not met as measured (20.0 min (1 sweep summed) > 15 min), and not measured as such" in text
    )

    # Sweeps one after another: the one before still holds its 2 workers in the next start's 1-min
    # average (2 exp(-1/60) = 1.97 carried), so 2.9 at a start 1 s later is quiet; 2.9 after a 10 min
    # gap (2 exp(-10) carried) or with no sweep before it is not.
    back_to_back = [
        _rec("case2-fidelity", 0.0, 300.0),
        _rec("case1-fusion", 301.0, 100.0, load_avg_start=[2.9, 1.5, 0.7], cache_files_start={"sim": 9}),
    ]
    text = "\n".join(sweep_cost_lines(back_to_back))
    assert "machine loaded (" not in text and "≤ 60 min: **met**, 6.7 min" in text
    gap = [back_to_back[0], {**back_to_back[1], "started_at": 900.0, "finished_at": 1000.0}]
    assert "machine loaded (load avg up to 2.9, 1 of 2 sweeps)" in "\n".join(sweep_cost_lines(gap))
    alone = "\n".join(sweep_cost_lines([back_to_back[1]]))
    assert "machine loaded (load avg up to 2.9" in alone

    warm = [_rec("case2-fidelity", 0.0, 300.0, cache_files_start={"sim": 7, "olm": 2})]
    text = "\n".join(sweep_cost_lines(warm))
    assert "not from an empty cache (case2-fidelity: 9 files at start)" in text and "**met**" not in text
    assert "| 9 files (olm 2, sim 7) |" in text
    assert "`case2` alone on 2 workers from an empty cache ≤ 15 min: not measured (no recorded sweep)" in text

    side_by_side = [_rec("a", 0.0, 600.0), _rec("b", 300.0, 600.0, cache_files_start={"sim": 1})]
    assert "overlapped (1 pairs, e.g. a and b)" in "\n".join(sweep_cost_lines(side_by_side))

    legacy = [
        {
            "experiment": "case2",
            "command": "c",
            "executor": "process",
            "workers": 2,
            "runs": 5,
            "started_at": 10.0,
            "finished_at": 70.0,
            "wall_time_s": 60.0,
            "executed": 5,
            "skipped": 0,
        }
    ]
    text = "\n".join(sweep_cost_lines(legacy))
    assert "cache state not recorded (case2)" in text and "load not recorded" in text
    assert "| not recorded | not recorded | not recorded | not recorded |" in text and "**met**" not in text
    assert sweep_cost_lines([]) == []


def test_the_report_header_shows_the_sweeps_of_its_store(tmp_path):
    store = ResultStore(tmp_path / "res")
    store.write({"run_key": "k", "experiment": "case2", "task": "x", "status": "ok", "finished_at": 1.0})
    write_sweep(store.root, _rec("case2", 1000.0, 800.0))
    md = write_report(store.root, out=tmp_path / "rep", command="c", figures=False).read_text()
    head = md.split("## What this benchmark found")[0]
    assert "**What the sweeps cost**" in head and "| case2 | 1970-01-01 00:16:40 |" in head
    assert "`case2` alone on 2 workers from an empty cache ≤ 15 min: **met**, 13.3 min" in head
    assert "Results of `rho-bench run case2`" in head and "last sweep" not in head


def _store(root: Path, keys: list[str], t: float, exp: str) -> ResultStore:
    s = ResultStore(root)
    for k in keys:
        s.write({"run_key": k, "experiment": exp, "task": "x", "status": "ok", "finished_at": t, "v": t})
    (root / "maps").mkdir(exist_ok=True)
    (root / "maps" / f"{exp}.npz").write_bytes(exp.encode())
    write_sweep(root, _rec(exp, t, 5.0))
    return s


def test_merge_two_stores_is_idempotent_and_takes_a_rerun(tmp_path):
    a = _store(tmp_path / "a", ["a1", "a2", "both"], 10.0, "ea")
    _store(tmp_path / "b", ["b1", "both"], 20.0, "eb")
    target = tmp_path / "all"
    s = merge_stores(target, [a.root, tmp_path / "b"], command="rho-bench merge all a b")
    assert s.rows == 4 and s.sweeps == 2 and s.maps_copied == 2 and s.duplicate_keys == 1
    df = read_results(target).set_index("run_key")
    assert sorted(df.index) == ["a1", "a2", "b1", "both"] and df.loc["both", "v"] == 20.0  # newest row
    assert {p.name for p in (target / "maps").iterdir()} == {"ea.npz", "eb.npz"}
    assert {json.loads(p.read_text())["experiment"] for p in (target / "meta").glob("*.json")} == {"ea", "eb"}
    parts = {p.name: p.read_bytes() for p in (target / "parts").iterdir()}

    again = merge_stores(target, [a.root, tmp_path / "b"])
    assert not again.written and len(again.unchanged) == 2 and again.rows == 4 and again.sweeps == 2
    assert {p.name: p.read_bytes() for p in (target / "parts").iterdir()} == parts

    a.write(
        {"run_key": "a1", "experiment": "ea", "task": "x", "status": "ok", "finished_at": 30.0, "v": 30.0}
    )
    a.write(
        {"run_key": "a3", "experiment": "ea", "task": "x", "status": "ok", "finished_at": 30.0, "v": 30.0}
    )
    write_sweep(a.root, _rec("ea", 30.0, 7.0))  # the re-run's own sweep record
    third = merge_stores(target, [a.root, tmp_path / "b"])
    assert list(third.written) == [str(a.root.resolve())] and third.rows == 5 and third.sweeps == 3
    df = read_results(target).set_index("run_key")
    assert df.loc["a1", "v"] == 30.0 and df.loc["both", "v"] == 20.0
    assert len(list((target / "parts").glob("*.parquet"))) == 2
    assert json.loads((target / "meta" / "ea.json").read_text())["started_at"] == 30.0
    log = json.loads((target / MERGED_FROM).read_text())
    assert log["command"] == "rho-bench merge all a b" and log["sources"][str(a.root.resolve())]["rows"] == 4
    md = write_report(target, out=tmp_path / "rep", command="c", figures=False).read_text()
    head = md.split("## What this benchmark found")[0]
    assert f"- Store merged by `rho-bench merge all a b` from 2 stores: `{a.root.resolve()}` (4 rows)" in head
    assert head.count("| ea |") == 2 and head.count("| eb |") == 1  # every sweep's record, the re-run's too


def test_merge_refuses_bad_input_before_writing(tmp_path, capsys):
    _store(tmp_path / "a", ["a1"], 1.0, "ea")
    (tmp_path / "empty").mkdir()
    (tmp_path / "file").write_text("x")
    target = tmp_path / "t"
    cases = [
        ([str(tmp_path / "a"), str(tmp_path / "missing")], "is not a store folder"),
        ([str(tmp_path / "a"), str(tmp_path / "empty")], "holds no results"),
        ([str(tmp_path / "a"), str(tmp_path / "a")], "is given twice"),
        ([str(target)], "is the target itself"),
    ]
    for sources, message in cases:
        assert cli_main(["merge", str(target), *sources]) == 2
        err = capsys.readouterr().err
        assert message in err and err.count("\n") == 1, err
        assert not target.exists()
    assert cli_main(["merge", str(tmp_path / "file"), str(tmp_path / "a")]) == 2
    assert "is a file" in capsys.readouterr().err
    assert cli_main(["merge", str(target), str(tmp_path / "a")]) == 0
    assert "1 rows written" in capsys.readouterr().out and len(read_results(target)) == 1


def test_cache_census_counts_files_per_kind_and_skips_temporaries(tmp_path):
    (tmp_path / "sim").mkdir()
    (tmp_path / "sim" / "a.npz").write_bytes(b"")
    (tmp_path / "sim" / ".a-123.tmp").write_bytes(b"")
    (tmp_path / "qp-c" / "x").mkdir(parents=True)
    (tmp_path / "qp-c" / "x" / "lib.so").write_bytes(b"")
    assert cache_census(tmp_path) == {"qp-c": 1, "sim": 1}
    assert cache_census(tmp_path / "absent") == {} and cache_census(None) is None


def _bench(name: str, group: str, info: dict, t_min: float) -> dict:
    return {
        "name": name,
        "fullname": f"tests/x.py::{name}",
        "group": group,
        "extra_info": info,
        "stats": {
            "min": t_min,
            "max": 2 * t_min,
            "mean": 1.5 * t_min,
            "median": 1.4 * t_min,
            "stddev": 0.1,
            "rounds": 5,
        },
    }


CROWD_DOC = {
    "machine_info": {"cpu": {"brand_raw": "Bench CPU", "count": 2}, "python_version": "3.11.7"},
    "commit_info": {"id": "0123456789abcdef"},
    "datetime": "2026-12-18T18:00:00.000000+00:00",
    "version": "5.3.0",
    "benchmarks": [
        _bench(
            "cfsm-30",
            "jupedsim-models",
            {
                "model": "cfsm",
                "agents": 30,
                "iterations": 100,
                "agent_steps_per_s": 27300.4,
                "load_avg": [0.42, 1.0, 1.0],
            },
            0.11,
        ),
        # no figure of its own: agents × iterations / the fastest round = 100 × 100 / 0.8 s
        _bench("cfsm-100", "jupedsim-models", {"model": "cfsm", "agents": 100, "iterations": 100}, 0.8),
        _bench(
            "avm-30",
            "jupedsim-models",
            {"model": "avm", "agents": 30, "iterations": 100, "agent_steps_per_s": 20900.0},
            0.14,
        ),
        _bench(
            "case2",
            "jupedsim-scenario",
            {
                "scenario": "case2",
                "simulated_s": 60.0,
                "agent_steps": 24000,
                "agent_steps_per_s": 5070.2,
                "load_avg": [6.6, 5.0, 3.0],
            },
            4.7,
        ),
        _bench("plan", "plans", {"planner": "astar"}, 0.01),  # another group: not in the section
    ],
}


def test_throughput_section_tabulates_agent_steps_per_model_and_crowd(tmp_path, capsys):
    store = ResultStore(tmp_path / "res")
    store.write({"run_key": "k", "experiment": "e", "task": "x", "status": "ok", "finished_at": 1.0})
    bench = tmp_path / "crowd.json"
    bench.write_text(json.dumps(CROWD_DOC))
    md = write_report(store.root, out=tmp_path / "rep", command="c", figures=False, benchmark_json=bench)
    text = md.read_text()
    section = text.split("## Crowd simulator throughput\n")[1].split("\n## ")[0]
    assert "| model | 30 agents | 100 agents |" in section
    assert "| cfsm (the sweeps' model) | 27,300 | 12,500 |" in section  # 12,500 = 100 × 100 / 0.8
    assert "| avm | 20,900 | – |" in section and "| gcfm | – | – |" in section  # gcfm: none in the file
    assert "| case2 | 60 | 24,000 | 5,070 |" in section
    assert "Bench CPU (2 logical cores), Python 3.11.7, at 2026-12-18 18:00 UTC, commit 0123456789" in section
    assert "load avg (1 min) 0.4–6.6" in section
    assert "astar" not in section
    assert (
        f"- Crowd simulator throughput: `{bench}`, made by `pytest tests/benchmarks/test_bench_crowd.py"
        in text
    )

    plain = write_report(store.root, out=tmp_path / "rep2", command="c", figures=False).read_text()
    section = plain.split("## Crowd simulator throughput\n")[1].split("\n## ")[0]
    assert "No benchmark file given. Make one with `pytest tests/benchmarks/test_bench_crowd.py" in section

    bad = tmp_path / "bad.json"
    bad.write_text('{"benchmarks": 3}')
    for f, message in ((bad, "has no 'benchmarks' list"), (tmp_path / "none.json", "no such file")):
        code = cli_main(
            [
                "report",
                str(store.root),
                "--out",
                str(tmp_path / "rep3"),
                "--no-figures",
                "--benchmark-json",
                str(f),
            ]
        )
        err = capsys.readouterr().err
        assert code == 2 and message in err and err.count("\n") == 1
    assert not (tmp_path / "rep3" / "report.md").exists()  # a bad file stops the report before writing
