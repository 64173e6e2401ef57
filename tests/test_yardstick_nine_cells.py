"""The nine-cell ``robot-crowd`` fit: the forms recover known laws, the chosen form leaves room for
the paper's RHO, the frozen constants are the recorded data's fit, and the sensitivity functions."""

from __future__ import annotations

import json

import numpy as np
import pytest

from memory.grid import DensityMap, Grid
from rho_bench.evaluation import calibration as cal
from rho_bench.evaluation.travel_time import LinearCrowdModel, travel_time, travel_time_static
from rho_bench.evaluation.yardsticks import ROBOT_CROWD_NINE_FIT, YARDSTICKS, make_yardstick
from rho_bench.report import paper

GRID = Grid.from_bounds(0.0, 30.0, 0.0, 10.0, 0.5)


def _band(level: float, lo: int, hi: int, t: float = 0.0) -> DensityMap:
    vals = GRID.zeros()
    vals[:, lo:hi] = level
    return DensityMap(GRID, vals, t)


def _synthetic_cases() -> list[cal.PathCase]:
    """Nine cells of static bands whose loads differ in length and level (no two collinear)."""
    cases = []
    levels = {"astar": (0.2, 0.5, 1.1), "cg1": (0.1, 0.3, 0.6), "cg2": (0.05, 0.25, 0.45)}
    for i, (planner, memory) in enumerate(cal.BENCHMARKS):
        for j, crowd in enumerate((30, 60, 100)):
            for seed, (end, width) in enumerate(((26.0, 10), (27.5, 6))):
                dm = _band(levels[planner][j] * (1 + 0.3 * seed), 20, 20 + width + 2 * j)
                turn = 5.0 + seed + 0.7 * i + 0.4 * j * j  # lengths differ between cells
                path = np.array([[1.0, 5.0], [14.0, turn], [end, 5.0]])
                cases.append(
                    cal.PathCase(crowd, seed, path, lambda t, dm=dm: dm, 0.0, 0.0, "reached", planner, memory)
                )
    return cases


def _record_with(cases, law) -> dict:
    """A record of ``cases`` whose targets are the times ``law(model)`` gives (static truth: one reading)."""
    rec = cal.record_cells(cases, progress=None)
    for cell in rec["cells"]:
        key = (cell["planner"], cell["memory"], cell["crowd"])
        sel = [c for c in cases if (c.planner, c.memory, c.crowd) == key]
        cell["paper_s"] = float(np.mean([law(c) for c in sel]))
    return rec


def test_linear_quadratic_and_delay_forms_recover_known_laws():
    cases = _synthetic_cases()

    def time_of(c, v0, kappa, mu=0.0, delay=0.0):
        tt = travel_time_static(c.path, c.truth(0.0), LinearCrowdModel(v0=v0))
        r, ell = tt.rho, tt.lengths
        return delay + float(np.sum(ell * (1 + kappa * r + mu * r**2))) / v0

    nine = cal.fit_record(_record_with(cases, lambda c: time_of(c, 0.32, 4.0)))
    f = nine.fits["linear"]
    assert f.v0 == pytest.approx(0.32, rel=1e-9) and f.kappa == pytest.approx(4.0, rel=1e-9)
    assert max(abs(r) for r in f.residuals_s) < 1e-8
    assert nine.chosen == "linear"
    assert f.t_free_s == pytest.approx(cal.straight_line_m() / 0.32, rel=1e-9)

    q = cal.fit_record(_record_with(cases, lambda c: time_of(c, 0.35, 2.0, mu=1.5))).fits["quadratic"]
    assert (q.v0, q.kappa, q.mu) == pytest.approx((0.35, 2.0, 1.5), rel=1e-7)

    d = cal.fit_record(_record_with(cases, lambda c: time_of(c, 0.3, 3.0, delay=7.0))).fits["trip-delay"]
    assert (d.v0, d.kappa, d.delay_s) == pytest.approx((0.3, 3.0, 7.0), rel=1e-6)
    assert d.t_free_s == pytest.approx(7.0 + cal.straight_line_m() / 0.3, rel=1e-6)


