"""Warped Hypertime: a short daily burst FreMEn misses, period choice, determinism, bad input, shapes."""

import json

import numpy as np
import pytest

from memory.fremen import FreMEn
from memory.hypertime import WarpedHypertime, warp_time

H = 3600.0
T0 = 1.7e9  # Unix-sized time stamps
DAY_STEPS = 144  # 10-min frames


def _burst(t: np.ndarray, period: float, centre_h: float, width_h: float) -> np.ndarray:
    """A Gaussian bump (peak 1) of s.d. width_h every ``period`` s, centred centre_h after T0."""
    ph = np.mod(t - T0 - centre_h * H, period)
    d = np.minimum(ph, period - ph)
    return np.exp(-0.5 * (d / (width_h * H)) ** 2)


def _crowd(seed: int = 0, days: int = 8, ny: int = 6, nx: int = 8):
    """Poisson counts (people per cell) on a 6 x 8 grid, 10-min frames.

    A 30-min (s.d.) burst at 08:00 every 24 h in the left half (2-4 people per cell at its peak) and a
    24-min burst every 7 h in the bottom half (1-2 people), over a 0.1-0.4 baseline.
    """
    rng = np.random.default_rng(seed)
    t = T0 + np.arange(0.0, days * 86400.0, 600.0)
    a24 = np.zeros((ny, nx))
    a24[:, : nx // 2] = rng.uniform(2.0, 4.0, (ny, nx // 2))
    a7 = np.zeros((ny, nx))
    a7[ny // 2 :, :] = rng.uniform(1.0, 2.0, (ny - ny // 2, nx))
    base = rng.uniform(0.1, 0.4, (ny, nx))
    lam = (
        base
        + _burst(t, 24 * H, 8.0, 0.5)[:, None, None] * a24
        + _burst(t, 7 * H, 2.0, 0.4)[:, None, None] * a7
    )
    return t, lam, rng.poisson(lam).astype(float)


@pytest.fixture(scope="module")
def crowd():
    return _crowd(0)


def _rmse(a, b) -> float:
    return float(np.sqrt(np.mean((np.asarray(a) - b) ** 2)))


def test_beats_fremen_of_the_same_order_on_a_short_daily_burst(crowd):
    t, lam, y = crowd
    n = 7 * DAY_STEPS  # fit on 7 days, test on the 8th (never seen)
    ht = WarpedHypertime(max_periods=2).fit(t[:n], y[:n])
    fm = FreMEn(order=2).fit(t[:n], y[:n])
    p_ht, p_fm = ht.predict(t[n:]), fm.predict(t[n:])
    e_ht, e_fm = _rmse(p_ht, lam[n:]), _rmse(p_fm, lam[n:])
    e_const = _rmse(y[:n].mean(axis=0), lam[n:])
    # Measured (seeds 0-2): hypertime 0.18-0.20, FreMEn(order=2) 0.41-0.42, per-cell mean 0.52 people/cell.
    assert e_ht < 0.6 * e_fm, (e_ht, e_fm)
    assert e_fm < e_const  # FreMEn does learn something: the comparison is not against a broken baseline
    # Against the noisy counts of day 8 too (Poisson noise alone gives ~0.68 here).
    assert _rmse(p_ht, y[n:]) < 0.93 * _rmse(p_fm, y[n:])
    # The burst is placed in time: at 08:00 burst cells are high, at 14:00 back near the baseline.
    day8 = t[n]
    at8, at14 = ht.predict(day8 + 8 * H), ht.predict(day8 + 14 * H)
    left = np.s_[:, :4]
    assert np.all(at8[left] > 0.5 * lam[n + 48][left])
    assert np.all(at8[left] > 3.0 * at14[left])
    np.testing.assert_allclose(at14[:3], lam[n + 84][:3], atol=0.25)  # top rows: no 7-h burst at 14:00


def test_picks_the_two_periods_and_nothing_else(crowd):
    t, lam, y = crowd
    n = 7 * DAY_STEPS
    m = WarpedHypertime(max_periods=4).fit(t[:n], y[:n])
    np.testing.assert_allclose(np.sort(m.periods), [7 * H, 24 * H])
    # Candidates are T_max / i with T_max the 7-day span (24 h = i 7, 7 h = i 24), as FreMEn's.
    np.testing.assert_allclose(m.candidate_periods, 7 * 86400.0 / np.arange(1, 25))
    assert m.selection[0][0] == ()
    kept = [e for s, e in m.selection if set(s) <= set(m.periods)]
    assert np.all(np.diff(kept) < 0)  # each kept period lowered the held-out RMSE
    # The stopping rule: no set tried beyond the chosen one gained min_improvement (2 %) on it.
    rejected = [e for s, e in m.selection if len(s) > len(m.periods)]
    assert rejected and min(rejected) >= (1.0 - m.min_improvement) * kept[-1]
    assert m.weights.shape == (4,) and m.weights.sum() == pytest.approx(1.0)
    assert m.means.shape == (4, 4) and m.covariances.shape == (4, 4, 4)


def test_no_rhythm_no_period():
    rng = np.random.default_rng(5)
    t = np.arange(1000) * 600.0
    y = rng.poisson(rng.uniform(0.2, 2.0, (5, 5)), (1000, 5, 5)).astype(float)
    m = WarpedHypertime().fit(t, y)
    assert m.periods.shape == (0,)
    assert len(m.selection) > 1  # periods were tried and rejected on the held-out tail
    np.testing.assert_allclose(m.predict(123.0), y.mean(axis=0))
    np.testing.assert_allclose(m.predict([0.0, 5e8]), np.stack([y.mean(axis=0)] * 2))


def test_deterministic(crowd):
    t, _, y = crowd
    t, y = t[: 5 * DAY_STEPS], y[: 5 * DAY_STEPS]
    q = t[-1] + np.arange(0.0, 86400.0, 1800.0)
    a = WarpedHypertime(seed=3).fit(t, y)
    b = WarpedHypertime(seed=3).fit(t, y)
    np.testing.assert_array_equal(a.predict(q), b.predict(q))
    assert a.selection == b.selection
    assert a.periods[0] == pytest.approx(24 * H)  # 5 days: 24 h = T_max / 5 (7 h is off that grid)
    g1 = WarpedHypertime(max_periods=2, seed=np.random.default_rng(11)).fit(t, y)
    g2 = WarpedHypertime(max_periods=2, seed=np.random.default_rng(11)).fit(t, y)
    np.testing.assert_array_equal(g1.predict(q), g2.predict(q))
    np.testing.assert_array_equal(g1.intensities, g2.intensities)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"max_periods": -1}, "max_periods"),
        ({"max_periods": 30, "n_periods": 24}, "max_periods"),
        ({"max_periods": 1.5}, "max_periods"),
        ({"n_components": 0}, "n_components"),
        ({"n_periods": 0}, "n_periods"),
        ({"t_max": -1.0}, "t_max"),
        ({"t_max": np.inf}, "t_max"),
        ({"holdout": 0.0}, "holdout"),
        ({"holdout": 0.6}, "holdout"),
        ({"min_improvement": 1.0}, "min_improvement"),
        ({"min_improvement": "a"}, "min_improvement"),
        ({"n_try": 0}, "n_try"),
        ({"n_init": 0}, "n_init"),
        ({"max_iter": 0}, "max_iter"),
        ({"tol": -1e-3}, "tol"),
        ({"reg_covar": 0.0}, "reg_covar"),
        ({"smoothing": -1.0}, "smoothing"),
        ({"seed": -2}, "seed"),
        ({"seed": 1.5}, "seed"),
    ],
)
def test_bad_parameters(kwargs, name):
    with pytest.raises(ValueError, match=f"^{name}"):
        WarpedHypertime(**kwargs)


