"""Statistics of the report: shifted geometric means, confidence intervals, paired T_s."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike
from scipy import stats as sps

__all__ = [
    "SHIFT_S",
    "shifted_geometric_mean",
    "charged_times",
    "mean_ci",
    "paired_ts",
    "ratio_of_means_ts",
    "one_sample_p",
    "holm",
    "fmt_ci",
]

#: Shift of the shifted geometric mean of times (s), as in qpbenchmark: 10 ms.
SHIFT_S = 0.01


def shifted_geometric_mean(times: ArrayLike, shift: float = SHIFT_S) -> float:
    """``exp(mean(log(t + shift))) - shift`` of times in s; NaN for an empty input.

    Raises
    ------
    ValueError
        If a time is negative or not finite, or ``shift <= 0``.
    """
    t = np.asarray(times, dtype=float).reshape(-1)
    if not shift > 0:
        raise ValueError(f"shift: must be > 0 s, got {shift}")
    if t.size == 0:
        return math.nan
    if not np.all(np.isfinite(t)) or np.any(t < 0):
        raise ValueError("times: must be finite and >= 0 s")
    return float(np.exp(np.mean(np.log(t + shift))) - shift)


def charged_times(plan_time_s: ArrayLike, success: ArrayLike, time_limit_s: ArrayLike) -> np.ndarray:
    """Plan times (s) with every failed or missing run charged its time limit."""
    t = np.asarray(plan_time_s, dtype=float)
    ok = np.asarray(success, dtype=bool)
    lim = np.broadcast_to(np.asarray(time_limit_s, dtype=float), t.shape)
    return np.where(ok & np.isfinite(t), t, lim)


def mean_ci(values: ArrayLike, level: float = 0.95) -> tuple[float, float, int]:
    """Mean, half-width of the Student-t confidence interval, and the number of finite values.

    The half-width is NaN with fewer than 2 values; the mean is NaN with none.
    """
    v = np.asarray(values, dtype=float).reshape(-1)
    v = v[np.isfinite(v)]
    n = int(v.size)
    if n == 0:
        return math.nan, math.nan, 0
    m = float(v.mean())
    if n < 2:
        return m, math.nan, n
    half = float(sps.t.ppf(0.5 + level / 2, n - 1) * v.std(ddof=1) / math.sqrt(n))
    return m, half, n


def paired_ts(
    t_ben: Sequence[float] | ArrayLike, t_rho: Sequence[float] | ArrayLike
) -> tuple[float, float, int]:
    """Paired efficiency improvement T_s = (T_ben − T_RHO) / T_ben, mean ± 95 % CI over pairs.

    Pairs with a missing (NaN) or non-positive benchmark time are left out.

    Returns
    -------
    (mean, half_width, n) : the mean and CI half-width as fractions (0.25 = 25 %), and the pair count.
    """
    b = np.asarray(t_ben, dtype=float).reshape(-1)
    r = np.asarray(t_rho, dtype=float).reshape(-1)
    if b.shape != r.shape:
        raise ValueError(f"t_ben, t_rho: need the same number of pairs, got {b.size} and {r.size}")
    ok = np.isfinite(b) & np.isfinite(r) & (b > 0)
    return mean_ci((b[ok] - r[ok]) / b[ok])


def ratio_of_means_ts(t_ben: ArrayLike, t_rho: ArrayLike) -> float:
    """The paper's T_s: (T̄_ben − T̄_RHO) / T̄_ben, a ratio of the mean travel times over the pairs
    where both are finite (fraction; NaN without pairs).

    It is not the mean of the per-pair ratios (:func:`paired_ts`): with ben = (100, 200) s and
    RHO = (90, 100) s it is (150 − 95) / 150 = 36.7 %, the paired mean (10 % + 50 %) / 2 = 30 %.
    """
    b = np.asarray(t_ben, dtype=float).reshape(-1)
    r = np.asarray(t_rho, dtype=float).reshape(-1)
    if b.shape != r.shape:
        raise ValueError(f"t_ben, t_rho: need the same number of pairs, got {b.size} and {r.size}")
    ok = np.isfinite(b) & np.isfinite(r) & (b > 0)
    if not ok.any():
        return math.nan
    return float((b[ok].mean() - r[ok].mean()) / b[ok].mean())


def one_sample_p(values: ArrayLike) -> float:
    """Two-sided p-value of Student's one-sample t-test of mean 0 (NaN with < 2 finite values; 1.0
    when every value is 0, 0.0 when they are all one non-zero value)."""
    v = np.asarray(values, dtype=float).reshape(-1)
    v = v[np.isfinite(v)]
    if v.size < 2:
        return math.nan
    if np.all(v == v[0]):
        return 1.0 if v[0] == 0 else 0.0
    return float(sps.ttest_1samp(v, 0.0).pvalue)


def holm(pvalues: Sequence[float]) -> list[float]:
    """Holm's step-down adjusted p-values (family-wise error), in the input order; NaN stays NaN
    and is not counted in the family.

    Sorted p_(1) ≤ … ≤ p_(m): adjusted p_(i) = max_{j ≤ i} min(1, (m − j + 1) p_(j)).
    """
    p = np.asarray(pvalues, dtype=float)
    out = np.full(p.shape, math.nan)
    idx = np.flatnonzero(np.isfinite(p))
    m = idx.size
    running = 0.0
    for rank, i in enumerate(idx[np.argsort(p[idx], kind="stable")]):
        running = max(running, min(1.0, (m - rank) * p[i]))
        out[i] = running
    return [float(x) for x in out]


def fmt_ci(mean: float, half: float, digits: int = 2, scale: float = 1.0, unit: str = "") -> str:
    """``"12.34 ± 0.56"`` (``"–"`` for NaN; no ± part when the half-width is NaN)."""
    if not math.isfinite(mean):
        return "–"
    s = f"{mean * scale:.{digits}f}"
    if math.isfinite(half):
        s += f" ± {half * scale:.{digits}f}"
    return s + unit
