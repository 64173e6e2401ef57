"""The real-olm task: bad input named; the "real crowds" table from stored rows; a real-data run
(skipped, with the reason, when the crowd data are absent)."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from rho_bench.evaluation.real_olms import atc_hours, edinburgh_days, missing_atc_hours
from rho_bench.experiments.spec import RunSpec
from rho_bench.experiments.tasks import execute, run_real_olm
from rho_bench.report.tables import real_olm_tables


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="olm"):
        atc_hours(olms=("fremen", "nope"))
    with pytest.raises(ValueError, match="eval_hours"):
        atc_hours(fit_hours=(9, 18), eval_hours=(17,))
    with pytest.raises(ValueError, match="scenario"):
        run_real_olm(RunSpec("x", "real-olm", "atc-minutes"))
    row = execute(RunSpec("x", "real-olm", "edinburgh-days", options=(("olms", "bogus"),)))
    assert row["status"] == "error" and "olm" in row["message"]


def test_missing_data_is_named(tmp_path, monkeypatch):
    monkeypatch.setenv("RHO_BENCH_DATA", str(tmp_path))
    assert missing_atc_hours([17, 18]) == [
        "atc_20121024/atc-1024-17_test.csv",
        "atc_20121024/atc-1024-18_test.csv",
    ]
    with pytest.raises(ValueError, match="fit_hours"):
        atc_hours()
    with pytest.raises(ValueError, match="days"):
        edinburgh_days()


def test_real_crowds_table_from_stored_rows():
    units = {"17:00–18:00": {"fremen": 0.002, "mean": 0.0016, "bins": 59, "empty_bins": 1}}
    df = pd.DataFrame(
        [
            {
                "experiment": "real-olms",
                "task": "real-olm",
                "scenario": "atc-hours",
                "status": "ok",
                "rmse_fremen": 0.002,
                "rmse_mean": 0.0016,
                "units_json": json.dumps(units),
                "missing_json": json.dumps(["atc_20121024/atc-1024-20_test.csv"]),
            }
        ]
    )
    (t,) = real_olm_tables(df)
    assert t.title.startswith("ATC 24 Oct 2012")
    assert list(t.frame.columns) == [
        "evaluated",
        "fremen RMSE",
        "fremen / mean",
        "mean RMSE",
        "bins (60 s)",
        "empty bins",
    ]
    r = t.frame.iloc[0]
    assert (r["fremen RMSE"], r["mean RMSE"], r["fremen / mean"], r["bins (60 s)"]) == (
        "2.000",
        "1.600",
        "1.250",
        59,
    )
    assert "atc-1024-20_test.csv" in t.note


@pytest.mark.data(*(f"edinburgh_forum/tracks.{d}.txt" for d in ("24Aug", "01Jul", "01Aug")))
def test_edinburgh_leave_one_day_out_on_the_data():
    res = edinburgh_days(olms=("fremen", "mean"))
    assert len(res.units) == 3 and not res.missing
    for unit, v in res.units.items():
        assert res.bins[unit] > 30
        assert 0 < v["mean"] < 0.1 and 0 < v["fremen"] < 0.1
