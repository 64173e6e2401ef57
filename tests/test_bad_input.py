"""Bad input never crashes: one clean line and exit 2 from the CLI, a named ValueError from the API.

One test per finding of the fuzz in issue "Bad input never crashes", then property-based tests that
throw generated bad input at the CLI parser, the experiment and scenario loaders and the public API
and accept only "a clean error naming an argument, or a valid result".
"""

from __future__ import annotations

import math
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from formulations.obstacles import Obstacles
from memory.grid import DensityMap, Grid
from rho_bench.cli import build_parser, main
from rho_bench.commands.plan import build_specs
from rho_bench.experiments.config import parse_experiment, validate_specs
from rho_bench.planners import RHOConfig, cg1, run_planner
from rho_bench.planners.registry import PLANNERS
from rho_bench.worlds import World
from rho_bench.worlds.random_map import random_world
from rho_bench.worlds.scenario import load_scenario, parse_scenario


def _fails_cleanly(argv: list[str], capsys, *, names: str) -> str:
    """Run the CLI; it must exit 2 with one line (no traceback) that contains ``names``."""
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and names in err, err
    return err


def _toml(tmp_path: Path, text: str, name: str = "exp.toml") -> str:
    p = tmp_path / name
    p.write_text(text)
    return str(p)


RUN = '[[runs]]\ntask = "random-map"\nscenario = "random"\nplanner = "astar"\n'


# --------------------------------------------------------------------------------------------------
# one test per finding
# --------------------------------------------------------------------------------------------------


def test_plot_into_a_missing_folder(capsys):
    _fails_cleanly(["plan", "--plot", "/no/such/dir/x.png"], capsys, names="--plot")


