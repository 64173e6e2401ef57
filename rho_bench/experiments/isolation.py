"""Run one spec at a time in a child process with a deadline.

:class:`IsolatedWorker` owns a long-lived child Python process (``python -m
rho_bench.experiments.worker_process``) started with ``subprocess`` (so it also works inside daemonic Dask
worker processes) and with the BLAS thread counts pinned to 1 in its environment, i.e. before numpy is
imported there. Specs go in and rows come back as pickles over the child's stdin/stdout; the child moves
C-level output (solver banners) off its stdout so nothing corrupts the protocol. A run past its time
limit gets the child killed (its whole process group) and a ``timeout`` row; a child that dies (a solver
crash, a segfault) gives an ``error`` row; the next run starts a fresh child. A child whose parent died
exits by itself within a second.
"""

from __future__ import annotations

import os
import pickle
import select
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import IO, Any

from rho_bench.experiments.spec import RunSpec
from rho_bench.experiments.worker_process import STARTED, recv

#: Extra time (s) a fresh child gets to start and import the run function before a run's limit counts.
STARTUP_GRACE_S = 120.0

__all__ = ["STARTUP_GRACE_S", "IsolatedWorker", "BLAS_ENV", "child_env", "timeout_row", "error_row"]

#: Environment that pins BLAS / OpenMP thread pools to one thread per worker.
BLAS_ENV: dict[str, str] = {
    "OPENBLAS_NUM_THREADS": "1",
    "OMP_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "VECLIB_MAXIMUM_THREADS": "1",
    "NUMEXPR_NUM_THREADS": "1",
    "MPLBACKEND": "Agg",
}


def child_env(extra: dict[str, str] | None = None) -> dict[str, str]:
    """The environment of a worker child: ours, BLAS pinned, ``sys.path`` passed on as PYTHONPATH."""
    env = dict(os.environ)
    env.update(BLAS_ENV)
    paths = [p for p in sys.path if p and Path(p).is_dir()]
    old = env.get("PYTHONPATH", "")
    env["PYTHONPATH"] = os.pathsep.join(([old] if old else []) + paths)
    env["PYTHONUNBUFFERED"] = "1"
    if extra:
        env.update(extra)
    return env


def timeout_row(spec: RunSpec) -> dict[str, Any]:
    """The partial row of a run killed at its time limit."""
    return {"status": "timeout", "message": f"killed after the time limit of {spec.time_limit_s:g} s"}


def error_row(message: str) -> dict[str, Any]:
    """The partial row of a run that raised or whose process died."""
    return {"status": "error", "message": message}


class IsolatedWorker:
    """One child process that executes specs (see the module docstring).

    Parameters
    ----------
    log : str or Path, optional
        File that receives the child's stderr (appended); by default it is discarded.
    env : dict, optional
        Extra environment variables for the child.
    """

    def __init__(self, log: str | Path | None = None, env: dict[str, str] | None = None) -> None:
        self.log = Path(log) if log else None
        self.env = env
        self.proc: subprocess.Popen[bytes] | None = None
        self.spec: RunSpec | None = None
        self.started_at = 0.0
        self.deadline = float("inf")
        self._log_file: IO[bytes] | None = None

    # -- lifecycle ---------------------------------------------------------------------------------
    def start(self) -> None:
        """Start the child if it is not running."""
        if self.proc is not None and self.proc.poll() is None:
            return
        if self.log is not None and self._log_file is None:
            self.log.parent.mkdir(parents=True, exist_ok=True)
            self._log_file = open(self.log, "ab")  # noqa: SIM115 - kept open for the child's life
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "rho_bench.experiments.worker_process"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=self._log_file if self._log_file is not None else subprocess.DEVNULL,
            env=child_env(self.env),
            start_new_session=True,
        )

    def kill(self) -> None:
        """Kill the child and its process group, and reap it."""
        proc, self.proc = self.proc, None
        if proc is None:
            return
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
        try:
            proc.kill()
        except ProcessLookupError:
            pass
        proc.wait()
        for f in (proc.stdin, proc.stdout):
            try:
                f.close()
            except OSError:
                pass

    def ask_to_exit(self) -> None:
        """Tell an idle child to exit (it does so after its current read); never raises."""
        proc = self.proc
        if proc is not None and proc.poll() is None and self.spec is None:
            try:
                pickle.dump(None, proc.stdin)
                proc.stdin.flush()
            except (OSError, ValueError):
                pass

    def close(self) -> None:
        """Ask the child to exit, then make sure it did (waits up to 2 s for it).

        To close several workers, call :meth:`ask_to_exit` on each first: their interpreters then
        shut down in parallel instead of one after the other.
        """
        self.ask_to_exit()
        proc = self.proc
        if proc is not None and proc.poll() is None and self.spec is None:
            try:
                proc.wait(timeout=2.0)
            except subprocess.TimeoutExpired:
                pass
        self.kill()
        if self._log_file is not None:
            self._log_file.close()
            self._log_file = None

    # -- one run ------------------------------------------------------------------------------------
    @property
    def busy(self) -> bool:
        """True while a spec is out."""
        return self.spec is not None

    def fileno(self) -> int:
        """The pipe to wait on for the result (for ``select``)."""
        assert self.proc is not None and self.proc.stdout is not None
        return self.proc.stdout.fileno()

    def submit(self, spec: RunSpec) -> None:
        """Send a spec to the child (starting it if needed).

        The run's time limit counts from the child's start marker (after imports); until then the
        deadline is the limit plus :data:`STARTUP_GRACE_S`.
        """
        if self.busy:
            raise RuntimeError("worker: a run is already in progress")
        self.start()
        assert self.proc is not None and self.proc.stdin is not None
        self.spec = spec
        self.started_at = time.time()
        self.deadline = time.monotonic() + spec.time_limit_s + STARTUP_GRACE_S
        try:
            pickle.dump(spec, self.proc.stdin, protocol=pickle.HIGHEST_PROTOCOL)
            self.proc.stdin.flush()
        except (BrokenPipeError, OSError):
            pass  # collect() will see the dead child

    def collect(self) -> dict[str, Any] | None:
        """Read the child's next message (call when :meth:`fileno` is readable); never raises.

        Returns None for the start marker (the deadline then restarts at the run's time limit), else
        the finished run's partial row.
        """
        assert self.proc is not None and self.proc.stdout is not None
        assert self.spec is not None
        try:
            row = recv(self.fileno())
            if row == STARTED:
                self.started_at = time.time()
                self.deadline = time.monotonic() + self.spec.time_limit_s
                return None
        except Exception as exc:  # EOF or garbage: the child died mid-run
            code = self.proc.poll()
            if code is None:
                try:
                    code = self.proc.wait(timeout=1.0)
                except subprocess.TimeoutExpired:
                    code = None
            self.kill()
            if code is not None and code < 0:
                how = f"killed by signal {signal.Signals(-code).name}"
            else:
                how = f"exit code {code}"
            row = error_row(f"worker process died ({how}) during the run: {type(exc).__name__}")
        self.spec = None
        return row

    def expire(self) -> dict[str, Any]:
        """Kill the child of a run past its deadline and return its ``timeout`` row."""
        spec = self.spec
        assert spec is not None
        self.kill()
        self.spec = None
        return timeout_row(spec)

    def run(self, spec: RunSpec) -> dict[str, Any]:
        """Execute one spec with its deadline and return its partial row."""
        self.submit(spec)
        while True:
            left = self.deadline - time.monotonic()
            if left <= 0:
                return self.expire()
            ready, _, _ = select.select([self.fileno()], [], [], left)
            if ready:
                row = self.collect()
                if row is not None:
                    return row