def test_power_form_finds_its_exponent_on_the_grid():
    cases = _synthetic_cases()

    def law(c):
        tt = travel_time_static(c.path, c.truth(0.0), LinearCrowdModel(v0=0.3))
        return float(np.sum(tt.lengths * (1 + 5.0 * np.sqrt(tt.rho)))) / 0.3

    f = cal.fit_record(_record_with(cases, law)).fits["power"]
    assert f.p == 0.5
    assert (f.v0, f.kappa) == pytest.approx((0.3, 5.0), rel=1e-9)
    # exact data: the held-out predictions are exact too
    assert f.loo_rms_s < 1e-6


def test_fixed_point_reads_a_moving_crowd_at_the_fitted_speed():
    """A band that moves: the loads depend on v0; the fixed point returns the v0 they were read at."""
    moving = lambda t: _band(1.0, int(min(40 + t, 55)), int(min(40 + t, 55)) + 4, t)  # noqa: E731
    cases = []
    for planner, memory in cal.BENCHMARKS:
        for crowd in (30, 60, 100):
            path = np.array([[1.0, 5.0], [29.0, 5.0 + crowd / 100]])
            cases.append(cal.PathCase(crowd, 0, path, moving, 0.0, 0.5, "reached", planner, memory))
    rec = cal.record_cells(cases, progress=None)
    v = rec["variants"]["linear"]
    assert v["converged"]
    nine = cal.fit_record(rec)
    assert nine.fits["linear"].v0 == pytest.approx(v["v0_read"], abs=1e-8)
    # the reader reads what travel_time reads at that speed
    reader = cal.CorridorReader(cases[0])
    tt = travel_time(cases[0].path, moving, 0.0, LinearCrowdModel(v0=v["v0_read"]), time_step=0.5)
    np.testing.assert_array_equal(reader.rho(v["v0_read"]), tt.rho)


def test_paper_table_is_the_reports():
    assert cal.PAPER_TABLE_II == paper.TABLE_II


def test_frozen_constants_are_the_recorded_datas_fit():
    rec = cal.load_record()
    assert rec["seeds"] == list(range(100, 110)) and min(rec["seeds"]) >= 100
    assert [(c["planner"], c["memory"]) for c in rec["cells"][::3]] == list(cal.BENCHMARKS)
    nine = cal.fit_record(rec)
    f = nine.fit
    assert nine.chosen == ROBOT_CROWD_NINE_FIT["form"]
    assert f.v0 == pytest.approx(ROBOT_CROWD_NINE_FIT["v0"], rel=1e-12)
    assert f.kappa == pytest.approx(ROBOT_CROWD_NINE_FIT["kappa"], rel=1e-12)
    np.testing.assert_allclose(f.residuals_s, ROBOT_CROWD_NINE_FIT["residuals_s"], atol=1e-4)
    np.testing.assert_allclose(f.loo_residuals_s, ROBOT_CROWD_NINE_FIT["loo_residuals_s"], atol=1e-4)
    assert f.t_free_s == pytest.approx(ROBOT_CROWD_NINE_FIT["t_free_straight_s"], rel=1e-12)
    # the registered yardstick is that fit
    m = make_yardstick("robot-crowd", 1.0)
    assert m.v0 == pytest.approx(f.v0, rel=1e-12) and m.kappa == pytest.approx(f.kappa, rel=1e-12)  # LS: BLAS
    # every variant was read at its own fixed point, or its fit left the physical range
    for v, d in rec["variants"].items():
        assert d["converged"] or not nine.fits[v.split("-")[0] if v.startswith("power") else v].physical, v