def test_real_atc_with_an_empty_data_folder(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("RHO_BENCH_DATA", str(tmp_path))
    _fails_cleanly(["memory-eval", "--scenario", "real-atc"], capsys, names="atc-1024-")


def test_out_is_a_file(tmp_path, capsys):
    f = tmp_path / "afile"
    f.write_text("x")
    _fails_cleanly(["run", "quick", "--out", str(f)], capsys, names="--out")
    _fails_cleanly(["report", str(f), "--out", str(f)], capsys, names="--out")


@pytest.mark.parametrize(
    ("line", "names"),
    [
        ("seeds = 1000000000000", "seeds"),
        ("seeds = 99999999999999999999999", "seeds"),
        ("seed_start = 9223372036854775807", "seed_start"),
        ("time_limit_s = 1e400", "time_limit_s"),
    ],
)
def test_absurd_experiment_sizes_are_refused_before_any_run(tmp_path, capsys, line, names):
    path = _toml(tmp_path, f"{line}\n{RUN}")
    _fails_cleanly(["run", path, "--out", str(tmp_path / "res")], capsys, names=names)
    assert not (tmp_path / "res").exists()  # nothing ran, nothing a rerun would take for a result


def test_absurd_crowd_in_a_toml_is_refused(tmp_path, capsys):
    path = _toml(
        tmp_path, '[[runs]]\ntask = "plan"\nscenario = "case2"\ncrowd = 100000000000\nplanner = "astar"\n'
    )
    _fails_cleanly(["run", path, "--out", str(tmp_path / "res")], capsys, names="crowd")


def test_report_on_a_csv_without_the_columns(tmp_path, capsys):
    csv = tmp_path / "x.csv"
    csv.write_text("a,b\n1,2\n")
    _fails_cleanly(["report", str(csv), "--out", str(tmp_path / "rep")], capsys, names="run_key")


def test_report_on_a_malformed_csv(tmp_path, capsys):
    csv = tmp_path / "bad.csv"
    csv.write_bytes(b"\xff\xfe\x00 not text at all \x00\n\x00\x01")
    _fails_cleanly(["report", str(csv), "--out", str(tmp_path / "rep")], capsys, names="bad.csv")


def test_a_day_long_duration_is_refused_not_simulated(capsys):
    _fails_cleanly(["plan", "--scenario", "case2", "--duration", "1e12"], capsys, names="--duration")


def test_crowd_without_a_scenario_is_not_silently_ignored(capsys):
    _fails_cleanly(["plan", "--crowd", "0"], capsys, names="--crowd")


def test_negative_seed_names_the_flag(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["plan", "--seed", "-1"])
    assert exc.value.code == 2 and "--seed" in capsys.readouterr().err


def test_non_utf8_files_are_named(tmp_path, capsys):
    p = tmp_path / "latin.toml"
    p.write_bytes('description = "caf\xe9"\n'.encode("latin-1") + RUN.encode())
    _fails_cleanly(["run", str(p), "--out", str(tmp_path / "res")], capsys, names="latin.toml")
    with pytest.raises(ValueError, match="latin.toml: not UTF-8"):
        load_scenario(p)


def test_cg1_on_a_nan_density_is_refused():
    g = Grid.from_bounds(0, 10, 0, 10, 0.5)
    v = np.zeros(g.shape)
    v[3, 3] = np.nan
    with pytest.raises(ValueError, match="^values:"):
        DensityMap(g, v, 0.0)
    dm = DensityMap(g, np.zeros(g.shape), 0.0)
    if dm.values.flags.writeable:  # a map changed in place after it was checked
        dm.values[3, 3] = np.nan
        with pytest.raises(ValueError, match="^density:"):
            World(Obstacles(), dm, (1, 1), (9, 9))


@pytest.mark.parametrize(
    ("kwargs", "names"),
    [({"seed": -1}, "seed"), ({"seed": 1.5}, "seed"), ({"size": math.inf}, "size"), ({"size": 1e5}, "size")],
)
def test_random_world_names_its_argument(kwargs, names):
    with pytest.raises(ValueError, match=f"^{names}:"):
        random_world(**kwargs)


def test_rho_config_refuses_an_infinite_iteration_cap():
    with pytest.raises(ValueError, match="^max_iterations:"):
        RHOConfig(max_iterations=math.inf)


@pytest.mark.parametrize("planner", ["rho", "astar", "cg1", "cg2"])
def test_start_equal_goal_is_reached_with_one_point(planner):
    w = random_world(0)
    same = World(w.obstacles, w.density, w.start, w.start, w.d_safe, w.t, w.bounds)
    r = run_planner(planner, same, "casadi-ipopt")
    assert r.status == "reached" and r.path.shape == (1, 2)


def test_an_iteration_cap_is_max_iterations_not_infeasible():
    r = run_planner("rho", random_world(0), "qp-daqp", max_iterations=3)
    assert r.status == "max_iterations" and "cap" in r.message


def test_debug_shows_the_traceback():
    with pytest.raises(ValueError, match="--crowd"):
        main(["--debug", "plan", "--crowd", "0"])


def test_no_code_unpickles_user_files():
    """Only the parent ↔ worker pipe carries pickles (objects this process made); no file is unpickled."""
    root = Path(__file__).resolve().parents[1]
    pipe = {"worker_process.py", "isolation.py"}
    for pkg in ("rho_bench", "solvers", "formulations", "memory"):
        for f in (root / pkg).rglob("*.py"):
            text = f.read_text(encoding="utf-8")
            assert "allow_pickle=True" not in text and "pd.read_pickle" not in text, f
            if f.name not in pipe:
                assert "pickle.load" not in text and "import_module(spec" not in text, f


# --------------------------------------------------------------------------------------------------
# property-based: generated bad input
# --------------------------------------------------------------------------------------------------

WEIRD = st.one_of(
    st.sampled_from(
        ["-1", "0", "1e400", "nan", "inf", "-inf", "1e12", "99999999999999999999", "", "x", "3.5"]
    ),
    st.integers(-(10**20), 10**20).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.text(max_size=8),
)
FLAGS = [
    "--seed",
    "--crowd",
    "--t-plan",
    "--duration",
    "--memory",
    "--planner",
    "--backend",
    "--scenario",
    "--yardstick",
]


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.tuples(st.sampled_from(FLAGS), WEIRD), min_size=1, max_size=4))
def test_plan_arguments_give_a_clean_error_or_valid_specs(pairs):
    argv = ["plan"] + [x for pair in pairs for x in pair]
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exc:  # argparse: usage line + exit 2
        assert exc.code == 2
        return
    try:
        specs = build_specs(args)
    except ValueError as exc:
        assert str(exc).split(":")[0].strip(), exc  # the message leads with what was wrong
        return
    assert specs and all(s.seed >= 0 for s in specs)


TOP = ["name", "description", "time_limit_s", "seeds", "seed_start", "runs", "bogus"]
BLOCK = ["task", "scenario", "crowd", "n_a", "t_plan_s", "memory", "planner", "backend", "seeds", "options"]
VALUES = st.one_of(
    st.integers(-(10**25), 10**25),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from(
        ["plan", "random-map", "memory-eval", "case2", "random", "rho", "astar", "ppum", "qp-daqp"]
    ),
    st.text(max_size=6),
    st.lists(st.integers(-5, 10**7), max_size=3),
    st.booleans(),
    st.dictionaries(
        st.sampled_from(["duration", "yardstick", "alpha"]), st.floats() | st.text(max_size=4), max_size=2
    ),
)


@settings(max_examples=200, deadline=None)
@given(
    st.dictionaries(st.sampled_from(TOP), VALUES, max_size=4),
    st.lists(st.dictionaries(st.sampled_from(BLOCK), VALUES, max_size=6), min_size=1, max_size=2),
)
def test_experiment_loader_gives_a_clean_error_or_bounded_specs(top, blocks):
    data = dict(top)
    data["runs"] = blocks
    try:
        specs = parse_experiment(data).expand()
        validate_specs(specs)
    except ValueError:
        return
    assert len(specs) <= 1_000_000 and all(0 <= s.seed <= 999_999 for s in specs)
    assert all(math.isfinite(s.time_limit_s) for s in specs)


