"""Run an experiment's specs on an executor and store one row per run.

Executors
---------
``serial``
    One run after the other in this process (handy under a debugger). The time limit is enforced with
    ``SIGALRM``, which interrupts Python code but not a long call inside a C library.
``process`` (default)
    ``workers`` child processes (:class:`~rho_bench.experiments.isolation.IsolatedWorker`, BLAS
    threads pinned to 1 each). A run past its limit has its child killed; a crashed child is replaced.
    A free worker takes a run of the instance it ran last if one is pending (warm caches: the
    simulated crowd and memory are built once per worker), else one no other worker is on.
``dask``
    A Dask distributed cluster at ``scheduler`` (``tcp://HOST:PORT``). Each Dask worker thread keeps
    its own isolated child, so limits and crashes behave as with ``process``.
``dask-local``
    The same on a ``LocalCluster`` of ``workers`` single-threaded worker processes started here.

Every finished run is written to the store at once (atomically), so a killed sweep restarts where it
stopped: runs whose key is already stored are skipped unless ``rerun`` is set.

Order (``order``): ``"longest"`` (default) hands the pending runs out grouped by instance, the groups
longest first by the times the store already holds, else by a prior per task kind
(:func:`rho_bench.experiments.scheduling.longest_first`), so a sweep's tail is short runs;
``"file"`` keeps the experiment's order. The order changes no row's numbers.
"""

from __future__ import annotations

import contextlib
import json
import os
import select
import signal
import sys
import threading
import time
import uuid
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rho_bench.experiments.config import Experiment, load_experiment, validate_specs
from rho_bench.experiments.environment import environment_info
from rho_bench.experiments.isolation import BLAS_ENV, IsolatedWorker, timeout_row
from rho_bench.experiments.scheduling import longest_first
from rho_bench.experiments.spec import RunSpec
from rho_bench.experiments.store import SUCCESS_STATUSES, ResultStore
from rho_bench.experiments.sweep_meta import cache_census, load_average, utc_text, write_sweep
from rho_bench.experiments.tasks import RunTimeout, affinity_key, execute
from solvers.cache_location import cache_root

__all__ = ["EXECUTORS", "ORDERS", "RunSummary", "make_row", "run_experiment", "run_specs"]

EXECUTORS: tuple[str, ...] = ("serial", "process", "dask", "dask-local")
#: How pending runs are ordered (module docstring).
ORDERS: tuple[str, ...] = ("longest", "file")


@dataclass
class RunSummary:
    """What a sweep did.

    Attributes
    ----------
    total : int
        Runs in the experiment.
    skipped : int
        Runs already in the store (not redone).
    done : int
        Runs executed now.
    failures : int
        Executed runs whose status is not a success.
    statuses : dict
        Count per status of the executed runs.
    wall_time_s : float
        Wall time of the sweep (s).
    store : Path
    """

    total: int
    skipped: int
    done: int = 0
    failures: int = 0
    statuses: dict[str, int] = field(default_factory=dict)
    wall_time_s: float = 0.0
    store: Path = Path("results")


def make_row(
    spec: RunSpec, partial: dict[str, Any], started_at: float, finished_at: float, env: dict[str, str]
) -> dict[str, Any]:
    """A full store row: the spec's identity, the run's columns, timings and the environment."""
    row: dict[str, Any] = {
        "experiment": spec.experiment,
        "run_key": spec.key,
        "task": spec.task,
        "scenario": spec.scenario,
        "seed": spec.seed,
        "crowd": spec.crowd,
        "n_a": spec.n_a,
        "t_plan_s": spec.t_plan_s,
        "memory": spec.memory,
        "planner": spec.planner,
        "backend": spec.backend,
        "label": spec.label,
        "time_limit_s": spec.time_limit_s,
        "options": json.dumps(spec.options_dict(), sort_keys=True),
    }
    reserved = set(row)
    for k, v in partial.items():
        if k not in reserved:
            row[k] = v
    if spec.memory is None and partial.get("memory"):  # the memory the task resolved (planner's own)
        row["memory"] = partial["memory"]
    row["status"] = str(partial.get("status", "error"))
    row["success"] = row["status"] in SUCCESS_STATUSES
    row["message"] = str(partial.get("message") or "")
    row["started_at"] = started_at
    row["finished_at"] = finished_at
    row["wall_time_s"] = finished_at - started_at
    row.update(env)
    return row


