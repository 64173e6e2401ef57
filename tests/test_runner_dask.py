"""The distributed path: ``rho-bench run … --executor dask --scheduler tcp://…`` against a real scheduler.

A one-worker, one-thread ``distributed.LocalCluster`` is started on 127.0.0.1 over TCP, its worker in
this process (``processes=False``: a worker process took ~25 s to start and stop here; the runner's
Dask task still runs each spec in the isolated child it keeps per worker thread, as on a remote
worker), the command line is given its scheduler address, and the stored rows must equal a serial
run's (timings, the machine and the sweep's identity aside). The fixture ends that child and closes
the cluster.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from rho_bench.cli import main
from rho_bench.experiments import runner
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
        with distributed.Client(c) as client:  # end the worker thread's isolated child, then the cluster
            client.submit(_close_isolated_child, pure=False).result(timeout=30)


def _close_isolated_child() -> bool:
    """Runs on the worker thread: close the child :func:`rho_bench.experiments.runner._dask_task` keeps."""
    worker = getattr(runner._local, "worker", None)
    if worker is None:
        return False
    worker.close()
    runner._local.worker = None
    return True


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
