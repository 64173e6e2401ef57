"""Recorded scenes read for planning: the checked, resampled recording of a place, its map, its
planning window and its OLMs fitted on other data of the same place only.

The rules are :mod:`rho_bench.evaluation.recorded_worlds`' (its module docstring); this module holds
the reading (:func:`recorded_place`, kept per process and in the disk cache) and the OLM fit
(:meth:`RecordedPlace.olm`).
"""

from __future__ import annotations

import functools
import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from formulations.obstacles import Obstacles
from memory import Grid, OfflineMemory
from rho_bench.evaluation.real_crowds import ATC_BOUNDS, atc_grid, hour_start, recorded_grid, resample
from rho_bench.memory_lineup import DEFAULT_OLM, OLMS
from rho_bench.worlds import disk_cache
from rho_bench.worlds.atc_map import ATC_MAP_FILE, atc_obstacle_circles
from rho_bench.worlds.datasets import RECORDED_DATASETS, data_dir, load_scene, scene_path
from rho_bench.worlds.olm_fitting import kernel_count_series
from rho_bench.worlds.scenario_schema import Robot
from rho_bench.worlds.truth import DEFAULT_SIGMA

__all__ = [
    "RECORDED_DT",
    "RECORDED_FIT_FRACTION",
    "ROBOT",
    "RecordingError",
    "RecordedPlace",
    "recorded_place",
]


#: Resampling step (s) of a recording (the truth's and the closed loop's frame period).
RECORDED_DT = 0.5
#: Share of an ETH/UCY or generic recording's span that fits the OLM.
RECORDED_FIT_FRACTION = 0.6
#: Case 2's robot.
ROBOT = Robot(start=(0.0, 0.0), goal=(0.0, 0.0), radius=0.3, d_safe=0.5, speed=1.0)
_ATC_SCENE = re.compile(r"^atc-1024-(\d{1,2})_(test|train)$")
_ATC_BIN_S = 60.0
_EDINBURGH_BIN_S = 60.0
_DAY_S = 86400.0
#: The ATC scenes' clock origin: 00:00 JST of 24 Oct 2012 (Unix s).
_ATC_T0 = hour_start(0)
#: The OLM's counts use the samples every this many s (a 60 s bin averages 12 instants; ours).
_FIT_SAMPLE_S = 5.0


class RecordingError(ValueError):
    """A recording that cannot be planned in (the message names the scene and the cause)."""


@dataclass(frozen=True, eq=False)
class RecordedPlace:
    """One recorded scene, ready to draw planning instances from.

    Attributes
    ----------
    name : str
        ``recorded:<dataset>/<scene>``.
    table : DataFrame
        The resampled recording of the scene (``t, id, x, y, vx, vy``; s, m, m/s).
    grid : Grid
    obstacles : Obstacles
        Static obstacles (ATC's blocks; none elsewhere).
    window : tuple of float
        ``(t_lo, t_hi)`` (s): when planning may start and the recording's end.
    fit_note : str
        What the OLM was fitted on (one line, for the row).
    fit_key : tuple
        What identifies the fit data (the disk cache's key).
    """

    name: str
    table: pd.DataFrame
    grid: Grid
    obstacles: Obstacles
    window: tuple[float, float]
    fit_note: str
    fit_key: tuple
    _fit_table: pd.DataFrame
    _fit_spans: tuple[tuple[float, float, float], ...]
    _bin_s: float
    _query_offset: float = 0.0

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """The map rectangle ``(xmin, xmax, ymin, ymax)`` (m): the grid's."""
        return self.grid.bounds

    @property
    def occluders(self) -> Obstacles:
        """What occludes the sensor: the obstacles and the map rectangle's four sides."""
        x0, x1, y0, y1 = self.bounds
        sides = [[x0, y0, x1, y0], [x1, y0, x1, y1], [x1, y1, x0, y1], [x0, y1, x0, y0]]
        return Obstacles(circles=self.obstacles.circles, segments=sides)

    def olm(self, olm: str = DEFAULT_OLM) -> OfflineMemory:
        """The OLM of kind ``olm`` fitted on the fit part (disk-cached, see the module docstring)."""
        return _fitted_olm(self, str(olm))


# ---- reading and checking ------------------------------------------------------------------------
def _file_stamp(p: Path) -> list:
    st = p.stat()
    return [p.name, int(st.st_size), int(st.st_mtime_ns)]


