"""Simulated crowds and fitted OLMs cached on disk, so a world is built once per machine.

An entry is one ``.npz`` file (read with ``allow_pickle=False``; never a pickle) holding named
arrays plus a ``__meta__`` string: a JSON object with the entry's full key, a SHA-256 of every
array's bytes and the parameters needed to rebuild the object. Its file name is the SHA-256 of the
key, which is made of

- the **content** of the validated :class:`~rho_bench.worlds.scenario.Scenario` (its
  ``dataclasses.asdict`` as canonical JSON, without ``description`` and ``source``, so the file a
  scenario came from does not matter and a changed number does),
- the run's arguments (seed(s), duration, anomaly flag, layout seed; for an OLM the grid, the
  number of training runs, σ, the OLM kind (``fremen``, ``whyte``, ``mean``) and its settings),
- a **code version**: a SHA-256 of the code of the modules that produce the object (see
  :data:`SIM_MODULES`, :data:`OLM_MODULES`) and of the versions of the libraries they call
  (:data:`LIBRARIES`), plus :data:`FORMAT`. A module's code is its syntax tree without comments
  and docstrings (``ast.dump`` of the parsed source, docstrings removed; the Python version is in
  the key): editing any statement misses every older entry, editing only words does not.

Safety: an entry that fails to load, whose key differs or whose checksum does not match is
rebuilt and overwritten (a warning is logged), never an error. Writes go to a temporary file in
the entry's folder, are ``fsync``-ed and then ``os.replace``-d into place, so concurrent workers
see either no entry or a whole one; two writers of one key leave one valid file.

Location: ``$RHO_BENCH_CACHE`` if set, else ``$XDG_CACHE_HOME/rho-bench``, else
``~/.cache/rho-bench``; ``RHO_BENCH_NO_CACHE=1`` turns the disk cache off. The commands' flags
``--cache-dir DIR`` and ``--no-cache`` set these variables for the command's duration
(:func:`settings`), so worker children started by the runners inherit them.
"""

from __future__ import annotations

import ast
import contextlib
import dataclasses
import hashlib
import importlib.metadata
import importlib.util
import inspect
import io
import json
import logging
import os
import sys
import tempfile
import textwrap
from collections.abc import Callable, Iterator, Mapping, Sequence
from functools import lru_cache
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from memory import Grid
from rho_bench.worlds.crowd_sim import ActiveInterval
from rho_bench.worlds.scenario import Scenario
from solvers.cache_location import ENV_DIR, ENV_OFF, cache_root

__all__ = [
    "ENV_DIR",
    "ENV_OFF",
    "FORMAT",
    "SIM_MODULES",
    "OLM_MODULES",
    "LIBRARIES",
    "cache_dir",
    "settings",
    "scenario_digest",
    "code_version",
    "entry_path",
    "load_entry",
    "store_entry",
    "load_or_build",
    "cached_simulation",
    "cached_olm",
]

log = logging.getLogger(__name__)

T = TypeVar("T")

#: Version of the entry layout; part of every key.
FORMAT = 1

#: Modules whose source makes a simulated crowd table.
SIM_MODULES = (
    "rho_bench.worlds.crowd_sim",
    "rho_bench.worlds.crowd_run",
    "rho_bench.worlds.geometry",
    "rho_bench.worlds.scenario",
    "rho_bench.worlds.scenario_schema",
    "rho_bench.worlds.trajectories",
    "rho_bench.worlds.disk_cache",
)
#: Modules whose source turns crowd tables into a fitted OLM (besides :data:`SIM_MODULES` and the
#: fit functions of :mod:`rho_bench.worlds.olm_fitting`, passed by the caller).
OLM_MODULES = ("rho_bench.worlds.truth", "memory.fremen", "memory.hypertime", "memory.grid", "memory._checks")
#: Distributions whose versions are part of the code version.
LIBRARIES = ("numpy", "pandas", "jupedsim", "shapely", "scipy")

_META = "__meta__"


# ---- location ------------------------------------------------------------------------------
def cache_dir() -> Path | None:
    """The cache folder now in force, or ``None`` when the disk cache is off (``RHO_BENCH_NO_CACHE``);
    the rule is :func:`solvers.cache_location.cache_root`, shared with the compiled back-ends."""
    return cache_root()


