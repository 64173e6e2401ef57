"""JuPedSim crowd simulation: determinism, attractors, table shape, planning instances."""

from __future__ import annotations

import numpy as np
import pytest

from rho_bench.worlds import load_scenario, simulate, truth_function
from rho_bench.worlds.instances import make_instance


@pytest.fixture(scope="module")
def corridor():
    return load_scenario("case1-anomaly1")


@pytest.mark.slow  # simulates a crowd with JuPedSim
def test_table_columns_and_sampling(corridor):
    df = simulate(corridor, 0, duration=12.0)
    assert list(df.columns) == ["t", "id", "x", "y", "vx", "vy"]
    t = np.unique(df["t"])
    assert t[0] == 0.0 and np.allclose(np.diff(t), 0.5)
    assert len(df) > 0 and df.groupby("t")["id"].nunique().equals(df.groupby("t").size())
    # walking people move at walking speeds
    sp = np.hypot(df["vx"], df["vy"])
    assert 0.5 < float(np.median(sp[sp > 0])) < 2.0


@pytest.mark.slow  # simulates a crowd with JuPedSim
def test_same_seed_bit_identical_different_seed_differs(corridor):
    a = simulate(corridor, 3, duration=20.0)
    b = simulate(corridor, 3, duration=20.0)
    c = simulate(corridor, 4, duration=20.0)
    assert a.equals(b)
    assert not (len(a) == len(c) and np.array_equal(a[["x", "y"]].to_numpy(), c[["x", "y"]].to_numpy()))


@pytest.mark.slow  # simulates a crowd with JuPedSim
def test_attractor_raises_density_within_its_radius(corridor):
    att = corridor.attractors[0]
    grid = corridor.make_grid()
    disc = grid.disc_mask(att.position, att.radius)
    dens = {}
    for anomaly in (False, True):
        df = simulate(corridor, 1, duration=70.0, anomaly=anomaly)
        truth = truth_function(df, grid)
        dens[anomaly] = np.mean([truth(t).values[disc].mean() for t in np.arange(45.0, 70.0, 2.5)])
    assert dens[True] > 1.3 * dens[False]


@pytest.mark.slow  # simulates a crowd with JuPedSim
def test_case2_instance_truth_and_obstacles():
    inst = make_instance("case2", 0, crowd=30, memory="truth", duration=6.0, t_plan=5.0)
    assert inst.obstacles.n_circles == 15
    assert inst.world.density.total() == pytest.approx(30.0)
    assert inst.truth(5.0).total() == pytest.approx(30.0)
    np.testing.assert_allclose(inst.start, inst.scenario.robot.start)
    # the same seed gives the same layout, another seed another one
    other = make_instance("case2", 1, crowd=30, memory="truth", duration=1.0, t_plan=0.5)
    assert not np.array_equal(inst.obstacles.circles, other.obstacles.circles)
    with pytest.raises(ValueError, match="memory"):
        make_instance("case2", 0, memory="oracle", duration=1.0, t_plan=0.5)
    with pytest.raises(ValueError, match="t_plan"):
        make_instance("case2", 0, memory="truth", duration=1.0, t_plan=5.0)


@pytest.mark.slow  # simulates a crowd with JuPedSim
def test_case2_instance_with_ppum_memory():
    inst = make_instance("case2", 2, crowd=30, memory="ppum", duration=8.0, t_plan=8.0)
    v = inst.world.density.values
    assert inst.memory is not None and inst.memory_name == "ppum"
    assert np.all((v >= 0) & (v <= 1)) and v.sum() > 0
    assert inst.world.t == 8.0 and inst.world.d_safe == inst.scenario.robot.d_safe


def test_random_endpoints_at_two_gates():
    from rho_bench.worlds.instances import random_endpoints

    s = load_scenario("case3-corridor")
    a, b = random_endpoints(s, np.random.default_rng(3))
    ends = sorted([a[0], b[0]])
    assert ends[0] < 2.0 and ends[1] > 28.0  # one at each end of the corridor
    a2, b2 = random_endpoints(s, np.random.default_rng(3))
    np.testing.assert_array_equal(np.r_[a, b], np.r_[a2, b2])
    with pytest.raises(ValueError, match="gate"):
        random_endpoints("case2", np.random.default_rng(0))