# ----------------------------------------------------------------------------------------------------
# executors: each yields (spec, partial row, started_at, finished_at, env)
# ----------------------------------------------------------------------------------------------------
Result = tuple[RunSpec, dict[str, Any], float, float, dict[str, str]]


def _serial(specs: Sequence[RunSpec], workers: int, scheduler: str | None) -> Iterator[Result]:
    env = environment_info()
    use_alarm = threading.current_thread() is threading.main_thread() and hasattr(signal, "setitimer")
    for spec in specs:
        t0 = time.time()
        if use_alarm:
            old = signal.signal(signal.SIGALRM, _raise_alarm)
            signal.setitimer(signal.ITIMER_REAL, spec.time_limit_s)
        try:
            partial = execute(spec)
        except RunTimeout:
            partial = timeout_row(spec)
        finally:
            if use_alarm:
                signal.setitimer(signal.ITIMER_REAL, 0)
                signal.signal(signal.SIGALRM, old)
        yield spec, partial, t0, time.time(), env


def _raise_alarm(signum: int, frame: Any) -> None:
    raise RunTimeout()


def _process(specs: Sequence[RunSpec], workers: int, scheduler: str | None) -> Iterator[Result]:
    pool = [IsolatedWorker() for _ in range(max(1, workers))]
    pending = list(specs)
    last: dict[int, Any] = {}
    try:
        for w in pool[: len(pending)]:  # the children import the run stack meanwhile
            w.start()
        env = environment_info()
        while pending or any(w.busy for w in pool):
            for i, w in enumerate(pool):
                if not w.busy and pending:
                    spec = pending.pop(_pick(pending, last.get(i), [v for j, v in last.items() if j != i]))
                    last[i] = affinity_key(spec)
                    w.submit(spec)
            busy = [w for w in pool if w.busy]
            now = time.monotonic()
            wait = max(0.0, min(w.deadline for w in busy) - now)
            ready, _, _ = select.select([w.fileno() for w in busy], [], [], wait)
            for w in busy:
                spec, t0 = w.spec, w.started_at
                assert spec is not None
                if w.fileno() in ready:
                    partial = w.collect()
                    if partial is None:  # start marker: the run's clock starts now
                        continue
                    t0 = w.started_at
                elif time.monotonic() >= w.deadline:
                    partial = w.expire()
                else:
                    continue
                yield spec, partial, t0, time.time(), env
    finally:
        for w in pool:  # all shut down at once
            w.ask_to_exit()
        for w in pool:
            w.close()


def _pick(pending: list[RunSpec], mine: Any, others: list[Any]) -> int:
    """Index of the next spec for a worker: one of its last instance if any (its caches are warm),
    else one of an instance no other worker holds, else the first."""
    if mine is not None:
        for k, spec in enumerate(pending):
            if affinity_key(spec) == mine:
                return k
    for k, spec in enumerate(pending):
        if affinity_key(spec) not in others:
            return k
    return 0


_local = threading.local()


def _dask_task(spec: RunSpec) -> tuple[dict[str, Any], float, float, dict[str, str]]:
    """Runs on a Dask worker: one isolated child per worker thread, kept across tasks."""
    worker = getattr(_local, "worker", None)
    if worker is None:
        worker = _local.worker = IsolatedWorker()
    partial = worker.run(spec)
    return partial, worker.started_at, time.time(), environment_info()


