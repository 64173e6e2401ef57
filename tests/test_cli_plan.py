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