@contextlib.contextmanager
def settings(directory: str | os.PathLike[str] | None = None, disabled: bool = False) -> Iterator[None]:
    """Set the cache folder and/or turn the cache off for the ``with`` block (and restore after).

    The settings are environment variables (:data:`ENV_DIR`, :data:`ENV_OFF`), so worker processes
    started inside the block inherit them.

    Parameters
    ----------
    directory : path, optional
        Cache folder; ``None`` keeps the one in force.
    disabled : bool
        True bypasses the disk cache (nothing read, nothing written).
    """
    old = {k: os.environ.get(k) for k in (ENV_DIR, ENV_OFF)}
    try:
        if directory is not None:
            os.environ[ENV_DIR] = str(Path(directory).expanduser().absolute())
        if disabled:
            os.environ[ENV_OFF] = "1"
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


# ---- keys ----------------------------------------------------------------------------------
def _canonical(value: Any) -> str:
    """Canonical JSON text (sorted keys, floats as their shortest round-trip repr)."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"), allow_nan=True, default=repr)


def scenario_digest(scenario: Scenario) -> str:
    """SHA-256 (hex) of a scenario's content: ``asdict`` without ``description`` and ``source``."""
    d = dataclasses.asdict(scenario)
    d.pop("description", None)
    d.pop("source", None)
    return hashlib.sha256(_canonical(d).encode()).hexdigest()


def code_text(source: str | bytes) -> str:
    """The code of a module's source without comments and docstrings (``ast.dump``): what can change
    a number. A source that does not parse is returned as it is."""
    try:
        tree = ast.parse(source)
    except (SyntaxError, ValueError):
        return source.decode(errors="replace") if isinstance(source, bytes) else source
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if (
            isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef)
            and body
            and isinstance(body[0], ast.Expr)
            and isinstance(body[0].value, ast.Constant)
            and isinstance(body[0].value.value, str)
        ):
            node.body = body[1:] or [ast.Pass()]
    return ast.dump(tree, annotate_fields=False, include_attributes=False)


#: Version of the on-disk memo of :func:`code_text` (``DIR/code/``); part of each memo's name.
_CODE_MEMO_FORMAT = 1


def _code_text_memo(source: bytes) -> str:
    """:func:`code_text` of ``source``, memoised on disk beside the entries (``DIR/code/<sha256>.txt``).

    Parsing and dumping the syntax trees of the modules of :data:`SIM_MODULES` and
    :data:`OLM_MODULES` takes ~1.5 s, paid by every process that builds or loads an instance (each
    ``rho-bench plan``, each sweep worker). The memo's name is the SHA-256 of the memo format, the
    Python version (``ast.dump`` depends on it) and the source's bytes, so an edited source gets a
    new memo and the text returned is always that of ``source``; a memo that cannot be read or
    written is recomputed (a damaged one could only make entries miss, never match wrongly:
    its text is checked against the SHA-256 stored in its first line).
    """
    d = cache_dir()
    if d is None:
        return code_text(source)
    tag = f"code_text {_CODE_MEMO_FORMAT}; python {sys.version_info[:2]}\0".encode()
    path = d / "code" / f"{hashlib.sha256(tag + source).hexdigest()}.txt"
    try:
        head, _, text = path.read_text(encoding="utf-8").partition("\n")
        if head == hashlib.sha256(text.encode()).hexdigest():
            return text
    except (OSError, UnicodeDecodeError):
        pass
    text = code_text(source)
    with contextlib.suppress(OSError):
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.stem[:16]}-", suffix=".tmp", dir=path.parent)
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                f.write(hashlib.sha256(text.encode()).hexdigest() + "\n" + text)
            os.replace(tmp, path)
        except BaseException:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            raise
    return text


@lru_cache(maxsize=64)
def _module_source(name: str) -> bytes:
    spec = importlib.util.find_spec(name)
    if spec is None or spec.origin is None:
        return f"<missing {name}>".encode()
    try:
        return _code_text_memo(Path(spec.origin).read_bytes()).encode()
    except OSError:
        return f"<unreadable {name}>".encode()


def _version(dist: str) -> str:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return "absent"


@lru_cache(maxsize=32)
def _code_version(modules: tuple[str, ...], sources: tuple[str, ...]) -> str:
    h = hashlib.sha256(f"format {FORMAT}; python {sys.version_info[:2]}\n".encode())
    for name in modules:
        h.update(name.encode() + b"\0" + _module_source(name) + b"\0")
    for text in sources:
        h.update(text.encode() + b"\0")
    for dist in LIBRARIES:
        h.update(f"{dist}=={_version(dist)}\n".encode())
    return h.hexdigest()


