"""Weighted-balance evidence fusion of the working memory (WM) and the off-line memory (OLM).

The frame of discernment of a cell is {C, NC} ("crowded", "not crowded") with no mass on
{C, NC} (the paper, Section II-C), so one number per cell, the mass of C, describes a source:
m(NC) = 1 − m(C). All functions are vectorised over numpy arrays (any broadcastable shapes; shapes
that do not broadcast raise a ``ValueError`` naming the argument).

- :func:`source_weight` — eq. 29: w_s = (e^{Σγ} + 1) / 2 from the mean position variance Σ (m²)
  of the tracks and a scale γ < 0 (1/m²; the paper gives no value), so w_s ∈ (0.5, 1); w_f = 1 − w_s.
- :func:`balance` — eq. 25–26: m̄ = w_s m_s + w_f m_f, m_s' = m_s, m_f' = 2 m̄ − m_f, clipped to [0, 1].
  ``rule="mean"`` (opt-in, not the printed eq. 26): m_f' = 2 m̄ − m_s, so that the balanced pair's
  plain average is m̄ — see :func:`balance` for why the printed rule is suspect.
- :func:`dempster` — eq. 30: m'(C) = ab / (ab + (1 − a)(1 − b)). Total conflict (a = 1, b = 0 or
  a = 0, b = 1, denominator 0) is defined as ``a``: trust the sensor (the first argument).
- :func:`combine` — both steps.

Three basic probability assignments (BPA) turn a map into masses:

- ``normalized`` — the paper's eq. 19: m(C) = p̂, a Remark-1 normalised map (values ~ 1/cells; how
  :class:`memory.PPUM` normalises each source, eq. 14 as printed or one shared normaliser, is its
  ``normaliser``);
- ``occupancy`` — m(C) = ρ / (ρ + ρ_c), ρ the expected people per m², ρ_c a crowding density
  (default 0.5 people/m²). :func:`occupancy_bpa` and :func:`occupancy_density` convert both ways.
- ``peak`` — m(C) = c / c_peak (:func:`peak_bpa`), people per cell over a peak: the busiest cell
  has m = 1, an empty one m = 0. The paper's Fig. 3 draws eq. 30 over masses spanning [0, 1] (its
  caption: under strong conflict the OLM's influence vanishes), which only happens when masses are
  of order 1, not ~1/cells as eq. 19 gives; this reading puts them there without a free density.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from memory import _checks as ck

__all__ = [
    "BPA_MODES",
    "BALANCE_RULES",
    "source_weight",
    "balance",
    "dempster",
    "combine",
    "occupancy_bpa",
    "occupancy_density",
    "peak_bpa",
    "check_mass",
    "check_weight",
    "check_rule",
]

BPA_MODES = ("normalized", "occupancy", "peak")
BALANCE_RULES = ("paper", "mean")

_W_LO = float(np.nextafter(0.5, 1.0))
_W_HI = float(np.nextafter(1.0, 0.0))


def check_mass(m: ArrayLike, name: str) -> NDArray[np.float64]:
    """Return ``m`` as a float array after checking every value is a mass in [0, 1].

    Raises
    ------
    ValueError
        If any value is NaN, infinite, below 0 or above 1.
    """
    return ck.in_range(ck.float_array(m, name), name, 0.0, 1.0, what="masses")


def check_weight(w_s: ArrayLike, name: str = "w_s") -> NDArray[np.float64]:
    """Return ``w_s`` as a float array after checking it lies in the open interval (0.5, 1).

    Raises
    ------
    ValueError
        If any value is NaN or outside (0.5, 1).
    """
    w = ck.float_array(w_s, name)
    if w.size == 0:
        return w
    lo, hi = w.min(), w.max()  # NaN propagates
    if not (lo > 0.5 and hi < 1.0):
        ck.all_finite(w, name, "the sensor weight")
        raise ValueError(
            f"{name}: the sensor weight must lie in the open interval (0.5, 1) "
            f"(range found [{lo:.6g}, {hi:.6g}])"
        )
    return w


def source_weight(mean_variance: ArrayLike, gamma: float = -1.0) -> NDArray[np.float64] | float:
    """Sensor weight w_s of eq. 29, w_s = (e^{Σγ} + 1) / 2.

    Parameters
    ----------
    mean_variance : float or array_like
        Σ, the mean position variance of the tracks (m²), >= 0.
    gamma : float
        Scale γ (1/m²), < 0. The larger |γ|, the faster the weight falls to 0.5 as Σ grows. The
        paper gives no value for γ; the default −1 /m² is *ours* (the unit rule: −1 in the unit of
        Σ, adding no scale of ours; see :class:`memory.PPUM`).

    Returns
    -------
    float or ndarray
        w_s, same shape as ``mean_variance``, inside the open interval (0.5, 1): the two ends
        (reached in floating point for Σγ → 0 or Σγ → −∞) are moved to the nearest float inside.
        The OLM's weight is w_f = 1 − w_s.

    Raises
    ------
    ValueError
        If γ is not a finite negative number, or Σ is NaN, infinite or negative.
    """
    gamma = ck.scalar(gamma, "gamma", "1/m²", lt=0.0)
    if type(mean_variance) is float and 0.0 <= mean_variance < np.inf:  # the fast path, per sensor step
        s = np.asarray(mean_variance)
    else:
        s = ck.in_range(ck.float_array(mean_variance, "mean_variance"), "mean_variance", 0.0, unit="m²")
    w = np.clip(0.5 * (np.exp(s * gamma) + 1.0), _W_LO, _W_HI)
    return float(w) if w.ndim == 0 else w


def check_rule(rule: str, name: str = "rule") -> str:
    """Return ``rule`` after checking it is one of :data:`BALANCE_RULES` (``name`` labels errors)."""
    if not isinstance(rule, str):
        raise ck.ArgumentTypeError(f"{name}: must be one of {BALANCE_RULES}, got {ck.describe(rule)}")
    if rule not in BALANCE_RULES:
        raise ValueError(f"{name}: the balance rule must be one of {BALANCE_RULES}, got {rule!r}")
    return rule


def _balanced_olm(m_s, m_f, w_s, rule: str):
    """m_f' before clipping: 2 w_s m_s + (1 − 2 w_s) m_f (paper) or (2 w_s − 1) m_s + 2 (1 − w_s) m_f."""
    w = np.asarray(w_s, dtype=float)
    if rule == "paper":
        out, rest = (2.0 * w) * m_s, (1.0 - 2.0 * w) * m_f
    else:
        out, rest = (2.0 * w - 1.0) * m_s, (2.0 - 2.0 * w) * m_f
    if np.shape(out) == np.shape(rest):
        out += rest  # in place when the shapes agree (the usual case)
        return out
    return out + rest