def test_chosen_form_leaves_the_paper_rho_possible():
    """The straight start–goal line on an empty room, scored by the registered yardstick."""
    from rho_bench.worlds.scenario import load_scenario

    scn = load_scenario("case2")
    grid = scn.make_grid()
    empty = DensityMap(grid, grid.zeros(), 0.0)
    line = np.array([scn.robot.start, scn.robot.goal], dtype=float)
    free = travel_time_static(line, empty, make_yardstick("robot-crowd", scn.robot.speed)).total_s
    assert free < cal.PAPER_RHO_30_S
    assert free == pytest.approx(cal.nine_cell_fit().fit.t_free_s, rel=1e-12)
    # the A*-only variant does not leave room for any crowd: its free flow is within 0.1 s of RHO's
    old = travel_time_static(line, empty, make_yardstick("robot-crowd-astar", scn.robot.speed)).total_s
    assert cal.PAPER_RHO_30_S - old < 0.1
    assert {"robot-crowd", "robot-crowd-astar"} <= set(YARDSTICKS.names())


def test_paper_reading():
    rows = cal.paper_reading()
    assert len(rows) == 9
    a30 = next(r for r in rows if (r["benchmark"], r["crowd"]) == ("astar", 30))
    assert a30["paper_ts"] == pytest.approx(paper.TABLE_II_TS["astar"][30], abs=1e-4)
    # under the A*-only fit the paper's RHO at 30 needs (almost) all of the free-flow room
    assert a30["share_astar_only"] > 0.99
    for r in rows:
        assert r["share_nine_cell"] < 1.0
        assert r["t_free_nine_low_s"] <= r["t_free_nine_cell_s"] <= r["t_free_nine_high_s"]


def _rows(planner, loads, length=26.0):
    return [
        {
            "planner": planner,
            "crowd": 100,
            "seed": s,
            "success": True,
            "corridor_length_m": length,
            "corridor_load": d,
        }
        for s, d in enumerate(loads)
    ]


def test_ts_sensitivity_brackets_the_fit():
    rows = _rows("rho", [1.0, 2.0, 1.5]) + _rows("cg1", [4.0, 5.0, 3.0], 27.0)
    rows += _rows("astar", [2.0, 2.0, 2.0])
    out = {r["benchmark"]: r for r in cal.ts_sensitivity(rows)}
    assert set(out) == {"astar", "cg1"} and out["cg1"]["pairs"] == 3
    f = cal.nine_cell_fit().fit
    t = lambda L, d: (L + f.kappa * d) / f.v0  # noqa: E731
    want = np.mean([(t(27.0, b) - t(26.0, r)) / t(27.0, b) for b, r in ((4, 1), (5, 2), (3, 1.5))])
    assert out["cg1"]["ts_nine_cell"] == pytest.approx(want, rel=1e-12)
    for r in out.values():
        assert r["ts_low"] < r["ts_nine_cell"] < r["ts_high"]
    assert out["cg1"]["ts_astar_only"] != pytest.approx(out["cg1"]["ts_nine_cell"], rel=1e-3)


def test_scored_rows_carry_what_run_time_reweighs():
    from rho_bench.evaluation.scoring import score_plan, scoring_for_static
    from rho_bench.planners.registry import run_planner
    from rho_bench.worlds.random_map import random_world

    world = random_world(seed=3)
    res = run_planner("astar", world)
    row = score_plan(res, world, scoring_for_static(world, "robot-crowd"))
    assert row["corridor_length_m"] == pytest.approx(res.length_m, rel=1e-9)
    assert row["corridor_load"] > 0
    assert cal.run_time(row, cal.nine_cell_fit().fit) == pytest.approx(row["travel_time_s"], rel=1e-9)


def test_command_refits_the_record(capsys, tmp_path):
    assert cal.main(["--from", str(cal.CELLS_FILE), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["chosen"] == ROBOT_CROWD_NINE_FIT["form"]
    assert out["fits"][out["chosen"]]["v0"] == pytest.approx(ROBOT_CROWD_NINE_FIT["v0"], rel=1e-12)
    assert cal.main(["--seeds", "0-9"]) == 2
    assert "development seeds" in capsys.readouterr().err
    bad = tmp_path / "bad.json"
    bad.write_text("{}", encoding="utf-8")
    assert cal.main(["--from", str(bad)]) == 2
