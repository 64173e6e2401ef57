"""Loaders of the recorded crowds: known row and person counts (from the data README)."""

from __future__ import annotations

import numpy as np
import pytest

from rho_bench.worlds import datasets


def _check_table(df):
    assert list(df.columns) == ["t", "id", "x", "y", "vx", "vy"]
    assert np.all(np.isfinite(df[["t", "x", "y", "vx", "vy"]].to_numpy()))


@pytest.mark.data("atc_20121024/atc-1024-9_test.csv")
def test_atc_known_rows():
    df = datasets.load_atc(9, "test")
    _check_table(df)
    assert len(df) == 2504  # README: rows per hour in _test
    assert 1351036800 < df["t"].min() < df["t"].max() < 1351036800 + 3 * 3600  # 09:00-12:00 JST
    sp = np.hypot(df["vx"], df["vy"])
    assert 0.3 < float(np.median(sp)) < 2.0  # walking speeds from finite differences


@pytest.mark.data("eth_ucy/biwi_eth.txt")
def test_eth_known_rows_and_people():
    df = datasets.load_eth_ucy("biwi_eth")
    _check_table(df)
    assert len(df) == 5492 and df["id"].nunique() == 360
    dt = np.diff(np.unique(df["t"]))
    assert np.isclose(np.min(dt), 0.4)  # 2.5 Hz


@pytest.mark.data("edinburgh_forum/tracks.24Aug.txt")
def test_edinburgh_known_points_and_tracks():
    df = datasets.load_edinburgh("24Aug")
    _check_table(df)
    assert len(df) == 76260 and df["id"].nunique() == 664
    # 640 x 480 px at 24.7 mm/px
    assert df["x"].max() <= 640 * 0.0247 + 1e-9 and df["y"].min() >= 0.0


def test_missing_file_names_it(monkeypatch, tmp_path):
    monkeypatch.setenv("RHO_BENCH_DATA", str(tmp_path))
    with pytest.raises(FileNotFoundError, match=r"atc-1024-9_test\.csv.*RHO_BENCH_DATA"):
        datasets.load_atc(9, "test")