def _dask(specs: Sequence[RunSpec], workers: int, scheduler: str | None) -> Iterator[Result]:
    from distributed import Client, LocalCluster, as_completed  # noqa: PLC0415 - dask only when asked for

    with contextlib.ExitStack() as stack:
        if scheduler is None:
            cluster = stack.enter_context(
                LocalCluster(
                    n_workers=max(1, workers),
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=None,
                    env=dict(_blas_env()),
                )
            )
            client = stack.enter_context(Client(cluster))
        else:
            client = stack.enter_context(Client(scheduler))
        futures = {}
        tag = uuid.uuid4().hex[:12]
        for i, spec in enumerate(specs):
            fut = client.submit(_dask_task, spec, pure=False, key=f"rho-bench-{tag}-{i}")
            futures[fut.key] = (fut, spec)
        for fut in as_completed([f for f, _ in futures.values()]):
            spec = futures[fut.key][1]
            try:
                partial, t0, t1, env = fut.result()
            except Exception as exc:  # the Dask task itself failed (worker lost, ...)
                t = time.time()
                partial, t0, t1, env = (
                    {"status": "error", "message": f"dask: {type(exc).__name__}: {exc}"},
                    t,
                    t,
                    environment_info(),
                )
            yield spec, partial, t0, t1, env


def _blas_env() -> dict[str, str]:
    return BLAS_ENV


_EXEC: dict[str, Callable[[Sequence[RunSpec], int, str | None], Iterator[Result]]] = {
    "serial": _serial,
    "process": _process,
    "dask": _dask,
    "dask-local": _dask,
}


def run_specs(
    specs: Sequence[RunSpec],
    store: ResultStore,
    executor: str = "process",
    workers: int = 2,
    scheduler: str | None = None,
    rerun: bool = False,
    progress: bool = True,
    on_row: Callable[[dict[str, Any]], None] | None = None,
    retry_errors: bool = False,
    order: str = "longest",
    summary: RunSummary | None = None,
) -> RunSummary:
    """Execute the specs not yet stored (all of them with ``rerun``), writing a row per run.

    Parameters
    ----------
    specs : sequence of RunSpec
    store : ResultStore
    executor : {"serial", "process", "dask", "dask-local"}
    workers : int
        Parallel workers of ``process`` and ``dask-local`` (>= 1).
    scheduler : str, optional
        Dask scheduler address, required by (and only allowed with) ``dask``.
    rerun : bool
        Redo runs that are already stored (their rows are replaced).
    progress : bool
        Show a tqdm progress bar on stderr (runs done, failures, ETA).
    retry_errors : bool
        Also redo stored runs whose status is ``error`` (a crash the harness caught, e.g. in the
        simulator), keeping every other stored row.
    on_row : callable, optional
        Called with every stored row.
    order : {"longest", "file"}
        ``"longest"``: instances longest first by the times the store holds (module docstring);
        ``"file"``: the specs' order.
    summary : RunSummary, optional
        Filled in place as runs finish (so a caller sees the counts of an interrupted sweep);
        a new one by default.

    Returns
    -------
    RunSummary
    """
    if order not in ORDERS:
        raise ValueError(f"order: must be one of {', '.join(ORDERS)}, got {order!r}")
    if executor not in EXECUTORS:
        raise ValueError(f"executor: must be one of {', '.join(EXECUTORS)}, got {executor!r}")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers: must be an integer >= 1, got {workers!r}")
    if executor == "dask" and not scheduler:
        raise ValueError("scheduler: --executor dask needs --scheduler tcp://HOST:PORT (or use dask-local)")
    if executor != "dask" and scheduler:
        raise ValueError(f"scheduler: only used with --executor dask, not {executor!r}")
    keys = [s.key for s in specs]
    if len(set(keys)) != len(keys):
        raise ValueError("specs: run keys must be unique")
    done = set() if rerun else store.done_keys()
    if retry_errors and done:
        done -= store.keys_with_status("error")
    todo = [s for s in specs if s.key not in done]
    if summary is None:
        summary = RunSummary(total=len(specs), skipped=0, store=store.root)
    summary.total, summary.skipped, summary.store = len(specs), len(specs) - len(todo), store.root
    t_start = time.monotonic()
    if not todo:
        return summary
    if order == "longest" and len(todo) > 1:
        todo = longest_first(todo, store.read())
    bar = _progress(len(todo), progress)
    with _terminate_as_interrupt():
        try:
            for spec, partial, t0, t1, env in _EXEC[executor](todo, workers, scheduler):
                row = make_row(spec, partial, t0, t1, env)
                store.write(row)
                summary.done += 1
                summary.statuses[row["status"]] = summary.statuses.get(row["status"], 0) + 1
                if not row["success"]:
                    summary.failures += 1
                if on_row is not None:
                    on_row(row)
                if bar is not None:
                    bar.set_postfix(failures=summary.failures, refresh=False)
                    bar.update(1)
        finally:
            if bar is not None:
                bar.close()
            summary.wall_time_s = time.monotonic() - t_start
    return summary


