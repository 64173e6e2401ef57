"""The report header's "What the sweeps cost": one row per recorded sweep, the total, the issue's goals.

The rows come from the store's sweep records (:func:`rho_bench.experiments.sweep_meta.read_sweeps`).
Goals (issue 24): the full report (every sweep recorded in the store) in <= 60 min on 2 workers from an
empty cache, and ``case2`` alone in <= 15 min. A goal is called met or not met only when it was
measured as such; otherwise the line gives the figure and every reason it was not:

- *not from an empty cache*: the cache held files when the first sweep (of the experiment) started,
  or its state was not recorded (a sweep stored before the records held it);
- *on N workers*: a sweep ran with another number of workers than 2;
- *machine loaded (load avg X)*: our rule, since the paper and the issue give none: a sweep started
  at a 1-minute load average above :data:`QUIET_START` plus what a recorded sweep that ended just
  before it still holds in that average (its workers × exp(−gap / 60 s): Linux's 1-minute average
  decays with a 60 s time constant, so sweeps run one after another do not count each other), or
  ended above its workers + :data:`QUIET_END_MARGIN` (more than its own workers were running);
- *overlapped*: two sweeps ran at the same time (their wall times then do not add up to a sequence);
- *interrupted / rows stored before*: a sweep that was stopped, or that found rows no recorded sweep
  had written (its cost is partly unrecorded).

Our reading (labelled): the issue names the experiment ``case2``; the committed report's Case 2 rows
come from ``case2-fidelity``, so both are held to the 15-minute goal, each on its own line.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from rho_bench.experiments.store_merge import MERGED_FROM
from rho_bench.experiments.sweep_meta import utc_text

__all__ = [
    "FULL_GOAL_MIN",
    "CASE2_GOAL_MIN",
    "GOAL_WORKERS",
    "QUIET_START",
    "QUIET_END_MARGIN",
    "CASE2_EXPERIMENTS",
    "sweep_cost_lines",
    "merged_from_line",
]

#: The issue's goal for every sweep of the report (min, on :data:`GOAL_WORKERS` workers, empty cache).
FULL_GOAL_MIN = 60.0
#: The issue's goal for ``case2`` alone (min).
CASE2_GOAL_MIN = 15.0
#: Workers the goals are stated for.
GOAL_WORKERS = 2
#: A sweep that starts at a 1-minute load average above this ran beside other work (our rule).
QUIET_START = 1.0
#: ... or that ends above its workers + this margin (our rule).
QUIET_END_MARGIN = 1.0
#: Time constant (s) of the kernel's 1-minute load average (an exponential moving average).
LOAD_TIME_CONSTANT_S = 60.0
#: Experiments held to the ``case2`` goal (our reading: the issue's name and the report's Case 2 sweep).
CASE2_EXPERIMENTS = ("case2", "case2-fidelity")


def _minutes(seconds: float) -> str:
    return f"{seconds / 60:.1f} min"


def _files(census: dict[str, int] | None) -> int | None:
    return None if census is None else sum(int(v) for v in census.values())


def _cache_start(rec: dict[str, Any]) -> str:
    if "cache_files_start" not in rec:
        return "not recorded"
    start = rec["cache_files_start"]
    if start is None:
        return "off (--no-cache)"
    n = _files(start) or 0
    if n == 0:
        return "empty"
    kinds = ", ".join(f"{k} {v}" for k, v in sorted(start.items()) if v)
    return f"{n} files ({kinds})"


def _cache_written(rec: dict[str, Any]) -> str:
    start, end = rec.get("cache_files_start"), rec.get("cache_files_end")
    if "cache_files_end" not in rec:
        return "not recorded"
    if start is None or end is None:
        return "–"
    grown = {k: int(v) - int(start.get(k, 0)) for k, v in end.items() if int(v) != int(start.get(k, 0))}
    return ", ".join(f"{k} {d:+d}" for k, d in sorted(grown.items())) or "none"


def _load(rec: dict[str, Any]) -> str:
    a, b = rec.get("load_avg_start"), rec.get("load_avg_end")
    if not a and not b:
        return "not recorded"
    fa = f"{a[0]:.1f}" if a else "?"
    fb = f"{b[0]:.1f}" if b else "?"
    return f"{fa} → {fb}"


def _no_end(rec: dict[str, Any]) -> bool:
    """A sweep whose end was never recorded: killed outright (SIGKILL, a crash), or still running."""
    return rec.get("finished_at") is None and "finished_at" in rec


def _runs(rec: dict[str, Any]) -> str:
    if _no_end(rec):
        return f"? of {rec.get('runs', '?')} (no end recorded: killed, or still running)"
    text = f"{rec.get('executed', '?')} / {rec.get('skipped', '?')} / {rec.get('failures', '?')}"
    return text + (" (interrupted)" if rec.get("interrupted") else "")


def _utc(rec: dict[str, Any], key: str) -> str:
    text = rec.get(f"{key}_utc")
    if text:
        return str(text).replace("T", " ").rstrip("Z")
    v = rec.get(f"{key}_at")
    return utc_text(float(v)).replace("T", " ").rstrip("Z") if v else "?"


def _commit(rec: dict[str, Any]) -> str:
    c = rec.get("git_commit")
    if not c:
        return "not recorded"
    return str(c)[:10] + (" (dirty)" if rec.get("git_dirty") else "")


def _carried_load(rec: dict[str, Any], others: Sequence[dict[str, Any]]) -> float:
    """What sweeps that ended before ``rec`` started still hold in its start's 1-minute load average.

    Each contributes its workers × exp(−gap / :data:`LOAD_TIME_CONSTANT_S`), ``gap`` the seconds
    between its end and ``rec``'s start (the kernel's 1-minute average decays with that constant).
    """
    t0 = float(rec.get("started_at") or 0)
    carried = 0.0
    for o in others:
        end = o.get("finished_at")
        if o is rec or end is None or float(end) > t0:
            continue
        carried += int(o.get("workers") or 1) * math.exp(-(t0 - float(end)) / LOAD_TIME_CONSTANT_S)
    return carried


def _loaded(rec: dict[str, Any], others: Sequence[dict[str, Any]] = ()) -> float | None:
    """The load average that makes a sweep 'loaded' by our rule, or ``None`` if it was quiet / unknown.

    ``others``: every recorded sweep of the store (those that ended before ``rec`` started are allowed
    for in its start's load, :func:`_carried_load`).
    """
    a, b = rec.get("load_avg_start"), rec.get("load_avg_end")
    workers = int(rec.get("workers") or 1)
    if a and a[0] > QUIET_START + _carried_load(rec, others):
        return float(a[0])
    if b and b[0] > workers + QUIET_END_MARGIN:
        return float(b[0])
    return None


def _overlaps(sweeps: Sequence[dict[str, Any]]) -> list[tuple[str, str]]:
    spans = sorted(
        (float(r.get("started_at") or 0), float(r.get("finished_at") or 0), str(r.get("experiment")))
        for r in sweeps
    )
    out = []
    for i, (_s0, e0, n0) in enumerate(spans):
        for s1, _, n1 in spans[i + 1 :]:
            if s1 < e0:
                out.append((n0, n1))
    return out


def _goal(
    name: str, goal_min: float, sweeps: Sequence[dict[str, Any]], store_sweeps: Sequence[dict[str, Any]] = ()
) -> str:
    """One goal line: met / not met when measured as such, else the figure and why it is not.

    ``store_sweeps``: every recorded sweep of the store (for the load a sweep that ended just before
    one of ``sweeps`` still holds in its start's average); default ``sweeps`` themselves.
    """
    if not sweeps:
        return f"- {name} ≤ {goal_min:g} min: not measured (no recorded sweep)."
    wall = sum(float(r.get("wall_time_s") or 0) for r in sweeps)
    why: list[str] = []
    first: dict[str, dict[str, Any]] = {}
    for r in sweeps:  # sweeps come in start order
        first.setdefault(str(r.get("experiment")), r)
    earliest = sweeps[0]
    start_files = _files(earliest.get("cache_files_start")) if "cache_files_start" in earliest else None
    if "cache_files_start" not in earliest:
        why.append(f"cache state not recorded ({earliest.get('experiment')})")
    elif earliest.get("cache_files_start") is None:
        why.append(f"cache off ({earliest.get('experiment')})")
    elif start_files:
        why.append(f"not from an empty cache ({earliest.get('experiment')}: {start_files} files at start)")
    dirs = {r.get("cache_dir") for r in sweeps if "cache_dir" in r}
    if len(dirs) > 1:
        why.append(f"{len(dirs)} cache folders")
    for w in sorted({int(r.get("workers") or 0) for r in sweeps} - {GOAL_WORKERS}):
        names = sorted({str(r.get("experiment")) for r in sweeps if int(r.get("workers") or 0) == w})
        why.append(f"on {w} worker{'s' if w != 1 else ''} ({', '.join(names)})")
    everyone = store_sweeps or sweeps
    loaded = [(r, v) for r in sweeps if (v := _loaded(r, everyone)) is not None]
    if loaded:
        worst = max(v for _, v in loaded)
        why.append(f"machine loaded (load avg up to {worst:.1f}, {len(loaded)} of {len(sweeps)} sweeps)")
    if any(not r.get("load_avg_start") for r in sweeps):
        why.append("load not recorded")
    if ov := _overlaps(sweeps):
        why.append(f"overlapped ({len(ov)} pairs, e.g. {ov[0][0]} and {ov[0][1]})")
    if unended := [str(r.get("experiment")) for r in sweeps if _no_end(r)]:
        why.append(f"no end recorded ({', '.join(unended)}: its cost is missing)")
    if stopped := [str(r.get("experiment")) for r in sweeps if r.get("interrupted")]:
        why.append(f"interrupted ({', '.join(stopped)}; resumed sweeps are summed)")
    pre = [e for e, r in first.items() if int(r.get("skipped") or 0) > 0 and not r.get("rerun")]
    if pre:
        why.append(f"rows stored before any recorded sweep ({', '.join(pre)})")
    figure = f"{_minutes(wall)} ({len(sweeps)} sweep{'s' if len(sweeps) != 1 else ''} summed)"
    over = wall / 60 > goal_min
    if not why:
        return f"- {name} ≤ {goal_min:g} min: **{'not met' if over else 'met'}**, {figure}."
    verdict = f"not met as measured ({figure} > {goal_min:g} min), and " if over else f"{figure}; "
    return f"- {name} ≤ {goal_min:g} min: {verdict}not measured as such: {'; '.join(why)}."


def sweep_cost_lines(sweeps: Sequence[dict[str, Any]]) -> list[str]:
    """Markdown lines of the header's "What the sweeps cost" (table, total, goals); none for no sweeps.

    Parameters
    ----------
    sweeps : sequence of dict
        Sweep records in start order (:func:`rho_bench.experiments.sweep_meta.read_sweeps`).
    """
    if not sweeps:
        return []
    lines = [
        "**What the sweeps cost**",
        "",
        "| sweep | started (UTC) | ended (UTC) | wall | executor × workers | runs executed / already "
        "stored / failed | cache at start | cache files written | load avg (1 min) start → end | commit |",
        "|---|---|---|---:|---|---|---|---|---|---|",
    ]
    for r in sweeps:
        lines.append(
            f"| {r.get('experiment')} | {_utc(r, 'started')} | {_utc(r, 'finished')} | "
            f"{float(r.get('wall_time_s') or 0):.1f} s | {r.get('executor')} × {r.get('workers')} | "
            f"{_runs(r)} | {_cache_start(r)} | {_cache_written(r)} | {_load(r)} | {_commit(r)} |"
        )
    wall = sum(float(r.get("wall_time_s") or 0) for r in sweeps)
    t0 = min(float(r.get("started_at") or 0) for r in sweeps)
    t1 = max(float(r.get("finished_at") or 0) for r in sweeps)
    executed = sum(int(r.get("executed") or 0) for r in sweeps)
    lines += [
        "",
        f"Total: {len(sweeps)} sweeps, {executed} runs executed, {wall:.1f} s of sweep wall time "
        f"({_minutes(wall)}) summed; first start to last end {_minutes(t1 - t0)}.",
        "",
        "Goals (issue 24; each called met only when measured as stated; 'machine loaded' is our rule: "
        f"1-min load above {QUIET_START:g} at a sweep's start (plus what a sweep that ended just before it "
        f"still holds in that average: its workers × exp(−gap / {LOAD_TIME_CONSTANT_S:g} s)) or above its "
        f"workers + {QUIET_END_MARGIN:g} at its end):",
        "",
        _goal(
            f"Full report (every sweep above) on {GOAL_WORKERS} workers from an empty cache",
            FULL_GOAL_MIN,
            sweeps,
        ),
    ]
    for name in CASE2_EXPERIMENTS:
        own = [r for r in sweeps if r.get("experiment") == name]
        if own or name == "case2":
            lines.append(
                _goal(f"`{name}` alone on {GOAL_WORKERS} workers from an empty cache", CASE2_GOAL_MIN, own,
                      sweeps)
            )
    return [*lines, ""]


def merged_from_line(store_root: Path | None) -> str | None:
    """The header line naming the stores ``rho-bench merge`` merged into this one (``None``: not merged)."""
    if store_root is None:
        return None
    try:
        log = json.loads((Path(store_root) / MERGED_FROM).read_text(encoding="utf-8"))
        sources = dict(log["sources"])
    except (OSError, ValueError, KeyError, TypeError):
        return None
    parts = ", ".join(f"`{p}` ({int(v.get('rows', 0))} rows)" for p, v in sorted(sources.items()))
    cmd = log.get("command")
    return f"- Store merged{f' by `{cmd}`' if cmd else ''} from {len(sources)} stores: {parts}"
