"""Loaders for the recorded crowds in the data folder, into the trajectory table ``t, id, x, y, vx, vy``.

The folder is ``$RHO_BENCH_DATA`` if set, else ``<project root>/../shared/data/crowds`` (its
README describes the files). Velocities come from finite differences per id
(:func:`~rho_bench.worlds.trajectories.add_velocities`), not from any velocity column in a file.

- ATC (``atc_20121024/atc-1024-H_{test,train}.csv``): ``t`` is Unix time (s), ``x, y`` in m.
- ETH/UCY (``eth_ucy/*.txt``): ``t = frame × 0.04`` s (annotated frames step by 10 at 2.5 Hz,
  Δt = 0.4 s), ``x, y`` in m.
- Edinburgh (``edinburgh_forum/tracks.*.txt``): pixels → m at 24.7 mm/px (the README's scale),
  image y flipped so y points up (``y = (480 − y_px) × 0.0247``); ``t = frame / 9`` s (the README's
  ≈ 9 fps), relative to the file's first frame 0.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from memory import atc
from rho_bench.worlds.trajectories import add_velocities

__all__ = [
    "DataMissing",
    "data_dir",
    "load_atc",
    "load_atc_hours",
    "load_eth_ucy",
    "load_edinburgh",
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
    """The crowd-data folder: ``$RHO_BENCH_DATA`` or ``<project root>/../shared/data/crowds``."""
    return atc.data_root()


def _file(sub: str, name: str) -> Path:
    base = data_dir()
    p = base / sub / name
    if not p.is_file():
        raise DataMissing(
            f"{name}: not found at {p}. Put the crowd data folder (with {sub}/{name}) at {base}, "
            "or set RHO_BENCH_DATA to the folder that holds it (see its README.md)."
        )
    return p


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


def load_eth_ucy(name: str) -> pd.DataFrame:
    """An ETH/UCY scene (``biwi_eth``, ``biwi_hotel``, ``crowds_zara01``, ``crowds_zara03``,
    ``students001``, ``uni_examples``; with or without ``.txt``) as a trajectory table
    (``t = frame × 0.04`` s, ``x, y`` m)."""
    fname = name if name.endswith(".txt") else f"{name}.txt"
    f = _file("eth_ucy", fname)
    d = pd.read_csv(f, sep=r"\s+", header=None, names=["frame", "id", "x", "y"], engine="c")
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


def load_edinburgh(day: str) -> pd.DataFrame:
    """An Edinburgh Informatics Forum day file (``24Aug``, ``01Jul``, ``01Aug``, or the file name)
    as a trajectory table: ``id`` = k of ``TRACK.Rk``, pixels → m and frames → s as the module
    docstring states."""
    fname = day if day.startswith("tracks.") else f"tracks.{day}.txt"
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
