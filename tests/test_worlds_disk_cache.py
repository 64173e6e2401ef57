"""The on-disk world cache (rho_bench.worlds.disk_cache): hits are exact, keys miss on any change,
corrupt entries are rebuilt, --no-cache bypasses, concurrent writers leave one valid file."""

from __future__ import annotations

import ast
import importlib.util
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from rho_bench import cli
from rho_bench.experiments import tasks
from rho_bench.worlds import disk_cache as dc
from rho_bench.worlds import instances, load_scenario, olm_fitting, simulate

ROOT = Path(__file__).resolve().parents[1]
T_SHORT = 8.0  # s: short runs keep the simulations cheap


@pytest.fixture
def cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A private cache folder for one test (and no in-process memo of earlier runs)."""
    d = tmp_path / "cache"
    monkeypatch.setenv(dc.ENV_DIR, str(d))
    olm_fitting.simulate_cached.cache_clear()
    yield d
    olm_fitting.simulate_cached.cache_clear()


def _entries(d: Path, kind: str = "sim") -> list[Path]:
    return sorted((d / kind).glob("*.npz")) if (d / kind).is_dir() else []


class Counter:
    """``build`` callable that counts its calls."""

    def __init__(self, fn):
        self.fn, self.calls = fn, 0

    def __call__(self):
        self.calls += 1
        return self.fn()


def _tiny_table() -> pd.DataFrame:
    df = pd.DataFrame({"t": [0.0, 0.5], "id": np.array([1, 1], np.int64), "x": [0.1, 0.2], "y": [1.0, 1.1]})
    df["vx"], df["vy"] = 0.2, 0.2
    df.attrs.update({"scenario": "x", "seed": 0, "anomaly": True, "schedule": []})
    return df


def _assert_tables_identical(a: pd.DataFrame, b: pd.DataFrame) -> None:
    assert list(a.columns) == list(b.columns)
    assert a.index.equals(b.index)
    for c in a.columns:
        assert a[c].dtype == b[c].dtype
        assert np.array_equal(a[c].to_numpy(), b[c].to_numpy())  # exact, not approximate
    assert a.attrs == b.attrs


# ---- hits are exact -----------------------------------------------------------------------
@pytest.mark.slow  # simulates a crowd with JuPedSim
def test_simulation_hit_is_identical_to_a_fresh_build(cache: Path) -> None:
    scn = load_scenario("case1-anomaly1")
    build = Counter(lambda: simulate(scn, 5, duration=T_SHORT, anomaly=True, layout_seed=5))
    first = dc.cached_simulation(scn, 5, T_SHORT, True, 5, build)
    assert build.calls == 1 and len(_entries(cache)) == 1
    hit = dc.cached_simulation(scn, 5, T_SHORT, True, 5, build)
    assert build.calls == 1  # read from disk
    fresh = simulate(scn, 5, duration=T_SHORT, anomaly=True, layout_seed=5)
    assert fresh.attrs["schedule"]  # the case has attractors: the schedule round-trips too
    _assert_tables_identical(hit, fresh)
    _assert_tables_identical(first, fresh)


@pytest.mark.slow  # simulates a crowd with JuPedSim
def test_olm_hit_is_identical_to_a_fresh_fit(cache: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    scn = load_scenario("case2").with_crowd(30)
    fresh = olm_fitting.fit_olm(scn, 2, runs=2, duration=T_SHORT, sigma=0.3)
    assert len(_entries(cache, "olm")) == 1 and len(_entries(cache, "sim")) == 2
    olm_fitting.simulate_cached.cache_clear()

    def no_simulation(*args, **kwargs):
        raise AssertionError("a cached OLM must not simulate its training runs")

    monkeypatch.setattr(olm_fitting, "simulate", no_simulation)
    hit = olm_fitting.fit_olm(scn, 2, runs=2, duration=T_SHORT, sigma=0.3)
    _, a = fresh.model.to_arrays()
    _, b = hit.model.to_arrays()
    assert a.keys() == b.keys()
    for k in a:
        assert a[k].dtype == b[k].dtype and np.array_equal(a[k], b[k]), k
    times = np.array([0.0, 1.7, 4.0, 33.3])
    assert np.array_equal(fresh.model.predict(times), hit.model.predict(times))
    assert np.array_equal(fresh.counts(3.0), hit.counts(3.0))


# ---- keys ---------------------------------------------------------------------------------
def test_scenario_digest_is_content_not_file() -> None:
    scn = load_scenario("case2")
    assert dc.scenario_digest(scn) == dc.scenario_digest(scn.replace(source="/elsewhere/x.toml"))
    assert dc.scenario_digest(scn) == dc.scenario_digest(scn.replace(description="reworded"))
    assert dc.scenario_digest(scn) != dc.scenario_digest(scn.replace(agent_radius=0.21))
    assert dc.scenario_digest(scn) != dc.scenario_digest(scn.with_crowd(30))


def test_a_change_of_scenario_content_misses(cache: Path) -> None:
    scn = load_scenario("case2")
    build = Counter(_tiny_table)
    dc.cached_simulation(scn, 1, None, True, None, build)
    dc.cached_simulation(scn, 1, None, True, None, build)
    assert build.calls == 1
    dc.cached_simulation(scn.replace(sample_dt=0.25), 1, None, True, None, build)
    assert build.calls == 2
    for args in [(2, None, True, None), (1, 10.0, True, None), (1, None, False, None), (1, None, True, 7)]:
        dc.cached_simulation(scn, *args, build)  # seed, duration, anomaly, layout seed
    assert build.calls == 6 and len(_entries(cache)) == 6
    dc.cached_simulation(scn, 1, float(scn.duration), True, 1, build)  # the defaults spelt out: a hit
    assert build.calls == 6


def test_a_change_of_code_or_library_version_misses(cache: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    scn = load_scenario("case2")
    build = Counter(_tiny_table)
    dc.cached_simulation(scn, 1, None, True, None, build)
    real = dc._module_source

    def edited(name: str) -> bytes:
        return real(name) + (b"\nEDITED = 1\n" if name == "rho_bench.worlds.crowd_sim" else b"")

    dc._code_version.cache_clear()
    monkeypatch.setattr(dc, "_module_source", edited)
    dc.cached_simulation(scn, 1, None, True, None, build)
    assert build.calls == 2
    monkeypatch.setattr(dc, "_module_source", real)
    dc._code_version.cache_clear()
    dc.cached_simulation(scn, 1, None, True, None, build)
    assert build.calls == 2  # back to the original code: the first entry again
    monkeypatch.setattr(dc, "_version", lambda dist: "0.0-other" if dist == "jupedsim" else "1")
    dc._code_version.cache_clear()
    dc.cached_simulation(scn, 1, None, True, None, build)
    assert build.calls == 3
    dc._code_version.cache_clear()


def test_olm_key_includes_the_fit_function_source() -> None:
    a = dc.code_version(dc.SIM_MODULES + dc.OLM_MODULES, olm_fitting._FIT_CODE)
    b = dc.code_version(dc.SIM_MODULES + dc.OLM_MODULES, olm_fitting._FIT_CODE[:-1])
    assert a != b and len(a) == 64
    assert a == dc.code_version(dc.SIM_MODULES + dc.OLM_MODULES, olm_fitting._FIT_CODE)


def _world_imports(module: str) -> set[str]:
    """The ``rho_bench.worlds`` modules ``module``'s source imports (read with ``ast``)."""
    spec = importlib.util.find_spec(module)
    assert spec is not None and spec.origin is not None
    out: set[str] = set()
    for node in ast.walk(ast.parse(Path(spec.origin).read_text(encoding="utf-8"))):
        names = [node.module or ""] if isinstance(node, ast.ImportFrom) else []
        names += [a.name for a in node.names] if isinstance(node, ast.Import) else []
        out |= {n for n in names if n.startswith("rho_bench.worlds.")}
    return out


