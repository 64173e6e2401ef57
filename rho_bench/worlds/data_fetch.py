"""Restore the recorded crowds into a data folder: download from the public sources, or copy from
a local mirror, and verify every file against the manifest (:mod:`rho_bench.worlds.data_manifest`).

For each expected file:

- a file already in the data folder whose SHA-256 matches is left alone (``kept``);
- otherwise the bytes come from the mirror (``<mirror>/<dataset>/<name>``, the data folder's own
  layout) or from the file's URL (:func:`urllib.request.urlopen`, with a timeout). For a file
  inside a zip (``member`` in the manifest), the whole archive is downloaded to a temporary file,
  its SHA-256 checked against ``archive_sha256``, and that one member extracted;
- the bytes are written to a temporary file in the destination folder while being hashed, and only
  if the hash matches is that file ``fsync``-ed and renamed onto the final name (``os.replace``), so
  a reader never sees a partial or unverified file (``written``, or ``replaced`` for a corrupt one);
- a file the mirror lacks, or whose source bytes do not match, is ``failed``: nothing is written.

A network failure other than an HTTP error (no route, no name resolution, a timeout) stops the run
with :class:`DataFetchError`: one line naming the file, the URL and the cause.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
import zipfile
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO, Literal
from urllib import error as urlerror
from urllib import request

from rho_bench.worlds.data_manifest import DataFile, file_status

__all__ = ["ACTIONS", "DEFAULT_TIMEOUT_S", "USER_AGENT", "DataFetchError", "FetchOutcome", "fetch"]

#: What happened to a file, in the order the summary lists them.
ACTIONS = ("kept", "written", "replaced", "failed")
#: Seconds a download may wait for the server at each connect or read.
DEFAULT_TIMEOUT_S = 30.0
USER_AGENT = "rho-bench-data-fetch/1"
_CHUNK = 1 << 20

Action = Literal["kept", "written", "replaced", "failed"]


class DataFetchError(RuntimeError):
    """A download could not reach its source (offline, no name resolution, timeout); one line."""


@dataclass(frozen=True)
class FetchOutcome:
    """What :func:`fetch` did with one expected file.

    Attributes
    ----------
    file : DataFile
        The manifest entry.
    path : Path
        Its path in the destination folder.
    action : {"kept", "written", "replaced", "failed"}
        ``kept``: already there and verified; ``written``: was missing, now verified; ``replaced``:
        was corrupt, now verified; ``failed``: not restored (see ``detail``).
    detail : str
        One line: where the bytes came from, what was wrong with the old file, or why it failed.
    """

    file: DataFile
    path: Path
    action: Action
    detail: str


class _Mismatch(Exception):
    """Source bytes whose SHA-256 (or size) is not the manifest's; the message says which."""


def _short(sha: str) -> str:
    return sha[:12] + "…"


def _copy_hashed(src: BinaryIO | _Download, dst: BinaryIO, limit: int) -> tuple[str, int]:
    """Copy ``src`` to ``dst`` in chunks, stopping after ``limit + 1`` bytes; (sha256 hex, bytes)."""
    h = hashlib.sha256()
    n = 0
    while n <= limit:
        chunk = src.read(min(_CHUNK, limit + 1 - n))
        if not chunk:
            break
        h.update(chunk)
        dst.write(chunk)
        n += len(chunk)
    return h.hexdigest(), n


def _install(src: BinaryIO | _Download, file: DataFile, target: Path, what: str) -> None:
    """Write ``src`` to ``target`` via a verified temporary file in its folder (atomic rename).

    Raises :class:`_Mismatch` (nothing written) when the bytes are not the manifest's.
    """
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{file.name}.", suffix=".part")
    try:
        with os.fdopen(fd, "wb") as out:
            sha, n = _copy_hashed(src, out, file.size)
            if n > file.size:
                raise _Mismatch(f"{what} is larger than the manifest's {file.size} bytes")
            if sha != file.sha256:
                raise _Mismatch(f"{what} has sha256 {_short(sha)}, the manifest {_short(file.sha256)}")
            out.flush()
            os.fsync(out.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, target)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def _offline(file: DataFile, url: str, exc: BaseException) -> DataFetchError:
    reason = getattr(exc, "reason", None) or exc
    return DataFetchError(
        f"{file.key}: cannot download {url}: {reason} (offline? `rho-bench data fetch --from DIR` "
        "copies from a local copy of the data folder)"
    )


