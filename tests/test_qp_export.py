"""``rho-bench export-qps``: files and index agree, problems reload and re-solve to the stored x, the
qpbenchmark module is what qpbenchmark looks for, the recording hook changes no number, bad input ends
with one line and exit code 2 (qpbenchmark itself runs the set in test_qp_export_qpbenchmark.py)."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest
import qpsolvers

from rho_bench.cli import main
from rho_bench.experiments.qp_export import INDEX_COLUMNS, export_qps, load_problem, read_index
from rho_bench.experiments.qpbenchmark_set import TEST_SET_CLASS, TEST_SET_MODULE, write_module
from rho_bench.planners.registry import run_planner
from rho_bench.worlds.random_map import random_world
from solvers.qp.recording import QPRecord, recording
from solvers.qp.sqp import SOLVER_DEFAULTS

KEYS = {"P", "q", "G", "h", "A", "b", "lb", "ub", "x", "obj", "status", "solver", "seed", "subproblem",
        "iteration", "scale"}  # fmt: skip


@pytest.fixture(scope="module")
def exported(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("qps") / "set"
    assert main(["export-qps", "--out", str(out), "--plans", "2", "--no-progress"]) == 0
    return out


def test_files_and_index_agree(exported):
    rows = read_index(exported)
    header = (exported / "index.csv").read_text().splitlines()[0].split(",")
    assert tuple(header) == INDEX_COLUMNS
    assert {r["name"] for r in rows} == {p.stem for p in exported.glob("*.npz")}
    assert len(rows) > 20 and {r["seed"] for r in rows} == {0, 1}
    assert (exported / "README.txt").read_text().count("allow_pickle=False") >= 1
    assert (exported / TEST_SET_MODULE).read_text().count(f"class {TEST_SET_CLASS}(TestSet)") == 1
    for r in rows:
        with np.load(exported / f"{r['name']}.npz", allow_pickle=False) as d:  # no pickle anywhere
            assert set(d.files) == KEYS
            n = d["q"].shape[0]
            assert (r["n"], r["m_ineq"], r["m_eq"]) == (n, d["G"].shape[0], 0) == (n, d["h"].size, 0)
            assert d["P"].shape == (n, n) and r["m_ineq"] > 0
            for absent in ("A", "b"):  # no equality rows: stored as None, which no-pickle loading refuses
                with pytest.raises(ValueError, match="allow_pickle"):
                    d[absent]
            assert d["lb"].shape == d["ub"].shape == (n,)
            assert (int(d["seed"]), int(d["subproblem"]), int(d["iteration"])) == (
                r["seed"], r["subproblem"], r["iteration"]
            )  # fmt: skip
            assert str(d["status"]) == r["status"] and str(d["solver"]) == r["solver"] == "daqp"
            if r["status"] == "optimal":
                x = d["x"]
                assert x.shape == (n,)
                f = 0.5 * x @ d["P"] @ x + d["q"] @ x
                assert float(d["obj"]) == r["ref_objective"] == pytest.approx(f, abs=1e-15)
    # the order follows each plan: iterations count up within a sub-problem and restart at 1
    for seed in (0, 1):
        plan = [(r["subproblem"], r["iteration"]) for r in rows if r["seed"] == seed]
        assert plan[0] == (0, 1)
        for (s0, i0), (s1, i1) in zip(plan, plan[1:], strict=False):
            assert (s1, i1) in ((s0, i0 + 1), (s0 + 1, 1))


def test_reloaded_problems_resolve_to_the_stored_x(exported):
    rows = [r for r in read_index(exported) if r["status"] == "optimal"]
    assert rows
    for r in rows[::3]:
        case = load_problem(exported / f"{r['name']}.npz")
        sol = qpsolvers.solve_problem(case.problem, solver="daqp", **SOLVER_DEFAULTS["daqp"])
        assert sol.found and np.abs(sol.x - case.x).max() <= 1e-9, r["name"]
        assert case.problem.A is None and case.problem.b is None
        # qpsolvers' own loader reads the same file, the absent equality block as None
        p = qpsolvers.Problem.load(str(exported / f"{r['name']}.npz"))
        assert p.A is None and p.b is None and p.G.shape == case.problem.G.shape
        sol2 = qpsolvers.solve_problem(p, solver="daqp", **SOLVER_DEFAULTS["daqp"])
        assert np.abs(sol2.x - case.x).max() <= 1e-9
        # its residuals, which qpbenchmark records, are defined (no max over an empty block)
        assert sol2.primal_residual() <= 1e-9 and np.isfinite(sol2.dual_residual())


def test_the_module_names_the_class_qpbenchmark_looks_for(tmp_path):
    path = write_module(tmp_path, 3, 1, "qp-daqp")
    assert path.name == TEST_SET_MODULE
    tree = ast.parse(path.read_text())
    classes = [n.name for n in tree.body if isinstance(n, ast.ClassDef)]
    # qpbenchmark.benchmark.load_test_set: the class is the file stem, title-cased, without "_"
    assert classes == [path.stem.title().replace("_", "")] == [TEST_SET_CLASS]
    imported = {a.name.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    imported |= {n.module.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    assert imported == {"csv", "os", "typing", "qpsolvers", "qpbenchmark"}  # usable without rho-bench


def test_recording_changes_no_number():
    world = random_world(4)
    plain = run_planner("rho-warm", world, "qp-daqp")
    records: list[QPRecord] = []
    with recording(records.append):
        recorded = run_planner("rho-warm", world, "qp-daqp")
    assert records and all(r.solver == "daqp" for r in records)
    assert recorded.status == plain.status and np.array_equal(recorded.path, plain.path)
    again = run_planner("rho-warm", world, "qp-daqp")  # the recorder is gone after the block
    assert np.array_equal(again.path, plain.path)
    with pytest.raises(TypeError, match="recorder"):
        with recording(None):  # type: ignore[arg-type]
            pass


def test_a_second_export_replaces_the_first(tmp_path):
    export_qps(tmp_path, plans=2)
    s = export_qps(tmp_path, plans=1, backend="qp-quadprog")
    rows = read_index(tmp_path)
    assert len(rows) == s.problems == len(list(tmp_path.glob("*.npz")))
    assert {r["solver"] for r in rows} == {"quadprog"} and {r["seed"] for r in rows} == {0}


@pytest.mark.parametrize(
    "argv, words",
    [
        (["--plans", "0"], "--plans"),
        (["--plans", "1001"], "--plans"),
        (["--backend", "casadi-ipopt"], "--backend"),
        (["--backend", "qp-nope"], "--backend"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, argv, words):
    assert main(["export-qps", "--out", str(tmp_path / "o"), *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and words in err and err.startswith("rho-bench export-qps: error:")
    assert not (tmp_path / "o").exists()


def test_out_must_be_a_writable_folder(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["export-qps", "--out", str(f), "--plans", "1"]) == 2
    assert "--out" in capsys.readouterr().err
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        rc = main(["export-qps", "--out", str(ro / "sub"), "--plans", "1"])
        err = capsys.readouterr().err
        if not (ro / "sub").exists():  # root may write anyway
            assert rc == 2 and err.count("\n") == 1
    finally:
        ro.chmod(0o700)


def test_help_names_the_format(capsys):
    with pytest.raises(SystemExit) as e:
        main(["export-qps", "--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    assert "index.csv" in out and "--plans" in out and "--backend" in out