def test_bad_data():
    m = WarpedHypertime()
    with pytest.raises(ValueError, match="fit"):
        m.predict(0.0)
    with pytest.raises(ValueError, match="^times"):
        m.fit([0.0, 1.0, 1.0, 2.0], np.ones((4, 2, 2)))
    with pytest.raises(ValueError, match="^times"):
        m.fit([0.0, 1.0], np.ones((2, 2, 2)))  # too short to hold out a tail
    with pytest.raises(ValueError, match="^times"):
        m.fit([0.0, np.nan, 2.0, 3.0], np.ones((4, 2)))
    with pytest.raises(ValueError, match="^counts"):
        m.fit([0.0, 1.0, 2.0], np.ones((3,)))
    with pytest.raises(ValueError, match="^counts"):
        m.fit([0.0, 1.0, 2.0], np.ones((4, 2, 2)))
    with pytest.raises(ValueError, match="^counts"):
        m.fit([0.0, 1.0, 2.0], np.ones((3, 0)))
    with pytest.raises(ValueError, match="^counts"):
        m.fit([0.0, 1.0, 2.0], -np.ones((3, 2, 2)))
    with pytest.raises(ValueError, match="^counts"):
        m.fit([0.0, 1.0, 2.0], np.full((3, 2, 2), np.nan))
    m.fit(np.arange(10.0), np.ones((10, 2, 2)))
    with pytest.raises(ValueError, match="^t"):
        m.predict([0.0, np.inf])


