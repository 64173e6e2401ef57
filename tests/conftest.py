"""Shared test settings: the on-disk caches go to a session temporary folder, never ``~``; CasADi's
functions and the sequential QP's model are interpreted unless a test asks for ``compiled=True``
(compiling C costs seconds per shape; the reference plans pin the interpreted forms)."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest

from rho_bench.worlds.disk_cache import ENV_DIR, ENV_OFF

#: ``solvers.casadi_codegen.ENV_CODEGEN`` (spelt out so that collecting tests imports no CasADi;
#: ``tests/test_casadi_codegen.py`` checks they agree).
ENV_CASADI_CODEGEN = "RHO_BENCH_CASADI_CODEGEN"
#: ``solvers.qp_sqp_kernels.ENV_KERNELS``: the reference plans pin the numpy form of the sequential
#: QP's model; the C form is held to it by ``tests/test_qp_kernels.py``.
ENV_QP_KERNELS = "RHO_BENCH_QP_KERNELS"


@pytest.fixture(scope="session")
def world_cache_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The session's world-cache folder (shared by every test, so later tests find warm entries).

    ``RHO_BENCH_TEST_CACHE=DIR`` makes it ``DIR`` instead, to run the tests on a warm cache.
    """
    given = os.environ.get("RHO_BENCH_TEST_CACHE")
    return Path(given) if given else tmp_path_factory.mktemp("rho-bench-cache")


@pytest.fixture(autouse=True)
def _world_cache_in_tmp(world_cache_dir: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    """Point ``RHO_BENCH_CACHE`` at the session folder, clear ``RHO_BENCH_NO_CACHE`` and make the
    automatic choice (``compiled=None``) of CasADi and of the sequential QP's model the interpreted
    (numpy) form, for each test."""
    monkeypatch.setenv(ENV_DIR, str(world_cache_dir))
    monkeypatch.delenv(ENV_OFF, raising=False)
    monkeypatch.setenv(ENV_CASADI_CODEGEN, "0")
    monkeypatch.setenv(ENV_QP_KERNELS, "numpy")
    yield
