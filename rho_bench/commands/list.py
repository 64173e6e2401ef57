"""``rho-bench list``: every registry, i.e. what this machine can run.

Scenarios are the registered ones followed by the recorded scenes found in the data folder now
(``recorded:<dataset>/<scene>``, one per scene file; see :mod:`rho_bench.experiments.scenarios`).
``--json`` prints ``{"backends": [...], "planners": [...], "memories": [...], "olms": [...],
"yardsticks": [...], "scenarios": [...], "experiments": [...], "tasks": [...], "excluded_backends": {name:
reason}}`` (every name, aliases included); the text form adds a one-line description of each entry
(an alias reads "alias of <target>", so each entry is described once), the back-ends a family knows but
cannot offer here (with the reason), and the back-end families or plug-ins that failed to load, with
the reason.
"""

from __future__ import annotations

import argparse
import json

import solvers
from rho_bench.commands import COMMANDS
from rho_bench.commands.json_stdout import stdout_to_stderr
from rho_bench.evaluation.yardsticks import YARDSTICKS
from rho_bench.experiments.config import builtin_experiments
from rho_bench.experiments.scenarios import SCENARIOS, all_scenarios
from rho_bench.experiments.tasks import TASKS
from rho_bench.memory_lineup import MEMORIES, OLMS
from rho_bench.planners.registry import PLANNERS
from rho_bench.registry import Registry

__all__ = ["register", "main", "collect", "describe"]


def collect() -> dict[str, object]:
    """Every registry's names, by section key, and the excluded back-ends with the reason."""
    return {
        "backends": solvers.available(),
        "planners": PLANNERS.names(),
        "memories": MEMORIES.names(),
        "olms": OLMS.names(),
        "yardsticks": YARDSTICKS.names(),
        "scenarios": list(all_scenarios()),
        "experiments": list(builtin_experiments()),
        "tasks": TASKS.names(),
        "excluded_backends": solvers.excluded(),
    }


def _descriptions(registry: Registry) -> dict[str, str]:
    """Each name's ``description``; an alias's is ``alias of <target>`` (and its note)."""
    aliases = registry.aliases()
    out = {}
    for name, entry in registry.entries().items():
        a = aliases.get(name)
        if a is None:
            out[name] = entry.description
        else:
            out[name] = f"alias of {a.target}" + (f": {a.note}" if a.note else "")
    return out


def describe() -> dict[str, dict[str, str]]:
    """Every registry's names with a one-line description each."""
    planners = {
        n: f"{k.description}; plans on {k.memory or 'no memory'}"
        + (", takes a back-end" if k.takes_backend else "")
        for n, k in PLANNERS.entries().items()
    }
    return {
        "backends": {n: "" for n in solvers.available()},
        "planners": planners,
        "memories": _descriptions(MEMORIES),
        "olms": _descriptions(OLMS),
        "yardsticks": {n: k.description for n, k in YARDSTICKS.entries().items()},
        "scenarios": {n: f"{k.kind}: {k.description}" for n, k in all_scenarios().items()},
        "experiments": builtin_experiments(),
        "tasks": {n: k.description for n, k in TASKS.entries().items()},
    }


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``list`` sub-command."""
    p = subparsers.add_parser(
        "list",
        help=COMMANDS["list"][1],
        description="List what can be used here: every registry of rho-bench, with descriptions.",
    )
    p.add_argument("--json", action="store_true", help='print JSON, e.g. {"backends": [...], ...}')
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    """Print the registries (text or JSON)."""
    if args.json:
        with stdout_to_stderr():  # loading the back-ends may print from C (banners)
            listing = collect()
        print(json.dumps(listing))
        return 0
    for key, entries in describe().items():
        print(f"{key}:")
        width = max((len(n) for n in entries), default=0)
        for name, text in entries.items():
            print(f"  {name:<{width}}  {text}".rstrip())
    excluded = solvers.excluded()
    if excluded:
        print("excluded backends (cannot run here):")
        width = max(len(n) for n in excluded)
        for name, why in excluded.items():
            print(f"  {name:<{width}}  {why}")
    errors = {**solvers.load_errors()}
    for reg in (PLANNERS, MEMORIES, OLMS, YARDSTICKS, SCENARIOS, TASKS):
        errors.update(reg.load_errors())
    if errors:
        print("not loaded:")
        for where, why in errors.items():
            print(f"  {where}: {why}")
    return 0
