"""Recorded scenes as planning worlds: ``recorded:<dataset>/<scene>`` for the ``plan`` task.

A recorded scene builds an :class:`~rho_bench.worlds.instances.Instance` like a simulated scenario
does, so every planner, the scoring (:mod:`rho_bench.evaluation.scoring`) and the closed loop run on
it unchanged; the truth is the recorded people themselves. Choices (all ours where the issue leaves
them open):

- **Recording**: the scene's file (:func:`rho_bench.worlds.datasets.load_scene`), checked (NaN
  positions, a person twice at one time stamp → one line naming the cause), resampled per person to
  :data:`RECORDED_DT` = 0.5 s (:func:`rho_bench.evaluation.real_crowds.resample`).
- **Place, fit part and planning window** (the OLM sees other data of the same place only):

  - ATC ``atc_20121024/atc-1024-H_{test,train}``: the hour H, **complete** (``_train`` + ``_test``;
    the ``_test`` file alone holds a random 10 % of the people, so an hour without its ``_train``
    file is refused, never scaled: planning happens only where the truth is everyone, 13–15 h on
    the shipped data). The OLM is fitted on the complete hours before H (hour 13 has none and is
    refused). Clock: s since 00:00 JST of 24 Oct 2012 (Unix seconds would leave float64 steps of
    2·10⁻⁷ s, coarser than a planner's shortest pieces). Map:
    :data:`~rho_bench.evaluation.real_crowds.ATC_BOUNDS`, 1 m cells, and the static obstacles of
    the occupancy image when it is in the data folder
    (:func:`rho_bench.worlds.atc_map.atc_obstacle_circles`); bounds only without it.
  - Edinburgh ``edinburgh_forum/tracks.<day>``: the tracker repeats a few frames with two
    positions of one person (140 of 76,260 samples on 24 Aug); those are merged to their mean
    position (every other recording refuses a duplicate ``(id, t)``). The OLM is fitted on every
    other day file of the folder (leave one day out; the files carry no clock, so each day's time
    runs from its first frame, the fit days are laid on consecutive days of one axis and the
    planned day on the next); the whole day is the planning window.
  - ETH/UCY and generic ``t,id,x,y`` CSVs: the first 60 % of the recording's span fit the OLM, the
    rest is the planning window.
  - Grid: ATC's above; otherwise :func:`~rho_bench.evaluation.real_crowds.recorded_grid` of the
    scene's (and fit days') samples. The map is the grid's rectangle (bounds; no walls).
- **OLM**: ``olm`` (``fremen`` of order 2, ``whyte``, ``mean``) on people per cell spread by the
  truth's kernel (σ = 0.5 m) in 60 s bins (ETH/UCY, generic: ``fit span / 30`` clipped to [5, 60] s),
  each bin the mean over the samples every 5 s (every ``bin / 5`` s in shorter bins); every OLM
  kind of a place is fitted on the same counts.
- **Start, goal, t0** (:func:`draw_endpoints`): a recorded person of the planning window, drawn with
  ``default_rng([seed, 22])`` among those whose first and last samples are at least
  :func:`min_separation` apart, both clear of the obstacles by ``d_safe``, whose first sample comes
  at least :data:`OBSERVE_FOR_S` after the recording starts (the memory's observation) and whose
  drive the recording covers: ``t0 + 3·|goal − start|/v0 + 20 s`` (the closed loop's time-out) is
  before its end. The robot starts where and when that person entered and goes where they left.
  If no person's drive is covered, the latest-ending candidate is used and the row's
  ``recorded_covered`` is false with ``recorded_ends_after_s`` saying where the recording ran out.
  Candidates are tried in the drawn order; the first whose start no other recorded person is within
  :data:`START_CLEAR_M` = 1.2 m of at t0 is taken (a person entering in a group would otherwise put
  the robot inside a companion).
- **Crowd window**: the instance's table (truth, sensor, closed loop) runs from 11 s before t0 to
  :data:`HORIZON_FACTOR` × the straight-line time + 60 s after it.
- **Working memory**: the robot's sensor at the start (Case 2's: 8 m range, 360°, σ = 0.1 m, miss 5 %,
  0.2 false positives, 2 scans/s; heading to the goal), occluded by the obstacles and the map's
  sides, watches the recorded people for Case 2's :data:`OBSERVE_FOR_S` = 10 s before ``t0``.
- **Robot**: Case 2's (radius 0.3 m, d_safe 0.5 m, 1 m/s).

Caching: the resampled recording and each fitted OLM are stored in the disk cache
(:mod:`rho_bench.worlds.disk_cache`, kinds ``rec`` and ``recolm``, keyed by the files' names, sizes
and modification times and this module's code) and kept per process.
"""

