"""qpbenchmark runs the test set that ``rho-bench export-qps`` writes, as is: every solver it knows among
the installed ones, on every exported QP, under each of its four settings, without an exception, and
writes its report (the whole command: ``run`` ends with the report, which needs every settings group, so
``--settings default`` would not finish)."""

from __future__ import annotations

import itertools
import os
import subprocess
import sys

import pandas as pd
import pytest
import qpsolvers

from rho_bench.cli import main
from rho_bench.experiments.qp_export import read_index
from rho_bench.experiments.qpbenchmark_set import TEST_SET_MODULE

SolverSettings = pytest.importorskip(
    "qpbenchmark.solver_settings",
    reason="qpbenchmark is not installed (it is in the dev extra: pip install -e '.[dev]')",
).SolverSettings


@pytest.mark.slow
def test_qpbenchmark_runs_every_solver_on_every_exported_qp(tmp_path):
    out = tmp_path / "set"
    assert main(["export-qps", "--out", str(out), "--plans", "1", "--no-progress"]) == 0
    names = {r["name"] for r in read_index(out)}
    assert len(names) > 20
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "MPLBACKEND": "Agg", "PYTHONPATH": ""}
    results = out / "r.csv"
    # the console script `qpbenchmark` is qpbenchmark.benchmark:main; --author spares its prompt
    cmd = [sys.executable, "-m", "qpbenchmark.benchmark", str(out / TEST_SET_MODULE),
           "--results-path", str(results), "run", "--author", "rho-bench"]  # fmt: skip
    proc = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True,
                          stdin=subprocess.DEVNULL)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "Caught solver" not in proc.stderr  # qpbenchmark's line for a solver that raised
    assert "skipped as its settings are unknown" not in proc.stderr
    df = pd.read_csv(results)
    solvers = {s for s in qpsolvers.available_solvers if SolverSettings.is_implemented(s)}
    assert "daqp" in solvers and set(df["solver"]) == solvers
    settings = set(df["settings"])
    assert {"default", "low_accuracy", "mid_accuracy", "high_accuracy"} <= settings
    expected = set(itertools.product(names, solvers, settings))
    got = list(zip(df["problem"], df["solver"], df["settings"], strict=True))
    assert len(got) == len(set(got)) and set(got) == expected
    # the residuals are defined (no empty equality block): DAQP, the reference, solves every QP
    daqp = df[(df["solver"] == "daqp") & (df["settings"] == "default")]
    assert daqp["found"].all() and (daqp["primal_residual"] <= 1e-6).all()
    assert (out / "rho_qps.md").is_file()  # qpbenchmark's report beside the results
