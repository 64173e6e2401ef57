"""Keep stdout for the JSON alone: what solvers print while a ``--json`` command works goes to stderr.

Solvers print from C straight to file descriptor 1 (OSQP's ``ERROR in osqp_update_data_vec: ...``,
HiGHS's banner, IPOPT's notices), which no ``sys.stdout`` swap can catch. :func:`stdout_to_stderr`
points descriptor 1 at stderr's (``os.dup2``) and ``sys.stdout`` at ``sys.stderr`` for the duration,
then flushes C's stdio buffers and restores both, so the JSON written after it is all stdout holds.
The worker process of ``rho-bench run`` does the same for its protocol pipe
(:mod:`rho_bench.experiments.worker_process`), for good.
"""

from __future__ import annotations

import ctypes
import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["stdout_to_stderr"]


def _flush_c_stdio() -> None:
    """``fflush(NULL)``: write out what C code left in its stdio buffers (to the current fd 1)."""
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError, TypeError):  # no C library to ask (e.g. Windows): nothing buffered
        pass


@contextmanager
def stdout_to_stderr(active: bool = True) -> Iterator[None]:
    """While the block runs, send everything written to stdout (C and Python) to stderr.

    Parameters
    ----------
    active : bool
        False makes this a no-op (the text output of a command without ``--json``).
    """
    if not active:
        yield
        return
    sys.stdout.flush()
    _flush_c_stdio()
    saved_fd = os.dup(1)
    saved_stdout = sys.stdout
    os.dup2(2, 1)
    sys.stdout = sys.stderr
    try:
        yield
    finally:
        sys.stderr.flush()
        _flush_c_stdio()  # C output buffered during the block belongs to stderr
        os.dup2(saved_fd, 1)
        os.close(saved_fd)
        sys.stdout = saved_stdout