from __future__ import annotations

import functools
import json
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from formulations.obstacles import Obstacles
from memory import Grid, OfflineMemory
from rho_bench.evaluation.real_crowds import ATC_BOUNDS, atc_grid, hour_start, recorded_grid, resample
from rho_bench.memory_lineup import DEFAULT_OLM, MEMORIES, OLMS, build_memories
from rho_bench.worlds import disk_cache
from rho_bench.worlds.atc_map import ATC_MAP_FILE, atc_obstacle_circles
from rho_bench.worlds.datasets import RECORDED_DATASETS, data_dir, load_scene, scene_path
from rho_bench.worlds.feeds import feed_sensor, scan_times
from rho_bench.worlds.instances import Instance
from rho_bench.worlds.olm_fitting import kernel_count_series
from rho_bench.worlds.scenario import SensorSpec
from rho_bench.worlds.scenario_schema import Evaluation, Geometry, GridSpec, Robot, Scenario
from rho_bench.worlds.sensor import Sensor
from rho_bench.worlds.snapshot import World
from rho_bench.worlds.truth import DEFAULT_SIGMA, truth_function

__all__ = [
    "RECORDED_DT",
    "OBSERVE_FOR_S",
    "RECORDED_FIT_FRACTION",
    "RecordedPlace",
    "RecordedInfo",
    "recorded_place",
    "min_separation",
    "draw_endpoints",
    "recorded_instance",
    "map_columns",
]

#: Resampling step (s) of a recording (the truth's and the closed loop's frame period).
RECORDED_DT = 0.5
#: Seconds the robot's sensor watches before t0 (Case 2: ``observe_for = 10``).
OBSERVE_FOR_S = 10.0
#: Share of an ETH/UCY or generic recording's span that fits the OLM.
RECORDED_FIT_FRACTION = 0.6
#: The instance's crowd table ends ``HORIZON_FACTOR · |goal − start| / v0 + 60 s`` after t0: the
#: closed loop's time-out (``3 · length / v0 + 20 s``) of any path up to twice the straight line (a
#: longer drive that outlasts it is flagged ``crowd_ended``); the closed loop's ORCA world holds
#: only the people of that window.
HORIZON_FACTOR = 6.0
#: Nobody else may stand this close (m) to the drawn start at t0 (the personal zone; ours).
START_CLEAR_M = 1.2
#: Case 2's robot and sensor.
ROBOT = Robot(start=(0.0, 0.0), goal=(0.0, 0.0), radius=0.3, d_safe=0.5, speed=1.0)
SENSOR = dict(range=8.0, fov_deg=360.0, noise_sd=0.1, miss_prob=0.05, false_positive_rate=0.2, rate=2.0)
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


@dataclass(frozen=True)
class RecordedInfo:
    """What a recorded instance adds to its row (:func:`map_columns` and the ``recorded_*`` columns)."""

    place: str
    fit_note: str
    t0: float
    person_id: int
    covered: bool
    ends_after_s: float
    bounds: tuple[float, float, float, float]
    circles: tuple[tuple[float, float, float], ...]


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
            ["rho_bench.evaluation.real_crowds", "rho_bench.evaluation.recorded_worlds"],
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
                "rho_bench.evaluation.recorded_worlds",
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


# ---- endpoints -----------------------------------------------------------------------------------
def min_separation(bounds: tuple[float, float, float, float]) -> float:
    """L (m): start and goal at least ``min(8, 0.4 × the map's diagonal)`` apart (ours)."""
    x0, x1, y0, y1 = bounds
    return float(min(8.0, 0.4 * math.hypot(x1 - x0, y1 - y0)))