CASE2 = tomllib.loads((resources.files("rho_bench.worlds") / "scenarios" / "case2.toml").read_text("utf-8"))


def _mutate(d: dict, path: list, value: object) -> dict:
    out = {k: (dict(v) if isinstance(v, dict) else v) for k, v in d.items()}
    node = out
    for k in path[:-1]:
        node = node.setdefault(k, {}) if isinstance(node.get(k, {}), dict) else {}
    node[path[-1]] = value
    return out


@settings(max_examples=150, deadline=None)
@given(
    st.sampled_from(
        [[k] for k in CASE2] + [[k, kk] for k, v in CASE2.items() if isinstance(v, dict) for kk in v]
    ),
    VALUES,
)
def test_scenario_loader_gives_a_clean_error_or_a_scenario(path, value):
    try:
        scn = parse_scenario(_mutate(CASE2, path, value), "case2-mutated")
    except ValueError as exc:
        assert str(exc), exc
        return
    assert math.isfinite(scn.duration) and scn.duration > 0


@settings(max_examples=100, deadline=None)
@given(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(allow_nan=True, allow_infinity=True),
    st.one_of(st.integers(-5, 5), st.floats(allow_nan=True)),
)
def test_grid_planner_on_generated_endpoints(x, y, beta):
    w = random_world(1, n_obstacles=3)
    try:
        world = World(w.obstacles, w.density, (x, y), w.goal, w.d_safe, w.t, w.bounds)
        r = cg1.plan(world, beta=beta)
    except ValueError as exc:
        assert str(exc).split(":")[0] in {"start", "beta", "world"} or "start" in str(exc), exc
        return
    assert r.status in ("reached", "no_path", "infeasible")


#: A point of each kind off the built-in 20 m map, and how the refusal names it.
_OFF_MAP = {"start": (-0.5, 1.0), "goal": (25.0, 19.0)}


def _forced_off_the_map(which: str) -> World:
    """A checked snapshot of the random map whose ``which`` is then forced off the map (only
    ``object.__setattr__`` gets past the snapshot's own guards)."""
    w = random_world(0)
    bad = World(w.obstacles, w.density, w.start, w.goal, w.d_safe, w.t, w.bounds)
    object.__setattr__(bad, which, np.array(_OFF_MAP[which]))
    return bad


def _refusal(which: str) -> str:
    x, y = _OFF_MAP[which]
    bounds = r"x in \[0, 20\] m, y in \[0, 20\] m"
    return rf"^{which}: \({x:.3f}, {y:.3f}\) m lies outside the map bounds {bounds}$"


@pytest.mark.parametrize("which", ["start", "goal"])
def test_a_snapshot_off_the_map_is_refused_and_cannot_be_moved_there(which):
    """The fuzz of issue 19: a goal off the map reached RHO (a sub-problem's *start* was then refused).
    A new snapshot refuses it; a checked one cannot be moved: start and goal are read-only copies."""
    w = random_world(0)
    points = {"start": w.start, "goal": w.goal}
    with pytest.raises(ValueError, match=_refusal(which)):
        World(w.obstacles, w.density, **{**points, which: _OFF_MAP[which]}, d_safe=w.d_safe)
    given = np.array(points[which])
    snap = World(w.obstacles, w.density, **{**points, which: given}, d_safe=w.d_safe)
    given[:] = _OFF_MAP[which]  # the caller's array changes: the snapshot does not
    assert getattr(snap, which).tolist() == points[which].tolist()
    with pytest.raises(ValueError, match="read-only"):
        getattr(snap, which)[0] = _OFF_MAP[which][0]


@pytest.mark.parametrize("which", ["start", "goal"])
@pytest.mark.parametrize("planner", PLANNERS.names())
def test_every_planner_refuses_a_start_or_goal_off_the_map_before_any_work(planner, which, monkeypatch):
    """Called directly (``PLANNERS[name].plan``, as ``RHOPlanner(...).plan`` was in the fuzz) and
    through :func:`run_planner`, every planner names the point, its coordinates and the bounds
    before any work: no back-end compiled, no guide route searched, no grid rasterised."""
    import rho_bench.planners.grid_search as grid_search
    import rho_bench.planners.rho as rho

    def work(*args, **kwargs):
        raise AssertionError("the planner started working on a world it must refuse")

    monkeypatch.setattr(rho.RHOPlanner, "compiled", work)
    monkeypatch.setattr(rho, "guide_route", work)
    monkeypatch.setattr(grid_search, "build_grid_problem", work)
    bad = _forced_off_the_map(which)
    kind = PLANNERS.get(planner)
    options = {"backend": "casadi-ipopt"} if kind.takes_backend else {}
    with pytest.raises(ValueError, match=_refusal(which)):
        kind.plan(bad, **options)
    with pytest.raises(ValueError, match=_refusal(which)):
        run_planner(planner, bad, "casadi-ipopt")
