"""The ``robot-crowd`` yardstick: speed law, registry, and the frozen calibration."""

from __future__ import annotations

import numpy as np
import pytest

from memory.grid import DensityMap, Grid
from rho_bench.evaluation.calibration import PAPER_ASTAR_S, PathCase, calibrate_cases, fit_linear
from rho_bench.evaluation.travel_time import LinearCrowdModel, travel_time, travel_time_static
from rho_bench.evaluation.yardsticks import (
    ROBOT_CROWD_ASTAR_FIT,
    ROBOT_CROWD_ASTAR_KAPPA,
    ROBOT_CROWD_ASTAR_V0,
    ROBOT_CROWD_KAPPA,
    ROBOT_CROWD_V0,
    YARDSTICKS,
    make_yardstick,
)


def test_speed_law():
    m = LinearCrowdModel(v0=0.4, kappa=3.0)
    np.testing.assert_allclose(m.speed([0.0, 1.0, 2.0]), [0.4, 0.1, 0.4 / 7.0])
    assert LinearCrowdModel(v0=0.4).speed(5.0) == pytest.approx(0.4)
    with pytest.raises(ValueError, match="rho"):
        m.speed([-0.1])
    with pytest.raises(ValueError, match="kappa"):
        LinearCrowdModel(v0=0.4, kappa=-1.0)
    with pytest.raises(ValueError, match="v0"):
        LinearCrowdModel(v0=0.0)


def test_time_is_length_plus_kappa_load_over_v0():
    grid = Grid.from_bounds(0.0, 10.0, 0.0, 10.0, 0.5)
    vals = grid.zeros()
    vals[:, 8:12] = 1.5  # a band of 1.5 people/m² across x in [4, 6)
    dm = DensityMap(grid, vals, 0.0)
    m = LinearCrowdModel(v0=0.5, kappa=4.0)
    tt = travel_time_static([[0.5, 5.0], [9.5, 5.0]], dm, m)
    load = float(np.sum(tt.lengths * tt.rho))
    assert load == pytest.approx(3.0)
    assert tt.total_s == pytest.approx((9.0 + 4.0 * load) / 0.5)
    # space–time reading at the model's own v0
    st = travel_time([[0.5, 5.0], [9.5, 5.0]], lambda t: dm, 0.0, m)
    assert st.total_s == pytest.approx(tt.total_s)


def test_registry():
    assert "robot-crowd" in YARDSTICKS.names() and "weidmann" in YARDSTICKS.names()
    m = make_yardstick("robot-crowd", 1.0)
    assert isinstance(m, LinearCrowdModel)
    # calibrated constants, whatever the robot's nominal speed
    assert m.v0 == ROBOT_CROWD_V0 and m.kappa == ROBOT_CROWD_KAPPA
    assert make_yardstick("robot-crowd", 0.7).v0 == ROBOT_CROWD_V0
    assert (m.piece, m.width, m.quad_step) == (1.0, 1.0, 0.1)
    # the A*-only fit stays registered under its own name
    a = make_yardstick("robot-crowd-astar", 1.0)
    assert (a.v0, a.kappa) == (ROBOT_CROWD_ASTAR_V0, ROBOT_CROWD_ASTAR_KAPPA) != (m.v0, m.kappa)


def test_frozen_astar_constants_reproduce_the_recorded_fit():
    fit = ROBOT_CROWD_ASTAR_FIT
    assert fit["crowds"] == [30, 60, 100]
    assert fit["targets_s"] == [PAPER_ASTAR_S[k] for k in fit["crowds"]]
    L = np.asarray(fit["mean_length_m"])
    D = np.asarray(fit["mean_load"])
    T = np.asarray(fit["targets_s"])
    pred = (L + ROBOT_CROWD_ASTAR_KAPPA * D) / ROBOT_CROWD_ASTAR_V0
    np.testing.assert_allclose(pred - T, fit["residuals_s"], atol=1e-3)
    # the least squares on the recorded data gives the frozen constants back
    v0, kappa, res = fit_linear(L, D, T)
    assert v0 == pytest.approx(ROBOT_CROWD_ASTAR_V0, rel=1e-5)
    assert kappa == pytest.approx(ROBOT_CROWD_ASTAR_KAPPA, rel=1e-5)
    np.testing.assert_allclose(res, fit["residuals_s"], atol=1e-3)


def test_calibration_recovers_a_known_law():
    """Synthetic paths through a static band: the fixed point finds the v0, κ that made the times."""
    grid = Grid.from_bounds(0.0, 30.0, 0.0, 10.0, 0.5)
    cases, targets = [], {}
    truth_v0, truth_k = 0.3, 5.0
    for crowd, level in ((30, 0.2), (60, 0.5), (100, 1.0)):
        vals = grid.zeros()
        vals[:, 20:30] = level
        dm = DensityMap(grid, vals, 0.0)
        path = np.array([[1.0, 5.0], [26.0, 5.0]])
        cases.append(PathCase(crowd, 0, path, lambda t, dm=dm: dm, 0.0, 0.0, "reached"))
        targets[crowd] = travel_time_static(path, dm, LinearCrowdModel(truth_v0, truth_k)).total_s
    fit = calibrate_cases(cases, targets, v0_start=1.0)
    assert fit.v0 == pytest.approx(truth_v0, rel=1e-6)
    assert fit.kappa == pytest.approx(truth_k, rel=1e-6)
    assert max(abs(r) for r in fit.residuals_s) < 1e-6
