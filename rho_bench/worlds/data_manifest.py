"""The manifest of the recorded crowds: every expected file, its public source and its SHA-256.

The manifest ships inside the package (``rho_bench/worlds/crowd_data.json``, package data), so a
clone or an install without the shared data folder knows what to fetch and how to check it. It was
made once from the data folder's ``README.md`` (source repository, commit and path of each file)
and ``SHA256SUMS``; ``tests/test_data_command.py`` checks that it still agrees with both when the
shared folder is present. Its JSON layout::

    {"format": 1, "about": "...",
     "datasets": {"<dataset folder>": [
        {"name": "<file name>", "sha256": "<64 hex>", "bytes": <int>, "url": "<raw-file URL>",
         "archive_sha256": "<64 hex>", "member": "<name in the zip>"},   # the last two: a file in a zip
        ...]}}

A file's status in a data folder (:func:`file_status`) is ``present`` (its SHA-256 matches),
``missing`` or ``corrupt`` (a file is there, its SHA-256 differs).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

__all__ = [
    "MANIFEST_PATH",
    "STATUSES",
    "DataFile",
    "FileStatus",
    "Manifest",
    "load_manifest",
    "sha256_of",
    "file_status",
    "folder_status",
]

#: The manifest shipped with the package.
MANIFEST_PATH = Path(__file__).with_name("crowd_data.json")
#: The statuses of an expected file in a data folder.
STATUSES = ("present", "missing", "corrupt")
_HEX64 = re.compile(r"[0-9a-f]{64}")
_CHUNK = 1 << 20

Status = Literal["present", "missing", "corrupt"]


@dataclass(frozen=True)
class DataFile:
    """One expected file of the data folder.

    Attributes
    ----------
    dataset : str
        Its folder in the data folder (``eth_ucy``, ...).
    name : str
        Its file name there.
    sha256 : str
        SHA-256 of its bytes (64 lower-case hex digits).
    size : int
        Its size in bytes.
    url : str
        Where to download it: the file itself or, with ``member``, a zip archive holding it.
    archive_sha256 : str or None
        SHA-256 of the archive at ``url`` (only with ``member``).
    member : str or None
        Name of the file inside the archive at ``url``; ``None`` when ``url`` is the file.
    """

    dataset: str
    name: str
    sha256: str
    size: int
    url: str
    archive_sha256: str | None = None
    member: str | None = None

    @property
    def key(self) -> str:
        """``<dataset>/<name>``: the file's path in the data folder."""
        return f"{self.dataset}/{self.name}"

    def path(self, folder: str | os.PathLike) -> Path:
        """Its path in the data folder ``folder``."""
        return Path(folder) / self.dataset / self.name


@dataclass(frozen=True)
class FileStatus:
    """An expected file as found in a data folder.

    Attributes
    ----------
    file : DataFile
        The manifest entry.
    path : Path
        Where it was looked for.
    status : {"present", "missing", "corrupt"}
        ``corrupt``: a file is there but its SHA-256 is not the manifest's.
    sha256 : str or None
        The SHA-256 found (``None`` if missing).
    size : int or None
        The size found in bytes (``None`` if missing).
    """

    file: DataFile
    path: Path
    status: Status
    sha256: str | None
    size: int | None


@dataclass(frozen=True)
class Manifest:
    """Every expected file, grouped by dataset folder (in the manifest's order).

    Attributes
    ----------
    files : tuple of DataFile
        The expected files.
    source : Path or None
        The JSON file it was read from.
    """

    files: tuple[DataFile, ...]
    source: Path | None = None

    @property
    def datasets(self) -> tuple[str, ...]:
        """The dataset folder names, in manifest order."""
        return tuple(dict.fromkeys(f.dataset for f in self.files))

    def select(self, names: Sequence[str] = ()) -> list[DataFile]:
        """The files of the datasets ``names`` (all when empty).

        Raises
        ------
        ValueError
            On a name that is not a dataset of the manifest (the message lists the known ones).
        """
        known = self.datasets
        bad = [n for n in names if n not in known]
        if bad:
            raise ValueError(
                f"dataset: unknown {', '.join(repr(b) for b in bad)}; known: {', '.join(known)}"
            )
        wanted = set(names) or set(known)
        return [f for f in self.files if f.dataset in wanted]

    def file(self, key: str) -> DataFile:
        """The entry of ``<dataset>/<name>``; ``KeyError`` naming the key if there is none."""
        for f in self.files:
            if f.key == key:
                return f
        raise KeyError(f"{key}: not a file of the crowd-data manifest {self.source}")