def balance(
    m_s: ArrayLike, m_f: ArrayLike, w_s: ArrayLike, rule: str = "paper"
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Weighted-balance step of eq. 25–26.

    m̄ = w_s m_s + (1 − w_s) m_f;  m_s' = m_s;  m_f' = clip(2 m̄ − m_f, 0, 1).

    Parameters
    ----------
    m_s, m_f : array_like
        Masses of "crowded" from the WM (sensor) and the OLM, in [0, 1], broadcastable.
    w_s : float or array_like
        Sensor weight in (0.5, 1), broadcastable against the masses.

    rule : {"paper", "mean"}
        ``"paper"`` (default): the printed eq. 26, m_f' = 2 m̄ − m_f. ``"mean"`` (opt-in):
        m_f' = 2 m̄ − m_s = (2 w_s − 1) m_s + 2 (1 − w_s) m_f, a convex combination (never clipped).

    Returns
    -------
    (m_s', m_f') : tuple of ndarray
        Broadcast shape. Paper rule: m_f' = m_s + (2 w_s − 1)(m_s − m_f) before clipping.

    Notes
    -----
    The printed rule is suspect: at equal trust (w_s = 0.5) it gives m_f' = m_s, discarding the
    OLM, and for w_s > 0.5 the OLM's mass enters with a negative sign (a larger m_f lowers the
    fused mass), so Dempster's rule then combines the sensor's evidence with a copy of itself.
    With ``"mean"`` the pair (m_s', m_f') averages to m̄, w_s = 0.5 is plain Dempster and w_s → 1
    replaces the OLM by the sensor. We keep the printed rule as the default (it is the paper).
    """
    a = check_mass(m_s, "m_s")
    b = check_mass(m_f, "m_f")
    w = check_weight(w_s)
    ck.broadcastable(("m_s", a), ("m_f", b), ("w_s", w))
    mf2 = np.clip(_balanced_olm(a, b, w, check_rule(rule)), 0.0, 1.0)
    a, mf2 = np.broadcast_arrays(a, mf2)
    return np.array(a, dtype=float), mf2


def _dempster(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    ab = a * b
    den = (1.0 - a) * (1.0 - b)
    den += ab
    conflict = den <= 0.0
    if np.any(conflict):
        with np.errstate(invalid="ignore", divide="ignore"):
            out = np.where(conflict, a, ab / np.where(conflict, 1.0, den))
    else:
        out = ab / den
    return np.clip(out, 0.0, 1.0)


def combine_unchecked(
    m_s: NDArray[np.float64],
    m_f: NDArray[np.float64],
    w_s: NDArray[np.float64] | float,
    rule: str = "paper",
) -> NDArray[np.float64]:
    """:func:`combine` without the input checks, for callers whose inputs are valid by construction."""
    mf2 = _balanced_olm(m_s, m_f, w_s, rule)
    np.clip(mf2, 0.0, 1.0, out=mf2)
    return _dempster(np.asarray(m_s, dtype=float), mf2)


def dempster(a: ArrayLike, b: ArrayLike) -> NDArray[np.float64]:
    """Dempster's rule on {C, NC} for the mass of C (eq. 30).

    m'(C) = a b / (1 − [a (1 − b) + (1 − a) b]) = a b / (a b + (1 − a)(1 − b)).

    Parameters
    ----------
    a : array_like
        Mass of C from the sensor (WM), in [0, 1].
    b : array_like
        Mass of C from the other source (balanced OLM), in [0, 1].

    Returns
    -------
    ndarray
        Fused mass of C in [0, 1], broadcast shape. 0.5 is neutral: ``dempster(a, 0.5) == a``.
        Total conflict (one source certain of C, the other certain of NC; conflict degree κ = 1)
        returns ``a``: the sensor is trusted. Away from that case the rule is symmetric.
    """
    a = check_mass(a, "a")
    b = check_mass(b, "b")
    ck.broadcastable(("a", a), ("b", b))
    return _dempster(a, b)


def combine(m_s: ArrayLike, m_f: ArrayLike, w_s: ArrayLike, rule: str = "paper") -> NDArray[np.float64]:
    """Fused mass of "crowded": :func:`balance` then :func:`dempster` (Algorithm 1, one cell each).

    Parameters
    ----------
    m_s, m_f : array_like
        WM and OLM masses of C in [0, 1], broadcastable.
    w_s : float or array_like
        Sensor weight in (0.5, 1) (see :func:`source_weight`).
    rule : {"paper", "mean"}
        Balance rule (see :func:`balance`); default the paper's eq. 26.

    Returns
    -------
    ndarray
        Fused mass in [0, 1], non-decreasing in ``m_s``.
    """
    a, b = balance(m_s, m_f, w_s, rule)
    return _dempster(a, b)


def occupancy_bpa(density: ArrayLike, rho_c: float = 0.5) -> NDArray[np.float64]:
    """Occupancy BPA: m(C) = ρ / (ρ + ρ_c).

    Parameters
    ----------
    density : array_like
        ρ, expected people per m², >= 0.
    rho_c : float
        Crowding density ρ_c (people/m²), > 0: the density at which m(C) = 0.5.
    """
    rho_c = ck.scalar(rho_c, "rho_c", "people/m², the crowding density", gt=0.0)
    r = ck.in_range(ck.float_array(density, "density"), "density", 0.0, unit="people/m²")
    return r / (r + rho_c)


def occupancy_density(
    mass: ArrayLike, rho_c: float = 0.5, rho_max: float | None = 5.4
) -> NDArray[np.float64]:
    """Inverse of :func:`occupancy_bpa`: ρ = min(ρ_c m / (1 − m), ρ_max) (people/m²).

    Parameters
    ----------
    mass : array_like
        m(C) in [0, 1].
    rho_c : float
        Crowding density (people/m²), > 0.
    rho_max : float or None
        Cap (people/m²), > 0; default 5.4, the jam density of Weidmann's speed–density relation.
        Eq. 30 readily returns m = 1 (or within rounding of it), whose uncapped density is
        infinite. ``None``: cap only at the density of m = 1 − 1e-12.
    """
    rho_c = ck.scalar(rho_c, "rho_c", "people/m², the crowding density", gt=0.0)
    if rho_max is not None:
        rho_max = ck.scalar(rho_max, "rho_max", "people/m², the density cap", gt=0.0)
    m = np.minimum(check_mass(mass, "mass"), 1.0 - 1e-12)
    rho = rho_c * m / (1.0 - m)
    return rho if rho_max is None else np.minimum(rho, rho_max)


def peak_bpa(counts: ArrayLike, peak: float | None = None) -> NDArray[np.float64]:
    """Peak-scaled BPA: m(C) = min(c / c_peak, 1), c_peak the largest count unless given.

    Parameters
    ----------
    counts : array_like
        c, expected people per cell, >= 0.
    peak : float, optional
        c_peak (people per cell), > 0; default ``max(counts)``. All-zero counts (no peak) give 0.

    Returns
    -------
    ndarray
        Masses in [0, 1], same shape as ``counts``.
    """
    c = ck.in_range(ck.float_array(counts, "counts"), "counts", 0.0, unit="people per cell")
    if peak is None:
        peak = float(c.max()) if c.size else 0.0
        if peak <= 0.0:
            return np.zeros_like(c, dtype=float)
    else:
        peak = ck.scalar(peak, "peak", "people per cell, the peak count", gt=0.0)
    return np.minimum(c / peak, 1.0)
