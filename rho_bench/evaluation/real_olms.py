"""The OLMs on long real recordings: fitted on earlier hours or days, scored on later ones.

No sensor and no fusion: each OLM's prediction (:data:`~rho_bench.memory_lineup.OLMS`: ``fremen``,
``whyte``, ``mean`` — the per-cell mean) at the centre of every 60 s bin of the evaluated part,
normalised to sum 1 (Remark 1), against the bin's observed people per cell likewise normalised;
RMSE over the cells, averaged over the bins of each evaluated hour or day. Both the fit's and the
truth's counts spread each person by the truth's kernel (σ = 0.5 m,
:func:`~rho_bench.worlds.olm_fitting.kernel_count_series`), after per-person resampling to 1 s
(:func:`~rho_bench.evaluation.real_crowds.resample`). Bins with nobody in them are not scored (a
normalised empty map is undefined); their count is reported.

- :func:`atc_hours` — ATC, 24 Oct 2012: fitted on 09:00–15:00 (hours 9–15; the recording starts
  at 09:20, so the fit starts at the first minute with data), scored hour by hour on 17:00–20:00
  (hours 17–20; the recording ends 20:26). Only the ``_test`` files (a random ~10 % of the people) exist
  for hours 9–12 and 17–20, so **every hour uses its ``_test`` file only**: the same ~10 % sample
  throughout (hour 16 is withheld from the data folder altogether).
- :func:`edinburgh_days` — Edinburgh Forum, three days: fitted on two days, scored on the third, each
  day held out once. The files carry no clock, so time is the frame time since the file's frame 0;
  the two fit days are laid back to back 24 h apart and the models' longest period is 24 h, so a
  pattern of the time since capture started is what they can learn.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from memory import Grid
from memory.gmm import normalize
from rho_bench.evaluation.real_crowds import atc_grid, hour_start, recorded_grid, resample
from rho_bench.memory_lineup import OLMS, make_olm_model
from rho_bench.worlds.datasets import data_dir, load_atc_hours, load_edinburgh
from rho_bench.worlds.olm_fitting import kernel_count_series
from rho_bench.worlds.truth import DEFAULT_SIGMA

__all__ = [
    "OLM_NAMES",
    "ATC_FIT_HOURS",
    "ATC_EVAL_HOURS",
    "EDINBURGH_DAYS",
    "OLMScores",
    "score_olms",
    "atc_hours",
    "edinburgh_days",
    "missing_atc_hours",
]

OLM_NAMES = ("fremen", "whyte", "mean")
ATC_FIT_HOURS = tuple(range(9, 16))
ATC_EVAL_HOURS = (17, 18, 19, 20)
EDINBURGH_DAYS = ("24Aug", "01Jul", "01Aug")
#: Bin (s) of the counts, the longest candidate period of the Edinburgh models (s), FreMEn order.
BIN_S = 60.0
DAY_S = 86400.0
ORDER = 2


@dataclass
class OLMScores:
    """RMSE of each OLM per evaluated unit (an hour or a held-out day).

    Attributes
    ----------
    units : dict
        Unit label → {OLM name → mean RMSE over the unit's scored bins}.
    bins : dict
        Unit label → number of scored bins (60 s each).
    empty_bins : dict
        Unit label → bins with nobody in them (not scored).
    missing : list of str
        Files that were asked for but are not in the data folder.
    """

    units: dict = field(default_factory=dict)
    bins: dict = field(default_factory=dict)
    empty_bins: dict = field(default_factory=dict)
    missing: list = field(default_factory=list)


def _check_olms(olms: Sequence[str]) -> tuple[str, ...]:
    olms = tuple(str(o) for o in olms)
    if not olms:
        raise ValueError("olms: need at least one OLM name")
    for o in olms:
        OLMS.get(o)  # ValueError "olm: unknown ..." naming the known kinds
    return olms


def score_olms(
    models: dict,
    grid: Grid,
    truth_df: pd.DataFrame,
    t0: float,
    t1: float,
    offset: float = 0.0,
    sigma: float = DEFAULT_SIGMA,
) -> tuple[dict, int, int]:
    """Mean RMSE of each fitted model over the 60 s bins of ``[t0, t1)`` (s) of ``truth_df``.

    The model is asked at bin centre + ``offset`` (s). Returns ({name: RMSE}, scored bins, empty bins).
    """
    tc, counts = kernel_count_series(truth_df, grid, BIN_S, t0, t1, sigma)
    keep = counts.reshape(len(tc), -1).sum(axis=1) > 0
    errs = {k: [] for k in models}
    for t, c in zip(tc[keep], counts[keep], strict=True):
        q = normalize(c)
        for k, m in models.items():
            p = normalize(np.asarray(m.predict(float(t) + offset), dtype=float))
            errs[k].append(float(np.sqrt(np.mean((p - q) ** 2))))
    out = {k: float(np.mean(v)) if v else math.nan for k, v in errs.items()}
    return out, int(keep.sum()), int((~keep).sum())


def missing_atc_hours(hours: Sequence[int]) -> list[str]:
    """The ``atc-1024-<h>_test.csv`` files of ``hours`` absent from the data folder."""
    folder = data_dir() / "atc_20121024"
    return [
        f"atc_20121024/atc-1024-{h}_test.csv"
        for h in hours
        if not (folder / f"atc-1024-{h}_test.csv").is_file()
    ]


def atc_hours(
    fit_hours: Sequence[int] = ATC_FIT_HOURS,
    eval_hours: Sequence[int] = ATC_EVAL_HOURS,
    olms: Sequence[str] = OLM_NAMES,
    sigma: float = DEFAULT_SIGMA,
) -> OLMScores:
    """ATC: OLMs fitted on ``fit_hours``, scored per hour of ``eval_hours`` (see the module docstring).

    Hours whose file is absent are left out and listed in ``missing``.

    Raises
    ------
    ValueError
        An unknown OLM (``olm: ...``), an evaluated hour not after every fit hour (``eval_hours``), or
        no fit hour present (``fit_hours``).
    """
    olms = _check_olms(olms)
    fit_hours = tuple(int(h) for h in fit_hours)
    eval_hours = tuple(int(h) for h in eval_hours)
    if not fit_hours or not eval_hours:
        raise ValueError("fit_hours, eval_hours: need at least one hour each")
    if min(eval_hours) <= max(fit_hours):
        raise ValueError(
            f"eval_hours: must all come after the fit hours {list(fit_hours)}, got {list(eval_hours)}"
        )
    out = OLMScores(missing=missing_atc_hours(fit_hours + eval_hours))
    have_fit = [h for h in fit_hours if f"atc_20121024/atc-1024-{h}_test.csv" not in out.missing]
    if not have_fit:
        raise ValueError(f"fit_hours: none of {list(fit_hours)} is in the data folder")
    grid = atc_grid()
    fit = resample(load_atc_hours(have_fit, part="test"))
    t0 = math.floor(float(fit["t"].min()) / BIN_S) * BIN_S
    t1 = hour_start(max(have_fit)) + 3600.0
    tc, counts = kernel_count_series(fit, grid, BIN_S, t0, t1, sigma)
    models = {o: make_olm_model(o, None, ORDER).fit(tc, counts) for o in olms}
    for h in eval_hours:
        if f"atc_20121024/atc-1024-{h}_test.csv" in out.missing:
            continue
        df = resample(load_atc_hours([h], part="test"))
        label = f"{h:02d}:00–{h + 1:02d}:00"
        out.units[label], out.bins[label], out.empty_bins[label] = score_olms(
            models, grid, df, hour_start(h), hour_start(h) + 3600.0, sigma=sigma
        )
    return out


def edinburgh_days(
    days: Sequence[str] = EDINBURGH_DAYS, olms: Sequence[str] = OLM_NAMES, sigma: float = DEFAULT_SIGMA
) -> OLMScores:
    """Edinburgh: each day held out once, the OLMs fitted on the others (see the module docstring).

    Raises
    ------
    ValueError
        An unknown OLM (``olm: ...``) or fewer than two days present (``days``).
    """
    olms = _check_olms(olms)
    folder = data_dir() / "edinburgh_forum"
    present = [d for d in days if (folder / f"tracks.{d}.txt").is_file()]
    out = OLMScores(missing=[f"edinburgh_forum/tracks.{d}.txt" for d in days if d not in present])
    if len(present) < 2:
        raise ValueError(f"days: need at least two Edinburgh days in the data folder, found {present}")
    data = {d: resample(load_edinburgh(d)) for d in present}
    grid = recorded_grid(pd.concat(list(data.values()), ignore_index=True))
    for held in present:
        times, counts = [], []
        for k, d in enumerate(x for x in present if x != held):
            df = data[d]
            tk, ck = kernel_count_series(df, grid, BIN_S, 0.0, float(df["t"].max()) + 1.0, sigma)
            times.append(tk + k * DAY_S)
            counts.append(ck)
        models = {
            o: make_olm_model(o, DAY_S, ORDER).fit(np.concatenate(times), np.concatenate(counts))
            for o in olms
        }
        df = data[held]
        label = f"{held} (fit on {', '.join(x for x in present if x != held)})"
        out.units[label], out.bins[label], out.empty_bins[label] = score_olms(
            models, grid, df, 0.0, float(df["t"].max()) + 1.0, offset=(len(present) - 1) * DAY_S, sigma=sigma
        )
    return out
