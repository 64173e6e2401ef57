"""Compiled per-cell loops of the memory's sensor-rate path: C by default, numba opt-in, numpy otherwise.

Each sensor step of a PPUM passes over every cell of the grid a dozen times in numpy (the OLM's
FreMEn prediction, the evidence store, the fusion) and runs small batched 4 × 4 products for the
Kalman filters; each pass is cheap but they add up to several times the truncated rasterisation
of the tracks. The loops here do each of those jobs in one pass. They compute the same operations
in the same order as the numpy code they replace (no fast-math, no reassociation), so their results
are the same floats, except for sums over the cells (sequential here, pairwise in numpy) and the
Kalman gain (a closed-form 2 × 2 inverse here, an LU solve in numpy): last-bit differences
(``tests/test_memory_pinned.py`` holds both paths to 1e-9 relative).

:func:`kernels` is what every caller asks: the numba loops when opted in (``RHO_BENCH_NUMBA=1`` and
numba installed, the ``fast`` extra), else the same loops in C (:mod:`memory._ckernels`: the default
where a C compiler works; ``RHO_BENCH_MEMORY_KERNELS=numpy`` pins numpy), else None (numpy).
Numba measured here (2 cores, load average ~7.5 from other work; ``tests/benchmarks/test_bench_memory.py``,
group ``memory-wm-ppum``, best of 300 rounds): one PPUM sensor step for 100 people on 200 × 200 cells
took 1.15 ms with the loops against 1.70 ms without (the truncated rasterisation alone: 0.17 ms),
but a process pays ~0.7-0.9 s to import numba and ~1-1.5 s more to set up and load the cached
machine code: it pays off only after several thousand sensor steps in one process (a long
sweep's worker), never for one ``rho-bench plan`` call; hence opt-in. The C library costs a
compile once per machine (cached) and a ``dlopen`` per process.
Numba's compiled code is cached on disk next to this file (numba's ``cache=True``).
"""

from __future__ import annotations

import os
from typing import Any

from memory import _ckernels

__all__ = ["available", "kernels"]

_KERNELS: Any = None
_TRIED = False


def available() -> bool:
    """Whether the numba loops are in use (imports numba on the first call)."""
    return _numba() is not None


def kernels() -> Any:
    """The compiled loops the callers use: numba's (opted in), else the C ones
    (:func:`memory._ckernels.loops`), else None (numpy)."""
    k = _numba()
    return k if k is not None else _ckernels.loops()


def _numba() -> Any:
    """The namespace of numba loops, or None (``RHO_BENCH_NUMBA`` unset or not 1, or no numba);
    decided once per process."""
    global _KERNELS, _TRIED
    if not _TRIED:
        _TRIED = True
        if os.environ.get("RHO_BENCH_NUMBA", "") == "1":
            try:
                _KERNELS = _build()
            except ImportError:
                _KERNELS = None
    return _KERNELS


def _build() -> Any:
    import numba as nb
    import numpy as np

    jit = nb.njit(cache=True, nogil=True, fastmath=False, boundscheck=False, error_model="numpy")

    class _K:
        pass

    k = _K()
    for name, fn in {**_grid_loops(jit, np), **_kalman_loops(jit, np)}.items():
        setattr(k, name, fn)
    k.np = np
    return k