def draw_endpoints(place: RecordedPlace, seed: int) -> tuple[np.ndarray, np.ndarray, float, RecordedInfo]:
    """Start, goal (m), t0 (s) and the row's info for ``seed`` (the module docstring's rule).

    Raises
    ------
    ValueError
        If no recorded person of the planning window qualifies (too few trajectories).
    """
    d = place.table
    t_lo, t_hi = place.window
    t_rec0 = float(d["t"].min())
    g = d.sort_values(["id", "t"], kind="stable").groupby("id", sort=True)
    first, last = g.first(), g.last()
    s = first[["x", "y"]].to_numpy(float)
    e = last[["x", "y"]].to_numpy(float)
    t0 = first["t"].to_numpy(float)
    dist = np.linalg.norm(e - s, axis=1)
    L = min_separation(place.bounds)
    ok = (dist >= L) & (t0 >= t_lo) & (t0 - OBSERVE_FOR_S >= t_rec0)
    dsafe = ROBOT.d_safe
    if place.obstacles.n_circles and ok.any():
        ok &= place.obstacles.distance_to_points(s) >= dsafe
        ok &= place.obstacles.distance_to_points(e) >= dsafe
    x0, x1, y0, y1 = place.bounds
    inside = (s[:, 0] >= x0) & (s[:, 0] <= x1) & (s[:, 1] >= y0) & (s[:, 1] <= y1)
    ok &= inside & (e[:, 0] >= x0) & (e[:, 0] <= x1) & (e[:, 1] >= y0) & (e[:, 1] <= y1)
    idx = np.flatnonzero(ok)
    if idx.size == 0:
        raise RecordingError(
            f"{place.name}: too few trajectories for a start and goal: no recorded person of the planning "
            f"window [{t_lo:.0f}, {t_hi:.0f}] s walked {L:.1f} m or more between entering and leaving "
            f"(of {len(first)} people)"
        )
    need = t0 + 3.0 * dist / ROBOT.speed + 20.0
    rng = np.random.default_rng([int(seed), 22])
    covered = idx[need[idx] <= t_hi]
    pool = rng.permutation(covered) if covered.size else idx[np.argsort(need[idx], kind="stable")]
    times = d["t"].to_numpy(float)
    k = -1
    for j in pool[:200]:  # the first in the drawn order whose start nobody else stands near at t0
        at = d[(np.abs(times - t0[j]) < 0.5 * RECORDED_DT) & (d["id"].to_numpy() != first.index[j])]
        gap = np.linalg.norm(at[["x", "y"]].to_numpy(float) - s[j], axis=1)
        if not (gap < START_CLEAR_M).any():
            k = int(j)
            break
    if k < 0:
        raise RecordingError(
            f"{place.name}: too few trajectories for a start and goal: every candidate's start has another "
            f"person within {START_CLEAR_M} m at its entry"
        )
    info = RecordedInfo(
        place=place.name,
        fit_note=place.fit_note,
        t0=float(t0[k]),
        person_id=int(first.index[k]),
        covered=bool(need[k] <= t_hi),
        ends_after_s=float(t_hi - t0[k]),
        bounds=tuple(float(v) for v in place.bounds),
        circles=tuple(tuple(round(float(v), 4) for v in c) for c in place.obstacles.circles),
    )
    return s[k].copy(), e[k].copy(), float(t0[k]), info


# ---- the instance --------------------------------------------------------------------------------
def recorded_instance(
    dataset: str,
    scene: str,
    seed: int,
    memory: str = "ppum",
    olm: str = DEFAULT_OLM,
    t_plan: float | None = None,
) -> Instance:
    """The planning instance of ``recorded:<dataset>/<scene>`` for ``seed`` (module docstring).

    ``t_plan`` (s, the recording's clock) overrides the drawn person's entry time (start and goal
    stay that person's).

    Raises
    ------
    ValueError
        As :func:`recorded_place` and :func:`draw_endpoints`; an unknown memory or OLM.
    """
    MEMORIES.get(memory)
    OLMS.get(olm)
    place = recorded_place(dataset, scene)
    start, goal, t0, info = draw_endpoints(place, int(seed))
    if t_plan is not None:
        t0 = float(t_plan)
        if not place.window[0] <= t0 <= place.window[1]:
            raise RecordingError(f"t_plan: must lie in the planning window {place.window} s, got {t0}")
    grid = place.grid
    horizon = t0 + HORIZON_FACTOR * float(np.linalg.norm(goal - start)) / ROBOT.speed + 60.0
    tt, ids = place.table["t"], place.table["id"]
    table = place.table[(tt >= t0 - OBSERVE_FOR_S - 1.0) & (tt <= horizon) & (ids != info.person_id)]
    table = table.reset_index(drop=True)
    truth = truth_function(table, grid, sigma=DEFAULT_SIGMA)
    heading = math.degrees(math.atan2(goal[1] - start[1], goal[0] - start[0]))
    spec = SensorSpec(pose=(float(start[0]), float(start[1]), heading), **SENSOR)
    mem = None
    if memory == "truth":
        density = truth(t0)
    else:
        mem = build_memories(place.olm(olm), [memory], person_sigma=DEFAULT_SIGMA)[memory]
        sensor = Sensor(spec, place.occluders)
        scans = scan_times(sensor, t0 - OBSERVE_FOR_S, t0)
        if hasattr(mem, "observe"):
            feed_sensor([mem], sensor, table, grid, scans, np.random.default_rng([int(seed), 11]))
        density = mem.estimate(t0)
    world = World(place.obstacles, density, start, goal, d_safe=ROBOT.d_safe, t=t0, bounds=place.bounds)
    circles = tuple(tuple(float(v) for v in c) for c in place.obstacles.circles)
    scn = Scenario(
        name=place.name,
        geometry=Geometry(rectangle=place.bounds, obstacles=circles),
        grid=GridSpec(cell=float(grid.cell), bounds=place.bounds),
        robot=Robot(tuple(start), tuple(goal), ROBOT.radius, ROBOT.d_safe, ROBOT.speed),
        sensor=spec,
        duration=float(place.window[1] - float(place.table["t"].min())),
        description=f"recorded scene; OLM fitted on {place.fit_note}",
        evaluation=Evaluation(observe_at=t0 - OBSERVE_FOR_S, observe_for=OBSERVE_FOR_S, t_plan=t0),
        sample_dt=RECORDED_DT,
        source=place.name,
    )
    return Instance(
        scenario=scn,
        seed=int(seed),
        world=world,
        trajectories=table,
        truth=truth,
        obstacles=place.obstacles,
        start=world.start,
        goal=world.goal,
        t_plan=t0,
        memory_name=memory,
        memory=mem,
        grid=grid,
        robot_speed=ROBOT.speed,
        recorded=info,
    )


