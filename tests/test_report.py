"""Report generation from a small stored table: every section present, numbers match the table."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy import stats as sps

from rho_bench.experiments.runner import make_row
from rho_bench.experiments.spec import RunSpec
from rho_bench.experiments.store import ResultStore, read_results
from rho_bench.report import SECTIONS, benchmark_rows, write_report
from rho_bench.report.stats import fmt_ci, mean_ci, paired_ts, shifted_geometric_mean

ENV = {"host": "h", "cpu": "Test CPU (2 logical cores)", "python": "3.11.0", "versions": '{"numpy": "2.4.0"}'}
LABELS = [("rho", "qp-daqp"), ("rho", "casadi-ipopt"), ("astar", None), ("cg1", None), ("cg2", None)]


def _row(spec: RunSpec, **cols):
    return make_row(spec, cols, 1000.0 + spec.seed, 1001.0 + spec.seed, ENV)


def _build_store(root) -> ResultStore:
    rng = np.random.default_rng(7)
    store = ResultStore(root)
    path = json.dumps([[1.0, 1.0], [10.0, 12.0], [19.0, 19.0]])
    for crowd in (30, 60):
        for planner, backend in LABELS:
            for seed in range(5):
                spec = RunSpec(
                    "case2", "plan", "case2", crowd, None, None, "ppum", planner, backend, seed, 10.0
                )
                failed = planner == "rho" and backend == "casadi-ipopt" and seed == 0
                base = 100.0 if planner != "rho" else 80.0
                store.write(
                    _row(
                        spec,
                        status="stalled" if failed else "reached",
                        plan_time_s=float(rng.uniform(0.01, 0.5)),
                        eq31_cost=float(rng.uniform(30, 40)),
                        path_length_m=float(rng.uniform(25, 30)),
                        travel_time_s=float(base + crowd * 0.3 + rng.normal(0, 3)),
                        yardstick="robot-crowd",  # the paper's times stand beside this one only
                        path=path,
                    )
                )
    for scen in ("case1-anomaly1", "case1-anomaly2"):
        for seed in range(4):
            spec = RunSpec("case1", "memory-eval", scen, seed=seed, time_limit_s=60.0)
            t = [0.0, 1.0, 2.0]
            store.write(
                _row(
                    spec,
                    status="ok",
                    rmse_olm=0.012 + 0.001 * seed,
                    rmse_pum=0.010 + 0.001 * seed,
                    rmse_ppum=0.008 + 0.0005 * seed,
                    curve_t=json.dumps(t),
                    curve_rmse_olm=json.dumps([0.01, 0.012, 0.013]),
                    curve_rmse_pum=json.dumps([0.01, 0.011, 0.01]),
                    curve_rmse_ppum=json.dumps([0.009, 0.008, 0.008]),
                )
            )
    for t_plan in (60.0, 360.0):
        for planner, backend, mem in (
            ("rho", "qp-daqp", "ppum"),
            ("cg1", None, "olm"),
            ("astar", None, "olm"),
        ):
            for seed in range(3):
                spec = RunSpec(
                    "case3-corridor",
                    "plan",
                    "case3-corridor",
                    None,
                    None,
                    t_plan,
                    mem,
                    planner,
                    backend,
                    seed,
                )
                store.write(
                    _row(
                        spec,
                        status="reached",
                        plan_time_s=0.1,
                        travel_time_s=60.0 + 10 * (planner != "rho") + seed,
                    )
                )
    for n_a in (0, 5):
        for planner, backend, mem in (("rho", "qp-daqp", "ppum"), ("cg2", None, "pum")):
            for seed in range(3):
                spec = RunSpec(
                    "case3-city", "plan", "case3-city", None, n_a, None, mem, planner, backend, seed
                )
                store.write(
                    _row(
                        spec,
                        status="reached",
                        plan_time_s=0.2,
                        travel_time_s=100.0 + 20 * (planner != "rho") + seed,
                    )
                )
    return store


def test_report_has_every_section_and_matching_numbers(tmp_path, monkeypatch):
    import rho_bench.worlds.instances as instances

    def no_world(*args, **kwargs):  # a report reads stored results only: it never builds a world
        raise AssertionError("the report built a scenario instance")

    monkeypatch.setattr(instances, "make_instance", no_world)
    store = _build_store(tmp_path / "res")
    out = tmp_path / "rep"
    md = write_report(store.root, out=out, command="rho-bench report res --out rep").read_text()
    for section in SECTIONS:
        assert f"## {section}\n" in md
    assert "Test CPU (2 logical cores)" in md and "numpy 2.4.0" in md
    assert "rho-bench report res --out rep" in md
    df = read_results(store.root)

    # solver summary, case2 crowd 30: success rate and SGM (failures charged the 10 s limit)
    g = df[(df.scenario == "case2") & (df.crowd == 30)]
    sgm = {}
    for label, h in g.groupby("label"):
        t = np.where(h.success, h.plan_time_s, h.time_limit_s)
        sgm[label] = float(np.exp(np.mean(np.log(t + 0.01))) - 0.01)
    best = min(sgm.values())
    lines = [ln for ln in md.splitlines() if ln.startswith("| rho/casadi-ipopt |")]
    first = lines[0].split(" | ")
    assert first[2] == "80.0"  # success % (1 of 5 stalled)
    assert first[3] == f"{sgm['rho/casadi-ipopt']:.4f}"
    assert first[4] == f"{sgm['rho/casadi-ipopt'] / best:.2f}"
    assert any(
        ln.split(" | ")[4:5] == ["1.00"]
        for ln in md.splitlines()
        if ln.startswith("| ") and "crowd" not in ln
    )

    # Table II: A* mean ± CI of travel time at crowd 30, and paper values
    a = g[g.label == "astar"].sort_values("seed").travel_time_s.to_numpy()
    m, half = a.mean(), sps.t.ppf(0.975, len(a) - 1) * a.std(ddof=1) / math.sqrt(len(a))
    assert f"{m:.2f} ± {half:.2f} (n=5)" in md
    assert "118.52" in md and "25.51 %" in md and "| 7.6 |" in md
    # paired T_s of the reference RHO (qp-daqp: all reached) vs A*
    r = g[g.label == "rho/qp-daqp"].sort_values("seed").travel_time_s.to_numpy()
    ts = (a - r) / a
    tm, th = ts.mean(), sps.t.ppf(0.975, 4) * ts.std(ddof=1) / math.sqrt(5)
    wins = int((r < a).sum())
    assert f"{100 * tm:.1f} ± {100 * th:.1f} % (wins {wins}/5)" in md
    assert "rho = rho/qp-daqp" in md

    # Table I: PPUM on Anomaly 1 (×10⁻³), and the ordering sentence
    v = 0.008 + 0.0005 * np.arange(4)
    mm, hh, _ = mean_ci(v)
    assert fmt_ci(mm, hh, 3, 1e3) + " (n=4)" in md
    assert "Protocol robot: does the paper's ordering PPUM < PUM < OLM hold" in md

    # Table III and IV rows exist with our T_s
    assert "Table III, Case 3.1 corridor" in md and "| 5 |" in md and "| 10 |" in md
    assert "Table IV, Case 3.2 city" in md and "cg2+pum" in md
    t_ben, t_rho = 120.0 + np.arange(3), 100.0 + np.arange(3)
    tm4, th4, _ = paired_ts(t_ben, t_rho)
    assert fmt_ci(tm4, th4, 1, 100.0, " %") in md

    # figures written and linked
    for name in (
        "fig3_fusion_surface.png",
        "fig9_case1_errors.png",
        "fig11_case2_example.png",
        "profile_case2_case2.png",
    ):
        assert (out / name).is_file() and f"]({name})" in md
    assert (out / "results.csv").is_file()
    assert "Fig. 4: fused memory map: the memory example is not available." in md
    assert not (tmp_path / "res" / "maps").exists()  # synthetic rows stored no maps: drawn without


def test_report_of_empty_sections_says_so(tmp_path):
    store = ResultStore(tmp_path / "res")
    spec = RunSpec("x", "memory-eval", "real-atc", seed=0)
    store.write(_row(spec, status="ok", rmse_olm=0.5, rmse_ppum=0.25))
    md = write_report(store.root, out=tmp_path / "rep", command="c", figures=False).read_text()
    for section in SECTIONS:
        assert f"## {section}\n" in md
    assert "No plan runs in these results." in md
    assert "No Case 1 memory evaluations." in md
    assert "Memory RMSE on real-atc" in md and "0.2500" in md


def test_benchmark_json_rows_feed_the_report(tmp_path):
    doc = {
        "machine_info": {"cpu": {"brand_raw": "Bench CPU"}, "python_version": "3.11.9"},
        "version": "5.3.0",
        "benchmarks": [
            {
                "group": "plan:random",
                "name": f"test_plan[{b}]",
                "fullname": f"tests/benchmarks/test_bench_plans.py::test_plan[{b}]",
                "stats": {
                    "min": t,
                    "max": 2 * t,
                    "mean": 1.1 * t,
                    "stddev": 0.1 * t,
                    "median": t,
                    "rounds": 5,
                },
                "extra_info": {
                    "planner": "rho", "backend": b, "status": s, "cost": 30.0, "length": 27.5,
                    **({"form_case": case, "form": form} if case else {}),
                },
            }
            for b, t, s, case, form in (
                ("qp-daqp", 0.05, "reached", "default", "C (gcc 12; 2 cached)"),
                ("cvxpy-clarabel", 0.4, "stalled", None, None),
                ("qp-daqp", 0.11, "reached", "numpy", "numpy"),
            )
        ],
    }  # fmt: skip
    df = benchmark_rows(doc)
    # the pinned form is a case of its own, labelled; the form that ran is beside each time
    assert list(df.label) == ["rho/qp-daqp", "rho/cvxpy-clarabel", "rho/qp-daqp [numpy]"]
    assert list(df.backend_form) == ["C (gcc 12; 2 cached)", "", "numpy"]
    assert list(df.success) == [True, False, True]
    md = write_report(df, out=tmp_path / "rep", command="c", figures=False).read_text()
    assert "Bench CPU" in md and "pytest-benchmark group plan:random" in md
    assert "| rho/qp-daqp | C (gcc 12; 2 cached) | 50.000 |" in md and "| rho/qp-daqp [numpy] | numpy |" in md
    # the failed back-end is charged the group's largest round time (0.8 s)
    ratio = shifted_geometric_mean([0.8]) / shifted_geometric_mean([0.05])
    assert f"| {ratio:.2f} |" in md
    with pytest.raises(ValueError, match="benchmarks"):
        benchmark_rows({"foo": 1})


def test_crashed_and_timed_out_runs_count_as_failures_in_the_solver_table():
    """A run whose worker process died (``error``, no plan time) or that hit its limit (``timeout``)
    stays in the solver table: counted in its success rate and charged the time limit (qpbenchmark's
    rule), never dropped."""
    import pandas as pd

    from rho_bench.experiments.isolation import error_row, timeout_row
    from rho_bench.report.tables import solver_summary

    rows = []
    for seed in range(4):
        ok = RunSpec("solvers", "random-map", "random", None, None, None, None, "rho", "qp-daqp", seed, 60.0)
        cols = {"eq31_cost": 30.0, "path_length_m": 25.0, "travel_time_s": 26.0, "closed_loop_time_s": 27.0}
        rows.append(_row(ok, status="reached", plan_time_s=0.1 + 0.01 * seed, **cols))
        bad = RunSpec(
            "solvers", "random-map", "random", None, None, None, None, "rho", "cvxpy-highs", seed, 60.0
        )
        died = error_row("worker process died (killed by signal SIGABRT) during the run: EOFError")
        rows.append(_row(bad, **(died if seed % 2 else timeout_row(bad))))
    (table,) = solver_summary(pd.DataFrame(rows))
    by = table.frame.set_index("solver")
    assert by.loc["rho/cvxpy-highs", "runs"] == 4
    assert by.loc["rho/cvxpy-highs", "success %"] == "0.0"
    assert by.loc["rho/cvxpy-highs", "SGM plan time (s)"] == "60.0000"
    assert by.loc["rho/qp-daqp", "success %"] == "100.0"


def test_figure_file_names_are_portable():
    from rho_bench.report.build import _file_part

    assert _file_part("recorded:eth_ucy/biwi_hotel") == "recorded-eth_ucy-biwi_hotel"
    assert _file_part("case3-city") == "case3-city"