def _grid_loops(jit: Any, np: Any) -> dict[str, Any]:
    """The per-cell loops (FreMEn prediction, evidence store, OLM mass), compiled with ``jit``."""

    @jit
    def fremen_predict(mu, ac, as_, idx, cw, sw, out):  # pragma: no cover - compiled
        """out = max(μ + Σ_i ac_i cos(ω_{idx_i} t) + as_i sin(ω_{idx_i} t), 0), terms in order
        (component by component over all cells, as the numpy code)."""
        n = mu.shape[0]
        for c in range(n):
            out[c] = mu[c]
        for i in range(idx.shape[0]):
            a, b, ix = ac[i], as_[i], idx[i]
            for c in range(n):
                k = ix[c]
                out[c] = out[c] + a[c] * cw[k]
                out[c] = out[c] + b[c] * sw[k]
        for c in range(n):
            if not out[c] > 0.0:  # np.maximum(v, 0) (v is never NaN: finite inputs)
                out[c] = 0.0

    @jit
    def store(fov, in_view, warm_up, seen, ev_counts, counts, ev_t, t, ev_w, w, wf_seen, unseen_f, nz):
        """One sensor step's evidence (see ``memory.crowd_memory._Observing._store`` and
        ``PPUM._store_extra``/``_refresh``); returns how many entries of ``nz`` it filled."""
        n_nz = 0
        for c in range(fov.shape[0]):
            if fov[c]:
                in_view[c] += 1
                if in_view[c] >= warm_up:
                    seen[c] = True
                    ev_counts[c] = counts[c]
                    ev_t[c] = t
                    ev_w[c] = w
            else:
                in_view[c] = 0
            if seen[c]:
                wf_seen[c] = 1.0 - ev_w[c]
                unseen_f[c] = 0.0
            else:
                wf_seen[c] = (1.0 - ev_w[c]) * 0.0
                unseen_f[c] = 1.0
            if ev_counts[c] > 0.0:
                nz[n_nz] = c
                n_nz += 1
        return n_nz

    @jit
    def olm_mass(c_f, inv_n, c_c, occupancy, wf_seen, unseen_f, out):  # pragma: no cover - compiled
        """PPUM.estimate's full-grid pass: m_f = c_f / n_ref (normalised BPA) or c_f / (c_f + c_c)
        (occupancy BPA); out = m_f · unseen; returns Σ wf_seen · m_f (sequential sum)."""
        acc = 0.0
        for c in range(c_f.shape[0]):
            if occupancy:
                m = c_f[c] / (c_f[c] + c_c)
            else:
                m = c_f[c] * inv_n
            acc += wf_seen[c] * m
            out[c] = m * unseen_f[c]
        return acc

    return {"fremen_predict": fremen_predict, "store": store, "olm_mass": olm_mass}


def _kalman_loops(jit: Any, np: Any) -> dict[str, Any]:
    """The per-track 4 × 4 Kalman loops (prediction, Joseph-form update), compiled with ``jit``."""

    @jit
    def kalman_predict(x, p, f, qm, x2, p2):  # pragma: no cover - compiled
        """x2 = x Fᵀ, p2 = F P Fᵀ + Q per track (n, 4) / (n, 4, 4)."""
        fp = np.empty((4, 4))
        for t in range(x.shape[0]):
            for i in range(4):
                acc = 0.0
                for k in range(4):
                    acc += x[t, k] * f[i, k]
                x2[t, i] = acc
                for j in range(4):
                    acc = 0.0
                    for k in range(4):
                        acc += f[i, k] * p[t, k, j]
                    fp[i, j] = acc
            for i in range(4):
                for j in range(4):
                    acc = 0.0
                    for k in range(4):
                        acc += fp[i, k] * f[j, k]
                    p2[t, i, j] = acc + qm[i, j]

    @jit
    def kalman_update(x, p, z, r2, x2, p2):  # pragma: no cover - compiled
        """Joseph-form position update per track (see ``memory.kalman._update``)."""
        kg = np.empty((4, 2))
        ikh = np.empty((4, 4))
        tmp = np.empty((4, 4))
        for t in range(x.shape[0]):
            s00 = p[t, 0, 0] + r2
            s01 = p[t, 0, 1]
            s10 = p[t, 1, 0]
            s11 = p[t, 1, 1] + r2
            det = s00 * s11 - s01 * s10
            i00, i01, i10, i11 = s11 / det, -s01 / det, -s10 / det, s00 / det
            for i in range(4):  # K = P Hᵀ S⁻¹ (P symmetric)
                kg[i, 0] = p[t, i, 0] * i00 + p[t, i, 1] * i10
                kg[i, 1] = p[t, i, 0] * i01 + p[t, i, 1] * i11
            e0 = z[t, 0] - x[t, 0]
            e1 = z[t, 1] - x[t, 1]
            for i in range(4):
                x2[t, i] = x[t, i] + (kg[i, 0] * e0 + kg[i, 1] * e1)
                for j in range(4):
                    ikh[i, j] = (1.0 if i == j else 0.0) - (kg[i, j] if j < 2 else 0.0)
            for i in range(4):
                for j in range(4):
                    acc = 0.0
                    for k in range(4):
                        acc += ikh[i, k] * p[t, k, j]
                    tmp[i, j] = acc
            for i in range(4):
                for j in range(4):
                    acc = 0.0
                    for k in range(4):
                        acc += tmp[i, k] * ikh[j, k]
                    p2[t, i, j] = acc + r2 * (kg[i, 0] * kg[j, 0] + kg[i, 1] * kg[j, 1])
            for i in range(4):
                for j in range(i + 1, 4):
                    v = 0.5 * (p2[t, i, j] + p2[t, j, i])
                    p2[t, i, j] = v
                    p2[t, j, i] = v
                p2[t, i, i] = 0.5 * (p2[t, i, i] + p2[t, i, i])

    return {"kalman_predict": kalman_predict, "kalman_update": kalman_update}
