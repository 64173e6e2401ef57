"""The distributed path: ``rho-bench run … --executor dask --scheduler tcp://…`` against a real scheduler.

A one-worker ``distributed.LocalCluster`` is started on 127.0.0.1 over TCP (in this process,
``processes=False``: no worker process to spawn; the runner's Dask task still runs each spec in its
own isolated child, as on a remote worker), the command line is given its scheduler address, and
the stored rows must equal a serial run's (timings, the machine and the sweep's identity aside).
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from rho_bench.cli import main
from rho_bench.experiments.rows import TIMING_COLUMNS
from rho_bench.experiments.store import read_results

distributed = pytest.importorskip("distributed")

EXPERIMENT = """
name = "dask-tiny"
description = "the distributed path, tested"
seeds = 2
time_limit_s = 60
[[runs]]
task = "random-map"
scenario = "random"
planner = "astar"
"""
#: Columns that differ between two executions of one spec by design.
NOT_COMPARED = {*TIMING_COLUMNS, "host", "experiment"}


def _rows(store: Path) -> pd.DataFrame:
    df = read_results(store)
    cols = sorted(c for c in df.columns if c not in NOT_COMPARED)
    return df[cols].sort_values("run_key").reset_index(drop=True)


@pytest.fixture
def cluster():
    """A one-worker, one-thread cluster on 127.0.0.1 over TCP, closed after the test."""
    with distributed.LocalCluster(
        n_workers=1,
        threads_per_worker=1,
        processes=False,
        protocol="tcp://",
        host="127.0.0.1",
        dashboard_address=None,
    ) as c:
        yield c


def test_run_on_a_dask_scheduler_stores_the_serial_rows(tmp_path, cluster, capsys):
    address = cluster.scheduler_address
    assert address.startswith("tcp://127.0.0.1:")
    exp = tmp_path / "tiny.toml"
    exp.write_text(EXPERIMENT)
    serial, dask = tmp_path / "serial", tmp_path / "dask"
    assert main(["run", str(exp), "--out", str(serial), "--executor", "serial", "--no-progress"]) == 0
    rc = main(["run", str(exp), "--out", str(dask), "--executor", "dask", "--scheduler", address,
               "--no-progress"])  # fmt: skip
    assert rc == 0
    out = capsys.readouterr().out
    assert "2 runs: 2 executed (reached 2)" in out
    a, b = _rows(serial), _rows(dask)
    assert sorted(a.seed) == [0, 1]
    assert set(a.status) == {"reached"} and a.path.nunique() == 2
    pd.testing.assert_frame_equal(a, b)
    # the runs went through this scheduler (the runner's task keys are rho-bench-<tag>-<i>)
    prefix = cluster.scheduler.task_prefixes["rho-bench"]
    assert prefix.state_counts["memory"] >= 2, dict(prefix.state_counts)  # both finished there
