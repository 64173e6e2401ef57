"""The memory's sensor-rate loops in C (``_kernels.c``, beside this file): the default where C compiles.

The same loops as the numba ones of :mod:`memory._kernels` (FreMEn's prediction, the evidence store,
the OLM's mass pass, the Kalman prediction and update), each one pass in C instead of a dozen numpy
passes, and the tracker's association (gating, the matching cascade and the assignment, the same
pairs as the numpy + ``scipy.optimize.linear_sum_assignment`` code; C only, numba has none),
compiled once by :func:`memory.c_compiler.shared_library` (cached in ``<cache>/memory-c`` by a hash
of the source, the compiler and :data:`FLAGS`) and called through :mod:`ctypes`. No fast-math and no
FMA contraction: the results are the numpy code's floats except for the sums over the cells
(sequential here) and the last bits of the Kalman gain (``tests/test_memory_pinned.py`` holds the
maps to the pinned fingerprints at 1e-9 relative, ``tests/test_memory_c_kernels.py`` the numpy twin
to this form). :func:`loops` exposes them with the numba loops' signatures, so each caller has one
compiled branch. ``RHO_BENCH_MEMORY_KERNELS=numpy`` pins the numpy form (as ``RHO_BENCH_QP_KERNELS``
does for the sequential QP); ``RHO_BENCH_NUMBA=1`` still selects the numba loops instead.
"""

from __future__ import annotations

import ctypes
import os
import weakref
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from memory.c_compiler import load_compiled

__all__ = ["ENV_KERNELS", "FLAGS", "enabled_by_env", "load_library", "loops"]

#: Environment variable that pins the numpy form (``numpy``, ``0``, ``off``, ``false``, ``no``).
ENV_KERNELS = "RHO_BENCH_MEMORY_KERNELS"
#: Compiler flags (part of the cache key): no fast-math, no FMA contraction.
FLAGS: tuple[str, ...] = ("-O2", "-fno-fast-math", "-ffp-contract=off")
_SOURCE = Path(__file__).with_name("_kernels.c")
_OFF = {"numpy", "0", "off", "false", "no"}


def enabled_by_env() -> bool:
    """False if :data:`ENV_KERNELS` asks for the numpy form."""
    return os.environ.get(ENV_KERNELS, "").strip().lower() not in _OFF


@lru_cache(maxsize=1)
def load_library() -> tuple[ctypes.CDLL | None, str]:
    """The compiled loops (built on first use, then from the cache) and a description, or None and
    why not (no compiler, or the compile failed)."""
    lib, form = load_compiled(_SOURCE.read_text(), "memory_kernels", FLAGS, "memory-c")
    if lib is None:
        return None, form
    P, L, D = ctypes.c_void_p, ctypes.c_int64, ctypes.c_double
    lib.fremen_predict.restype = None
    lib.fremen_predict.argtypes = [P, P, P, P, L, L, P, P, P]
    lib.store.restype = L
    lib.store.argtypes = [P, P, L, P, P, P, P, D, P, D, P, P, P, L]
    lib.store_mass.restype = None
    lib.store_mass.argtypes = [P, P, L, P, D, P, L]
    lib.olm_mass.restype = D
    lib.olm_mass.argtypes = [P, D, D, L, P, P, P, L]
    lib.kalman_predict.restype = None
    lib.kalman_predict.argtypes = [P, P, P, P, P, P, L]
    lib.kalman_update.restype = None
    lib.kalman_update.argtypes = [P, P, P, D, P, P, L]
    lib.associate.restype = L
    lib.associate.argtypes = [P, P, P, L, P, L, D, D, P, P]
    lib.tracker_step.restype = L
    lib.tracker_step.argtypes = [P, P, P, P, P, P, L, P, L, L, P, P, D, D, L, L, D, D, L] + [P] * 7
    return lib, form


#: id(array) → (weak reference, data address): reading an address costs microseconds per array (an
#: ``__array_interface__`` dict), so the buffers a caller passes every step (PPUM's per-cell evidence,
#: kept as the same flat arrays) are looked up once; the weak reference makes a reused id miss.
_ADDRESSES: dict[int, tuple[weakref.ref, int]] = {}
#: Size at which the dead entries are dropped; doubled past the live ones after each sweep, so a
#: caller keeping many live buffers (34 memories × 6 maps in a Case 1 line-up) does not sweep the
#: whole table on every call.
_SWEEP_AT = [256]


def _ptr(a: np.ndarray) -> int:
    """The data address of a C-contiguous array of the kernel's dtype (the callers' own buffers)."""
    hit = _ADDRESSES.get(id(a))
    if hit is not None and hit[0]() is a:
        return hit[1]
    if not a.flags.c_contiguous:
        raise ValueError("memory kernels: array is not C-contiguous")
    address = a.__array_interface__["data"][0]
    if len(_ADDRESSES) > _SWEEP_AT[0]:  # dead entries of short-lived arrays
        for key in [k for k, (ref, _) in _ADDRESSES.items() if ref() is None]:
            del _ADDRESSES[key]
        _SWEEP_AT[0] = max(256, 2 * len(_ADDRESSES))
    _ADDRESSES[id(a)] = (weakref.ref(a), address)
    return address


def _addr(a: np.ndarray) -> int:
    """The data address of an array made by the caller just now (C-contiguous, not worth caching)."""
    return a.__array_interface__["data"][0]


