"""Warped Hypertime per cell, vectorised over cells (Vintr et al. 2019; Krajník et al. 2019).

Time is warped onto circles: for a set of periods T_1 … T_P (s) a time stamp t becomes

    φ(t) = [cos 2πt/T_1, sin 2πt/T_1, …, cos 2πt/T_P, sin 2πt/T_P] ∈ R^{2P}.

**Model (a latent-class mixture over the joint (warped time, counts) space).** Each time frame i (its
time stamp t_i and its count vector y_i over all C cells) belongs to one of K latent classes ("crowd
regimes": quiet, morning rush, …). Class k has a weight π_k, a full-covariance Gaussian in warped
time N(φ; μ_k, Σ_k) — where on the circles the regime happens — and an intensity λ_kc ≥ 0 (people per
cell) for every cell, the counts being Poisson given the class:

    p(φ, y) = Σ_k π_k N(φ; μ_k, Σ_k) Π_c Poisson(y_c; λ_kc).

The mixture is shared by all cells and fitted by EM; an E-step is one ``(T, C) @ (C, K)`` product (the
count log-likelihoods ``Σ_c y_c log λ_kc − λ_kc``) plus K small Gaussians in 2P dimensions, an M-step
one ``(K, T) @ (T, C)`` product, so a 200 × 200 grid costs a few matrix products per iteration. The
prediction is the conditional mean given time only,

    E[y_c | t] = Σ_k p(k | φ(t)) λ_kc,  p(k | φ) ∝ π_k N(φ; μ_k, Σ_k),

a convex combination of non-negative intensities, so it is ≥ 0 without clipping. A narrow Gaussian on
the daily circle represents a short daily burst directly, where a sum of a few cosines (FreMEn) needs
many harmonics. Non-integer counts (e.g. people per cell averaged over a frame) are fitted with the
Poisson quasi-likelihood. Intensities are MAP estimates under a Gamma prior worth ``smoothing``
pseudo-frames at the cell's mean, λ_kc = (Σ_i r_ik y_ic + a m_c) / (Σ_i r_ik + a), so no class has a
zero intensity in a cell that has ever been occupied.

**Periods.** Candidates are T_max / i, i = 1 … ``n_periods``, as in :class:`memory.fremen.FreMEn`. The
last ``holdout`` fraction of the series (by time, deterministic) is held out. Starting from the
per-cell mean (no period), the periodogram of the training residuals y − E[y | t], summed over
cells (Σ_c |mean_i r_ic e^{−iωt_i}|²), averaged over each candidate's first three harmonics that are
candidates too (T, T/2, T/3), ranks the periods the model explains least; the mixture is
refitted with each of the ``n_try`` strongest added in turn, the one with the lowest held-out RMSE is
the step's proposal (a short burst has nearly equal power at its period and at its harmonics, and only
the fundamental's circle can represent it), and it is kept if the held-out RMSE (people per cell, over all
held-out frames and cells) drops by at least the relative ``min_improvement``; otherwise selection stops
(as in the reference implementation, which stops when the error rises). At most ``max_periods`` are
added. Candidates longer than the training part are skipped: they have not repeated once in it, and
their phase in the held-out part lies on an arc of the circle the training data never visited. The
final model is refitted on the whole series with the periods kept.

**What it can and cannot learn from a few hours.** The point of hypertime is weeks of data: a daily or
weekly rhythm is only learnable when the series covers several of its cycles, and T_max defaults to
the span, so a few hours of data offer candidate periods of at most a few hours — it then learns
within-run rhythms (a train or a class changing every so many minutes, a signal-light cycle) and
otherwise, through the held-out check, falls back to the per-cell mean (the constant OLM). It cannot
tell time-of-day from trend in a short run, cannot extrapolate a regime to a phase the training part
never saw, and the held-out part (the last 20 %) is a single window, so its choice is noisy when that
window holds only a cycle or two. Whatever the length, three limits hold: (i) with K classes it
represents at most K distinct crowd patterns across the map, and a class's intensity is the mean over
its frames, so a burst comes out as a softly blended plateau at the burst's mean level (on the test's
30-min bursts, ~60-75 % of the peak), not its exact shape; (ii) periods are found only on the
T_max / i grid — a rhythm off the grid is matched approximately (7 h in 5 days gives 7.06 h, whose
phase drifts), if at all; (iii) a circle of period T also carries every rhythm whose period divides
T, so after 24 h a 6-h rhythm may need no circle of its own, and the choice between such sets rests on
the held-out window.

Random initialisation (k-means++ seeding on the square-root counts, ``n_init`` restarts plus a warm
start from the previous period's model) uses ``seed``; the same integer seed gives the same numbers (a
Generator passed as ``seed`` is advanced by each fit, as numpy Generators are).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import cholesky, solve_triangular
from scipy.special import logsumexp

__all__ = ["WarpedHypertime", "warp_time"]

_TINY = 1e-12


def warp_time(t: NDArray[np.float64], periods: NDArray[np.float64]) -> NDArray[np.float64]:
    """Warped-time features φ(t), shape ``(len(t), 2·len(periods))``: cos, sin per period.

    The phase is reduced modulo the period in float64 first, so large (Unix) times stay exact.
    """
    t = np.asarray(t, dtype=float).reshape(-1)
    p = np.asarray(periods, dtype=float).reshape(-1)
    ang = 2.0 * np.pi * (np.mod(t[:, None], p[None, :]) / p[None, :])
    out = np.empty((t.shape[0], 2 * p.shape[0]))
    out[:, 0::2] = np.cos(ang)
    out[:, 1::2] = np.sin(ang)
    return out


@dataclass
class _Mixture:
    """One fitted mixture: π (K,), μ (K, D), Σ (K, D, D), λ (K, C); D = 2P (0 for the constant model)."""

    weights: NDArray[np.float64]
    means: NDArray[np.float64]
    covariances: NDArray[np.float64]
    intensities: NDArray[np.float64]
    log_likelihood: float = -np.inf

    def time_log_resp(self, phi: NDArray[np.float64]) -> NDArray[np.float64]:
        """log p(k | φ), shape (n, K)."""
        lt = np.log(np.maximum(self.weights, 1e-300))[None, :] + _gauss_logpdf(
            phi, self.means, self.covariances
        )
        return lt - logsumexp(lt, axis=1, keepdims=True)

    def predict(self, phi: NDArray[np.float64]) -> NDArray[np.float64]:
        """E[y | φ], shape (n, C)."""
        if self.means.shape[1] == 0:
            return np.broadcast_to(
                self.intensities[0].astype(float), (phi.shape[0], self.intensities.shape[1])
            )
        r = np.exp(self.time_log_resp(phi))
        return r @ self.intensities.astype(float, copy=False)


def _gauss_logpdf(phi: NDArray, means: NDArray, covs: NDArray) -> NDArray[np.float64]:
    """log N(φ_i; μ_k, Σ_k), shape (n, K)."""
    n, d = phi.shape
    k = means.shape[0]
    out = np.zeros((n, k))
    if d == 0:
        return out
    const = d * math.log(2.0 * math.pi)
    for j in range(k):
        low = cholesky(covs[j], lower=True)
        z = solve_triangular(low, (phi - means[j]).T, lower=True)
        out[:, j] = -0.5 * (np.sum(z * z, axis=0) + const) - np.sum(np.log(np.diag(low)))
    return out


class WarpedHypertime:
    """Warped-hypertime count model per cell (a latent-class mixture shared by all cells).

    Parameters
    ----------
    max_periods : int
        Most periods added to the warped time, >= 0 (0: the per-cell mean). Default 3.
    n_components : int
        K, the number of latent classes (crowd regimes), >= 1. Default 4.
    n_periods : int
        Number of candidate periods T_max / i, i = 1 … n_periods, >= 1. Default 24 (as FreMEn).
    t_max : float, optional
        Longest candidate period (s), > 0. Default: the span the series covers (last − first time
        stamp plus one median step), as FreMEn.
    holdout : float
        Fraction of the series (its last frames by time) held out to choose the periods, in (0, 0.5].
        Default 0.2.
    min_improvement : float
        A period is kept if the held-out RMSE falls by at least this relative amount, in [0, 1).
        Default 0.02: on synthetic Poisson data a spurious period (noise fitted on one held-out window,
        after ``n_try`` tries) gained up to ~1.2 %, a real one 5–8 %.
    n_try : int
        At each step the ``n_try`` strongest candidates of the residual spectrum are each tried and the
        one with the lowest held-out RMSE is the step's proposal, >= 1 (1: the reference's pure greedy
        choice). A short burst has nearly equal power at its period and its harmonics T/2, T/3, …; a
        harmonic alone cannot represent it, and trying a few peaks lets the held-out error pick the
        fundamental. Default 3.
    n_init : int
        Random (k-means++) initialisations per EM fit, >= 1; the best training log-likelihood wins (a
        warm start from the previous period's model competes too). Default 2.
    max_iter : int
        EM iterations per fit, >= 1. Default 100.
    tol : float
        EM stops when the log-likelihood gains less than ``tol`` times its magnitude, >= 0. Default 1e-7.
    reg_covar : float
        Added to the diagonal of each warped-time covariance, > 0 (the features lie on unit circles, so
        this bounds how sharp a class can be: ~√reg_covar · T / 2π in time). Default 1e-3.
    smoothing : float
        Gamma-prior weight a (pseudo-frames at the cell's mean) in the intensities, >= 0. Default 1.0.
    seed : int or numpy.random.Generator, optional
        Seed of the random initialisation. Default 0.

    Attributes (after :meth:`fit`)
    ------------------------------
    periods : ndarray, shape (P,)
        The chosen periods T_k (s), in the order they were added.
    candidate_periods : ndarray, shape (n_periods,)
        The candidates T_max / i (s).
    selection : list of (tuple of float, float)
        Every tried period set and its held-out RMSE (people per cell), the first entry the per-cell
        mean ``()``; the last entry may be a rejected set.
    weights : ndarray, shape (K',)
        π_k (K' = K, or 1 without periods).
    means, covariances : ndarray, shapes (K', 2P) and (K', 2P, 2P)
        The classes' Gaussians in warped time (dimensionless).
    intensities : ndarray, shape (K', ny, nx) or (K', N)
        λ_kc (people per cell).
    mean : ndarray, shape (ny, nx) or (N,)
        The per-cell mean over the series (people per cell).
    """

    def __init__(
        self,
        max_periods: int = 3,
        n_components: int = 4,
        n_periods: int = 24,
        t_max: float | None = None,
        holdout: float = 0.2,
        min_improvement: float = 0.02,
        n_try: int = 3,
        n_init: int = 2,
        max_iter: int = 100,
        tol: float = 1e-7,
        reg_covar: float = 1e-3,
        smoothing: float = 1.0,
        seed: int | np.random.Generator | None = 0,
    ) -> None:
        def _int(name: str, v: object, lo: int) -> int:
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < lo:
                raise ValueError(f"{name}: must be an integer >= {lo}, got {v!r}")
            return int(v)

        def _real(name: str, v: object, lo: float, hi: float, lo_open: bool, hi_open: bool) -> float:
            try:
                x = float(v)  # type: ignore[arg-type]
            except (TypeError, ValueError):
                raise ValueError(f"{name}: must be a real number, got {v!r}") from None
            bad = not np.isfinite(x) or x < lo or x > hi or (lo_open and x == lo) or (hi_open and x == hi)
            if bad:
                rng_txt = f"{'(' if lo_open else '['}{lo}, {hi}{')' if hi_open else ']'}"
                raise ValueError(f"{name}: must be in {rng_txt}, got {v!r}")
            return x

        self.n_periods = _int("n_periods", n_periods, 1)
        self.max_periods = _int("max_periods", max_periods, 0)
        if self.max_periods > self.n_periods:
            raise ValueError(f"max_periods: must be <= n_periods={self.n_periods}, got {max_periods}")
        self.n_components = _int("n_components", n_components, 1)
        self.n_try = _int("n_try", n_try, 1)
        self.n_init = _int("n_init", n_init, 1)
        self.max_iter = _int("max_iter", max_iter, 1)
        if t_max is not None:
            t_max = _real("t_max", t_max, 0.0, np.inf, True, True)
        self.t_max = t_max
        self.holdout = _real("holdout", holdout, 0.0, 0.5, True, False)
        self.min_improvement = _real("min_improvement", min_improvement, 0.0, 1.0, False, True)
        self.tol = _real("tol", tol, 0.0, np.inf, False, True)
        self.reg_covar = _real("reg_covar", reg_covar, 0.0, np.inf, True, True)
        self.smoothing = _real("smoothing", smoothing, 0.0, np.inf, False, True)
        if seed is not None and not isinstance(seed, np.random.Generator):
            if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
                raise ValueError(
                    f"seed: must be a non-negative integer, a numpy Generator or None, got {seed!r}"
                )
        self.seed = seed
        self._model: _Mixture | None = None

    # ------------------------------------------------------------------------------------
    def fit(self, times: ArrayLike, counts: ArrayLike) -> WarpedHypertime:
        """Choose the periods on the held-out tail, then fit the mixture on the whole series.

        Parameters
        ----------
        times : array_like, shape (T,)
            Time stamps (s), finite and strictly increasing; the training part (the first
            ``1 − holdout``) needs at least 2 frames and the held-out part at least 1.
        counts : array_like, shape (T, ny, nx) or (T, N)
            Counts (people per cell, or any non-negative quantity) at each time. float32 input is
            fitted in float32 (the large matrix products; the small Gaussian parts stay float64).

        Returns
        -------
        WarpedHypertime
            ``self``.
        """
        t = np.asarray(times, dtype=float).reshape(-1)
        c = np.asarray(counts)
        if c.dtype != np.float32:
            c = c.astype(float, copy=False)
        n_t = t.shape[0]
        if n_t < 3:
            raise ValueError(f"times: need at least 3 time stamps, got {n_t}")
        if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
            raise ValueError("times: must be finite and strictly increasing (s)")
        if c.ndim not in (2, 3) or c.shape[0] != n_t:
            raise ValueError(f"counts: expected shape (T={n_t}, ny, nx) or (T={n_t}, N), got {c.shape}")
        if c.size == 0:
            raise ValueError(f"counts: need at least one cell, got shape {c.shape}")
        self.shape = c.shape[1:]
        y = c.reshape(n_t, -1)
        if not np.all(np.isfinite(y)):
            raise ValueError("counts: must be finite (NaN or infinity found)")
        lo = float(y.min())
        if lo < 0:
            raise ValueError(f"counts: must be >= 0 (minimum found {lo:.6g})")
        n_val = max(1, int(math.ceil(self.holdout * n_t)))
        n_tr = n_t - n_val
        if n_tr < 2:
            raise ValueError(
                f"times: holdout={self.holdout} of {n_t} frames leaves {n_tr} to train on (need 2)"
            )
        step = float(np.median(np.diff(t)))
        t_max = self.t_max if self.t_max is not None else float(t[-1] - t[0] + step)
        cand = t_max / np.arange(1, self.n_periods + 1)
        self.candidate_periods = cand
        rng = self.seed if isinstance(self.seed, np.random.Generator) else np.random.default_rng(self.seed)

        t_tr, y_tr, t_val, y_val = t[:n_tr], y[:n_tr], t[n_tr:], y[n_tr:]
        span_tr = float(t_tr[-1] - t_tr[0] + step)
        eligible = cand <= span_tr * (1.0 + 1e-9)
        # Periodogram rows of the training frames for every candidate, and their products with the data
        # (once): the residual spectrum is then (B @ y) − (B @ r) @ λ, no (T, C) residual is formed.
        ang = 2.0 * np.pi * (np.mod(t_tr[None, :], cand[:, None]) / cand[:, None])
        basis = np.vstack([np.cos(ang), np.sin(ang)]) / n_tr  # (2n, T_tr)
        b_y = (basis.astype(y.dtype) @ y_tr).astype(float)  # (2n, C)

        z_tr = _sqrt_counts(y_tr)
        chosen: list[float] = []
        model = self._constant(y_tr)
        best = _rmse(model.predict(np.zeros((n_val, 0))), y_val)
        self.selection: list[tuple[tuple[float, ...], float]] = [((), best)]
        while len(chosen) < self.max_periods:
            phi_tr = warp_time(t_tr, np.array(chosen))
            if chosen:
                b_fit = (basis @ np.exp(model.time_log_resp(phi_tr))) @ model.intensities.astype(float)
            else:
                b_fit = basis.sum(axis=1, keepdims=True) * model.intensities[0].astype(float)[None, :]
            res = b_y - b_fit
            npc = cand.shape[0]
            power = np.sum(res[:npc] ** 2 + res[npc:] ** 2, axis=1)
            score = _harmonic_score(power)
            ok = eligible & ~np.isin(cand, chosen)
            if not np.any(ok):
                break
            order = np.argsort(-np.where(ok, score, -np.inf), kind="stable")[: min(self.n_try, int(ok.sum()))]
            warm = np.exp(self._joint_log_resp(model, phi_tr, y_tr)[0]) if chosen else None
            step_best: tuple[float, list[float], _Mixture] | None = None
            for j in order:
                trial = [*chosen, float(cand[j])]
                new = self._em(warp_time(t_tr, np.array(trial)), y_tr, z_tr, rng, warm)
                err = _rmse(new.predict(warp_time(t_val, np.array(trial))), y_val)
                self.selection.append((tuple(trial), err))
                if step_best is None or err < step_best[0]:
                    step_best = (err, trial, new)
            assert step_best is not None
            if not step_best[0] < best * (1.0 - self.min_improvement):
                break
            best, chosen, model = step_best

        self.periods = np.array(chosen, dtype=float)
        if chosen:
            phi = warp_time(t, self.periods)
            warm = np.exp(self._joint_log_resp(model, phi, y)[0])  # the selected model, on all frames
            self._model = self._em(phi, y, _sqrt_counts(y), rng, warm)
        else:
            self._model = self._constant(y)
        self.mean = y.mean(axis=0, dtype=float).reshape(self.shape)
        return self

    # ------------------------------------------------------------------------------------
    def _constant(self, y: NDArray) -> _Mixture:
        mu = y.mean(axis=0, dtype=float)
        return _Mixture(np.ones(1), np.zeros((1, 0)), np.zeros((1, 0, 0)), mu[None, :].astype(y.dtype))

    def _joint_log_resp(self, m: _Mixture, phi: NDArray, y: NDArray) -> tuple[NDArray, float]:
        """log p(k | φ_i, y_i), shape (T, K), and the total log-likelihood (up to Σ log y!)."""
        lam = m.intensities
        log_lam = np.log(np.maximum(lam, _TINY)).astype(y.dtype)
        lj = (y @ log_lam.T).astype(float) - lam.sum(axis=1, dtype=float)[None, :]
        lj += np.log(np.maximum(m.weights, 1e-300))[None, :] + _gauss_logpdf(phi, m.means, m.covariances)
        lse = logsumexp(lj, axis=1, keepdims=True)
        return lj - lse, float(lse.sum())

    def _m_step(self, phi: NDArray, y: NDArray, resp: NDArray, m_c: NDArray) -> _Mixture:
        n, d = phi.shape
        nk = resp.sum(axis=0)
        weights = nk / n
        nk_safe = np.maximum(nk, _TINY)
        means = (resp.T @ phi) / nk_safe[:, None]
        diff = phi[:, None, :] - means[None, :, :]
        covs = np.einsum("tk,tkd,tke->kde", resp, diff, diff) / nk_safe[:, None, None]
        empty = nk < 1e-8 * n
        if np.any(empty):  # a class that lost all its frames: park it on the whole series, weight ~0
            means[empty] = phi.mean(axis=0)
            covs[empty] = np.cov(phi.T, bias=True).reshape(d, d)
        covs += self.reg_covar * np.eye(d)[None, :, :]
        a = self.smoothing
        lam = (resp.T.astype(y.dtype) @ y).astype(float) + a * m_c[None, :]
        lam /= np.maximum(nk + a, _TINY)[:, None]
        return _Mixture(weights, means, covs, lam.astype(y.dtype))

    def _init_resp(self, z: NDArray, zz: NDArray, rng: np.random.Generator) -> NDArray:
        """k-means++ seeding on z = √y (variance-stabilised counts; zz = Σ_c z²), hard assignment.

        Returns the (T, K) one-hot responsibilities.
        """
        n = z.shape[0]
        k = min(self.n_components, n)
        idx = [int(rng.integers(n))]
        d2 = np.maximum(zz + zz[idx[0]] - 2.0 * (z @ z[idx[0]]).astype(float), 0.0)
        for _ in range(1, k):
            tot = d2.sum()
            nxt = int(rng.choice(n, p=d2 / tot)) if tot > 0 else int(rng.integers(n))
            idx.append(nxt)
            d2 = np.minimum(d2, np.maximum(zz + zz[nxt] - 2.0 * (z @ z[nxt]).astype(float), 0.0))
        cen = z[idx]
        dist = zz[:, None] + np.einsum("kc,kc->k", cen, cen, dtype=float)[None, :] - 2.0 * (z @ cen.T)
        lab = np.argmin(dist, axis=1)
        resp = np.zeros((n, self.n_components))
        resp[np.arange(n), lab] = 1.0
        return resp

    def _em(
        self,
        phi: NDArray,
        y: NDArray,
        z: tuple[NDArray, NDArray],
        rng: np.random.Generator,
        warm: NDArray | None,
    ) -> _Mixture:
        """Best of ``n_init`` k-means++ starts (and ``warm``, responsibilities (T, K)) by log-likelihood.

        ``z`` is ``_sqrt_counts(y)``, computed once per series.
        """
        m_c = y.mean(axis=0, dtype=float)
        starts = [self._init_resp(*z, rng) for _ in range(self.n_init)]
        if warm is not None:
            starts.append(warm)
        best: _Mixture | None = None
        for resp in starts:
            m = self._m_step(phi, y, resp, m_c)
            prev = -np.inf
            for _ in range(self.max_iter):
                log_r, ll = self._joint_log_resp(m, phi, y)
                m = self._m_step(phi, y, np.exp(log_r), m_c)
                if ll - prev <= self.tol * abs(ll):
                    break
                prev = ll
            m.log_likelihood = self._joint_log_resp(m, phi, y)[1]
            if best is None or m.log_likelihood > best.log_likelihood:
                best = m
        assert best is not None
        return best

    # ------------------------------------------------------------------------------------
    #: Settings stored by :meth:`to_arrays` (a Generator seed is stored as ``None``).
    _SETTINGS = (
        "max_periods",
        "n_components",
        "n_periods",
        "t_max",
        "holdout",
        "min_improvement",
        "n_try",
        "n_init",
        "max_iter",
        "tol",
        "reg_covar",
        "smoothing",
    )

    def to_arrays(self) -> tuple[dict, dict[str, NDArray]]:
        """The fitted model as ``(params, arrays)``: JSON-able settings and its state arrays (no pickle).

        :meth:`from_arrays` rebuilds a model whose :meth:`predict` is bit-identical.
        """
        m = self._check_fitted()
        params: dict = {k: getattr(self, k) for k in self._SETTINGS}
        params["seed"] = None if isinstance(self.seed, np.random.Generator) else self.seed
        params["shape"] = [int(v) for v in self.shape]
        params["log_likelihood"] = float(m.log_likelihood)
        params["selection"] = [[list(p), float(e)] for p, e in self.selection]
        arrays = {
            "periods": np.asarray(self.periods, dtype=float),
            "candidate_periods": np.asarray(self.candidate_periods, dtype=float),
            "mean": np.asarray(self.mean),
            "weights": np.asarray(m.weights),
            "means": np.asarray(m.means),
            "covariances": np.asarray(m.covariances),
            "intensities": np.asarray(m.intensities),
        }
        return params, arrays

    @classmethod
    def from_arrays(cls, params: dict, arrays: dict[str, NDArray]) -> WarpedHypertime:
        """The fitted model stored by :meth:`to_arrays`."""
        model = cls(**{k: params[k] for k in cls._SETTINGS}, seed=params["seed"])
        model.shape = tuple(int(v) for v in params["shape"])
        model.periods = np.asarray(arrays["periods"], dtype=float)
        model.candidate_periods = np.asarray(arrays["candidate_periods"], dtype=float)
        model.mean = np.asarray(arrays["mean"])
        model.selection = [(tuple(float(v) for v in p), float(e)) for p, e in params["selection"]]
        model._model = _Mixture(
            np.asarray(arrays["weights"]),
            np.asarray(arrays["means"]),
            np.asarray(arrays["covariances"]),
            np.asarray(arrays["intensities"]),
            float(params["log_likelihood"]),
        )
        return model

    def _check_fitted(self) -> _Mixture:
        if self._model is None:
            raise ValueError("model: call fit(times, counts) before predict or reading the components")
        return self._model

    @property
    def weights(self) -> NDArray[np.float64]:
        return self._check_fitted().weights.copy()

    @property
    def means(self) -> NDArray[np.float64]:
        return self._check_fitted().means.copy()

    @property
    def covariances(self) -> NDArray[np.float64]:
        return self._check_fitted().covariances.copy()

    @property
    def intensities(self) -> NDArray[np.float64]:
        m = self._check_fitted()
        return m.intensities.astype(float).reshape(-1, *self.shape)

    def predict(self, t: float | ArrayLike) -> NDArray[np.float64]:
        """Expected counts (people per cell) at time(s) ``t`` (s), E[y | φ(t)] >= 0.

        Returns
        -------
        ndarray
            Shape ``(ny, nx)`` (or ``(N,)``) for a scalar ``t``, ``(len(t), ny, nx)`` (or
            ``(len(t), N)``) for an array.
        """
        m = self._check_fitted()
        tt = np.asarray(t, dtype=float)
        if not np.all(np.isfinite(tt)):
            raise ValueError("t: must be finite seconds")
        scalar = tt.ndim == 0
        tt = tt.reshape(-1)
        out = np.maximum(m.predict(warp_time(tt, self.periods)), 0.0).reshape(tt.shape[0], *self.shape)
        return out[0] if scalar else out


def _harmonic_score(power: NDArray[np.float64], n_harmonics: int = 3) -> NDArray[np.float64]:
    """Mean residual power of each candidate T_max/i over its harmonics T_max/(h·i), h = 1 … n_harmonics.

    Only harmonics inside the candidate set count (the mean is over those), so a long period does not
    collect the power of unrelated short ones, and a short burst (equal power at T, T/2, T/3) ranks its
    fundamental — the one circle that can represent it — above its harmonics.
    """
    n = power.shape[0]
    score = np.empty(n)
    for i in range(1, n + 1):
        idx = np.arange(i, min(n_harmonics * i, n) + 1, i) - 1
        score[i - 1] = power[idx].mean()
    return score


def _sqrt_counts(y: NDArray) -> tuple[NDArray, NDArray]:
    """√y in float32 (k-means++ seeding only) and its per-frame squared norms (float64)."""
    z = np.sqrt(y, dtype=np.float32)
    return z, np.einsum("tc,tc->t", z, z, dtype=float)


def _rmse(pred: NDArray, y: NDArray) -> float:
    """RMSE over all frames and cells (people per cell)."""
    d = np.asarray(pred, dtype=float) - y
    return float(np.sqrt(np.mean(d * d)))
