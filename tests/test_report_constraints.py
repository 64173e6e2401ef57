"""The report's constraints file: recorded versions win, every other dependency as installed (transitively),
the header names the installed versions that differ; ``rho-bench report`` writes it beside report.md."""

from __future__ import annotations

import json
from importlib import metadata

import pandas as pd
import pytest
from packaging.requirements import Requirement

from rho_bench.cli import main
from rho_bench.experiments.environment import package_versions
from rho_bench.experiments.runner import make_row
from rho_bench.experiments.spec import RunSpec
from rho_bench.experiments.store import ResultStore
from rho_bench.report import write_report
from rho_bench.report.constraints import (
    CONSTRAINTS_FILE,
    constraints_text,
    dependency_closure,
    header_lines,
    recorded_versions,
    report_versions,
    version_differences,
)

NUMPY = metadata.version("numpy")


def _frame(*versions: dict[str, str] | str | None) -> pd.DataFrame:
    return pd.DataFrame(
        {"versions": [v if v is None or isinstance(v, str) else json.dumps(v) for v in versions]}
    )


def _pins(text: str) -> dict[str, str]:
    out = {}
    for line in text.splitlines():
        if line.startswith("#"):
            continue
        req = Requirement(line)  # every line is a valid requirement ...
        (spec,) = req.specifier  # ... with one exact pin
        assert spec.operator == "==" and line == f"{req.name}=={spec.version}"
        out[req.name] = spec.version
    return out


def test_recorded_versions_take_the_most_rows_and_say_where_rows_disagree():
    df = _frame(
        {"numpy": "1.0", "Scikit_Image": "0.2", "rho-bench": "0.1.0"},
        {"numpy": "1.0"},
        {"numpy": "2.0"},
        "not json",
        None,
    )
    chosen, mixed = recorded_versions(df)
    assert chosen == {"numpy": "1.0", "scikit-image": "0.2"}  # canonical names, the project left out
    assert mixed == {"numpy": {"1.0": 2, "2.0": 1}}
    assert recorded_versions(pd.DataFrame({"x": [1]})) == ({}, {})


def test_the_closure_follows_installed_requirements_and_extras():
    closure = dependency_closure(["matplotlib", "no-such-distribution-xyz", "dask[distributed]"])
    # matplotlib's own requirements (not named above) come with their installed versions
    assert closure["kiwisolver"] == metadata.version("kiwisolver")
    assert closure["matplotlib"] == metadata.version("matplotlib")
    assert "distributed" in closure  # through the extra
    assert "no-such-distribution-xyz" not in closure
    assert "distributed" not in dependency_closure(["dask"])  # not without the extra


def test_recorded_versions_win_and_the_header_names_the_difference():
    rv = report_versions(_frame({"numpy": "0.0.1", "rho-bench": "9.9"}))
    assert rv.pins["numpy"] == "0.0.1" and rv.recorded == {"numpy"}
    assert "rho-bench" not in rv.pins
    # every other pin is what is installed
    assert rv.pins["scipy"] == metadata.version("scipy") and rv.pins["kiwisolver"] == metadata.version(
        "kiwisolver"
    )
    assert version_differences(rv) == [("numpy", "0.0.1", NUMPY)]
    lines = header_lines(rv)
    assert lines[1] == f"- Installed versions differ from the report's: numpy {NUMPY} (report 0.0.1)"
    text = constraints_text(rv)
    assert _pins(text) == rv.pins and "numpy==0.0.1" in text.splitlines()


def test_versions_recorded_here_differ_in_nothing():
    rv = report_versions(_frame(package_versions()))
    assert version_differences(rv) == []
    assert header_lines(rv)[1] == "- Installed versions: the same as the report's"


def test_a_package_recorded_but_not_installed_is_pinned_and_named():
    rv = report_versions(_frame({"no-such-distribution-xyz": "1.2"}, {"no-such-distribution-xyz": "1.3"}))
    assert rv.pins["no-such-distribution-xyz"] == "1.3"  # tie: the higher
    assert ("no-such-distribution-xyz", "1.3", None) in version_differences(rv)
    lines = header_lines(rv)
    assert "no-such-distribution-xyz not installed (report 1.3)" in lines[1]
    assert "several versions of no-such-distribution-xyz (1.2 in 1 rows, 1.3 in 1 rows)" in lines[2]


def test_report_writes_the_file_beside_report_md(tmp_path, capsys):
    store = ResultStore(tmp_path / "res")
    env = {"host": "h", "cpu": "c", "python": "3.11.0", "versions": json.dumps({"numpy": "0.0.1"})}
    spec = RunSpec("x", "memory-eval", "real-atc", seed=0)
    store.write(make_row(spec, {"status": "ok", "rmse_olm": 0.5, "rmse_ppum": 0.25}, 1.0, 2.0, env))
    out = tmp_path / "rep"
    assert main(["report", str(store.root), "--out", str(out), "--no-figures"]) == 0
    md = (out / "report.md").read_text()
    pins = _pins((out / CONSTRAINTS_FILE).read_text())
    assert pins["numpy"] == "0.0.1" and pins["pandas"] == metadata.version("pandas")
    assert f"`{CONSTRAINTS_FILE}` beside this report pins {len(pins)} distributions" in md
    assert f"numpy {NUMPY} (report 0.0.1)" in md
    # the same through the Python API, from a table without versions: all as installed
    df = pd.read_csv(out / "results.csv").drop(columns=["versions"])
    write_report(df, out=tmp_path / "rep2", command="c", figures=False)
    pins2 = _pins((tmp_path / "rep2" / CONSTRAINTS_FILE).read_text())
    assert pins2["numpy"] == NUMPY
    assert "- Installed versions: the same as the report's" in (tmp_path / "rep2" / "report.md").read_text()


def _project_requires() -> list[str]:
    try:
        return metadata.requires("rho-bench") or []
    except metadata.PackageNotFoundError:
        return []


@pytest.mark.skipif(
    not any(Requirement(r).name == "pytest" for r in _project_requires()),
    reason="rho-bench is not installed (pip install -e '.[dev]'): no dev extra to follow",
)
def test_the_dev_extra_is_pinned_too():
    pins = report_versions(_frame()).pins
    assert pins["pytest"] == metadata.version("pytest")


def test_below_a_package_installed_in_another_version_pip_chooses():
    """cvxpy recorded in another version than installed: what the installed cvxpy needs (sparsediffpy,
    whose range changed between cvxpy 1.9.3 and 1.9.4) is left unpinned, or pip could not resolve."""
    cvxpy = metadata.version("cvxpy")
    needs = {Requirement(r).name for r in metadata.requires("cvxpy") or [] if Requirement(r).marker is None}
    rv = report_versions(_frame({"cvxpy": "0.0.1", "numpy": NUMPY}))
    assert rv.pins["cvxpy"] == "0.0.1" and rv.pins["numpy"] == NUMPY  # recorded: pinned, even below cvxpy
    assert "scipy" in needs and "scipy" in rv.unpinned and "scipy" not in rv.pins
    assert "numpy" not in rv.unpinned and "matplotlib" in rv.pins  # not below cvxpy: pinned as installed
    assert f"Left to pip: {', '.join(rv.unpinned)}" in constraints_text(rv)
    assert any(line.startswith("- Not pinned in `constraints.txt`") for line in header_lines(rv))
    same = report_versions(_frame({"cvxpy": cvxpy}))
    assert same.unpinned == () and same.pins["scipy"] == metadata.version("scipy")
