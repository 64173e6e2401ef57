"""Loaders for the recorded crowds in the data folder, into the trajectory table ``t, id, x, y, vx, vy``.

The folder is :func:`memory.data_folder.data_root`'s: ``$RHO_BENCH_DATA`` if set, else
``<project root>/../shared/data/crowds`` if present, else the user's data folder
``$XDG_DATA_HOME/rho-bench/crowds`` (``~/.local/share/rho-bench/crowds``), where
``rho-bench data fetch`` puts the files (:mod:`rho_bench.worlds.data_manifest` lists them).
Velocities come from finite differences per id (:func:`~rho_bench.worlds.trajectories.add_velocities`),
not from any velocity column in a file.

- ATC (``atc_20121024/atc-1024-H_{test,train}.csv``): ``t`` is Unix time (s), ``x, y`` in m.
- ETH/UCY (``eth_ucy/*.txt``): ``t = frame × 0.04`` s (annotated frames step by 10 at 2.5 Hz,
  Δt = 0.4 s), ``x, y`` in m.
- Edinburgh (``edinburgh_forum/tracks.*.txt``): pixels → m at 24.7 mm/px (the README's scale),
  image y flipped so y points up (``y = (480 − y_px) × 0.0247``); ``t = frame / 9`` s (the README's
  ≈ 9 fps), relative to the file's first frame 0.

Every loader also takes a path (an :class:`os.PathLike`) to a file of its format anywhere, and
:func:`load_atc_file` reads one ATC CSV. **Recorded scenes** (:data:`RECORDED_DATASETS`): a scene is
``<dataset>/<scene>``, ``<dataset>`` a folder of the data folder (``eth_ucy``, ``edinburgh_forum``,
``atc_20121024``) and ``<scene>`` a file stem in it (``biwi_hotel``, ``tracks.24Aug``,
``atc-1024-13_test``); the folder picks the format, so a file a user drops into a folder is a scene
(:func:`recorded_scenes`, :func:`scene_path`, :func:`load_scene`).

**Generic recordings.** Any other folder of the data folder holds scenes too: each
``<folder>/<name>.csv`` whose first line is the header ``t,id,x,y`` (s, an integer person id, m) is
the scene ``<folder>/<name>`` (:func:`load_generic_csv`). Such a file is taken as it is, so it is
refused with one line naming the cause when a position or time is NaN or a person has two rows at
one time stamp.
"""

from __future__ import annotations

import os
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from memory import atc
from memory.data_folder import data_root
from rho_bench.worlds.trajectories import add_velocities

__all__ = [
    "DataMissing",
    "data_dir",
    "load_atc",
    "load_atc_hours",
    "load_eth_ucy",
    "load_edinburgh",
    "load_atc_file",
    "load_generic_csv",
    "GENERIC_HEADER",
    "RecordedDataset",
    "RECORDED_DATASETS",
    "recorded_scenes",
    "scene_path",
    "load_scene",
    "EDINBURGH_M_PER_PX",
    "EDINBURGH_FPS",
    "ETH_UCY_S_PER_FRAME",
]

EDINBURGH_M_PER_PX = 0.0247
EDINBURGH_FPS = 9.0
EDINBURGH_IMAGE_HEIGHT = 480
ETH_UCY_S_PER_FRAME = 0.04


class DataMissing(FileNotFoundError, ValueError):
    """A recorded-crowd file is not where the loaders look (the message says which file and where)."""


def data_dir() -> Path:
    """The crowd-data folder (:func:`memory.data_folder.data_root`; see the module docstring)."""
    return data_root()


def _file(sub: str, name: str) -> Path:
    base = data_dir()
    p = base / sub / name
    if not p.is_file():
        raise DataMissing(
            f"{name}: not found at {p}. Run `rho-bench data fetch {sub}` (it puts {sub}/ into {base}), "
            "or set RHO_BENCH_DATA to a folder that holds it."
        )
    return p


def _existing(p: Path) -> Path:
    if not p.is_file():
        raise DataMissing(f"{p.name}: not found at {p}")
    return p