def _field(entry: dict, key: str, kind: type, where: str) -> object:
    v = entry.get(key)
    if not isinstance(v, kind) or isinstance(v, bool):
        raise ValueError(f"{where}: field {key!r} must be a {kind.__name__}, got {v!r}")
    return v


def _entry(dataset: str, entry: object, where: str) -> DataFile:
    if not isinstance(entry, dict):
        raise ValueError(f"{where}: each file must be a JSON object, got {entry!r}")
    name = str(_field(entry, "name", str, where))
    at = f"{where}: {dataset}/{name}"
    if not name or "/" in name or "\\" in name or name in (".", ".."):
        raise ValueError(f"{at}: 'name' must be a plain file name")
    sha = str(_field(entry, "sha256", str, at))
    size = int(_field(entry, "bytes", int, at))  # type: ignore[arg-type]
    url = str(_field(entry, "url", str, at))
    if not _HEX64.fullmatch(sha):
        raise ValueError(f"{at}: 'sha256' must be 64 lower-case hex digits, got {sha!r}")
    if size < 0:
        raise ValueError(f"{at}: 'bytes' must be >= 0, got {size}")
    member = entry.get("member")
    archive = entry.get("archive_sha256")
    if (member is None) != (archive is None):
        raise ValueError(f"{at}: 'member' and 'archive_sha256' go together (a file inside a zip)")
    if member is not None:
        member = str(_field(entry, "member", str, at))
        archive = str(_field(entry, "archive_sha256", str, at))
        if not _HEX64.fullmatch(archive):
            raise ValueError(f"{at}: 'archive_sha256' must be 64 lower-case hex digits, got {archive!r}")
    return DataFile(dataset, name, sha, size, url, archive, member)


def load_manifest(path: str | os.PathLike | None = None) -> Manifest:
    """Read a manifest (default: the one shipped, :data:`MANIFEST_PATH`).

    Parameters
    ----------
    path : str or os.PathLike, optional
        A JSON file of the layout in the module docstring (tests and private mirrors pass their own).

    Raises
    ------
    ValueError
        If the file is not such a manifest (the message names the file and the field).
    FileNotFoundError
        If the file does not exist.
    """
    p = MANIFEST_PATH if path is None else Path(path)
    try:
        raw = json.loads(p.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise ValueError(f"manifest {p}: not JSON: {exc}") from None
    if not isinstance(raw, dict) or raw.get("format") != 1 or not isinstance(raw.get("datasets"), dict):
        raise ValueError(f'manifest {p}: expected {{"format": 1, "datasets": {{...}}}}')
    files: list[DataFile] = []
    for dataset, entries in raw["datasets"].items():
        if not dataset or "/" in dataset or "\\" in dataset or dataset in (".", ".."):
            raise ValueError(f"manifest {p}: dataset {dataset!r} must be a plain folder name")
        if not isinstance(entries, list) or not entries:
            raise ValueError(f"manifest {p}: dataset {dataset!r} must list its files")
        files.extend(_entry(dataset, e, f"manifest {p}") for e in entries)
    keys = [f.key for f in files]
    if len(set(keys)) != len(keys):
        dup = sorted({k for k in keys if keys.count(k) > 1})
        raise ValueError(f"manifest {p}: files listed twice: {', '.join(dup)}")
    return Manifest(tuple(files), p)


def sha256_of(path: str | os.PathLike) -> str:
    """SHA-256 (hex) of the bytes of the file at ``path``, read in 1 MiB chunks."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(_CHUNK), b""):
            h.update(chunk)
    return h.hexdigest()


def file_status(folder: str | os.PathLike, file: DataFile) -> FileStatus:
    """The status of ``file`` in the data folder ``folder`` (hashes the file if it is there)."""
    p = file.path(folder)
    if not p.is_file():
        return FileStatus(file, p, "missing", None, None)
    sha = sha256_of(p)
    return FileStatus(file, p, "present" if sha == file.sha256 else "corrupt", sha, p.stat().st_size)


def folder_status(folder: str | os.PathLike, files: Iterable[DataFile]) -> list[FileStatus]:
    """:func:`file_status` of each of ``files`` in ``folder``, in order."""
    return [file_status(folder, f) for f in files]