def code_version(modules: Sequence[str], functions: Sequence[Callable[..., Any]] = ()) -> str:
    """SHA-256 (hex) of the source of ``modules`` and ``functions``, :data:`LIBRARIES` versions,
    the Python version and :data:`FORMAT` (computed once per process)."""
    texts = tuple(_code_text_memo(textwrap.dedent(inspect.getsource(f)).encode()) for f in functions)
    return _code_version(tuple(modules), texts)


def entry_path(kind: str, key: Mapping[str, Any], directory: Path | None = None) -> Path | None:
    """Where the entry of ``key`` lives: ``DIR/<kind>/<sha256 of the key>.npz`` (``None``: cache off)."""
    d = cache_dir() if directory is None else directory
    if d is None:
        return None
    return d / kind / f"{hashlib.sha256(_canonical(dict(key)).encode()).hexdigest()}.npz"


# ---- entries -------------------------------------------------------------------------------
def _checksum(arrays: Mapping[str, NDArray]) -> str:
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}:{a.dtype.str}:{a.shape}\0".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def store_entry(
    path: Path, key: Mapping[str, Any], params: Mapping[str, Any], arrays: Mapping[str, NDArray]
) -> None:
    """Write an entry atomically (temporary file in the same folder, ``fsync``, ``os.replace``).

    Parameters
    ----------
    path : Path
        The entry's file (see :func:`entry_path`).
    key : mapping
        The full key, stored to be checked on load.
    params : mapping
        JSON-able parameters returned by :func:`load_entry`.
    arrays : mapping of str to ndarray
        Numeric (or fixed-width string) arrays; object arrays are refused.
    """
    arrays = {k: np.asarray(v) for k, v in arrays.items()}
    for k, a in arrays.items():
        if a.dtype.hasobject or k == _META:
            raise ValueError(f"array {k!r}: object arrays (or the reserved name) cannot be stored")
    meta = _canonical({"key": dict(key), "params": dict(params), "sha256": _checksum(arrays)})
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem[:16]}-", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez(f, **arrays, **{_META: np.array(meta)})
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp makes 0600; give the entry the usual mode
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    with contextlib.suppress(OSError):  # make the rename durable where the OS allows it
        dfd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)


def _read_umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


#: The process's umask, read once at import (``os.umask`` can only be read by setting it).
_UMASK = _read_umask()


def load_entry(path: Path, key: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, NDArray]] | None:
    """Read an entry: ``(params, arrays)``, or ``None`` if it is absent, unreadable, truncated, for
    another key or fails its checksum (logged as a warning, except absence)."""
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        return None
    except OSError as exc:
        log.warning("disk cache: cannot read %s (%s); rebuilding", path, exc)
        return None
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
        meta = json.loads(str(arrays.pop(_META)))
        if meta["key"] != json.loads(_canonical(dict(key))):
            raise ValueError("stored key differs")
        if meta["sha256"] != _checksum(arrays):
            raise ValueError("checksum mismatch")
        return dict(meta["params"]), arrays
    except Exception as exc:  # any corruption: rebuild, never crash
        log.warning("disk cache: corrupt entry %s (%s: %s); rebuilding", path, type(exc).__name__, exc)
        return None


def load_or_build(
    kind: str,
    key: Mapping[str, Any],
    build: Callable[[], T],
    dump: Callable[[T], tuple[Mapping[str, Any], Mapping[str, NDArray]]],
    restore: Callable[[dict[str, Any], dict[str, NDArray]], T],
) -> T:
    """The cached object of ``key``, else ``build()`` stored for next time.

    With the cache off (:func:`cache_dir` is ``None``) this is ``build()``. A failure to write
    (read-only or full disk) is logged and the built object returned.

    Parameters
    ----------
    kind : str
        Sub-folder and kind of entry (``"sim"``, ``"olm"``).
    key : mapping
        JSON-able key (with its code version).
    build : callable
        Makes the object on a miss.
    dump : callable
        ``dump(obj) -> (params, arrays)`` to store it.
    restore : callable
        ``restore(params, arrays) -> obj`` on a hit.
    """
    path = entry_path(kind, key)
    if path is None:
        return build()
    hit = load_entry(path, key)
    if hit is not None:
        try:
            return restore(*hit)
        except Exception as exc:
            log.warning("disk cache: cannot restore %s (%s: %s); rebuilding", path, type(exc).__name__, exc)
    obj = build()
    try:
        params, arrays = dump(obj)
        store_entry(path, key, params, arrays)
    except OSError as exc:
        log.warning("disk cache: cannot write %s (%s)", path, exc)
    return obj


