"""``rho-bench data``: the recorded crowds, one command away.

- ``rho-bench data fetch [NAME ...] [--from DIR] [--to DIR]``: restore the datasets ``NAME``
  (folders of the data folder; none = all) from their public sources, or from a local mirror
  ``DIR`` of the data folder's layout, verifying each file's SHA-256 against the manifest shipped
  in the package (:mod:`rho_bench.worlds.data_fetch`). A good file is left alone, a corrupt one is
  named and replaced. One line per file on stdout, then a summary; exit code 0 when every file is
  verified, 2 otherwise (the last line on stderr names the files not restored and why), and 2 with
  one line when offline.
- ``rho-bench data list [--json]``: every expected file as ``present``, ``missing`` or ``corrupt``
  (its SHA-256 differs). ``--json`` prints ``{"folder": ..., "origin": ..., "counts": {status: n},
  "files": [{"dataset", "name", "path", "status", "bytes", "sha256", "expected_sha256"}, ...]}``.

The data folder is ``--to DIR`` / ``--dir DIR``, else the one the readers use
(:func:`memory.data_folder.resolve_data_root`: ``$RHO_BENCH_DATA``, ``../shared/data/crowds``,
else ``$XDG_DATA_HOME/rho-bench/crowds``). ``--manifest FILE`` reads another manifest (tests, a
private mirror).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from memory.data_folder import resolve_data_root
from rho_bench.commands import COMMANDS
from rho_bench.worlds.data_fetch import ACTIONS, DEFAULT_TIMEOUT_S, DataFetchError, fetch
from rho_bench.worlds.data_manifest import STATUSES, folder_status, load_manifest

__all__ = ["register", "main_fetch", "main_list", "fetch_command"]


def _positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds > 0, got {text!r}") from None
    if not v > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return v


def _common(p: argparse.ArgumentParser, folder_flag: str, verb: str) -> None:
    p.add_argument(
        folder_flag,
        dest="folder",
        metavar="DIR",
        default=None,
        help=f"data folder to {verb} (default: $RHO_BENCH_DATA, else ../shared/data/crowds beside the "
        "project if present, else $XDG_DATA_HOME/rho-bench/crowds or ~/.local/share/rho-bench/crowds)",
    )
    p.add_argument(
        "--manifest",
        metavar="FILE",
        default=None,
        help="manifest JSON to use instead of the one shipped (rho_bench/worlds/crowd_data.json)",
    )


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``data`` sub-command with its ``fetch`` and ``list`` actions."""
    p = subparsers.add_parser(
        "data",
        help=COMMANDS["data"][1],
        description="The recorded crowd data: fetch them (download or copy, verified) or list what is here.",
    )
    sub = p.add_subparsers(dest="action", metavar="ACTION")
    f = sub.add_parser(
        "fetch",
        help="download (or copy with --from) and verify the recorded datasets",
        description="Restore recorded datasets into the data folder, each file verified by SHA-256: a good "
        "file is left alone, a missing one written, a corrupt one named and replaced. Exit code 2 if a file "
        "could not be restored or the sources cannot be reached.",
    )
    f.add_argument("names", nargs="*", metavar="NAME", help="dataset folders to fetch (default: all)")
    f.add_argument(
        "--from",
        dest="mirror",
        metavar="DIR",
        default=None,
        help="copy from this local folder of the data folder's layout (DIR/<dataset>/<file>) instead of "
        "downloading",
    )
    f.add_argument(
        "--timeout",
        type=_positive_float,
        default=DEFAULT_TIMEOUT_S,
        metavar="S",
        help=f"seconds a download may wait at each connect or read (default {DEFAULT_TIMEOUT_S:g})",
    )
    _common(f, "--to", "write into")
    f.set_defaults(func=main_fetch)
    ls = sub.add_parser(
        "list",
        help="every expected file: present, missing or corrupt",
        description="List every expected file of the recorded datasets with its status: present, missing "
        "or corrupt (a file whose SHA-256 is not the manifest's).",
    )
    ls.add_argument("names", nargs="*", metavar="NAME", help="dataset folders to list (default: all)")
    ls.add_argument("--json", action="store_true", help='print JSON: {"folder": ..., "files": [...], ...}')
    _common(ls, "--dir", "look in")
    ls.set_defaults(func=main_list)
    p.set_defaults(func=lambda _args: _no_action(p))


