"""The nine-cell fit's candidate forms, their least squares and the selection rule (R1–R5).

The forms, the rule and the confidence region are written out in :mod:`rho_bench.evaluation.calibration`;
here each form's design columns (:data:`COLUMNS`), its fit on the cells (:func:`fit_form`,
:class:`FormFit`), the rule's choice (:func:`choose_form`, :class:`NineCellFit`) and the A*-only
constants as a form (:func:`astar_only_fit`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import stats

from rho_bench.evaluation.calibration_data import FEATURES, POWERS, ArrayLike1, straight_line_m
from rho_bench.evaluation.yardsticks import ROBOT_CROWD_ASTAR_KAPPA, ROBOT_CROWD_ASTAR_V0

__all__ = [
    "FORMS",
    "LEVEL",
    "COLUMNS",
    "FormFit",
    "NineCellFit",
    "design_matrix",
    "least_squares",
    "fit_form",
    "choose_form",
    "astar_only_fit",
]

#: The candidate forms, in the rule's order (:mod:`rho_bench.evaluation.calibration`).
FORMS: tuple[str, ...] = ("linear", "power", "quadratic", "trip-delay")
#: Confidence level of the free-flow bound (rule R2) and of the sensitivity region.
LEVEL: float = 0.95

#: Design columns of each form variant (``one``: the trip delay's constant).
COLUMNS: dict[str, tuple[str, ...]] = {
    "linear": ("length_m", "load_p1"),
    "quadratic": ("length_m", "load_p1", "load_p2"),
    "trip-delay": ("one", "length_m", "load_p1"),
    **{f"power-{p:g}": ("length_m", f"load_p{p:g}") for p in POWERS if p != 1.0},
}


def _variants(form: str) -> list[str]:
    """The fixed-point variants of a form (``power``: one per grid exponent)."""
    return [v for v in COLUMNS if v.startswith("power-")] if form == "power" else [form]


def _n_params(form: str) -> int:
    return 3 if form == "power" else len(COLUMNS[form])


@dataclass(frozen=True)
class FormFit:
    """One form fitted on the nine cells (:mod:`rho_bench.evaluation.calibration`, rules R1–R2).

    Attributes
    ----------
    form : str
        One of :data:`FORMS`.
    p : float
        The load's exponent (1 unless ``power``).
    columns : list of str
        The design columns (:data:`FEATURES` names, ``one`` for the trip delay).
    coef : list of float
        θ: the least-squares coefficients on ``columns`` (s/m for ``length_m``, s·m^(2p−1) for a load, s
        for ``one``).
    cov : list of list of float
        ``s² (XᵀX)⁻¹``, the covariance of θ.
    v0 : float
        Free speed ``1 / θ_length`` (m/s).
    kappa, mu, delay_s : float
        κ (m^(2p)), μ (m⁴; ``quadratic``, else 0), t_d (s; ``trip-delay``, else 0).
    v0_read : float
        The speed the loads were read at (m/s; the fixed point, equal to ``v0`` to ``tol``).
    predicted_s, residuals_s : list of float
        Per cell: the fit (s) and ``predicted − paper`` (s).
    rms_s : float
        RMS of the residuals (s).
    dof : int
        n − k.
    t_free_s, t_free_lo_s, t_free_hi_s : float
        The straight line's free-flow time (s) and its two-sided :data:`LEVEL` interval (rule R2).
    physical : bool
        Rule R1.
    loo_residuals_s : list of float
        Held-out errors (s), one per cell left out (rule R4).
    loo_rms_s : float
    """

    form: str
    p: float
    columns: list[str]
    coef: list[float]
    cov: list[list[float]]
    v0: float
    kappa: float
    mu: float
    delay_s: float
    v0_read: float
    predicted_s: list[float]
    residuals_s: list[float]
    rms_s: float
    dof: int
    t_free_s: float
    t_free_lo_s: float
    t_free_hi_s: float
    physical: bool
    loo_residuals_s: list[float] = field(default_factory=list)
    loo_rms_s: float = math.nan

    def time(self, features: Mapping[str, Any] | NDArray[np.float64], coef: ArrayLike1 | None = None) -> Any:
        """Travel time(s) (s) of paths with ``features`` (a mapping of :data:`FEATURES` names to numbers
        or arrays), under θ = ``coef`` (default the fit's)."""
        th = np.asarray(self.coef if coef is None else coef, dtype=float)
        return sum(th[j] * _column(features, c) for j, c in enumerate(self.columns))


def _column(features: Mapping[str, Any] | NDArray[np.float64], name: str) -> Any:
    if isinstance(features, Mapping):
        if name == "one":
            ref = np.asarray(features["length_m"], dtype=float)
            return np.ones_like(ref) if ref.ndim else 1.0
        return np.asarray(features[name], dtype=float)
    f = np.asarray(features, dtype=float)
    return np.ones(f.shape[:-1]) if name == "one" else f[..., FEATURES.index(name)]


def design_matrix(features: NDArray[np.float64], columns: Sequence[str]) -> NDArray[np.float64]:
    """The design matrix of ``columns`` on rows of :data:`FEATURES`, shape (rows, len(columns))."""
    return np.column_stack([_column(features, c) for c in columns])


def least_squares(X: NDArray[np.float64], T: NDArray[np.float64]) -> NDArray[np.float64]:
    """θ minimising ``|X θ − T|²`` (``X`` shape (n, k), ``T`` in s), shape (k,)."""
    theta, *_ = np.linalg.lstsq(X, T, rcond=None)
    return theta


def _sse(features: NDArray[np.float64], columns: Sequence[str], T: NDArray[np.float64]) -> float:
    X = design_matrix(features, columns)
    r = X @ least_squares(X, T) - T
    return float(r @ r)


def fit_form(
    form: str,
    features: Mapping[str, NDArray[np.float64]],
    targets: ArrayLike1,
    v0_read: Mapping[str, float] | None = None,
    straight_m: float | None = None,
    level: float = LEVEL,
    loo: bool = True,
) -> FormFit:
    """Least squares of one form on the cells (rules R1, R2 and the held-out score of R4).

    Parameters
    ----------
    form : str
        One of :data:`FORMS`.
    features : mapping
        Per variant of the form (``linear``, ``power-0.5``, …) the cells' :data:`FEATURES` at that
        variant's reading, shape (cells, len(FEATURES)).
    targets : array_like, shape (cells,)
        The paper's times (s).
    v0_read : mapping, optional
        Per variant, the speed its features were read at (m/s), recorded only.
    straight_m : float, optional
        The straight start–goal length (m); default :func:`straight_line_m` of ``case2``.
    level : float
        Two-sided confidence level of ``T_free``.
    loo : bool
        Also score the form by leaving each cell out.

    Raises
    ------
    ValueError
        On an unknown form, a missing variant, or fewer cells than the form has parameters + 1.
    """
    if form not in FORMS:
        raise ValueError(f"form: unknown {form!r}; known: {', '.join(FORMS)}")
    T = np.asarray(targets, dtype=float)
    k = _n_params(form)
    if T.size <= k:
        raise ValueError(f"targets: {form} has {k} parameters and needs more than {k} cells, got {T.size}")
    variants = _variants(form)
    missing = [v for v in variants if v not in features]
    if missing:
        raise ValueError(f"features: no reading for {', '.join(missing)}")
    best = min(variants, key=lambda v: _sse(np.asarray(features[v], dtype=float), COLUMNS[v], T))
    cols = COLUMNS[best]
    X = design_matrix(np.asarray(features[best], dtype=float), cols)
    theta = least_squares(X, T)
    pred = X @ theta
    res = pred - T
    dof = T.size - k
    s2 = float(res @ res) / dof
    cov = s2 * np.linalg.pinv(X.T @ X)
    j_len = cols.index("length_m")
    a = float(theta[j_len])
    v0 = 1.0 / a if a > 0 else math.nan
    get = {c: float(theta[j]) for j, c in enumerate(cols)}
    load = cols[j_len + 1]
    p = float(load.removeprefix("load_p"))
    L0 = straight_line_m() if straight_m is None else float(straight_m)
    x0 = np.array([1.0 if c == "one" else (L0 if c == "length_m" else 0.0) for c in cols])
    t_free = float(x0 @ theta)
    half = float(stats.t.ppf(0.5 + level / 2, dof) * math.sqrt(max(float(x0 @ cov @ x0), 0.0)))
    physical = a > 0 and all(v >= 0 for c, v in get.items() if c != "length_m")
    loo_res: list[float] = []
    if loo:
        for i in range(T.size):
            keep = np.arange(T.size) != i
            sub = {v: np.asarray(features[v], dtype=float)[keep] for v in variants}
            f = fit_form(form, sub, T[keep], straight_m=L0, level=level, loo=False)
            xi = np.asarray(features[_variant_of(f)], dtype=float)[i]
            loo_res.append(float(f.time(xi) - T[i]))
    return FormFit(
        form=form,
        p=p,
        columns=list(cols),
        coef=[float(x) for x in theta],
        cov=cov.tolist(),
        v0=v0,
        kappa=get[load] / a if a > 0 else math.nan,
        mu=get.get("load_p2", 0.0) / a if form == "quadratic" and a > 0 else 0.0,
        delay_s=get.get("one", 0.0),
        v0_read=float((v0_read or {}).get(best, math.nan)),
        predicted_s=[float(x) for x in pred],
        residuals_s=[float(x) for x in res],
        rms_s=float(np.sqrt(np.mean(res**2))),
        dof=dof,
        t_free_s=t_free,
        t_free_lo_s=t_free - half,
        t_free_hi_s=t_free + half,
        physical=bool(physical),
        loo_residuals_s=loo_res,
        loo_rms_s=float(np.sqrt(np.mean(np.square(loo_res)))) if loo_res else math.nan,
    )


def _variant_of(fit: FormFit) -> str:
    return f"power-{fit.p:g}" if fit.form == "power" else fit.form


def choose_form(fits: Mapping[str, FormFit], limit: float) -> tuple[str, str]:
    """Rules R3–R5: the chosen form and why."""
    others = [f for f in FORMS if f != "linear"]

    def by_score(names: list[str]) -> str:
        return min(names, key=lambda n: (round(fits[n].loo_rms_s, 2), _n_params(n), FORMS.index(n)))

    for bound, tag in ((lambda f: f.t_free_hi_s, "upper 95 % bound"), (lambda f: f.t_free_s, "point value")):
        lin = fits["linear"]
        if lin.physical and bound(lin) < limit:
            rule = "R3" if tag.startswith("upper") else "R5 (the upper bound was not met by any form)"
            return "linear", f"{rule}: linear's {tag} of T_free {bound(lin):.2f} s < {limit} s"
        ok = [n for n in others if fits[n].physical and bound(fits[n]) < limit]
        if ok:
            win = by_score(ok)
            rule = "R4" if tag.startswith("upper") else "R5 (the upper bound was not met by any form)"
            return win, (
                f"{rule}: linear's {tag} of T_free {bound(lin):.2f} s >= {limit} s; among "
                + ", ".join(f"{n} (LOO RMS {fits[n].loo_rms_s:.2f} s)" for n in ok)
                + f", {win} has the lowest held-out residual"
            )
    return "linear", (
        f"R5: no form puts the straight line's free-flow time below {limit} s; the paper's RHO column "
        "stays impossible under every form tried"
    )


@dataclass(frozen=True)
class NineCellFit:
    """Every form fitted on a record and the rule's choice.

    Attributes
    ----------
    chosen : str
        The form rules R3–R5 chose.
    reason : str
    fits : dict of str to FormFit
    cells : list of (planner, memory, crowd)
    targets_s : list of float
    straight_m : float
    astar_only_predicted_s : list of float
        The A*-only fit's time (s) of every cell (its reading of the record), if recorded.
    """

    chosen: str
    reason: str
    fits: dict[str, FormFit]
    cells: list[tuple[str, str, int]]
    targets_s: list[float]
    straight_m: float
    astar_only_predicted_s: list[float]

    @property
    def fit(self) -> FormFit:
        """The chosen form's fit."""
        return self.fits[self.chosen]


def astar_only_fit() -> FormFit:
    """The A*-only constants as a ``linear`` :class:`FormFit` (no region: three cells, one dof)."""
    a = 1.0 / ROBOT_CROWD_ASTAR_V0
    L0 = straight_line_m()
    return FormFit(
        "linear",
        1.0,
        ["length_m", "load_p1"],
        [a, ROBOT_CROWD_ASTAR_KAPPA * a],
        [[0.0, 0.0], [0.0, 0.0]],
        ROBOT_CROWD_ASTAR_V0,
        ROBOT_CROWD_ASTAR_KAPPA,
        0.0,
        0.0,
        ROBOT_CROWD_ASTAR_V0,
        [],
        [],
        math.nan,
        1,
        L0 * a,
        L0 * a,
        L0 * a,
        True,
    )
