"""The tidy trajectory table every world produces: columns ``t, id, x, y, vx, vy``.

``t`` in s, ``id`` an integer person id, ``x, y`` in m, ``vx, vy`` in m/s; one row per person per
sample, sorted by ``t`` then ``id``.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

__all__ = ["COLUMNS", "SampleIndex", "add_velocities", "positions_at", "check_table"]

COLUMNS = ("t", "id", "x", "y", "vx", "vy")


def add_velocities(df: pd.DataFrame) -> pd.DataFrame:
    """Add ``vx, vy`` (m/s) by finite differences in time per ``id``.

    Central differences where a person has samples on both sides, one-sided at the ends of a track
    (``numpy.gradient`` on the track's own time stamps), 0 for a single-sample track. Returns a new
    table sorted by ``t, id`` with :data:`COLUMNS`.
    """
    d = df[["t", "id", "x", "y"]].sort_values(["id", "t"], kind="stable").reset_index(drop=True)
    vx = np.zeros(len(d))
    vy = np.zeros(len(d))
    ids = d["id"].to_numpy()
    t = d["t"].to_numpy(dtype=float)
    x = d["x"].to_numpy(dtype=float)
    y = d["y"].to_numpy(dtype=float)
    if len(d):
        starts = np.flatnonzero(np.r_[True, ids[1:] != ids[:-1]])
        ends = np.r_[starts[1:], len(d)]
        for a, b in zip(starts, ends, strict=True):
            if b - a >= 2:
                tt = t[a:b]
                if np.all(np.diff(tt) > 0):
                    vx[a:b] = np.gradient(x[a:b], tt)
                    vy[a:b] = np.gradient(y[a:b], tt)
    d["vx"] = vx
    d["vy"] = vy
    return d.sort_values(["t", "id"], kind="stable").reset_index(drop=True)[list(COLUMNS)]


def check_table(df: pd.DataFrame, name: str = "trajectories") -> pd.DataFrame:
    """Raise a ValueError unless ``df`` has the columns ``t, id, x, y`` with finite values."""
    missing = [c for c in ("t", "id", "x", "y") if c not in df.columns]
    if missing:
        raise ValueError(f"{name}: missing columns {missing}; expected {list(COLUMNS)}")
    if len(df) and not np.all(np.isfinite(df[["t", "x", "y"]].to_numpy(dtype=float))):
        raise ValueError(f"{name}: t, x and y must be finite")
    return df


class SampleIndex:
    """The rows of a trajectory table grouped by sample time, for fast repeated look-ups.

    ``positions_at(df, t)`` filters the whole table (and pandas copies its ``attrs``) on every call;
    a sensor fed for an hour at 1 Hz calls it thousands of times. This index sorts the table by
    ``t`` once (stable, so the rows of one sample keep their order) and answers
    :meth:`nearest` with a slice.

    Parameters
    ----------
    df : pandas.DataFrame
        A trajectory table with columns ``t, x, y`` (s, m).
    """

    def __init__(self, df: pd.DataFrame) -> None:
        t = df["t"].to_numpy(dtype=float)
        order = np.argsort(t, kind="stable")
        self._t = t[order]
        self._xy = df[["x", "y"]].to_numpy(dtype=float)[order]
        self.times = np.unique(self._t)
        self._lo = np.searchsorted(self._t, self.times, side="left")
        self._hi = np.searchsorted(self._t, self.times, side="right")

    def nearest(self, t: float) -> np.ndarray:
        """Positions (m), shape ``(N, 2)``, at the sample time nearest to ``t`` (s; ties to the
        earlier one) — the same rows, in the same order, as ``positions_at(df, t)``."""
        times = self.times
        if times.size == 0:
            return np.zeros((0, 2))
        k = int(np.clip(np.searchsorted(times, t), 0, times.size - 1))
        if k > 0 and abs(times[k - 1] - t) <= abs(times[k] - t):
            k -= 1
        return self._xy[self._lo[k] : self._hi[k]]


def positions_at(df: pd.DataFrame, t: float, mode: str = "nearest") -> np.ndarray:
    """True positions (m), shape ``(N, 2)``, of the people present at time ``t`` (s).

    ``mode = "nearest"``: the rows of the sample time nearest to ``t`` (ties to the earlier one).
    ``mode = "linear"``: per person, linear interpolation between its samples bracketing ``t``
    (people whose track does not span ``t`` are absent).
    """
    times = np.unique(df["t"].to_numpy(dtype=float))
    if times.size == 0:
        return np.zeros((0, 2))
    if mode == "nearest":
        k = int(np.clip(np.searchsorted(times, t), 0, times.size - 1))
        if k > 0 and abs(times[k - 1] - t) <= abs(times[k] - t):
            k -= 1
        rows = df[df["t"].to_numpy() == times[k]]
        return rows[["x", "y"]].to_numpy(dtype=float)
    if mode == "linear":
        k = int(np.searchsorted(times, t))
        if k < times.size and times[k] == t:
            rows = df[df["t"].to_numpy() == t]
            return rows[["x", "y"]].to_numpy(dtype=float)
        if k == 0 or k == times.size:
            return np.zeros((0, 2))
        t0, t1 = times[k - 1], times[k]
        a = df[df["t"].to_numpy() == t0].set_index("id")[["x", "y"]]
        b = df[df["t"].to_numpy() == t1].set_index("id")[["x", "y"]]
        common = a.index.intersection(b.index)
        w = (t - t0) / (t1 - t0)
        return ((1 - w) * a.loc[common].to_numpy(float) + w * b.loc[common].to_numpy(float)).reshape(-1, 2)
    raise ValueError(f"mode: must be 'nearest' or 'linear', got {mode!r}")