def _no_action(p: argparse.ArgumentParser) -> int:
    p.print_help(sys.stderr)
    return 2


def _folder(args: argparse.Namespace) -> tuple[Path, str]:
    if args.folder is not None:
        return Path(args.folder).expanduser(), "given"
    return resolve_data_root()


def fetch_command(names: list[str], to: str | None = None) -> str:
    """The command that restores the datasets ``names`` (none: all) into the data folder now in
    force, or into ``to``: ``rho-bench data fetch NAME ... [--to DIR]``."""
    return " ".join(["rho-bench data fetch", *names, *(["--to", to] if to else [])])


def main_fetch(args: argparse.Namespace) -> int:
    """Restore the datasets named (all by default) and print what was done with each file."""
    manifest = load_manifest(args.manifest)
    files = manifest.select(args.names)
    if args.mirror is not None and not Path(args.mirror).is_dir():
        raise ValueError(f"--from: no such folder: {args.mirror}")
    folder, origin = _folder(args)
    print(f"data folder: {folder} ({origin})")
    try:
        outcomes = fetch(files, folder, mirror=args.mirror, timeout=args.timeout)
    except DataFetchError as exc:
        print(f"rho-bench data fetch: error: {exc}", file=sys.stderr)
        return 2
    width = max(len(o.file.key) for o in outcomes)
    for o in outcomes:
        print(f"{o.action:<8}  {o.file.key:<{width}}  {o.detail}")
    counts = {a: sum(o.action == a for o in outcomes) for a in ACTIONS}
    print(f"{len(outcomes)} files: " + ", ".join(f"{n} {a}" for a, n in counts.items()))
    failed = [o for o in outcomes if o.action == "failed"]
    if failed:
        what = "; ".join(f"{o.file.key}: {o.detail}" for o in failed)
        print(f"rho-bench data fetch: error: {len(failed)} file(s) not restored: {what}", file=sys.stderr)
        return 2
    return 0


def main_list(args: argparse.Namespace) -> int:
    """Print every expected file's status in the data folder (text or JSON); exit code 0."""
    manifest = load_manifest(args.manifest)
    files = manifest.select(args.names)
    folder, origin = _folder(args)
    found = folder_status(folder, files)
    counts = {s: sum(st.status == s for st in found) for s in STATUSES}
    if args.json:
        rows = [
            {
                "dataset": st.file.dataset,
                "name": st.file.name,
                "path": str(st.path),
                "status": st.status,
                "bytes": st.size,
                "sha256": st.sha256,
                "expected_sha256": st.file.sha256,
            }
            for st in found
        ]
        print(json.dumps({"folder": str(folder), "origin": origin, "counts": counts, "files": rows}))
        return 0
    print(f"data folder: {folder} ({origin})")
    width = max(len(st.file.key) for st in found)
    for st in found:
        line = f"{st.status:<8}  {st.file.key:<{width}}"
        if st.status == "present":
            line += f"  {st.size} B"
        elif st.status == "corrupt":
            line += f"  sha256 {st.sha256[:12]}…, expected {st.file.sha256[:12]}…"  # type: ignore[index]
        print(line.rstrip())
    print(f"{len(found)} files: " + ", ".join(f"{n} {s}" for s, n in counts.items()))
    bad = sorted({st.file.dataset for st in found if st.status != "present"})
    if bad:
        names = [] if set(bad) == set(manifest.datasets) else bad
        cmd = fetch_command(names, args.folder)
        print(f"to restore them: {cmd}  (or add --from DIR to copy from a local copy)")
    return 0