def map_columns(info: RecordedInfo) -> dict[str, Any]:
    """The row columns of a recorded instance (the map itself is in the row's ``bounds``,
    ``obstacles``, ``walls`` as for every plan).

    ``recorded_t0_s`` (s, the recording's clock: the planning and departure time), ``recorded_fit``
    (what the OLM was fitted on), ``recorded_person`` (the id whose entry and exit gave start, goal
    and t0), ``recorded_covered`` (the recording outlasts the drive's time-out),
    ``recorded_ends_after_s`` (s from t0 to the end of the recording).
    """
    return {
        "recorded_t0_s": info.t0,
        "recorded_fit": info.fit_note,
        "recorded_person": info.person_id,
        "recorded_covered": info.covered,
        "recorded_ends_after_s": info.ends_after_s,
    }


def strict_replay_columns(result: Any, scored: dict[str, Any], scoring: Any) -> dict[str, Any]:
    """The closed loop as a **strict replay** (``crowd_mode = "positions"``: the recorded people never
    see the robot), beside the tethered one of :func:`~rho_bench.evaluation.scoring.score_plan`.

    Columns (only for a plan the scoring accepted, ``scored["success"]``): ``replay_status``
    (``reached``, ``collision``, ``timeout``), ``replay_success`` (arrived without any collision),
    ``replay_time_s`` (s, None unless arrived), ``replay_collisions``, ``replay_min_person_gap_m``
    (m), ``replay_time_stalled_s`` (s), ``replay_crowd_ended`` (the recording ended during the drive),
    and the encounters of the driven trajectory with the recorded people where the loop placed them
    (:func:`rho_bench.evaluation.social.encounters_at_samples`, as ``closed_loop_*`` of
    ``score_plan``): ``replay_intimate_people``, ``replay_intimate_s``, ``replay_personal_people``,
    ``replay_personal_s`` (< 0.45 m and < 1.2 m, centre to centre), ``replay_min_distance_m`` (m).
    """
    from dataclasses import replace

    from rho_bench.evaluation.closed_loop import run_closed_loop
    from rho_bench.evaluation.social import encounters_at_samples, zone_columns

    if not scored.get("success") or scoring.crowd is None:
        return {}
    cfg = replace(scoring.closed_loop, crowd_mode="positions")
    run = run_closed_loop(result.path, scoring.obstacles, scoring.crowd, scoring.t0, cfg)
    cl = run.to_dict()
    arrived = cl.get("status") in ("reached", "collision")
    placed = run.people_placed  # as score_plan's closed loop: the people where the loop placed them
    enc = encounters_at_samples(run.trajectory, placed[:, 0], placed[:, 1], placed[:, 2:])
    return {
        **zone_columns(enc, "replay"),
        "replay_min_distance_m": float(enc.min_distance_m) if np.isfinite(enc.min_distance_m) else None,
        "replay_status": cl.get("status"),
        "replay_success": bool(run.success),
        "replay_time_s": cl.get("arrival_time_s") if arrived else None,
        "replay_collisions": cl.get("collisions"),
        "replay_min_person_gap_m": cl.get("min_person_gap_m"),
        "replay_time_stalled_s": cl.get("time_stalled_s"),
        "replay_crowd_ended": cl.get("crowd_ended"),
    }
