"""The library versions a report was made with, as a pip constraints file (``constraints.txt``).

``pip install -c constraints.txt -e '.[dev]'`` then installs those versions. Which version of a
distribution is pinned:

* **as the rows recorded it**, for the packages every result row records (column ``versions``,
  :data:`rho_bench.experiments.environment.PACKAGES`: numpy, scipy, the solvers, jupedsim, ...).
  These versions made the report's numbers, whatever is installed when the report is written (it
  may be written later, or on another machine), so they win. If the rows recorded several versions
  of one package (sweeps run at different times), the version of most rows is pinned and the
  report's header says so;
* **as installed here**, for every other distribution the project depends on, transitively (its
  requirements with all extras, followed through each installed distribution's own requirements,
  markers evaluated here). The rows do not record these, so the installed version is the best
  evidence there is; it is exact when the report is written in the environment that ran the sweeps.
  Except below a recorded package that is installed here in another version: the unrecorded
  distributions it needs (and theirs, down to recorded ones) are left to pip, as their installed
  versions are what the *installed* version wanted (cvxpy 1.9.4 needs sparsediffpy 0.10, the
  recorded 1.9.3 needs < 0.7); the file and the header name them.

The project itself is not pinned. :func:`version_differences` compares the pins with what is
installed; the report's header lists the differences.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from dataclasses import dataclass, field
from importlib import metadata

import pandas as pd
from packaging.requirements import InvalidRequirement, Requirement
from packaging.utils import canonicalize_name

from rho_bench.experiments.environment import PACKAGES

__all__ = [
    "CONSTRAINTS_FILE",
    "PROJECT",
    "ReportVersions",
    "constraints_text",
    "dependency_closure",
    "dependency_graph",
    "header_lines",
    "project_requirements",
    "recorded_versions",
    "report_versions",
    "version_differences",
]

#: File name of the constraints file beside ``report.md``.
CONSTRAINTS_FILE = "constraints.txt"
#: The distribution whose dependencies are pinned (never pinned itself).
PROJECT = "rho-bench"


@dataclass(frozen=True)
class ReportVersions:
    """The pins of a report.

    Attributes
    ----------
    pins : dict
        Canonical distribution name -> version, sorted by name.
    recorded : frozenset
        The names pinned as the rows recorded them (the others as installed).
    mixed : dict
        Name -> {version: rows} for packages the rows recorded in more than one version.
    unpinned : tuple of str
        Installed dependencies left to pip: they sit below a recorded package that is installed here
        in another version, so their installed versions need not fit the recorded one.
    """

    pins: dict[str, str]
    recorded: frozenset[str] = frozenset()
    mixed: dict[str, dict[str, int]] = field(default_factory=dict)
    unpinned: tuple[str, ...] = ()


def recorded_versions(df: pd.DataFrame) -> tuple[dict[str, str], dict[str, dict[str, int]]]:
    """The version of each package the rows of ``df`` recorded (column ``versions``, JSON objects).

    Returns
    -------
    (versions, mixed)
        ``versions``: canonical name -> the version most rows recorded (ties: the highest string);
        ``mixed``: name -> {version: rows} where rows disagree. Rows without (valid) versions are
        skipped; :data:`PROJECT` is left out.
    """
    counts: dict[str, dict[str, int]] = {}
    if "versions" in df.columns and len(df):
        for raw, rows in df["versions"].dropna().value_counts().items():
            try:
                versions = json.loads(raw)
            except (TypeError, ValueError):
                continue
            if not isinstance(versions, dict):
                continue
            for name, version in versions.items():
                key = canonicalize_name(str(name))
                if key == PROJECT:
                    continue
                per = counts.setdefault(key, {})
                per[str(version)] = per.get(str(version), 0) + int(rows)
    chosen = {k: max(v.items(), key=lambda kv: (kv[1], kv[0]))[0] for k, v in counts.items()}
    mixed = {k: dict(sorted(v.items())) for k, v in counts.items() if len(v) > 1}
    return chosen, mixed


def _installed(name: str) -> metadata.Distribution | None:
    try:
        return metadata.distribution(name)
    except metadata.PackageNotFoundError:
        return None


def _applies(req: Requirement, extras: Iterable[str]) -> bool:
    if req.marker is None:
        return True
    return any(req.marker.evaluate({"extra": e}) for e in {"", *extras})


def project_requirements() -> list[str]:
    """Requirement strings of :data:`PROJECT` as installed, with every extra, plus :data:`PACKAGES`
    (which names those installed without their declared dependencies, e.g. pyrvo).

    Without an installed :data:`PROJECT` (run from a source tree) only :data:`PACKAGES`.
    """
    out = [p for p in PACKAGES if canonicalize_name(p) != PROJECT]
    dist = _installed(PROJECT)
    if dist is not None:
        extras = dist.metadata.get_all("Provides-Extra") or []
        for raw in dist.requires or []:
            try:
                req = Requirement(raw)
            except InvalidRequirement:
                continue
            if _applies(req, extras):
                req.marker = None  # it applies: follow it unconditionally
                out.append(str(req))
    return out


def dependency_graph(requirements: Iterable[str]) -> tuple[dict[str, str], dict[str, set[str]]]:
    """Installed distributions that ``requirements`` need, transitively, and who needs whom.

    Each requirement's extras are followed; markers are evaluated for this interpreter. A
    requirement that is not installed (or not valid) is skipped, and so are its dependencies.

    Returns
    -------
    (versions, children)
        ``versions``: canonical name -> installed version (:data:`PROJECT` left out);
        ``children``: canonical name -> the installed distributions it requires.
    """
    found: dict[str, str] = {}
    children: dict[str, set[str]] = {}
    extras_seen: dict[str, set[str]] = {}
    stack: list[tuple[str | None, str, frozenset[str]]] = []
    for raw in requirements:
        try:
            req = Requirement(raw)
        except InvalidRequirement:
            continue
        if _applies(req, ()):
            stack.append((None, req.name, frozenset(req.extras)))
    while stack:
        parent, name, extras = stack.pop()
        dist = _installed(name)
        if dist is None:
            continue
        key = canonicalize_name(dist.metadata["Name"])
        if parent is not None:
            children.setdefault(parent, set()).add(key)
        seen = extras_seen.get(key)
        if seen is not None and extras <= seen:
            continue
        extras_seen[key] = (seen or set()) | set(extras)
        found[key] = dist.version
        for raw in dist.requires or []:
            try:
                req = Requirement(raw)
            except InvalidRequirement:
                continue
            if _applies(req, extras_seen[key]):
                stack.append((key, req.name, frozenset(req.extras)))
    found.pop(PROJECT, None)
    return found, children


def dependency_closure(requirements: Iterable[str]) -> dict[str, str]:
    """The ``versions`` of :func:`dependency_graph`: canonical name -> installed version."""
    return dependency_graph(requirements)[0]


def report_versions(df: pd.DataFrame) -> ReportVersions:
    """The pins for a report of ``df`` (module docstring: recorded versions win, else installed;
    nothing pinned below a package installed in another version than the rows recorded)."""
    recorded, mixed = recorded_versions(df)
    installed, children = dependency_graph(project_requirements())
    # below a recorded package installed here in another version, the installed versions are those
    # its *installed* version wanted (cvxpy 1.9.4 wants sparsediffpy 0.10, the recorded 1.9.3 < 0.7)
    stack = [n for n, v in recorded.items() if installed.get(n) != v]
    below: set[str] = set()
    while stack:  # down through unrecorded distributions (a recorded one is pinned, and so is its own)
        for child in children.get(stack.pop(), ()):
            if child not in below and child not in recorded:
                below.add(child)
                stack.append(child)
    unpinned = tuple(sorted(n for n in below if n in installed))
    pins = {**{n: v for n, v in installed.items() if n not in unpinned}, **recorded}
    return ReportVersions(dict(sorted(pins.items())), frozenset(recorded), mixed, unpinned)


def version_differences(rv: ReportVersions) -> list[tuple[str, str, str | None]]:
    """``(name, pinned, installed or None)`` for every pin the installed version differs from."""
    out: list[tuple[str, str, str | None]] = []
    for name, version in rv.pins.items():
        dist = _installed(name)
        have = None if dist is None else dist.version
        if have != version:
            out.append((name, version, have))
    return out


def constraints_text(rv: ReportVersions) -> str:
    """The constraints file: a comment header, then one ``name==version`` line per pin."""
    head = [
        "# pip constraints: the library versions of the report beside this file (rho-bench report).",
        "#   pip install -c constraints.txt -e '.[dev]'",
        f"# {len(rv.recorded)} pinned as the result rows recorded them, "
        f"{len(rv.pins) - len(rv.recorded)} as installed where this file was written.",
    ]
    for name, per in rv.mixed.items():
        rows = ", ".join(f"{v}: {n} rows" for v, n in per.items())
        head.append(f"# {name}: the rows recorded several versions ({rows}); the most common is pinned.")
    if rv.unpinned:
        head.append(
            f"# Left to pip: {', '.join(rv.unpinned)} (needed by a package installed there in another "
            "version than the rows recorded)."
        )
    return "\n".join(head + [f"{name}=={version}" for name, version in rv.pins.items()]) + "\n"


def header_lines(rv: ReportVersions, file_name: str = CONSTRAINTS_FILE) -> list[str]:
    """Report header lines: the constraints file and whether the installed versions differ from it."""
    lines = [
        f"- Library versions: `{file_name}` beside this report pins {len(rv.pins)} distributions "
        f"({len(rv.recorded)} as the rows recorded them, the others as installed here); "
        f"`pip install -c {file_name} -e '.[dev]'` installs them"
    ]
    diff = version_differences(rv)
    if diff:
        items = ", ".join(
            f"{n} {have} (report {want})" if have else f"{n} not installed (report {want})"
            for n, want, have in diff
        )
        lines.append(f"- Installed versions differ from the report's: {items}")
    else:
        lines.append("- Installed versions: the same as the report's")
    if rv.unpinned:
        lines.append(
            f"- Not pinned in `{file_name}` (needed by a package installed here in another version than "
            f"the report's, so pip chooses them): {', '.join(rv.unpinned)}"
        )
    for name, per in rv.mixed.items():
        rows = ", ".join(f"{v} in {n} rows" for v, n in per.items())
        lines.append(
            f"- The rows recorded several versions of {name} ({rows}); `{file_name}` pins the most common"
        )
    return lines