def _check_raw(df: pd.DataFrame, name: str, merge_duplicates: bool = False) -> pd.DataFrame:
    """The table, refused on NaN positions or duplicate ``(id, t)`` (merged by their mean position
    instead with ``merge_duplicates``: the Edinburgh tracker's repeated frames)."""
    xy = df[["t", "x", "y"]].to_numpy(dtype=float)
    if not np.isfinite(xy).all():
        r = int(np.flatnonzero(~np.isfinite(xy).all(axis=1))[0])
        raise RecordingError(f"{name}: NaN or infinite position or time in row {r + 1} of the recording")
    dup = df.duplicated(["id", "t"])
    if dup.any() and merge_duplicates:
        merged = df.groupby(["id", "t"], as_index=False, sort=False)[["x", "y"]].mean()
        return merged.sort_values(["t", "id"], kind="stable").reset_index(drop=True)
    if dup.any():
        r = int(np.flatnonzero(dup.to_numpy())[0])
        raise RecordingError(
            f"{name}: duplicate time stamps: person {int(df['id'].iloc[r])} has two rows at "
            f"t = {float(df['t'].iloc[r]):g} s"
        )
    return df


def _dump_table(df: pd.DataFrame) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    return {"columns": list(df.columns)}, {f"col_{c}": df[c].to_numpy() for c in df.columns}


def _restore_table(params: dict[str, Any], arrays: dict[str, np.ndarray]) -> pd.DataFrame:
    return pd.DataFrame({c: arrays[f"col_{c}"] for c in params["columns"]})


def _resampled(files: list[Path], load, name: str, merge_duplicates: bool = False) -> pd.DataFrame:
    """The checked, resampled table of ``load()`` (disk-cached by the files' stamps)."""

    def build() -> pd.DataFrame:
        return resample(_check_raw(load(), name, merge_duplicates), RECORDED_DT)

    key = {
        "kind": "rec",
        "files": [_file_stamp(p) for p in files],
        "dt": RECORDED_DT,
        "merge_duplicates": bool(merge_duplicates),
        "code": disk_cache.code_version(
            ["rho_bench.evaluation.real_crowds", "rho_bench.evaluation.recorded_places"],
            [_check_raw, resample],
        ),
    }
    return disk_cache.load_or_build("rec", key, build, _dump_table, _restore_table)


def _atc_files(hour: int) -> tuple[Path, Path] | None:
    folder = data_dir() / "atc_20121024"
    a, b = folder / f"atc-1024-{hour}_test.csv", folder / f"atc-1024-{hour}_train.csv"
    return (a, b) if a.is_file() and b.is_file() else None


def _atc_place(name: str, hour: int) -> RecordedPlace:
    from rho_bench.worlds.datasets import load_atc_file

    files = _atc_files(hour)
    if files is None:
        raise RecordingError(
            f"{name}: ATC hour {hour} lacks atc-1024-{hour}_train.csv; its _test file alone holds a random "
            "10 % of the people, so planning is done only in complete hours (_train + _test: 13-15 h "
            "on the shipped data)"
        )

    def both(fs: tuple[Path, ...]) -> pd.DataFrame:
        d = pd.concat([load_atc_file(p)[["t", "id", "x", "y"]] for p in fs], ignore_index=True)
        d["t"] = d["t"] - _ATC_T0  # s since 00:00 JST: Unix seconds leave float64 ~2e-7 s steps
        return d.sort_values(["t", "id"], kind="stable").reset_index(drop=True)

    table = _resampled(list(files), lambda: both(files), name)
    fit_hours = [h for h in range(0, hour) if _atc_files(h) is not None]
    if not fit_hours:
        raise RecordingError(
            f"{name}: no complete ATC hour before {hour} h to fit the OLM on (needs atc-1024-H_train.csv "
            "and _test.csv for an earlier H; the shipped data are complete for 13-15 h)"
        )
    fit_files = [p for h in fit_hours for p in _atc_files(h)]
    fit = _resampled(fit_files, lambda: both(tuple(fit_files)), f"ATC hours {fit_hours}")
    walked = np.vstack([table[["x", "y"]].to_numpy(float), fit[["x", "y"]].to_numpy(float)])
    img = data_dir() / "atc_20121024" / ATC_MAP_FILE
    circles = atc_obstacle_circles(img, ATC_BOUNDS, walked) if img.is_file() else np.zeros((0, 3))
    t_lo = hour_start(hour) - _ATC_T0
    spans = tuple((hour_start(h) - _ATC_T0, hour_start(h) - _ATC_T0 + 3600.0, 0.0) for h in fit_hours)
    return RecordedPlace(
        name=name,
        table=table,
        grid=atc_grid(1.0),
        obstacles=Obstacles(circles=circles),
        window=(t_lo, float(table["t"].max())),
        fit_note=f"ATC complete hours {','.join(map(str, fit_hours))} (before {hour} h)",
        fit_key=tuple(tuple(_file_stamp(p)) for p in fit_files),
        _fit_table=fit,
        _fit_spans=spans,
        _bin_s=_ATC_BIN_S,
    )