def _progress(total: int, enabled: bool) -> Any:
    if not enabled:
        return None
    from tqdm import tqdm  # noqa: PLC0415 - only with a progress bar

    return tqdm(total=total, unit="run", desc="runs", file=sys.stderr, dynamic_ncols=True)


@contextlib.contextmanager
def _terminate_as_interrupt() -> Iterator[None]:
    """Make SIGTERM unwind like Ctrl-C, so worker children are killed on the way out."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def run_experiment(
    experiment: str | Path | Experiment,
    out: str | Path = "results",
    seeds: int | None = None,
    executor: str = "process",
    workers: int = 2,
    scheduler: str | None = None,
    rerun: bool = False,
    progress: bool = True,
    command: str | None = None,
    compact: bool = True,
    retry_errors: bool = False,
    order: str = "longest",
) -> RunSummary:
    """Load (if needed), expand and run an experiment into the store at ``out``.

    Also records the sweep (the command, executor, workers, UTC times, wall seconds, runs executed /
    already stored, load averages, cache state, commit: :mod:`rho_bench.experiments.sweep_meta`) in
    ``out/meta/sweeps/`` and as ``out/meta/<experiment>.json``, also when the sweep is interrupted.

    Parameters
    ----------
    experiment : str, Path or Experiment
        Built-in name, TOML path, or a loaded experiment.
    out : str or Path
        Result store directory.
    seeds : int, optional
        Override the number of seeds of every block.
    executor, workers, scheduler, rerun, progress, retry_errors, order
        See :func:`run_specs`.
    command : str, optional
        The command line to record (defaults to ``sys.argv``).
    compact : bool
        After a sweep that was not interrupted, merge the parts into ``out/results.parquet``.
    """
    exp = experiment if isinstance(experiment, Experiment) else load_experiment(experiment)
    specs = exp.expand(seeds=seeds)
    validate_specs(specs)
    store = ResultStore(out)
    store.root.mkdir(parents=True, exist_ok=True)
    cache = cache_root()
    meta: dict[str, Any] = {
        "sweep_id": uuid.uuid4().hex[:16],
        "experiment": exp.name,
        "source": exp.source,
        "description": exp.description,
        "command": command if command is not None else " ".join(["rho-bench", *sys.argv[1:]]),
        "executor": executor,
        "workers": 1 if executor == "serial" else workers,
        "order": order,
        "rerun": rerun,
        "retry_errors": retry_errors,
        "cpu_count": os.cpu_count(),
        "load_avg_start": load_average(),
        "cache_dir": None if cache is None else str(cache),
        "cache_files_start": cache_census(cache),
        **{k: v for k, v in environment_info().items() if k in ("host", "cpu", "git_commit", "git_dirty")},
    }
    started, t0 = time.time(), time.monotonic()
    meta.update(started_at=started, started_utc=utc_text(started), finished_at=None, wall_time_s=None)
    write_sweep(store.root, meta)  # a sweep killed outright (SIGKILL) still leaves its start on record
    summary = RunSummary(total=len(specs), skipped=0, store=store.root)
    interrupted = True
    try:
        summary = run_specs(
            specs,
            store,
            executor,
            workers,
            scheduler,
            rerun,
            progress,
            retry_errors=retry_errors,
            order=order,
            summary=summary,
        )
        if compact:
            store.compact()
        interrupted = False
    finally:  # an interrupted sweep's cost is recorded too (it is part of what the rows cost)
        finished = time.time()
        meta.update(
            finished_at=finished,
            finished_utc=utc_text(finished),
            wall_time_s=time.monotonic() - t0,
            interrupted=interrupted,
            runs=summary.total,
            executed=summary.done,
            skipped=summary.skipped,
            failures=summary.failures,
            statuses=dict(summary.statuses),
            load_avg_end=load_average(),
            cache_files_end=cache_census(cache),
        )
        write_sweep(store.root, meta)
    return summary