class _CLoops:
    """The C loops behind the numba loops' signatures (:mod:`memory._kernels`)."""

    def __init__(self, lib: ctypes.CDLL, form: str) -> None:
        self._lib = lib
        self.form = form

    def fremen_predict(self, mu, ac, as_, idx, cw, sw, out) -> None:
        cw = np.ascontiguousarray(cw, dtype=float)
        sw = np.ascontiguousarray(sw, dtype=float)
        self._lib.fremen_predict(
            _ptr(mu), _ptr(ac), _ptr(as_), _ptr(idx), idx.shape[0], mu.shape[0], _ptr(cw), _ptr(sw), _ptr(out)
        )

    def store(self, fov, in_view, warm_up, seen, ev_counts, counts, ev_t, t, ev_w, w, wf_seen, unseen_f, nz):
        return int(
            self._lib.store(
                _ptr(fov), _ptr(in_view), int(warm_up), _ptr(seen), _ptr(ev_counts), _ptr(counts),
                _ptr(ev_t), float(t), _ptr(ev_w), float(w), _ptr(wf_seen), _ptr(unseen_f), _ptr(nz),
                fov.shape[0],
            )
        )  # fmt: skip

    def store_mass(self, fov, in_view, warm_up, counts, total, ev_mass) -> None:
        """ev_mass = counts / total (0 if total <= 0) on the cells in view ``warm_up`` scans in a row."""
        self._lib.store_mass(
            _ptr(fov), _ptr(in_view), int(warm_up), _ptr(counts), float(total), _ptr(ev_mass), fov.shape[0]
        )

    def olm_mass(self, c_f, inv_n, c_c, occupancy, wf_seen, unseen_f, out) -> float:
        return float(
            self._lib.olm_mass(
                _ptr(c_f), float(inv_n), float(c_c), int(bool(occupancy)), _ptr(wf_seen), _ptr(unseen_f),
                _ptr(out), c_f.shape[0],
            )
        )  # fmt: skip

    def kalman_predict(self, x, p, f, qm, x2, p2) -> None:
        f = np.ascontiguousarray(f, dtype=float)
        qm = np.ascontiguousarray(qm, dtype=float)
        self._lib.kalman_predict(_ptr(x), _ptr(p), _ptr(f), _ptr(qm), _ptr(x2), _ptr(p2), x.shape[0])

    def kalman_update(self, x, p, z, r2, x2, p2) -> None:
        self._lib.kalman_update(_ptr(x), _ptr(p), _ptr(z), float(r2), _ptr(x2), _ptr(p2), x.shape[0])

    def associate(self, x, p, confirmed, z, r2, gate) -> tuple[np.ndarray, np.ndarray]:
        """The tracker's gated, cascaded assignment (``memory.tracker._associate_numpy``): matched
        (tracks, detections), int64 arrays of one length. x (n, 4), p (n, 4, 4) C-contiguous float64."""
        n, m = x.shape[0], z.shape[0]
        z = np.ascontiguousarray(z, dtype=float)
        conf = np.ascontiguousarray(confirmed, dtype=np.uint8)
        mt = np.empty(min(n, m), np.int64)
        md = np.empty(min(n, m), np.int64)
        k = int(
            self._lib.associate(
                _ptr(x), _ptr(p), _ptr(conf), n, _ptr(z), m, float(r2), float(gate), _ptr(mt), _ptr(md)
            )
        )
        if k < 0:
            raise MemoryError("memory kernels: the tracker's association ran out of memory")
        return mt[:k], md[:k]

    def tracker_step(self, tr, z, f, qm) -> int:
        """One :meth:`memory.MultiTargetTracker.step` after its checks, on the tracker ``tr``'s arrays
        (replaced by the step's; its ``_next_id`` advanced): predict with ``f``, ``qm`` (4, 4) unless
        they are None, associate, update, count, confirm, drop the dead, give births. Returns the
        number of tracks."""
        n, m = tr.x.shape[0], z.shape[0]
        z = np.ascontiguousarray(z, dtype=float)
        cap = n + m
        x2, p2 = np.empty((cap, 4)), np.empty((cap, 4, 4))
        ids2, hits2, misses2 = np.empty(cap, np.int64), np.empty(cap, np.int64), np.empty(cap, np.int64)
        conf2 = np.empty(cap, bool)
        born = np.zeros(1, np.int64)
        predict = f is not None
        if predict:
            f = np.ascontiguousarray(f, dtype=float)
            qm = np.ascontiguousarray(qm, dtype=float)
        n2 = int(
            self._lib.tracker_step(
                _ptr(tr.x), _ptr(tr.P), _ptr(tr.ids), _ptr(tr.hits), _ptr(tr.misses), _ptr(tr.confirmed), n,
                _ptr(z), m, int(predict), _addr(f) if predict else None, _addr(qm) if predict else None,
                float(tr.r * tr.r), float(tr.gate), int(tr.birth_hits), int(tr.death_misses),
                float(tr.r**2), float(tr.velocity_std**2), int(tr._next_id),
                _addr(x2), _addr(p2), _addr(ids2), _addr(hits2), _addr(misses2), _addr(conf2), _addr(born),
            )
        )  # fmt: skip
        if n2 < 0:
            raise MemoryError("memory kernels: the tracker's step ran out of memory")
        tr.x, tr.P, tr.ids = x2[:n2], p2[:n2], ids2[:n2]
        tr.hits, tr.misses, tr.confirmed = hits2[:n2], misses2[:n2], conf2[:n2]
        tr._next_id += int(born[0])
        return n2


@lru_cache(maxsize=1)
def _c_loops() -> Any:
    lib, form = load_library()
    return None if lib is None else _CLoops(lib, form)


def loops() -> Any:
    """The C loops (numba's signatures), or None: pinned to numpy by :data:`ENV_KERNELS`, or no
    compiler (the library is built or loaded once per process; the environment is read per call)."""
    return _c_loops() if enabled_by_env() else None