def _edinburgh_place(name: str, scene: str) -> RecordedPlace:
    ds = RECORDED_DATASETS["edinburgh_forum"]
    p = scene_path("edinburgh_forum", scene)
    table = _resampled([p], lambda: ds.load(p), name, merge_duplicates=True)
    others = sorted(q for q in p.parent.iterdir() if q.is_file() and q.name.endswith(ds.suffix) and q != p)
    if not others:
        raise RecordingError(f"{name}: no other Edinburgh day file in {p.parent} to fit the OLM on")
    parts = [
        _resampled([q], functools.partial(ds.load, q), f"edinburgh_forum/{q.stem}", merge_duplicates=True)
        for q in others
    ]
    fit = pd.concat(parts, ignore_index=True)
    # no clock: day k of the fit is laid on day k of one axis, the planned day on the next one
    spans = tuple(
        (float(d["t"].min()), float(d["t"].max()), k * _DAY_S - float(d["t"].min()))
        for k, d in enumerate(parts)
    )
    grid = recorded_grid(pd.concat([table[["x", "y"]], fit[["x", "y"]]], ignore_index=True))
    return RecordedPlace(
        name=name,
        table=table,
        grid=grid,
        obstacles=Obstacles(),
        window=(float(table["t"].min()), float(table["t"].max())),
        fit_note="Edinburgh days " + ",".join(q.name[len("tracks.") : -len(ds.suffix)] for q in others),
        fit_key=tuple(tuple(_file_stamp(q)) for q in others),
        _fit_table=fit,
        _fit_spans=spans,
        _bin_s=_EDINBURGH_BIN_S,
        _query_offset=len(parts) * _DAY_S - float(table["t"].min()),
    )


def _split_place(name: str, dataset: str, scene: str) -> RecordedPlace:
    p = scene_path(dataset, scene)
    table = _resampled([p], lambda: load_scene(dataset, scene), name)
    if table["t"].nunique() < 2:
        raise RecordingError(f"{name}: the recording spans less than {RECORDED_DT} s after resampling")
    t_first, t_last = float(table["t"].min()), float(table["t"].max())
    t_split = t_first + RECORDED_FIT_FRACTION * (t_last - t_first)
    fit = table[table["t"] < t_split]
    return RecordedPlace(
        name=name,
        table=table,
        grid=recorded_grid(table),
        obstacles=Obstacles(),
        window=(t_split, t_last),
        fit_note=f"first {RECORDED_FIT_FRACTION:.0%} of the recording ({t_split - t_first:.0f} s)",
        fit_key=(tuple(_file_stamp(p)), RECORDED_FIT_FRACTION),
        _fit_table=fit,
        _fit_spans=((t_first, t_split, 0.0),),
        _bin_s=float(np.clip((t_split - t_first) / 30.0, 5.0, 60.0)),
    )


@functools.lru_cache(maxsize=8)
def _place(dataset: str, scene: str, root: str) -> RecordedPlace:
    name = f"recorded:{dataset}/{scene}"
    if dataset == "atc_20121024":
        scene_path(dataset, scene)
        m = _ATC_SCENE.match(scene)
        if m is None:
            raise RecordingError(f"{name}: an ATC scene is named atc-1024-<hour>_test or _train")
        place = _atc_place(name, int(m.group(1)))
    elif dataset == "edinburgh_forum":
        place = _edinburgh_place(name, scene)
    else:
        place = _split_place(name, dataset, scene)
    w = float(place.table["x"].max() - place.table["x"].min()) if len(place.table) else 0.0
    h = float(place.table["y"].max() - place.table["y"].min()) if len(place.table) else 0.0
    need = 2.0 * ROBOT.d_safe
    if w < need or h < need:
        raise RecordingError(
            f"{name}: the scene ({w:.2f} m x {h:.2f} m walked) is smaller than the robot "
            f"(needs at least 2 d_safe = {need:g} m each way)"
        )
    return place


