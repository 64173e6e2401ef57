"""Shared test settings: the on-disk caches go to a session temporary folder, never ``~``; CasADi's
functions and the sequential QP's model are interpreted unless a test asks for ``compiled=True``
(compiling C costs seconds per shape; the reference plans pin the interpreted forms).

Tests that need the recorded crowds say which files with the marker
``@pytest.mark.data("<dataset>/<name>", ...)`` (no argument: every file of the manifest). Before such
a test runs, each file is checked in the data folder the readers use (present, with the manifest's
SHA-256); if one is missing or corrupt the test is skipped with the exact command that restores it
(``rho-bench data fetch <dataset> ...``), or, with ``RHO_BENCH_REQUIRE_DATA=1`` (what ``.ci/run``
sets), it fails.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from functools import cache
from pathlib import Path

import pytest

from memory.data_folder import resolve_data_root
from rho_bench.worlds.data_manifest import DataFile, Manifest, file_status, load_manifest
from rho_bench.worlds.disk_cache import ENV_DIR, ENV_OFF
from solvers.cache_location import TRUE_VALUES

#: ``solvers.casadi.codegen.ENV_CODEGEN`` (spelt out so that collecting tests imports no CasADi;
#: ``tests/test_casadi_codegen.py`` checks they agree).
ENV_CASADI_CODEGEN = "RHO_BENCH_CASADI_CODEGEN"
#: ``solvers.qp.kernels.ENV_KERNELS``: the reference plans pin the numpy form of the sequential
#: QP's model; the C form is held to it by ``tests/test_qp_kernels.py``.
ENV_QP_KERNELS = "RHO_BENCH_QP_KERNELS"
#: Set to 1 to make a test whose recorded crowd data are missing or corrupt fail instead of skip.
ENV_REQUIRE_DATA = "RHO_BENCH_REQUIRE_DATA"


@cache
def _manifest() -> Manifest:
    return load_manifest()


@cache
def _status(path: Path, size: int, mtime_ns: int, file: DataFile) -> str:
    """The file's status, hashed once per session per (path, size, mtime)."""
    return file_status(path.parent.parent, file).status


def _data_problems(keys: tuple[str, ...]) -> tuple[Path, list[str]]:
    """The data folder now in force and ``"<key> (missing|corrupt)"`` for each needed file not good."""
    folder = resolve_data_root()[0]
    manifest = _manifest()
    files = [manifest.file(k) for k in keys] if keys else list(manifest.files)
    bad = []
    for f in files:
        p = f.path(folder)
        if not p.is_file():
            bad.append(f"{f.key} (missing)")
            continue
        st = p.stat()
        status = _status(p, st.st_size, st.st_mtime_ns, f)
        if status != "present":
            bad.append(f"{f.key} ({status})")
    return folder, bad


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_call(item: pytest.Item) -> None:
    """Skip (or, under ``RHO_BENCH_REQUIRE_DATA=1``, fail) a ``data`` test whose files are not good."""
    markers = list(item.iter_markers("data"))
    if not markers:
        return
    keys = tuple(dict.fromkeys(str(k) for m in markers for k in m.args))
    try:
        folder, bad = _data_problems(keys)
    except KeyError as exc:  # a misspelt file in the marker
        pytest.fail(f"@pytest.mark.data: {exc.args[0]}", pytrace=False)
    if not bad:
        return
    datasets = sorted({b.split("/", 1)[0] for b in bad})
    why = (
        f"recorded crowd data not in {folder}: {', '.join(bad)}; "
        f"run `rho-bench data fetch {' '.join(datasets)}` to get them"
    )
    if os.environ.get(ENV_REQUIRE_DATA, "").strip().lower() in TRUE_VALUES:
        pytest.fail(f"{why} ({ENV_REQUIRE_DATA} is set: missing data fail the test)", pytrace=False)
    pytest.skip(why)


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
