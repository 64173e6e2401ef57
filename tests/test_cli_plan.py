"""``rho-bench plan`` and ``rho-bench list``."""

from __future__ import annotations

import json

import numpy as np
import pytest

import solvers
from formulations import Obstacles, is_path_clear
from rho_bench.cli import main

#: Keys every plan JSON carries (it is the stored row plus the map the path was checked against).
KEYS = {
    "status",
    "message",
    "planner",
    "backend",
    "memory",
    "yardstick",
    "path",
    "start",
    "goal",
    "obstacles",
    "walls",
    "d_safe",
    "d_s",
    "path_length_m",
    "eq31_cost",
    "weighted_length_m",
    "travel_time_s",
    "plan_time_s",
    "iterations",
    "run_key",
}


def test_plan_json_has_the_documented_keys_and_a_clear_path(capsys):
    assert main(["plan", "--backend", "qp-daqp", "--seed", "4", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert KEYS <= set(out), KEYS - set(out)
    assert out["status"] == "reached"
    path = np.array(out["path"])
    assert np.allclose(path[0], out["start"]) and np.allclose(path[-1], out["goal"])
    obs = Obstacles(circles=out["obstacles"])
    assert len(out["obstacles"]) == 15 and all(len(o) == 3 for o in out["obstacles"])
    assert is_path_clear(path, obs, out["d_safe"])
    assert out["walls"] == [] and out["yardstick"] == "weidmann"
    length = np.linalg.norm(np.diff(path, axis=0), axis=1).sum()
    assert out["path_length_m"] == pytest.approx(length, abs=1e-6)
    assert out["weighted_length_m"] >= out["path_length_m"] - 1e-3
    assert out["iterations"] >= 1 and out["plan_time_s"] > 0


def test_plan_text_and_plot(tmp_path, capsys):
    png = tmp_path / "plan.png"
    assert main(["plan", "--backend", "qp-quadprog", "--seed", "1", "--plot", str(png)]) == 0
    text = capsys.readouterr().out
    assert "reached" in text and "rho/qp-quadprog" in text
    assert png.stat().st_size > 10_000 and png.read_bytes()[:4] == b"\x89PNG"


def test_plan_same_seed_same_path(capsys):
    main(["plan", "--seed", "2", "--json"])
    a = json.loads(capsys.readouterr().out)["path"]
    main(["plan", "--seed", "2", "--json"])
    assert json.loads(capsys.readouterr().out)["path"] == a


def test_plan_unknown_backend_is_one_clear_error(capsys):
    assert main(["plan", "--backend", "nope"]) == 2
    err = capsys.readouterr().err
    assert "backend: 'nope'" in err and "qp-daqp" in err and "Traceback" not in err


def test_list_json_lists_working_backends(capsys):
    assert main(["list", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["backends"] == solvers.available()
    assert "qp-daqp" in data["backends"]


def test_list_text(capsys):
    assert main(["list"]) == 0
    assert "  qp-daqp" in capsys.readouterr().out


def test_plan_json_is_the_json_alone_for_every_backend():
    """Every registered back-end through ``plan --json`` in one child process (fd-level output is
    invisible to capsys): stdout must parse as the JSON list, one row per back-end, whatever the
    solvers printed from C. Seed 8's first sub-problem makes OSQP (1.1.3, through CVXPY) refuse a
    warm-start update and print ``ERROR in osqp_update_data_vec`` to fd 1; one iteration per plan
    keeps it cheap (about 15 s here, the compiled back-ends loaded from the disk cache)."""
    import subprocess
    import sys

    names = solvers.available()
    argv = ["plan", "--seed", "8", "--max-iterations", "1", "--json", "--backend", ",".join(names)]
    code = "import sys; from rho_bench.cli import main; sys.exit(main(sys.argv[1:]))"
    proc = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True, timeout=900)
    assert proc.returncode == 1, proc.stderr[-2000:]  # every plan stops at the cap: "max_iterations"
    rows = json.loads(proc.stdout)
    assert [r["label"] for r in rows] == [f"rho/{n}" for n in names]
    assert all(r["status"] == "max_iterations" and r["iterations"] == 1 for r in rows), rows
    if "cvxpy-osqp" in names and "osqp_update_data_vec" in proc.stderr:
        assert "osqp_update_data_vec" not in proc.stdout  # where it went: stderr


def test_list_json_is_the_json_alone(capfd):
    assert main(["list", "--json"]) == 0
    assert json.loads(capfd.readouterr().out)["backends"] == solvers.available()


@pytest.mark.parametrize("name", [b for b in solvers.available() if b.startswith("qp-")])
def test_plan_json_is_clean_json_for_every_qp_backend(name, capfd):
    # capfd sees C-level output too (HiGHS prints a banner on its first use unless silenced)
    assert main(["plan", "--backend", name, "--seed", "7", "--json"]) == 0
    out = capfd.readouterr().out
    assert json.loads(out)["status"] == "reached"


def test_help_imports_no_command_and_no_solver():
    """``rho-bench --help`` lists the commands from a table: it imports neither them nor any solver."""
    import subprocess
    import sys

    code = (
        "import sys, contextlib, io\n"
        "from rho_bench.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()) as out:\n"
        "    try:\n        main(['--help'])\n    except SystemExit:\n        pass\n"
        "assert 'memory-eval' in out.getvalue()\n"
        "names = ('solvers', 'casadi', 'cvxpy', 'matplotlib', 'rho_bench.commands.plan')\n"
        "heavy = [m for m in names if m in sys.modules]\n"
        "print(','.join(heavy))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == ""


def test_plan_runs_each_rho_planner_on_each_backend_named(capsys):
    argv = ["plan", "--seed", "0", "--planner", "rho,astar", "--backend", "qp-daqp,qp-quadprog,qp-daqp"]
    assert main([*argv, "--max-iterations", "2", "--json"]) == 1  # the RHO plans stop at the cap
    rows = json.loads(capsys.readouterr().out)
    assert [r["label"] for r in rows] == ["rho/qp-daqp", "rho/qp-quadprog", "astar"]
    assert [r["status"] for r in rows] == ["max_iterations", "max_iterations", "reached"]
    assert len(rows[0]["path"]) == len(rows[1]["path"]) == 3  # the start and 2 waypoints


@pytest.mark.parametrize(
    ("argv", "names"),
    [
        (["--backend", "qp-daqp,"], "--backend"),
        (["--planner", "astar", "--max-iterations", "3"], "--max-iterations"),
        (["--max-iterations", "0"], "--max-iterations"),
    ],
)
def test_plan_backend_list_and_cap_are_checked(argv, names, capsys):
    assert main(["plan", *argv]) == 2
    err = capsys.readouterr().err
    assert names in err and "Traceback" not in err


def test_stdout_to_stderr_moves_c_and_python_output_off_stdout(capfd):
    import ctypes
    import os

    from rho_bench.commands.json_stdout import stdout_to_stderr

    try:
        libc = ctypes.CDLL(None)
    except OSError:
        pytest.skip("no C library to print from")
    with stdout_to_stderr():
        os.write(1, b"written to fd 1\n")
        libc.printf(b"printed by C, left in its stdio buffer\n")  # no flush: the context flushes it
        print("printed by Python")
    print('{"json": 1}')
    out, err = capfd.readouterr()
    assert out == '{"json": 1}\n'
    for text in ("written to fd 1", "printed by C", "printed by Python"):
        assert text in err
