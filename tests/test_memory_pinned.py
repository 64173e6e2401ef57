"""The working memory + PPUM numbers are pinned: a fixed-seed sensor sequence gives the same maps.

``tests/reference/memory_steps.json`` was written by this file's :func:`fingerprints` run on main's
code (at 3f360fa, before the memory's sensor-rate work; ``python tests/test_memory_pinned.py --write``
with main's packages on the path); the test demands
the same fingerprints to 1e-9 relative. Each fingerprint of a (ny, nx) map: its sum, its sum of
squares, a seeded random weighting of all cells, and the values of 32 fixed cells plus its 16
largest values (sorted), so any change of a cell beyond the tolerance shows.

Cases: both BPAs of PPUM (plus ageing and the mean balance rule), a PUM, and a field of view that
moves (so cells enter and leave view and the warm-up counter matters), over 25 steps of 0.1 s with
80 walkers of which some leave the view.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from memory import PPUM, PUM, FreMEn, Grid, OfflineMemory, WorkingMemory
from memory.tracker import MultiTargetTracker

REFERENCE = Path(__file__).parent / "reference" / "memory_steps.json"
GRID = Grid((0.0, 0.0), 0.1, (120, 150))  # 15 m wide, 12 m high
STEPS = 25
DT = 0.1
CELLS = np.random.default_rng(99).integers(0, GRID.shape[0] * GRID.shape[1], 32)
WEIGHTS = np.random.default_rng(98).random(GRID.shape)


def _olm() -> OfflineMemory:
    rng = np.random.default_rng(3)
    t = np.arange(48) * 1800.0
    series = (rng.random(GRID.shape) * 0.02)[None] * (1.0 + np.cos(2 * np.pi * t / 86400.0))[:, None, None]
    return OfflineMemory(GRID, FreMEn(order=2, n_periods=8).fit(t, series))


def _memories(olm: OfflineMemory) -> dict[str, object]:
    def wm() -> WorkingMemory:
        return WorkingMemory(GRID, MultiTargetTracker(r=0.05, q=0.5, birth_hits=3, death_misses=3))

    # "ppum" and "ppum-ageing-mean" are the keys of the reference file, written when memory "ppum"
    # was the shared-normaliser reading: they pin that reading (normaliser="shared"), which keeps its
    # numbers exactly; the printed reading (eq. 14 per source) is ``ppum-own`` below, checked against
    # eq. 14 + 26 + 30 recomputed from its stored evidence.
    return {
        "ppum": PPUM(olm, normaliser="shared", working_memory=wm()),
        "ppum-occupancy": PPUM(olm, mode="occupancy", working_memory=wm()),
        "ppum-peak": PPUM(olm, mode="peak", working_memory=wm()),
        "ppum-ageing-mean": PPUM(
            olm, ageing_tau=0.5, balance_rule="mean", normaliser="shared", working_memory=wm()
        ),
        "pum": PUM(olm, tau=1.0, working_memory=wm()),
    }


def _print(a: np.ndarray) -> dict[str, object]:
    flat = a.ravel()
    return {
        "sum": float(flat.sum()),
        "sumsq": float(np.dot(flat, flat)),
        "weighted": float(np.dot(WEIGHTS.ravel(), flat)),
        "cells": flat[CELLS].tolist(),
        "top": np.sort(flat)[-16:].tolist(),
    }


def fingerprints() -> dict[str, list[dict[str, object]]]:
    """Fingerprints of every memory's estimate, WM counts and evidence after each step."""
    rng = np.random.default_rng(7)
    c = rng.uniform(2.0, 13.0, (80, 2)) * [1.0, 0.8]
    r = rng.uniform(1.0, 2.0, 80)
    w = rng.uniform(0.8, 1.2, 80) / r * rng.choice([-1.0, 1.0], 80)
    p0 = rng.uniform(0, 2 * np.pi, 80)
    noise = np.random.default_rng(8)
    mems = _memories(_olm())
    out: dict[str, list[dict[str, object]]] = {name: [] for name in mems}
    yy, xx = np.mgrid[0 : GRID.shape[0], 0 : GRID.shape[1]]
    for k in range(STEPS):
        t = 1000.0 + k * DT
        a = w * t + p0
        z = np.clip(c + r[:, None] * np.stack([np.cos(a), np.sin(a)], axis=1), 0.01, 11.99)
        z = np.clip(z + noise.normal(0.0, 0.05, z.shape), [0.01, 0.01], [14.99, 11.99])
        fov = xx < 40 + 4 * k  # the view sweeps right: cells enter it
        if k >= 20:
            fov = fov & (yy < 90)  # and some leave it
        for name, mem in mems.items():
            mem.observe(z, fov, t)
            q = t + 0.05
            est = mem.estimate(q)
            out[name].append(
                {
                    "estimate": _print(est.values),
                    "wm_counts": _print(mem.wm.counts),
                    "ev_counts": _print(mem.ev_counts),
                    "tracks": len(mem.wm.tracks),
                }
            )
    return out


def _close(a: object, b: object, path: str) -> None:
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), path
        for key in a:
            _close(a[key], b[key], f"{path}.{key}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _close(x, y, f"{path}[{i}]")
    elif isinstance(a, float):
        assert b == pytest.approx(a, rel=1e-9, abs=1e-300), path
    else:
        assert a == b, path


@pytest.mark.skipif(not REFERENCE.exists(), reason="no reference fingerprints written")
def test_memory_maps_match_the_pinned_fingerprints():
    ref = json.loads(REFERENCE.read_text())
    got = json.loads(json.dumps(fingerprints()))
    assert ref.keys() == got.keys()
    for name in ref:
        assert any(step["tracks"] > 30 for step in ref[name]), "the case must track people"
        _close(ref[name], got[name], name)


@pytest.mark.skipif(not REFERENCE.exists(), reason="no reference fingerprints written")
@pytest.mark.parametrize("numba", ["", "1"])
def test_numpy_and_compiled_paths_both_match(numba, tmp_path):
    """The numpy path (the default) and the compiled one (``RHO_BENCH_NUMBA=1``), in fresh
    processes (the choice is made once per process)."""
    import importlib.util
    import os
    import subprocess

    if numba and importlib.util.find_spec("numba") is None:
        pytest.skip("numba is not installed (the optional 'fast' extra)")
    out = tmp_path / "fp.json"
    env = {**os.environ, "RHO_BENCH_NUMBA": numba}
    code = (
        "import json, sys; sys.path.insert(0, sys.argv[1]); import test_memory_pinned as m; "
        "from memory import _kernels; "
        "open(sys.argv[2], 'w').write(json.dumps({'fp': m.fingerprints(), 'compiled': _kernels.available()}))"
    )
    subprocess.run([sys.executable, "-c", code, str(Path(__file__).parent), str(out)], env=env, check=True)
    got = json.loads(out.read_text())
    assert got["compiled"] is bool(numba)
    ref = json.loads(REFERENCE.read_text())
    for name in ref:
        _close(ref[name], got["fp"][name], name)


if __name__ == "__main__":
    if "--write" in sys.argv:
        REFERENCE.write_text(json.dumps(fingerprints(), indent=None, separators=(",", ":")) + "\n")
        print(f"wrote {REFERENCE}")