def test_every_worlds_module_the_simulation_imports_is_in_the_sim_key() -> None:
    # a module split out of crowd_sim or scenario must join SIM_MODULES, or editing it would
    # leave stale simulations in the cache
    seen: set[str] = set()
    todo = ["rho_bench.worlds.crowd_sim"]
    while todo:
        m = todo.pop()
        if m not in seen:
            seen.add(m)
            todo += sorted(_world_imports(m))
    assert {"rho_bench.worlds.crowd_run", "rho_bench.worlds.scenario_schema"} <= seen
    assert seen <= set(dc.SIM_MODULES), sorted(seen - set(dc.SIM_MODULES))


# ---- corruption ---------------------------------------------------------------------------
@pytest.mark.parametrize("damage", ["truncate", "garbage", "empty", "flip", "other-key"])
def test_a_corrupt_entry_is_rebuilt(cache: Path, damage: str, caplog: pytest.LogCaptureFixture) -> None:
    scn = load_scenario("case2")
    build = Counter(_tiny_table)
    want = dc.cached_simulation(scn, 1, None, True, None, build)
    (path,) = _entries(cache)
    data = path.read_bytes()
    if damage == "truncate":
        path.write_bytes(data[: len(data) // 2])
    elif damage == "garbage":
        path.write_bytes(b"not an npz at all")
    elif damage == "empty":
        path.write_bytes(b"")
    elif damage == "flip":  # one byte of the x column's data changed (the zip CRC or our checksum fails)
        raw = bytearray(data)
        i = data.index(np.float64(0.2).tobytes())
        raw[i] ^= 0x01
        path.write_bytes(bytes(raw))
    else:  # a valid file for another key under this name
        other = dc.entry_path("sim", {"something": "else"})
        dc.store_entry(other, {"something": "else"}, *dc._dump_trajectories(_tiny_table()))
        os.replace(other, path)
    got = dc.cached_simulation(scn, 1, None, True, None, build)
    assert build.calls == 2
    _assert_tables_identical(got, want)
    assert "rebuilding" in caplog.text
    assert dc.cached_simulation(scn, 1, None, True, None, build) is not None and build.calls == 2  # healed


# ---- bypass -------------------------------------------------------------------------------
def test_no_cache_bypasses(cache: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    scn = load_scenario("case2")
    build = Counter(_tiny_table)
    with dc.settings(disabled=True):
        assert dc.cache_dir() is None
        dc.cached_simulation(scn, 1, None, True, None, build)
        dc.cached_simulation(scn, 1, None, True, None, build)
    assert build.calls == 2 and not cache.exists()
    assert os.environ.get(dc.ENV_OFF) is None  # restored after the block
    monkeypatch.setenv(dc.ENV_OFF, "1")
    dc.cached_simulation(scn, 1, None, True, None, build)
    assert build.calls == 3 and not cache.exists()


def test_cache_dir_default_and_environment(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.delenv(dc.ENV_DIR, raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert dc.cache_dir() == tmp_path / "xdg" / "rho-bench"
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert dc.cache_dir() == Path.home() / ".cache" / "rho-bench"
    with dc.settings(tmp_path / "here"):
        assert dc.cache_dir() == tmp_path / "here"
        assert os.environ[dc.ENV_DIR] == str(tmp_path / "here")  # what worker children inherit
    assert dc.ENV_DIR not in os.environ


def _forget_in_process() -> None:
    olm_fitting.simulate_cached.cache_clear()
    tasks._instance.cache_clear()
    instances.clear_feeds()  # the memories fed in this process (they hold their OLM)


@pytest.mark.slow  # simulates a crowd with JuPedSim
def test_cli_cache_flags(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    _forget_in_process()
    argv = ["plan", "--scenario", "case2", "--crowd", "30", "--seed", "1", "--planner", "cg1"]
    argv += ["--duration", "31", "--no-closed-loop", "--json"]
    off = tmp_path / "off"
    assert cli.main([*argv, "--cache-dir", str(off), "--no-cache"]) == 0
    assert not off.exists()
    a = json.loads(capsys.readouterr().out)
    _forget_in_process()
    on = tmp_path / "on"
    assert cli.main([*argv, "--cache-dir", str(on)]) == 0
    assert len(_entries(on, "sim")) == 3 and len(_entries(on, "olm")) == 1  # test run + 2 training runs
    b = json.loads(capsys.readouterr().out)
    for k in ("status", "path_length_m", "eq31_cost", "path"):
        assert a.get(k) == b.get(k)
    assert os.environ[dc.ENV_DIR] != str(on) and dc.ENV_OFF not in os.environ
    _forget_in_process()


# ---- concurrency --------------------------------------------------------------------------
_WRITER = textwrap.dedent(
    """
    import sys
    from pathlib import Path
    import numpy as np
    from rho_bench.worlds import disk_cache as dc
    path, tag = Path(sys.argv[1]), int(sys.argv[2])
    key = {"kind": "test", "n": 1}
    arrays = {"a": np.arange(1_000_000, dtype=np.float64), "b": np.full(1000, 7, np.int64)}
    Path(sys.argv[3], f"ready{tag}").touch()
    while not all(Path(sys.argv[3], f"ready{i}").exists() for i in (0, 1)):
        pass
    for _ in range(15):
        dc.store_entry(path, key, {"p": 1}, arrays)
        got = dc.load_entry(path, key)
        assert got is not None, "a reader saw a half-written entry"
    """
)


def test_two_processes_writing_one_key_leave_one_valid_file(tmp_path: Path) -> None:
    path = tmp_path / "test" / "entry.npz"
    path.parent.mkdir()
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", _WRITER, str(path), str(i), str(tmp_path)], env=env, stderr=subprocess.PIPE
        )
        for i in (0, 1)
    ]
    for p in procs:
        _, err = p.communicate(timeout=120)
        assert p.returncode == 0, err.decode()
    got = dc.load_entry(path, {"kind": "test", "n": 1})
    assert got is not None
    params, arrays = got
    assert params == {"p": 1}
    assert np.array_equal(arrays["a"], np.arange(1_000_000, dtype=np.float64))
    assert sorted(p.name for p in path.parent.iterdir()) == ["entry.npz"]  # no temporary left


def test_no_pickle_in_entries(cache: Path) -> None:
    with pytest.raises(ValueError, match="object arrays"):
        dc.store_entry(cache / "x.npz", {"k": 1}, {}, {"o": np.array([{"a": 1}], dtype=object)})
    scn = load_scenario("case2")
    dc.cached_simulation(scn, 1, None, True, None, _tiny_table)
    (path,) = _entries(cache)
    with np.load(path, allow_pickle=False) as z:  # loads without pickle
        assert "__meta__" in z.files and all(z[k].dtype != object for k in z.files)


def test_code_version_ignores_comments_and_docstrings_but_not_code():
    from rho_bench.worlds.disk_cache import code_text

    src = 'def f(x):\n    """Doc."""\n    return x + 1  # one\n'
    words = '# a comment\ndef f(x):\n    """Other words, more of them."""\n\n    return x + 1\n'
    code = 'def f(x):\n    """Doc."""\n    return x + 2\n'
    assert code_text(src) == code_text(words)
    assert code_text(src) != code_text(code)
    assert code_text("def (") == "def ("  # unparseable: as it is


def test_code_text_memo_is_the_code_text_and_a_damaged_memo_is_recomputed(
    cache: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    src = importlib.util.find_spec("rho_bench.worlds.crowd_run").origin
    raw = Path(src).read_bytes()
    want = dc.code_text(raw)
    assert dc._code_text_memo(raw) == want  # computed and written
    (memo,) = (cache / "code").glob("*.txt")
    calls = []
    real = dc.code_text
    monkeypatch.setattr(dc, "code_text", lambda s: calls.append(1) or real(s))
    assert dc._code_text_memo(raw) == want and not calls  # read back, not recomputed
    memo.write_text(memo.read_text().replace("Name", "Nome", 1))  # damaged: fails its checksum
    assert dc._code_text_memo(raw) == want and len(calls) == 1
    assert dc._code_text_memo(raw + b"\nEDITED = 1\n") != want  # another source, another memo
    # the code version is the same with the memo as without the cache
    monkeypatch.setattr(dc, "code_text", real)
    dc._module_source.cache_clear()
    dc._code_version.cache_clear()
    with_memo = dc.code_version(dc.SIM_MODULES + dc.OLM_MODULES, olm_fitting._FIT_CODE)
    monkeypatch.setenv(dc.ENV_OFF, "1")
    dc._module_source.cache_clear()
    dc._code_version.cache_clear()
    assert dc.code_version(dc.SIM_MODULES + dc.OLM_MODULES, olm_fitting._FIT_CODE) == with_memo
    dc._module_source.cache_clear()
    dc._code_version.cache_clear()
