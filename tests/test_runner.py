"""The runner: executors agree, runs are isolated (error / timeout rows), killed sweeps resume."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from rho_bench.experiments import ResultStore, load_experiment, read_results, run_experiment
from rho_bench.experiments.rows import PROFILE_COLUMNS

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent


# ---------------------------------------------------------------------------------------------------
# test-only run functions, in a small module written next to each test's files (worker children import
# it through PYTHONPATH; it imports nothing heavy, so children start fast)
# ---------------------------------------------------------------------------------------------------
TASKS = """
import os, time

def misbehave(spec):
    if spec.planner == "raise":
        raise RuntimeError("solver exploded")
    if spec.planner == "sleep":
        time.sleep(3600)
    if spec.planner == "die":
        os._exit(9)
    if spec.planner == "nap":
        time.sleep(float(spec.options_dict().get("nap_s", 0.2)))
    blas = os.environ.get("OPENBLAS_NUM_THREADS")
    return {"status": "reached", "plan_time_s": 0.001 * (spec.seed + 1), "blas": blas}


def tasks():
    from rho_bench.experiments.tasks import TaskKind

    return {"misbehave": TaskKind("misbehave", misbehave, False, "test task that misbehaves on cue")}
"""


@pytest.fixture
def tasks(tmp_path, monkeypatch):
    """Install the plug-in task ``misbehave`` (module ``h7_tasks``, entry-point group ``rho_bench.tasks``)
    here and in worker children: a plug-in is the only way a task gets into an experiment."""
    from rho_bench.experiments.tasks import TASKS as REGISTRY

    d = tmp_path / "mods"
    d.mkdir()
    (d / "h7_tasks.py").write_text(TASKS)
    info = d / "h7plug-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: h7plug\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[rho_bench.tasks]\nh7 = h7_tasks:tasks\n")
    monkeypatch.syspath_prepend(str(d))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(d), str(ROOT)]))
    REGISTRY.refresh()
    yield d
    REGISTRY.refresh()


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "exp.toml"
    p.write_text(text)
    return p


TINY = """
name = "tiny"
seeds = [3]
time_limit_s = 120
[[runs]]
task = "random-map"
scenario = "random"
planner = ["rho", "astar", "cg1"]
backend = "qp-daqp"
"""

TIMING = {
    *PROFILE_COLUMNS,
    "wall_time_s",
    "started_at",
    "finished_at",
    "plan_time_s",
    "build_time_s",
    "solve_time_s",
    "instance_time_s",
    "evaluation_time_s",
    "host",
}


def _comparable(df: pd.DataFrame) -> pd.DataFrame:
    cols = [c for c in df.columns if c not in TIMING]
    return df[cols].sort_values("run_key").reset_index(drop=True)


def test_tiny_experiment_same_on_serial_process_and_dask(tmp_path):
    exp = _write(tmp_path, TINY)
    tables = {}
    for ex in ("serial", "process", "dask-local"):
        s = run_experiment(exp, out=tmp_path / ex, executor=ex, workers=2, progress=False)
        assert (s.total, s.done) == (3, 3)
        tables[ex] = _comparable(read_results(tmp_path / ex))
    assert len(tables["serial"]) == 3 and set(tables["serial"].status) == {"reached"}
    assert set(tables["serial"].label) == {"rho/qp-daqp", "astar", "cg1"}
    assert tables["serial"]["path"].nunique() > 1
    pd.testing.assert_frame_equal(tables["serial"], tables["process"])
    pd.testing.assert_frame_equal(tables["serial"], tables["dask-local"])


MISBEHAVE = """
name = "bad"
seeds = 1
time_limit_s = 1.5
[[runs]]
task = "misbehave"
planner = ["raise", "sleep", "fine"]
"""


@pytest.mark.parametrize("executor", ["serial", "process"])
def test_raising_and_hanging_runs_give_one_row_each(tmp_path, tasks, executor, monkeypatch):
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "4")
    exp = load_experiment(_write(tmp_path, MISBEHAVE))
    s = run_experiment(exp, out=tmp_path / "r", executor=executor, progress=False)
    assert s.statuses == {"error": 1, "timeout": 1, "reached": 1}
    df = read_results(tmp_path / "r").set_index("planner")
    assert len(df) == 3
    assert (
        df.loc["raise", "status"] == "error" and "RuntimeError: solver exploded" in df.loc["raise", "message"]
    )
    assert df.loc["sleep", "status"] == "timeout" and "1.5 s" in df.loc["sleep", "message"]
    assert df.loc["sleep", "wall_time_s"] < 30
    assert df.loc["fine", "status"] == "reached" and bool(df.loc["fine", "success"])
    if executor == "process":
        assert df.loc["fine", "blas"] == "1"  # pinned in every worker child, whatever the parent has
    assert not df.loc["raise", "success"] and not df.loc["sleep", "success"]
    if executor == "serial":  # --retry-errors redoes the crashed run only
        again = run_experiment(exp, out=tmp_path / "r", executor=executor, progress=False, retry_errors=True)
        assert again.skipped == 2 and again.statuses == {"error": 1}


def test_worker_death_is_an_error_row_and_the_pool_goes_on(tmp_path, tasks):
    exp = _write(tmp_path, MISBEHAVE.replace('["raise", "sleep", "fine"]', '["die", "fine"]'))
    s = run_experiment(exp, out=tmp_path / "r", executor="process", progress=False)
    df = read_results(tmp_path / "r").set_index("planner")
    assert s.statuses == {"error": 1, "reached": 1}
    assert "worker process died (exit code 9)" in df.loc["die", "message"]


KILLABLE = """
name = "long"
seeds = 12
time_limit_s = 30
[[runs]]
task = "misbehave"
planner = ["nap"]
options = { nap_s = 0.25 }
[[runs]]
task = "misbehave"
planner = "fine"
seeds = 4
"""


def _start_and_kill(cmd, env, out, sig, at_least):
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and len(ResultStore(out)._part_files()) < at_least:
        time.sleep(0.05)
    proc.send_signal(sig)
    proc.wait(timeout=30)


def test_killed_sweep_resumes_without_duplicates_or_losses(tmp_path, tasks):
    """SIGTERM, then SIGKILL mid-sweep, then a full run: every run exactly once, none redone."""
    exp = _write(tmp_path, KILLABLE)
    out = tmp_path / "res"
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    cmd = [sys.executable, "-m", "rho_bench.cli", "run", str(exp), "--out", str(out), "--no-progress"]
    _start_and_kill(cmd, env, out, signal.SIGTERM, 3)
    n1 = len(read_results(out))
    _start_and_kill(cmd, env, out, signal.SIGKILL, n1 + 3)
    before = read_results(out)
    assert 3 <= n1 < len(before) < 16, "both sweeps should have been stopped mid-way"
    first = dict(zip(before.run_key, before.finished_at, strict=True))
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert f"{len(before)} already stored" in done.stdout
    after = read_results(out)
    assert len(after) == 16 and after.run_key.is_unique
    assert set(after.run_key) == {s.key for s in load_experiment(exp).expand()}
    again = dict(zip(after.run_key, after.finished_at, strict=True))
    assert all(again[k] == v for k, v in first.items()), "stored rows must not be redone"
    assert not list((out / "parts").glob(".tmp-*"))


def test_rerun_replaces_rows_and_compaction_keeps_one_per_run(tmp_path, tasks):
    exp = _write(
        tmp_path,
        MISBEHAVE.replace('["raise", "sleep", "fine"]', '["fine"]').replace("seeds = 1", "seeds = 3"),
    )
    out = tmp_path / "r"
    run_experiment(exp, out=out, executor="serial", progress=False)
    t1 = read_results(out).set_index("run_key").finished_at
    s = run_experiment(exp, out=out, executor="serial", progress=False)
    assert (s.done, s.skipped) == (0, 3)
    store = ResultStore(out)
    store.compact()
    assert not list(store.parts.glob("*.parquet")) and store.compacted.is_file()
    s = run_experiment(exp, out=out, executor="serial", rerun=True, progress=False)
    assert s.done == 3
    df = read_results(out).set_index("run_key")
    assert len(df) == 3 and (df.finished_at > t1.reindex(df.index)).all()


def test_store_keeps_one_row_per_key_and_mixed_extra_columns(tmp_path):
    store = ResultStore(tmp_path / "s")
    store.write({"run_key": "a", "experiment": "e", "finished_at": 1.0, "x": None})
    store.write({"run_key": "b", "experiment": "e", "finished_at": 2.0, "x": "text"})
    store.write({"run_key": "a", "experiment": "e", "finished_at": 3.0, "x": 1.5})  # replaces a
    assert len(store._part_files()) == 2
    store.compact()
    store.write({"run_key": "b", "experiment": "e", "finished_at": 4.0, "x": 2})  # newer than compacted b
    df = store.read().set_index("run_key")
    assert list(df.index) == ["a", "b"] and df.loc["a", "x"] == "1.5" and float(df.loc["b", "x"]) == 2.0
    assert store.done_keys() == {"a", "b"}
    with pytest.raises(ValueError, match="run_key"):
        store.write({"experiment": "e"})


def test_cpu_brand_is_read_from_proc_cpuinfo(tmp_path):
    from rho_bench.experiments import environment as envmod

    f = tmp_path / "cpuinfo"
    f.write_text("processor\t: 0\nvendor_id\t: X\nmodel name\t: Example CPU @ 2.0GHz\n\nprocessor\t: 1\n")
    assert envmod._proc_cpuinfo_brand(str(f)) == "Example CPU @ 2.0GHz"
    f.write_text("processor\t: 0\n")
    assert envmod._proc_cpuinfo_brand(str(f)) == ""
    assert envmod._proc_cpuinfo_brand(str(tmp_path / "missing")) == ""
    name = envmod.cpu_name()
    assert name.endswith("logical cores)") and len(name) > len(" (1 logical cores)")


def test_resumed_sweep_skips_finished_runs_and_hands_out_the_rest_longest_first(tmp_path, tasks):
    from rho_bench.experiments.runner import run_specs
    from rho_bench.experiments.scheduling import longest_first

    exp = load_experiment(_write(tmp_path, KILLABLE.replace("nap_s = 0.25", "nap_s = 0.05")))
    specs = exp.expand()
    store = ResultStore(tmp_path / "r")
    first = [s for s in specs if s.planner == "nap" and s.seed < 2] + [
        s for s in specs if s.planner == "fine"
    ][:1]
    run_specs(first, store, executor="serial", progress=False)
    before = store.read().set_index("run_key").finished_at
    expected = longest_first([s for s in specs if s.key not in set(before.index)], store.read())
    order: list[str] = []
    s = run_specs(
        specs, store, executor="serial", progress=False, on_row=lambda r: order.append(r["run_key"])
    )
    assert (s.total, s.skipped, s.done) == (16, 3, 13)
    assert order == [x.key for x in expected] and set(order).isdisjoint(before.index)
    # pending: seeds 2, 3 nap + fine, 4-11 nap (0.05 s, stored kind), 1 fine alone (stored ~0 s)
    assert [(x.seed, x.planner) for x in expected] == [
        (2, "nap"), (2, "fine"), (3, "nap"), (3, "fine"), *[(k, "nap") for k in range(4, 12)], (1, "fine")
    ]  # fmt: skip
    after = store.read().set_index("run_key").finished_at
    assert all(after[k] == v for k, v in before.items()), "stored rows must not be redone"