class _Download:
    """A response being read: an ``OSError`` while reading (a timeout, a reset) is a
    :class:`DataFetchError` naming the file and URL, not a local I/O error."""

    def __init__(self, file: DataFile, url: str, timeout: float) -> None:
        self.file, self.url = file, url
        req = request.Request(url, headers={"User-Agent": USER_AGENT})
        try:
            self.resp = request.urlopen(req, timeout=timeout)  # noqa: S310 (the manifest's URLs)
        except urlerror.HTTPError as exc:
            raise _Mismatch(f"{url} answered HTTP {exc.code} {exc.reason}") from None
        except OSError as exc:  # URLError: offline, DNS, refused; TimeoutError
            raise _offline(file, url, exc) from None

    def read(self, n: int) -> bytes:
        try:
            return self.resp.read(n)
        except OSError as exc:
            raise _offline(self.file, self.url, exc) from None

    def __enter__(self) -> _Download:
        return self

    def __exit__(self, *exc: object) -> None:
        self.resp.close()


def _from_url(file: DataFile, target: Path, timeout: float) -> str:
    """Download ``file`` into ``target``; the detail line of the outcome."""
    if file.member is None:
        with _Download(file, file.url, timeout) as resp:
            _install(resp, file, target, f"the download {file.url}")
        return f"downloaded from {file.url}"
    limit = 2 * file.size + _CHUNK  # a zip of one member: about its size or less
    with tempfile.TemporaryFile() as archive:
        with _Download(file, file.url, timeout) as resp:
            sha, n = _copy_hashed(resp, archive, limit)
        if n > limit or sha != file.archive_sha256:
            want = _short(str(file.archive_sha256))
            raise _Mismatch(f"the archive {file.url} has sha256 {_short(sha)}, the manifest {want}")
        archive.seek(0)
        try:
            with zipfile.ZipFile(archive) as zf, zf.open(file.member) as member:
                _install(member, file, target, f"{file.member} in {file.url}")
        except KeyError:
            raise _Mismatch(f"the archive {file.url} holds no {file.member}") from None
        except zipfile.BadZipFile as exc:
            raise _Mismatch(f"the archive {file.url} is not a zip: {exc}") from None
    return f"extracted {file.member} from {file.url}"


def _from_mirror(file: DataFile, target: Path, mirror: Path) -> str:
    """Copy ``file`` from the mirror into ``target``; the detail line of the outcome."""
    src = file.path(mirror)
    if not src.is_file():
        raise _Mismatch(f"not in the mirror: no {src}")
    if src.resolve() == target.resolve():
        raise _Mismatch(f"the mirror's copy is this corrupt file itself ({src})")
    with open(src, "rb") as fh:
        _install(fh, file, target, f"the mirror's {src}")
    return f"copied from {src}"


def fetch(
    files: Iterable[DataFile],
    dest: str | os.PathLike,
    mirror: str | os.PathLike | None = None,
    timeout: float = DEFAULT_TIMEOUT_S,
) -> list[FetchOutcome]:
    """Restore ``files`` into the data folder ``dest`` (see the module docstring).

    Parameters
    ----------
    files : iterable of DataFile
        The manifest entries to restore (:meth:`~rho_bench.worlds.data_manifest.Manifest.select`).
    dest : str or os.PathLike
        The data folder; ``<dest>/<dataset>/`` is created as needed.
    mirror : str or os.PathLike, optional
        A local folder of the data folder's layout to copy from instead of downloading.
    timeout : float
        Seconds a download may wait at each connect or read (> 0).

    Returns
    -------
    list of FetchOutcome
        One per file, in order.

    Raises
    ------
    ValueError
        If ``mirror`` is not a folder or ``timeout`` is not positive.
    DataFetchError
        When a download cannot reach its source (the files before it are done).
    """
    if not (isinstance(timeout, (int, float)) and timeout > 0):
        raise ValueError(f"timeout: must be a positive number of seconds, got {timeout!r}")
    src_dir = None if mirror is None else Path(mirror)
    if src_dir is not None and not src_dir.is_dir():
        raise ValueError(f"mirror: no such folder: {src_dir}")
    out: list[FetchOutcome] = []
    for f in files:
        st = file_status(dest, f)
        if st.status == "present":
            out.append(FetchOutcome(f, st.path, "kept", "already present, sha256 matches"))
            continue
        was = "" if st.status == "missing" else f"was corrupt (sha256 {_short(str(st.sha256))}); "
        try:
            if src_dir is not None:
                how = _from_mirror(f, st.path, src_dir)
            else:
                how = _from_url(f, st.path, timeout)
        except _Mismatch as exc:
            out.append(FetchOutcome(f, st.path, "failed", f"{was}{exc}"))
            continue
        action: Action = "written" if st.status == "missing" else "replaced"
        out.append(FetchOutcome(f, st.path, action, f"{was}{how}"))
    return out