# ---- simulated crowds ----------------------------------------------------------------------
def _dump_trajectories(df: pd.DataFrame) -> tuple[dict[str, Any], dict[str, NDArray]]:
    sched = df.attrs.get("schedule", [])
    arrays = {f"col_{c}": df[c].to_numpy() for c in df.columns}
    arrays["schedule_attractor"] = np.array([iv.attractor for iv in sched], dtype=np.int64)
    arrays["schedule_on"] = np.array([iv.on for iv in sched], dtype=float)
    arrays["schedule_off"] = np.array([iv.off for iv in sched], dtype=float)
    attrs = {k: v for k, v in df.attrs.items() if k != "schedule"}
    return {"columns": [str(c) for c in df.columns], "attrs": attrs}, arrays


def _restore_trajectories(params: dict[str, Any], arrays: dict[str, NDArray]) -> pd.DataFrame:
    df = pd.DataFrame({c: arrays[f"col_{c}"] for c in params["columns"]})
    df.attrs.update(params["attrs"])
    df.attrs["schedule"] = [
        ActiveInterval(int(i), float(a), float(b))
        for i, a, b in zip(
            arrays["schedule_attractor"], arrays["schedule_on"], arrays["schedule_off"], strict=True
        )
    ]
    return df


def cached_simulation(
    scenario: Scenario,
    seed: int,
    duration: float | None,
    anomaly: bool,
    layout_seed: int | None,
    build: Callable[[], pd.DataFrame],
) -> pd.DataFrame:
    """The trajectory table of one simulated run, from the disk cache or ``build()``.

    Parameters
    ----------
    scenario : Scenario
    seed : int
        Crowd seed.
    duration : float, optional
        Simulated time (s); ``None`` is the scenario's.
    anomaly : bool
        Anomaly attractors on (evaluated run) or off (regular run).
    layout_seed : int, optional
        Obstacle layout seed; ``None`` is ``seed``.
    build : callable
        ``build() -> DataFrame``: the simulation itself (see
        :func:`~rho_bench.worlds.crowd_sim.simulate`), called on a miss.
    """
    key = {
        "kind": "sim",
        "scenario": scenario_digest(scenario),
        "seed": int(seed),
        "duration_s": float(scenario.duration if duration is None else duration),
        "anomaly": bool(anomaly),
        "layout_seed": int(seed if layout_seed is None else layout_seed),
        "code": code_version(SIM_MODULES),
    }
    return load_or_build("sim", key, build, _dump_trajectories, _restore_trajectories)


# ---- fitted OLMs ---------------------------------------------------------------------------
def cached_olm(
    scenario: Scenario,
    seed: int,
    grid: Grid,
    runs: int,
    duration: float,
    layout_seed: int,
    sigma: float,
    olm: str,
    settings: Mapping[str, Any],
    build: Callable[[], T],
    restore: Callable[[dict[str, Any], dict[str, NDArray]], T],
    fit_code: Sequence[Callable[..., Any]] = (),
) -> T:
    """The OLM's fitted count model for evaluated ``seed``, from the disk cache or ``build()``.

    Parameters
    ----------
    scenario : Scenario
    seed : int
        Evaluated seed (the training seeds follow from it).
    grid : Grid
        The OLM's grid.
    runs : int
        Number of regular training runs.
    duration : float
        Length of each run (s).
    layout_seed : int
        Obstacle layout seed of the training runs.
    sigma : float
        Person kernel (m) of the training counts.
    olm : str
        The OLM kind (:data:`rho_bench.memory_lineup.OLMS` name), part of the key.
    settings : mapping
        JSON-able settings of the model (e.g. FreMEn's ``order``, ``n_periods``), part of the key.
    build : callable
        ``build() -> model``: simulate the training runs and fit, called on a miss.
    restore : callable
        ``restore(params, arrays) -> model``, the inverse of the model's ``to_arrays()`` (no pickle).
    fit_code : sequence of callable
        The functions that do the fit (their source is part of the code version).
    """
    key = {
        "kind": "olm",
        "olm": str(olm),
        "scenario": scenario_digest(scenario),
        "seed": int(seed),
        "grid": {
            "origin": [float(v) for v in grid.origin],
            "cell": float(grid.cell),
            "shape": list(grid.shape),
        },
        "runs": int(runs),
        "duration_s": float(duration),
        "layout_seed": int(layout_seed),
        "sigma_m": float(sigma),
        "settings": json.loads(_canonical(dict(settings))),
        "code": code_version(SIM_MODULES + OLM_MODULES, fit_code),
    }
    return load_or_build("olm", key, build, lambda m: m.to_arrays(), restore)
