"""Shared test settings: the on-disk world cache goes to a session temporary folder, never ``~``."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest

from rho_bench.worlds.disk_cache import ENV_DIR, ENV_OFF


@pytest.fixture(scope="session")
def world_cache_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The session's world-cache folder (shared by every test, so later tests find warm entries).

    ``RHO_BENCH_TEST_CACHE=DIR`` makes it ``DIR`` instead, to run the tests on a warm cache.
    """
    given = os.environ.get("RHO_BENCH_TEST_CACHE")
    return Path(given) if given else tmp_path_factory.mktemp("rho-bench-cache")


@pytest.fixture(autouse=True)
def _world_cache_in_tmp(world_cache_dir: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    """Point ``RHO_BENCH_CACHE`` at the session folder and clear ``RHO_BENCH_NO_CACHE`` for each test."""
    monkeypatch.setenv(ENV_DIR, str(world_cache_dir))
    monkeypatch.delenv(ENV_OFF, raising=False)
    yield