def test_shapes_non_negativity_and_dtypes(crowd):
    t, _, y = crowd
    t, y = t[: 4 * DAY_STEPS], y[: 4 * DAY_STEPS]
    grid = WarpedHypertime(max_periods=2).fit(t, y)
    flat = WarpedHypertime(max_periods=2).fit(t, y.reshape(len(t), -1))
    q = t[-1] + np.linspace(0.0, 3e6, 7)
    assert grid.predict(q[0]).shape == (6, 8)
    assert grid.predict(q).shape == (7, 6, 8)
    assert grid.intensities.shape[1:] == (6, 8) and grid.mean.shape == (6, 8)
    assert flat.predict(q[0]).shape == (48,)
    assert flat.predict(q).shape == (7, 48)
    np.testing.assert_allclose(flat.predict(q), grid.predict(q).reshape(7, 48))
    dense = grid.predict(t[-1] + np.arange(0.0, 86400.0 * 3, 97.0))
    assert dense.min() >= 0.0 and np.all(np.isfinite(dense))
    assert dense.max() <= y.max()  # a convex combination of class intensities, each a mean of counts
    g32 = WarpedHypertime(max_periods=2).fit(t, y.astype(np.float32))
    np.testing.assert_array_equal(g32.periods, grid.periods)
    np.testing.assert_allclose(g32.predict(q), grid.predict(q), atol=1e-3)
    m0 = WarpedHypertime(max_periods=0).fit(t, y)
    assert m0.periods.shape == (0,) and len(m0.selection) == 1
    np.testing.assert_allclose(m0.predict(q), np.broadcast_to(y.mean(axis=0), (7, 6, 8)))


def test_warp_time_keeps_large_times_exact():
    p = np.array([86400.0, 7 * H])
    small = warp_time(np.array([8 * H, 9 * H]), p)
    big = warp_time(1.7e9 - np.mod(1.7e9, 7 * 86400.0) + np.array([8 * H, 9 * H]), p)  # whole weeks later
    np.testing.assert_allclose(big, small, atol=1e-9)
    np.testing.assert_allclose(small[0, :2], [np.cos(2 * np.pi / 3), np.sin(2 * np.pi / 3)])


def test_to_arrays_round_trip_is_bit_identical():
    rng = np.random.default_rng(3)
    t = np.arange(240) * 60.0
    lam = 1.5 + np.cos(2 * np.pi * t / 3600.0)[:, None, None] * np.ones((1, 2, 3))
    m = WarpedHypertime(seed=1).fit(t, rng.poisson(lam).astype(float))
    params, arrays = m.to_arrays()
    assert all(a.dtype != object for a in arrays.values())
    back = WarpedHypertime.from_arrays(json.loads(json.dumps(params)), arrays)
    tt = np.linspace(0.0, 30_000.0, 41)
    assert np.array_equal(m.predict(tt), back.predict(tt))
    assert np.array_equal(m.periods, back.periods) and back.selection == m.selection
