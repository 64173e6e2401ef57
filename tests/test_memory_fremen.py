"""FreMEn: recovery of a synthetic periodic signal, prediction, bad input; the ATC data check."""

import numpy as np
import pytest

from memory import FreMEn, Grid
from memory.atc import AtcDataMissing, atc_counts, atc_files, atc_grid


def test_recovers_amplitude_period_and_phase():
    t = 1.35e9 + np.arange(0.0, 86400.0, 60.0)  # one day at 1-min steps, Unix-sized times
    t_max = 86400.0
    p1, a1, f1 = t_max / 3, 2.5, 0.7
    p2, a2, f2 = t_max / 8, 1.0, -2.0
    s = 6.0 + a1 * np.cos(2 * np.pi * t / p1 - f1) + a2 * np.cos(2 * np.pi * t / p2 - f2)
    counts = np.stack([s, 0.5 * s, np.full_like(s, 3.0)], axis=1).reshape(-1, 1, 3)
    m = FreMEn(order=2, n_periods=24, t_max=t_max).fit(t, counts)
    assert m.mean[0, 0] == pytest.approx(6.0, abs=1e-6)
    np.testing.assert_allclose(m.periods[:, 0, 0], [p1, p2])
    np.testing.assert_allclose(m.amplitudes[:, 0, 0], [a1, a2], rtol=1e-6)
    np.testing.assert_allclose(np.angle(np.exp(1j * (m.phases[:, 0, 0] - [f1, f2]))), 0.0, atol=1e-6)
    np.testing.assert_allclose(m.amplitudes[:, 0, 1], [a1 / 2, a2 / 2], rtol=1e-6)
    assert np.all(m.amplitudes[:, 0, 2] < 1e-9)
    later = t[-1] + np.array([600.0, 7777.0])  # extrapolation to the next day
    expect = 6.0 + a1 * np.cos(2 * np.pi * later / p1 - f1) + a2 * np.cos(2 * np.pi * later / p2 - f2)
    np.testing.assert_allclose(m.predict(later)[:, 0, 0], expect, rtol=1e-6)
    assert m.predict(later[0]).shape == (1, 3)


def test_float32_fit_and_clipping_and_order_zero():
    rng = np.random.default_rng(0)
    t = np.arange(500.0)
    s = 0.2 + 1.0 * np.cos(2 * np.pi * t / 100.0)  # dips below 0: data clipped at 0 below
    c = np.clip(s, 0, None)[:, None, None] * np.ones((1, 4, 5)) + rng.random((500, 4, 5)) * 0.01
    m32 = FreMEn(order=3, t_max=500.0).fit(t, c.astype(np.float32))
    m64 = FreMEn(order=3, t_max=500.0).fit(t, c)
    np.testing.assert_allclose(m32.predict(123.0), m64.predict(123.0), atol=1e-4)
    assert m64.predict(np.arange(0.0, 500.0, 7.0)).min() >= 0.0
    m0 = FreMEn(order=0).fit(t, c)
    np.testing.assert_allclose(m0.predict(1e6), c.mean(axis=0))


def test_bad_input():
    with pytest.raises(ValueError, match="order"):
        FreMEn(order=5, n_periods=3)
    with pytest.raises(ValueError, match="n_periods"):
        FreMEn(n_periods=0)
    with pytest.raises(ValueError, match="t_max"):
        FreMEn(t_max=-1.0)
    m = FreMEn()
    with pytest.raises(ValueError, match="fit"):
        m.predict(0.0)
    with pytest.raises(ValueError, match="times"):
        m.fit([0.0, 0.0, 1.0], np.ones((3, 2, 2)))
    with pytest.raises(ValueError, match="counts"):
        m.fit([0.0, 1.0, 2.0], np.ones((3, 2)))
    with pytest.raises(ValueError, match="counts"):
        m.fit([0.0, 1.0], -np.ones((2, 2, 2)))
    with pytest.raises(ValueError, match="counts"):
        m.fit([0.0, 1.0], np.full((2, 2, 2), np.nan))


def test_atc_missing_data_names_files(tmp_path):
    with pytest.raises(AtcDataMissing, match="atc-1024-13_train.csv"):
        atc_files([13], data_dir=tmp_path)
    with pytest.raises(ValueError, match="hours"):
        atc_files([25], data_dir=tmp_path)
    with pytest.raises(ValueError, match="parts"):
        atc_files([13], parts=["val"], data_dir=tmp_path)
    with pytest.raises(ValueError, match="bin_s"):
        atc_counts(Grid((0.0, 0.0), 1.0, (4, 4)), 7.0, data_dir=tmp_path)


@pytest.mark.data(*(f"atc_20121024/atc-1024-{h}_{p}.csv" for h in (13, 14, 15) for p in ("test", "train")))
def test_atc_fremen_vs_mean_on_held_out_hour():
    """Fit on 13–15 h (complete), predict 15–16 h: FreMEn vs per-cell mean RMSE, measured, not asserted."""
    grid = atc_grid(cell=2.0)
    bin_s = 60.0
    t_fit, c_fit = atc_counts(grid, bin_s, hours=(13, 14))
    t_test, c_test = atc_counts(grid, bin_s, hours=(15,))
    assert c_fit.shape == (120, *grid.shape) and c_test.shape == (60, *grid.shape)
    # ~21 people tracked on average over 13–16 h (data README)
    assert 10.0 < c_fit.sum(axis=(1, 2)).mean() < 40.0
    results = {}
    for name, model in {
        "mean": FreMEn(order=0),
        "fremen-k1": FreMEn(order=1, n_periods=24),
        "fremen-k2": FreMEn(order=2, n_periods=24),
    }.items():
        model.fit(t_fit, c_fit)
        pred = model.predict(t_test)
        assert pred.shape == c_test.shape and np.all(pred >= 0)
        results[name] = float(np.sqrt(np.mean((pred - c_test) ** 2)))
    assert all(np.isfinite(v) and v > 0 for v in results.values())
    # order 0 is the per-cell mean of the fitted hours, whatever the held-out hour holds
    mean_pred = FreMEn(order=0).fit(t_fit, c_fit).predict(t_test)
    assert np.allclose(mean_pred, np.broadcast_to(c_fit.mean(axis=0), c_test.shape))
