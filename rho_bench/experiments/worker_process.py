"""Worker child of :class:`rho_bench.experiments.isolation.IsolatedWorker` (run as ``python -m``).

Reads pickled :class:`RunSpec` objects from stdin until EOF or ``None``. For each: imports its run
function, sends the marker :data:`STARTED`, executes it with
:func:`rho_bench.experiments.tasks.execute` and sends the partial row. Messages to the parent are
length-prefixed pickles (:func:`send`, :func:`recv`) on the original stdout, so the parent can wait
on the raw pipe with ``select`` without Python-level buffering hiding a message.
File descriptor 1 is pointed at stderr first, so solver banners printed from C never reach the
protocol pipe. A watchdog thread exits the process when its parent dies.
"""

from __future__ import annotations

import os
import pickle
import struct
import sys
import threading
import time
from typing import IO, Any

#: Sent when the run function is imported and the run starts (its time limit counts from here).
STARTED = "__started__"


def send(f: IO[bytes], obj: Any) -> None:
    """Write one length-prefixed pickle and flush."""
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    f.write(struct.pack("<Q", len(data)) + data)
    f.flush()


def _read_exact(fd: int, n: int) -> bytes:
    chunks, got = [], 0
    while got < n:
        b = os.read(fd, n - got)
        if not b:
            raise EOFError("pipe closed")
        chunks.append(b)
        got += len(b)
    return b"".join(chunks)


def recv(fd: int) -> Any:
    """Read one length-prefixed pickle from a raw file descriptor (EOFError if closed)."""
    (n,) = struct.unpack("<Q", _read_exact(fd, 8))
    return pickle.loads(_read_exact(fd, n))


def _watch_parent(parent: int) -> None:
    while True:
        time.sleep(1.0)
        if os.getppid() != parent:
            os._exit(3)


def main() -> int:
    """Serve specs until EOF; returns the exit code."""
    proto_out = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)
    sys.stdout = sys.stderr
    proto_in = sys.stdin.buffer
    threading.Thread(target=_watch_parent, args=(os.getppid(),), daemon=True).start()

    # imported after the pipes are set up: importing the tasks loads the heavy stack (numpy, solvers)
    from rho_bench.experiments.tasks import execute, resolve_task  # noqa: PLC0415

    while True:
        try:
            spec = pickle.load(proto_in)
        except EOFError:
            return 0
        if spec is None:
            return 0
        try:  # import the run function before the clock starts
            resolve_task(spec.task)
        except Exception:
            pass  # execute() reports it
        try:
            send(proto_out, STARTED)
            send(proto_out, execute(spec))
        except BrokenPipeError:
            return 0


if __name__ == "__main__":
    sys.exit(main())
