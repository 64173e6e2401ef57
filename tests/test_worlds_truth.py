"""Ground-truth density: mass equals the people inside; normalised variant sums to 1."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from memory.grid import Grid
from rho_bench.worlds.truth import count_series, density_from_points, normalized, truth_function


def test_mass_equals_number_inside():
    g = Grid((0.0, 0.0), 0.5, (12, 20))  # 10 m x 6 m
    rng = np.random.default_rng(0)
    inside = np.column_stack([rng.uniform(0, 10, 37), rng.uniform(0, 6, 37)])
    inside[:3] = [[0.01, 0.01], [9.99, 5.99], [5.0, 0.0]]  # at the border: kernel spills, mass kept
    outside = np.array([[-1.0, 2.0], [11.0, 3.0], [4.0, 7.5]])
    for sigma in (0.0, 0.3, 1.0):
        dm = density_from_points(np.vstack([inside, outside]), g, sigma=sigma)
        assert dm.total() == pytest.approx(37.0, rel=1e-12)
        assert normalized(dm).values.sum() == pytest.approx(1.0)
    # smoothing spreads a person over neighbouring cells
    one = density_from_points([[5.25, 3.25]], g, sigma=0.5)
    assert (one.values > 1e-3).sum() > 4 and one.values.max() < 1.0 / g.cell_area


def test_truth_function_nearest_and_linear():
    g = Grid((0.0, 0.0), 1.0, (5, 5))
    df = pd.DataFrame(
        {"t": [0.0, 1.0, 0.0, 1.0], "id": [1, 1, 2, 2], "x": [0.5, 1.5, 4.5, 4.5], "y": [0.5] * 4}
    )
    tn = truth_function(df, g, sigma=0.0)
    assert tn(0.4).values[0, 0] == 1.0 and tn(0.6).values[0, 1] == 1.0
    assert tn(0.4).total() == 2.0
    tl = truth_function(df, g, sigma=0.0, mode="linear")
    assert tl(0.6).values[0, 1] == 1.0 and tl(0.6).total() == 2.0
    with pytest.raises(ValueError, match="mode"):
        truth_function(df, g, mode="cubic")


def test_count_series_means_per_bin():
    g = Grid((0.0, 0.0), 1.0, (4, 4))
    df = pd.DataFrame(
        {"t": [0.0, 0.5, 1.0, 1.5], "id": [1, 1, 1, 1], "x": [0.5, 0.5, 2.5, 2.5], "y": [0.5] * 4}
    )
    times, c = count_series(df, g, 1.0, 0.0, 2.0)
    np.testing.assert_allclose(times, [0.5, 1.5])
    assert c[0, 0, 0] == 1.0 and c[1, 0, 2] == 1.0 and c.sum() == 2.0


def test_kernel_count_series_matches_the_truth_kernel():
    from rho_bench.worlds.olm_fitting import kernel_count_series

    g = Grid((0.0, 0.0), 1.0, (6, 8))
    df = pd.DataFrame(
        {
            "t": [0.0, 0.0, 0.5, 1.0, 1.5],
            "id": [1, 2, 1, 1, 1],
            "x": [2.5, 5.2, 2.7, 4.5, 4.6],
            "y": [2.5, 3.1, 2.6, 3.5, 3.4],
        }
    )
    # sigma 0 is count_series exactly
    t0, c0 = kernel_count_series(df, g, 1.0, 0.0, 2.0, 0.0)
    t1, c1 = count_series(df, g, 1.0, 0.0, 2.0)
    np.testing.assert_array_equal(t0, t1)
    np.testing.assert_array_equal(c0, c1)
    # sigma > 0: each bin is the mean over its sample times of the truth's kernel (people per cell)
    times, c = kernel_count_series(df, g, 1.0, 0.0, 2.0, 0.5)
    np.testing.assert_allclose(times, [0.5, 1.5])
    a = g.cell_area
    d = [density_from_points(df[df.t == t][["x", "y"]].to_numpy(), g, 0.5).values * a for t in df.t.unique()]
    np.testing.assert_allclose(c[0], 0.5 * (d[0] + d[1]))
    np.testing.assert_allclose(c[1], 0.5 * (d[2] + d[3]))
    np.testing.assert_allclose(c.sum(axis=(1, 2)), c1.sum(axis=(1, 2)))  # same people per bin
    assert (c[0] > 0).sum() > (c1[0] > 0).sum()  # spread, not one cell per person
    with pytest.raises(ValueError, match="sigma"):
        kernel_count_series(df, g, 1.0, 0.0, 2.0, -1.0)


def test_nearest_truth_equals_a_filter_of_the_table_bit_for_bit():
    # truth(t) reads a SampleIndex; it must give the very maps positions_at's filter gives, on a
    # table whose rows are not sorted by time, at sample times, between them and beyond the ends
    from rho_bench.worlds.trajectories import positions_at

    rng = np.random.default_rng(4)
    g = Grid((0.0, 0.0), 0.5, (24, 30))
    t = np.repeat(np.arange(0.0, 20.0, 0.5), 9)
    df = pd.DataFrame(
        {
            "t": t,
            "id": np.tile(np.arange(9), t.size // 9),
            "x": rng.uniform(0, 15, t.size),
            "y": rng.uniform(0, 12, t.size),
        }
    ).sample(frac=1.0, random_state=3)
    df = df[rng.random(len(df)) > 0.2]  # people absent at some samples
    df.attrs["attracted"] = [[1, 0, 0.0, 5.0]] * 50
    truth = truth_function(df, g, sigma=0.5)
    for q in (-3.0, 0.0, 0.25, 0.26, 7.5, 7.74, 19.5, 40.0):
        want = density_from_points(positions_at(df, q), g, 0.5, q)
        got = truth(q)
        assert got.t == want.t and np.array_equal(got.values, want.values), q