def recorded_place(dataset: str, scene: str) -> RecordedPlace:
    """The place of ``recorded:<dataset>/<scene>`` (kept per process and data folder).

    Raises
    ------
    ValueError
        A missing file (naming it and the fetch command), or a recording refused by the module's
        rules (NaN positions, duplicate time stamps, an incomplete ATC hour, no fit data, a scene
        smaller than the robot), in one line naming the cause.
    """
    return _place(str(dataset), str(scene), str(data_dir()))


# ---- the OLM -------------------------------------------------------------------------------------
def _fit_key(place: RecordedPlace) -> dict[str, Any]:
    grid = place.grid
    return {
        "place": place.name,
        "fit": json.loads(json.dumps(place.fit_key)),
        "grid": [float(grid.origin[0]), float(grid.origin[1]), float(grid.cell), list(grid.shape)],
        "bin_s": place._bin_s,
        "sigma_m": DEFAULT_SIGMA,
        "code": disk_cache.code_version(
            [
                "rho_bench.evaluation.recorded_places",
                "rho_bench.worlds.olm_fitting",
                "rho_bench.worlds.truth",
            ],
            [kernel_count_series],
        ),
    }


@functools.lru_cache(maxsize=8)
def _fit_counts(place: RecordedPlace) -> tuple[np.ndarray, np.ndarray]:
    """``(times (T,), counts (T, ny, nx))`` the OLMs of ``place`` are fitted on (every kind shares
    them; disk-cached as ``reccounts``). A bin averages the samples every :data:`_FIT_SAMPLE_S` s."""

    def build() -> tuple[np.ndarray, np.ndarray]:
        times, counts = [], []
        ft = place._fit_table
        step = min(_FIT_SAMPLE_S, place._bin_s / 5.0)
        thin = ft[np.isclose(np.mod(ft["t"].to_numpy(float) + 1e-6, step), 0.0, atol=1e-3)]
        for a, b, offset in place._fit_spans:
            part = thin[(thin["t"] >= a) & (thin["t"] <= b)]
            tk, ck = kernel_count_series(part, place.grid, place._bin_s, a, b, DEFAULT_SIGMA)
            times.append(tk + offset)
            counts.append(ck)
        t = np.concatenate(times)
        order = np.argsort(t, kind="stable")
        return t[order], np.concatenate(counts)[order]

    key = {"kind": "reccounts", **_fit_key(place), "sample_s": _FIT_SAMPLE_S}
    return disk_cache.load_or_build(
        "reccounts",
        key,
        build,
        lambda tc: ({}, {"times": tc[0], "counts": tc[1]}),
        lambda _p, a: (np.asarray(a["times"]), np.asarray(a["counts"])),
    )


@functools.lru_cache(maxsize=16)
def _fitted_olm(place: RecordedPlace, olm: str) -> OfflineMemory:
    kind = OLMS.get(olm)
    grid = place.grid

    def build():
        t, c = _fit_counts(place)
        return kind.make(None, 2).fit(t, c)

    if kind.restore is None:
        model = build()
    else:
        key = {
            "kind": "recolm",
            "olm": olm,
            "settings": json.loads(json.dumps(kind.settings(2), default=str)),
            **_fit_key(place),
            "sample_s": _FIT_SAMPLE_S,
        }
        model = disk_cache.load_or_build("recolm", key, build, lambda m: m.to_arrays(), kind.restore)
    return OfflineMemory(grid, _Shifted(model, -place._query_offset))


class _Shifted:
    """A fitted count model queried on its fit axis: ``predict(t) = model.predict(t − t_ref)``.

    ATC (Unix time) and split recordings are fitted on their own clock (``t_ref = 0``); the
    Edinburgh days are laid on consecutive days of one axis and the planned day is the next one.
    """

    def __init__(self, model: Any, t_ref: float) -> None:
        self.model, self.t_ref = model, float(t_ref)

    def predict(self, t: float) -> np.ndarray:
        return self.model.predict(float(t) - self.t_ref)

    def predict_cells(self, t: float, cells: np.ndarray) -> np.ndarray:
        part = getattr(self.model, "predict_cells", None)
        if part is None:
            return np.asarray(self.predict(t)).ravel()[cells]
        return part(float(t) - self.t_ref, cells)