def load_atc_file(path: str | os.PathLike) -> pd.DataFrame:
    """One ATC CSV anywhere (no header; ``time, person_id, x, y, velocity, motion_angle``) as a
    trajectory table: ``t`` Unix time (s), ``id``, ``x, y`` (m), ``vx, vy`` (m/s, by finite
    differences). Rows repeating a ``(t, id)`` are dropped."""
    f = _existing(Path(path))
    try:
        d = pd.read_csv(f, header=None, names=list(atc.ATC_COLUMNS))
    except (pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        what = "time, person_id, x, y, velocity, motion_angle"
        raise ValueError(f"{f.name}: not an ATC CSV ({what}): {exc}") from None
    cols = d[["time", "person_id", "x", "y"]]
    if not len(d) or cols.isna().to_numpy().any():
        raise ValueError(f"{f.name}: not an ATC CSV: expected numeric time, person_id, x, y as columns 1-4")
    d = d.rename(columns={"time": "t", "person_id": "id"})[["t", "id", "x", "y"]]
    d["id"] = d["id"].astype(np.int64)
    d = d.drop_duplicates(["t", "id"]).sort_values(["t", "id"], kind="stable").reset_index(drop=True)
    return add_velocities(d)


def load_atc(hour: int, part: str = "both") -> pd.DataFrame:
    """One hour of the ATC day (24 Oct 2012), ``hour`` 9–20 (JST), as a trajectory table.

    The files are read by :func:`memory.atc.load_atc` (the one ATC reader; its error names any
    missing file and where to put it).

    Parameters
    ----------
    hour : int
        Start hour (JST) of the file ``atc-1024-<hour>_<part>.csv``.
    part : {"test", "train", "both"}
        ``test``: ~10 % of the people (all hours but 16); ``train``: the other ~90 % (13–15 only);
        ``both``: their union, the complete hour (13–15).

    Returns
    -------
    DataFrame
        ``t`` Unix time (s), ``id`` the ATC track id, ``x, y`` (m), ``vx, vy`` (m/s).
    """
    return load_atc_hours([hour], part)


def load_atc_hours(hours: Sequence[int], part: str = "both") -> pd.DataFrame:
    """Several ATC hours in one trajectory table (a track crossing an hour boundary is merged by id).

    Parameters are those of :func:`load_atc`, with ``hours`` a sequence of hours (JST).
    """
    if part not in ("test", "train", "both"):
        raise ValueError(f"part: must be 'test', 'train' or 'both', got {part!r}")
    parts = ("test", "train") if part == "both" else (part,)
    d = atc.load_atc([int(h) for h in hours], parts)
    d = d.rename(columns={"time": "t", "person_id": "id"})[["t", "id", "x", "y"]]
    d["id"] = d["id"].astype(np.int64)
    d = d.drop_duplicates(["t", "id"]).sort_values(["t", "id"], kind="stable").reset_index(drop=True)
    return add_velocities(d)


def load_eth_ucy(name: str | os.PathLike) -> pd.DataFrame:
    """An ETH/UCY scene as a trajectory table (``t = frame × 0.04`` s, ``x, y`` m).

    Parameters
    ----------
    name : str or os.PathLike
        A scene of ``eth_ucy/`` (``biwi_eth``, ``biwi_hotel``, ``crowds_zara01``, ``crowds_zara03``,
        ``students001``, ``uni_examples``; with or without ``.txt``), or the path of any file in
        that format (whitespace-separated ``frame ped_id x y``, no header).
    """
    if isinstance(name, os.PathLike):
        f = _existing(Path(name))
        fname = f.name
    else:
        fname = name if name.endswith(".txt") else f"{name}.txt"
        f = _file("eth_ucy", fname)
    try:
        d = pd.read_csv(f, sep=r"\s+", header=None, names=["frame", "id", "x", "y"], engine="c")
    except (pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise ValueError(f"{fname}: not an ETH/UCY file (frame ped_id x y): {exc}") from None
    if d.shape[1] != 4 or d.isna().to_numpy().any() or not d.shape[0]:
        raise ValueError(f"{fname}: not an ETH/UCY file: expected 4 numeric columns frame ped_id x y")
    out = pd.DataFrame(
        {
            "t": d["frame"].to_numpy(dtype=float) * ETH_UCY_S_PER_FRAME,
            "id": d["id"].to_numpy(dtype=float).astype(np.int64),
            "x": d["x"].to_numpy(dtype=float),
            "y": d["y"].to_numpy(dtype=float),
        }
    )
    return add_velocities(out)


_TRACK = re.compile(r"TRACK\.R(\d+)\s*=\s*\[(.*?\])\s*\]\s*;", re.S)


def load_edinburgh(day: str | os.PathLike) -> pd.DataFrame:
    """An Edinburgh Informatics Forum day file as a trajectory table.

    ``id`` = k of ``TRACK.Rk``, pixels → m and frames → s as the module docstring states.

    Parameters
    ----------
    day : str or os.PathLike
        ``24Aug``, ``01Jul``, ``01Aug`` or a file name of ``edinburgh_forum/`` (``tracks.24Aug`` with
        or without ``.txt``), or the path of any file in that format.
    """
    if isinstance(day, os.PathLike):
        f = _existing(Path(day))
        fname = f.name
    else:
        fname = day if day.startswith("tracks.") else f"tracks.{day}.txt"
        fname = fname if fname.endswith(".txt") else f"{fname}.txt"
        f = _file("edinburgh_forum", fname)
    text = f.read_text(encoding="utf-8", errors="replace")
    ids, xs, ys, ts = [], [], [], []
    for m in _TRACK.finditer(text):
        k = int(m.group(1))
        body = m.group(2).replace("[", " ").replace("]", " ").replace(";", " ")
        vals = np.array(body.split(), dtype=float)
        if vals.size % 3:
            raise ValueError(f"{fname}: TRACK.R{k} does not hold [x y t] triples")
        v = vals.reshape(-1, 3)
        ids.append(np.full(v.shape[0], k, dtype=np.int64))
        xs.append(v[:, 0])
        ys.append(v[:, 1])
        ts.append(v[:, 2])
    if not ids:
        raise ValueError(f"{fname}: no TRACK.Rk blocks found; is it an Edinburgh Forum tracks file?")
    d = pd.DataFrame(
        {
            "t": np.concatenate(ts) / EDINBURGH_FPS,
            "id": np.concatenate(ids),
            "x": np.concatenate(xs) * EDINBURGH_M_PER_PX,
            "y": (EDINBURGH_IMAGE_HEIGHT - np.concatenate(ys)) * EDINBURGH_M_PER_PX,
        }
    )
    return add_velocities(d)


# ----------------------------------------------------------------------------------------------------
# recorded scenes: <dataset folder>/<file stem>
# ----------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RecordedDataset:
    """One folder of the data folder whose files are scenes of one format.

    Attributes
    ----------
    folder : str
        Folder name inside the data folder.
    suffix : str
        File name ending of a scene (``.txt``, ``.csv``); the scene name is the name without it.
    load : callable
        ``load(path) -> DataFrame``: the trajectory table ``t, id, x, y, vx, vy`` (s, m, m/s).
    format : str
        One line naming the format (for error messages).
    """

    folder: str
    suffix: str
    load: Callable[[os.PathLike], pd.DataFrame]
    format: str


#: The dataset folders a recorded scene can come from, by folder name.
RECORDED_DATASETS: dict[str, RecordedDataset] = {
    "eth_ucy": RecordedDataset(
        "eth_ucy", ".txt", load_eth_ucy, "ETH/UCY: whitespace-separated frame ped_id x y (m), 2.5 Hz"
    ),
    "edinburgh_forum": RecordedDataset(
        "edinburgh_forum", ".txt", load_edinburgh, "Edinburgh Forum tracks file (TRACK.Rk=[[x y frame];...];)"
    ),
    "atc_20121024": RecordedDataset(
        "atc_20121024", ".csv", load_atc_file, "ATC CSV: time (Unix s), person_id, x, y (m), velocity, angle"
    ),
}


#: The header line that makes ``<folder>/<name>.csv`` a generic recorded scene.
GENERIC_HEADER = "t,id,x,y"


def _generic_header(path: Path) -> bool:
    try:
        with path.open(encoding="utf-8", errors="replace") as fh:
            return fh.readline().strip().replace(" ", "") == GENERIC_HEADER
    except OSError:
        return False


def load_generic_csv(path: str | os.PathLike) -> pd.DataFrame:
    """A generic recording ``t,id,x,y`` (header line; s, integer id, m) as a trajectory table.

    Raises
    ------
    ValueError
        One line naming the file and the cause: not that header, a non-numeric or NaN value, a
        non-integer id, or a person with two rows at one time stamp (duplicate ``(id, t)``).
    """
    f = _existing(Path(path))
    if not _generic_header(f):
        raise ValueError(f"{f.name}: a generic recording starts with the header line {GENERIC_HEADER}")
    try:
        d = pd.read_csv(f, skipinitialspace=True)
    except (pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise ValueError(f"{f.name}: not a CSV of {GENERIC_HEADER}: {exc}") from None
    try:
        vals = d[["t", "id", "x", "y"]].apply(pd.to_numeric, errors="raise").to_numpy(dtype=float)
    except (ValueError, TypeError, KeyError) as exc:
        raise ValueError(f"{f.name}: non-numeric value in {GENERIC_HEADER} ({exc})") from None
    bad = ~np.isfinite(vals)
    if bad.any():
        r, c = np.argwhere(bad)[0]
        what = ("t", "id", "x", "y")[c]
        raise ValueError(
            f"{f.name}: NaN or infinite {what} on data line {r + 1}; every row needs t, id, x, y"
        )
    if not vals.shape[0]:
        raise ValueError(f"{f.name}: no rows after the header {GENERIC_HEADER}")
    if np.any(vals[:, 1] != np.round(vals[:, 1])):
        raise ValueError(f"{f.name}: id must be an integer person id")
    out = pd.DataFrame({"t": vals[:, 0], "id": vals[:, 1].astype(np.int64), "x": vals[:, 2], "y": vals[:, 3]})
    dup = out.duplicated(["id", "t"])
    if dup.any():
        r = int(np.flatnonzero(dup.to_numpy())[0])
        raise ValueError(
            f"{f.name}: duplicate time stamp: person {out['id'][r]} has two rows at t = {out['t'][r]:g} s "
            f"(data line {r + 1})"
        )
    out = out.sort_values(["t", "id"], kind="stable").reset_index(drop=True)
    return add_velocities(out)


def _generic(folder: str) -> RecordedDataset:
    return RecordedDataset(folder, ".csv", load_generic_csv, f"generic CSV with the header {GENERIC_HEADER}")


def _dataset(dataset: str) -> RecordedDataset:
    if dataset not in RECORDED_DATASETS:
        if dataset and "/" not in dataset and dataset not in (".", "..") and (data_dir() / dataset).is_dir():
            return _generic(dataset)
        raise ValueError(
            f"recorded: unknown dataset folder {dataset!r}; known: {', '.join(RECORDED_DATASETS)} "
            f"(folders of the data folder {data_dir()})"
        )
    return RECORDED_DATASETS[dataset]


def recorded_scenes() -> list[tuple[str, str]]:
    """Every ``(dataset, scene)`` found in the data folder (sorted per dataset; none if it is absent)."""
    out: list[tuple[str, str]] = []
    base = data_dir()
    for name, ds in RECORDED_DATASETS.items():
        folder = base / name
        if folder.is_dir():
            files = [p for p in folder.iterdir() if p.is_file() and p.name.endswith(ds.suffix)]
            stems = sorted(p.name[: -len(ds.suffix)] for p in files)
            out.extend((name, s) for s in stems if s)
    if base.is_dir():
        for folder in sorted(p for p in base.iterdir() if p.is_dir() and p.name not in RECORDED_DATASETS):
            files = sorted(p for p in folder.iterdir() if p.is_file() and p.suffix == ".csv")
            out.extend((folder.name, p.stem) for p in files if _generic_header(p))
    return out


def scene_path(dataset: str, scene: str) -> Path:
    """The file of scene ``<dataset>/<scene>``: ``<data folder>/<dataset>/<scene><suffix>``.

    Raises
    ------
    ValueError
        On an unknown dataset folder (the message lists the known ones).
    DataMissing
        If the file is not there (the message says what to put where, and the scenes found).
    """
    ds = _dataset(dataset)
    if not scene or "/" in scene or "\\" in scene or scene in (".", ".."):
        raise ValueError(f"recorded: scene must be a file stem in {dataset}/, got {scene!r}")
    folder = data_dir() / ds.folder
    p = folder / f"{scene}{ds.suffix}"
    if p.is_file() and ds.folder not in RECORDED_DATASETS and not _generic_header(p):
        raise ValueError(
            f"recorded:{dataset}/{scene}: {p} does not start with the header line {GENERIC_HEADER}"
        )
    if not p.is_file():
        found = [s for d, s in recorded_scenes() if d == dataset]
        raise DataMissing(
            f"recorded:{dataset}/{scene}: no file {p.name} in {folder}; put a file of the folder's "
            f"format ({ds.format}) there (`rho-bench data fetch {dataset}` restores the recorded ones), "
            f"or set RHO_BENCH_DATA to a data folder holding {dataset}/{p.name}; "
            f"scenes found in {dataset}/: {', '.join(found) or '(none)'}"
        )
    return p


def load_scene(dataset: str, scene: str) -> pd.DataFrame:
    """The trajectory table (``t, id, x, y, vx, vy``; s, m, m/s) of scene ``<dataset>/<scene>``,
    read by the loader of the dataset folder's format (see :func:`scene_path` for the errors)."""
    p = scene_path(dataset, scene)
    return _dataset(dataset).load(p)
