"""What a sweep cost: the record :func:`rho_bench.experiments.runner.run_experiment` writes per sweep.

Layout in a store directory::

    DIR/meta/<experiment>.json                  the experiment's last sweep (the report's commands)
    DIR/meta/sweeps/<experiment>--<id>.json     every sweep, one file each, never overwritten

A record holds the command, executor and workers, start / end (epoch s and UTC text), wall seconds,
runs executed / already stored / failed, the load average (1, 5, 15 min) at start and end
(``os.getloadavg``), the code commit, and the state of the on-disk cache (:func:`cache_census`):
the files of each kind (``sim``, ``olm``, ``rec``, ``qp-c``, ...) at start and at end.

Cache hits and misses are inferred from what the sweep wrote, not counted at each look-up: the worlds
cache's own module is part of its entries' code version (:data:`rho_bench.worlds.disk_cache.SIM_MODULES`),
so a counter added there would miss every stored world. Files present at start > 0 means the sweep
did not start from an empty cache; files written meanwhile are entries built (misses stored), by this
sweep or by anything else sharing the folder. A record stored before these fields existed (a
*legacy* record) lacks them and the report says "not recorded".
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

__all__ = [
    "SWEEPS_DIR",
    "cache_census",
    "load_average",
    "utc_text",
    "sweep_id",
    "sweep_path",
    "write_sweep",
    "read_sweeps",
]

#: Sub-folder of ``DIR/meta`` holding one record per sweep.
SWEEPS_DIR = "sweeps"


def cache_census(root: Path | None) -> dict[str, int] | None:
    """Files per kind (top-level sub-folder) of the cache folder ``root``; ``None`` if caching is off.

    Temporary files (names starting with ``.``) are not counted; a missing folder is an empty cache.
    """
    if root is None:
        return None
    out: dict[str, int] = {}
    try:
        kinds = sorted(p for p in Path(root).iterdir() if p.is_dir())
    except OSError:
        return {}
    for kind in kinds:
        n = 0
        for _, dirs, files in os.walk(kind):
            dirs[:] = [d for d in dirs if not d.startswith(".")]
            n += sum(1 for f in files if not f.startswith("."))
        out[kind.name] = n
    return out


def load_average() -> list[float] | None:
    """The machine's 1, 5 and 15 minute load averages (``None`` where the OS has none)."""
    try:
        return [round(v, 2) for v in os.getloadavg()]
    except (OSError, AttributeError):
        return None


def utc_text(epoch_s: float) -> str:
    """``2026-12-18T17:53:28Z`` for an epoch time (s)."""
    return _dt.datetime.fromtimestamp(float(epoch_s), _dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


def sweep_id(record: dict[str, Any]) -> str:
    """The record's ``sweep_id``, else (a legacy record) one made of its experiment, start and command."""
    sid = record.get("sweep_id")
    if isinstance(sid, str) and sid:
        return sid
    text = f"{record.get('experiment')}|{record.get('started_at')}|{record.get('command')}"
    return "legacy-" + hashlib.sha1(text.encode("utf-8")).hexdigest()[:12]


def _write_json(path: Path, data: dict[str, Any]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.parent / f".{path.name}.tmp"
    tmp.write_text(json.dumps(data, indent=1, sort_keys=True), encoding="utf-8")
    os.replace(tmp, path)


def sweep_path(store_root: Path, record: dict[str, Any]) -> Path:
    """Where the record of one sweep lives: ``meta/sweeps/<experiment>--<id>.json``."""
    return Path(store_root) / "meta" / SWEEPS_DIR / f"{record.get('experiment')}--{sweep_id(record)}.json"


def write_sweep(store_root: Path, record: dict[str, Any], last: bool = True) -> None:
    """Store one sweep's record (atomically) under ``meta/sweeps/``; with ``last`` also as the
    experiment's ``meta/<experiment>.json`` (unless that file holds a later sweep)."""
    record = {**record, "sweep_id": sweep_id(record)}
    _write_json(sweep_path(store_root, record), record)
    if last:
        target = Path(store_root) / "meta" / f"{record['experiment']}.json"
        old = _read(target)
        if old is None or float(old.get("finished_at") or 0) <= float(record.get("finished_at") or 0):
            _write_json(target, record)


def _read(path: Path) -> dict[str, Any] | None:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) and data.get("experiment") else None


def read_sweeps(store_root: Path | None) -> list[dict[str, Any]]:
    """Every sweep recorded in a store: ``meta/sweeps/*.json`` and the ``meta/<experiment>.json``
    files (legacy stores have only these), one per ``sweep_id``, in the order they started."""
    if store_root is None:
        return []
    meta = Path(store_root) / "meta"
    files: Iterable[Path] = [*sorted((meta / SWEEPS_DIR).glob("*.json")), *sorted(meta.glob("*.json"))]
    seen: dict[str, dict[str, Any]] = {}
    for p in files:
        rec = _read(p)
        if rec is not None:
            seen.setdefault(sweep_id(rec), {**rec, "sweep_id": sweep_id(rec)})
    return sorted(seen.values(), key=lambda r: (float(r.get("started_at") or 0), str(r.get("experiment"))))
