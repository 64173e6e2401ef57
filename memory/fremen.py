"""FreMEn (Frequency Map Enhancement) per cell, vectorised over cells.

A cell's count series s(t) is modelled as its mean plus the ``order`` strongest of a set of
candidate periodic components (Krajník et al.):

    ŝ(t) = max(0, μ + Σ_k a_k cos(2π t / T_k − φ_k)),

with candidate periods T_max / i, i = 1 … ``n_periods``. For each candidate the spectral
projection of the centred series is taken,

    C = mean((s − μ) cos ωt),  S = mean((s − μ) sin ωt),  ω = 2π / T,

so a = 2√(C² + S²) (the component's amplitude, in counts; the DESIGN's "2A" with A = |γ|) and
φ = atan2(S, C) (rad, with respect to t = 0). Each cell keeps its own ``order`` largest amplitudes.
``order = 0`` gives the constant per-cell mean model.

The fit is two matrix products, ``(n_periods, T) @ (T, cells)``; a float32 series is fitted in
float32 (the phase matrix itself is computed in float64 first, so large Unix times stay exact).

Size limits: ``n_periods`` <= :data:`MAX_PERIODS`; :meth:`FreMEn.fit` and :meth:`FreMEn.predict`
refuse inputs whose intermediates (``(1 + 2 n_periods) × max(T, cells)``, ``len(t) × cells``) would
exceed :data:`memory._checks.MAX_ARRAY_ELEMENTS` elements.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from memory import _checks as ck
from memory import _kernels

__all__ = ["FreMEn", "MAX_PERIODS"]

MAX_PERIODS = 10_000
"""Largest number of candidate periods ``n_periods`` of a :class:`FreMEn`."""


class FreMEn:
    """Per-cell FreMEn model.

    Parameters
    ----------
    order : int
        k, the number of periodic components kept per cell, 0 <= k <= ``n_periods``. Default 2.
    n_periods : int
        Number of candidate periods T_max / i, i = 1 … n_periods, >= 1. Default 24.
    t_max : float, optional
        Longest candidate period (s), > 0. Default: the span the series covers (last − first time
        stamp plus one median step).

    Attributes (after :meth:`fit`)
    ------------------------------
    mean : ndarray, shape (ny, nx)
        μ per cell (counts).
    periods, amplitudes, phases : ndarray, shape (order, ny, nx)
        T_k (s), a_k (counts) and φ_k (rad) of each cell's components, strongest first.
    candidate_periods : ndarray, shape (n_periods,)
        The candidates T_max / i (s).
    """

    def __init__(self, order: int = 2, n_periods: int = 24, t_max: float | None = None) -> None:
        n_periods = ck.integer(n_periods, "n_periods", ge=1, le=MAX_PERIODS)
        self.order = ck.integer(order, "order", ge=0, le=n_periods)
        self.n_periods = n_periods
        self.t_max = None if t_max is None else ck.scalar(t_max, "t_max", "s, the longest period", gt=0.0)
        self.mean: NDArray | None = None

    # ------------------------------------------------------------------------------------
    def fit(self, times: ArrayLike, counts: ArrayLike) -> FreMEn:
        """Fit every cell's model.

        Parameters
        ----------
        times : array_like, shape (T,)
            Time stamps (s), finite and strictly increasing, T >= 2.
        counts : array_like, shape (T, ny, nx)
            Counts (people per cell, or any non-negative quantity) at each time. float32 input is
            fitted in float32.

        Returns
        -------
        FreMEn
            ``self``.
        """
        t = ck.float_array(times, "times").reshape(-1)
        c = (
            counts
            if isinstance(counts, np.ndarray) and counts.dtype == np.float32
            else ck.float_array(counts, "counts")
        )
        if t.shape[0] < 2:
            raise ValueError(f"times: need at least 2 time stamps, got {t.shape[0]}")
        if not np.isfinite(t).all() or np.any(np.diff(t) <= 0):
            raise ValueError("times: must be finite and strictly increasing (s)")
        if c.ndim != 3 or c.shape[0] != t.shape[0] or c.shape[1] == 0 or c.shape[2] == 0:
            raise ValueError(
                f"counts: expected shape (T={t.shape[0]}, ny, nx) with ny, nx >= 1, got {c.shape}"
            )
        n_t, ny, nx = c.shape
        rows = 1 + 2 * (self.n_periods if self.order else 0)
        ck.max_elements(float(rows) * max(n_t, ny * nx), "counts", f"a fit with {rows - 1} period terms")
        s = c.reshape(n_t, ny * nx)
        t_max = self.t_max if self.t_max is not None else float(t[-1] - t[0] + np.median(np.diff(t)))
        if not np.isfinite(t_max):
            raise ValueError(f"times: their span overflows (first {t[0]:g} s, last {t[-1]:g} s)")
        cand = t_max / np.arange(1, self.n_periods + 1)
        self.candidate_periods = cand
        self.shape = (ny, nx)
        k = self.order
        n_p = self.n_periods if k else 0
        # One pass over the series: rows [1, cos ω_i t, sin ω_i t] @ s. The phase matrix is built in
        # float64 (exact for Unix-sized t) and only then cast to the series' dtype.
        ang = (2.0 * np.pi / cand[:n_p])[:, None] * t[None, :]
        basis = np.vstack([np.ones((1, n_t)), np.cos(ang), np.sin(ang)])
        proj = (basis.astype(s.dtype) @ s).astype(float) / n_t  # (1 + 2P, cells)
        mu = proj[0]
        if not np.all(np.isfinite(mu)):
            raise ValueError("counts: must be finite (NaN or infinity found)")
        lo = float(s.min())
        if lo < 0:
            raise ValueError(f"counts: must be >= 0 (minimum found {lo:.6g})")
        self.mean = mu.reshape(ny, nx)
        if k == 0:
            self._idx = np.zeros((0, ny * nx), np.int64)
            self._amp = np.zeros((0, ny * nx))
            self._phase = np.zeros((0, ny * nx))
        else:
            basis_mean = basis.mean(axis=1)
            cs = proj[1 : 1 + n_p] - basis_mean[1 : 1 + n_p, None] * mu[None, :]
            sn = proj[1 + n_p :] - basis_mean[1 + n_p :, None] * mu[None, :]
            amp = 2.0 * np.hypot(cs, sn)  # (P, cells)
            if k < n_p:
                idx = np.argpartition(-amp, k - 1, axis=0)[:k]
            else:
                idx = np.broadcast_to(np.arange(k)[:, None], amp.shape).copy()
            a_sel = np.take_along_axis(amp, idx, axis=0)
            order = np.argsort(-a_sel, axis=0, kind="stable")
            idx = np.take_along_axis(idx, order, axis=0)
            self._amp = np.take_along_axis(amp, idx, axis=0)
            self._phase = np.arctan2(np.take_along_axis(sn, idx, axis=0), np.take_along_axis(cs, idx, axis=0))
            self._idx = idx
        self._omega_cand = 2.0 * np.pi / cand
        self._const = None  # _constant_components, found on first use
        self._sums = None  # _grid_sums, found on first use
        # a cos(ωt − φ) = (a cos φ) cos ωt + (a sin φ) sin ωt: cos ωt and sin ωt are needed only for the
        # n_periods candidates, then gathered per cell.
        self._ac = self._amp * np.cos(self._phase)
        self._as = self._amp * np.sin(self._phase)
        return self

    # The fitted state as plain arrays (for the on-disk cache of rho_bench.worlds.disk_cache).
    _STATE = ("mean", "candidate_periods", "_idx", "_amp", "_phase", "_omega_cand", "_ac", "_as")

    def to_arrays(self) -> tuple[dict, dict[str, NDArray]]:
        """The fitted model as ``(params, arrays)``: JSON-able settings and its state arrays.

        :meth:`from_arrays` rebuilds a model whose :meth:`predict` is bit-identical.
        """
        self._check_fitted()
        params = {"order": self.order, "n_periods": self.n_periods, "t_max": self.t_max}
        params["shape"] = list(self.shape)
        return params, {name.lstrip("_"): np.asarray(getattr(self, name)) for name in self._STATE}

    @classmethod
    def from_arrays(cls, params: dict, arrays: dict[str, NDArray]) -> FreMEn:
        """The fitted model stored by :meth:`to_arrays`."""
        model = cls(order=params["order"], n_periods=params["n_periods"], t_max=params["t_max"])
        model.shape = (int(params["shape"][0]), int(params["shape"][1]))
        for name in cls._STATE:
            setattr(model, name, np.asarray(arrays[name.lstrip("_")]))
        return model

    def _compiled_ok(self) -> bool:
        """Whether :meth:`predict` may use the compiled loop: float64 state (a float32 model is
        summed in float32 by the numpy code, which the loop does not copy), contiguous arrays."""
        arrays = (self.mean, self._ac, self._as)
        return all(a.dtype == np.float64 and a.flags.c_contiguous for a in arrays) and (
            self._idx.dtype == np.int64 and self._idx.flags.c_contiguous
        )

    def _check_fitted(self) -> None:
        if self.mean is None:
            raise ValueError("model: call fit(times, counts) before predict or reading the components")

    @property
    def periods(self) -> NDArray[np.float64]:
        self._check_fitted()
        return self.candidate_periods[self._idx].reshape(self.order, *self.shape)

    @property
    def amplitudes(self) -> NDArray[np.float64]:
        self._check_fitted()
        return self._amp.reshape(self.order, *self.shape)

    @property
    def phases(self) -> NDArray[np.float64]:
        self._check_fitted()
        return self._phase.reshape(self.order, *self.shape)

    def predict(self, t: float | ArrayLike) -> NDArray[np.float64]:
        """Predicted counts at time(s) ``t`` (s), clipped at 0.

        Parameters
        ----------
        t : float or array_like of float
            Finite time(s) (s); any shape is read as a flat list of times.

        Returns
        -------
        ndarray
            Shape ``(ny, nx)`` for a scalar ``t``, ``(len(t), ny, nx)`` for an array.
        """
        self._check_fitted()
        tt = np.asarray(ck.scalar(t, "t", "s")) if type(t) is float else ck.float_array(t, "t")
        if not np.isfinite(tt).all():
            raise ValueError("t: must be finite seconds")
        ck.max_elements(float(tt.size) * self.mean.size, "t", "predicting len(t) × cells counts")
        scalar = tt.ndim == 0
        tt = tt.reshape(-1)
        mu = self.mean.reshape(-1)
        out = np.empty((tt.shape[0], mu.shape[0]))
        kern = _kernels.kernels() if self.order and self._compiled_ok() else None
        if kern is not None:  # one compiled pass per time (same operations, same order)
            for j, tj in enumerate(tt):
                ang = self._omega_cand * tj
                kern.fremen_predict(mu, self._ac, self._as, self._idx, np.cos(ang), np.sin(ang), out[j])
            out = out.reshape(tt.shape[0], *self.shape)
            return out[0] if scalar else out
        for j, tj in enumerate(tt):
            self._evaluate(tj, None, out[j])
        out = out.reshape(tt.shape[0], *self.shape)
        return out[0] if scalar else out

    def predict_cells(self, t: float, cells: NDArray[np.intp]) -> NDArray[np.float64]:
        """Predicted counts at one time ``t`` (s) on some cells only: the same numbers as
        ``predict(t).ravel()[cells]``.

        Parameters
        ----------
        t : float
            Finite time (s).
        cells : ndarray of int, shape (k,)
            Flat (row-major) indices of the cells, 0 <= cells < ny · nx.

        Returns
        -------
        ndarray, shape (k,)
        """
        self._check_fitted()
        t = ck.scalar(t, "t", "s")
        out = np.empty(cells.shape[0])
        self._evaluate(t, cells, out)
        return out

    def predict_total(self, t: float) -> tuple[float, float]:
        """Σ over all cells of ``predict(t)`` without predicting every cell: ``(total, bound)``.

        ``total`` is the sum of the *unclipped* predictions, in closed form per candidate frequency
        (Σ μ + Σ_i Σ_k (Σ_{cells picking k} a_c) cos ω_k t + (Σ b_c) sin ω_k t, a few dozen terms);
        the clipped sum lies in ``[total, total + bound]``: a cell's prediction can go negative (and
        be clipped to 0) by at most ``max(0, Σ_i |(a_i, b_i)| − μ)``, plus the rounding of each cell's
        own evaluation (4 ε (μ + Σ_i |(a_i, b_i)|)). The caller decides whether ``bound`` is small
        enough (:meth:`memory.offline.OfflineMemory.total`).
        """
        self._check_fitted()
        t = ck.scalar(t, "t", "s")
        mu_sum, a_sums, b_sums, bound = self._grid_sums()
        if not self.order:
            return mu_sum, bound
        ang = self._omega_cand * t
        return float(mu_sum + np.sum(a_sums @ np.cos(ang)) + np.sum(b_sums @ np.sin(ang))), bound

    def _grid_sums(self) -> tuple[float, NDArray[np.float64], NDArray[np.float64], float]:
        """Σ μ, the per-(component, candidate) sums of a and b over the cells (order, n_periods), and
        :meth:`predict_total`'s bound (cached per fit)."""
        sums = getattr(self, "_sums", None)
        if sums is None:
            mu = self.mean.reshape(-1).astype(float)
            n_cand = self._omega_cand.shape[0]
            a_sums = np.zeros((self._idx.shape[0], n_cand))
            b_sums = np.zeros((self._idx.shape[0], n_cand))
            amp = np.zeros_like(mu)  # Σ_i √(a_i² + b_i²): how far below μ a cell can go
            mag = np.zeros_like(mu)  # Σ_i |a_i| + |b_i|: the size of the terms, for their rounding
            for i in range(self._idx.shape[0]):
                ac, as_ = self._ac[i].reshape(-1).astype(float), self._as[i].reshape(-1).astype(float)
                a_sums[i] = np.bincount(self._idx[i].reshape(-1), weights=ac, minlength=n_cand)
                b_sums[i] = np.bincount(self._idx[i].reshape(-1), weights=as_, minlength=n_cand)
                amp += np.hypot(ac, as_)
                mag += np.abs(ac) + np.abs(as_)
            eps = float(np.finfo(float).eps)
            bound = float(np.maximum(amp - mu, 0.0).sum() + 4.0 * eps * (np.abs(mu) + mag).sum())
            sums = self._sums = (float(mu.sum()), a_sums, b_sums, bound)
        return sums

    def _constant_components(self) -> list[int | None]:
        """Per component, its candidate index when every cell picked the same one, else None."""
        const = getattr(self, "_const", None)
        if const is None or len(const) != self._idx.shape[0]:
            const = []
            for row in self._idx:
                first = int(row[0]) if row.size else 0
                const.append(first if row.size and bool(np.all(row == first)) else None)
            self._const = const
        return const

    def _evaluate(self, t: float, cells: NDArray[np.intp] | None, out: NDArray[np.float64]) -> None:
        """out = max(μ + Σ_i ac_i cos ω_{idx_i} t + as_i sin ω_{idx_i} t, 0) on ``cells`` (None: all),
        terms added in that order (a component all cells share is one scalar, not a gather)."""
        mu = self.mean.reshape(-1)
        if cells is None:
            np.copyto(out, mu)
        else:
            np.take(mu, cells, out=out)
        if self.order:
            ang = self._omega_cand * t
            cw, sw = np.cos(ang), np.sin(ang)
            buf = np.empty_like(out)
            for i, k in enumerate(self._constant_components()):
                ac, as_ = self._ac[i], self._as[i]
                if cells is not None:
                    ac, as_ = ac[cells], as_[cells]
                if k is not None:
                    np.multiply(ac, cw[k], out=buf)
                    out += buf
                    np.multiply(as_, sw[k], out=buf)
                    out += buf
                else:
                    ix = self._idx[i] if cells is None else self._idx[i][cells]
                    np.multiply(ac, cw[ix], out=buf)
                    out += buf
                    np.multiply(as_, sw[ix], out=buf)
                    out += buf
        np.maximum(out, 0.0, out=out)
