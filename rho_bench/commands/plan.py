"""``rho-bench plan``: plan with one or more planners on a scenario instance or a random map, and score.

Every planner's run is one :class:`~rho_bench.experiments.spec.RunSpec` executed by the task road
(:func:`rho_bench.experiments.tasks.execute`), the very function ``rho-bench run`` calls, and turned
into a row by :func:`rho_bench.experiments.runner.make_row`: the JSON of a plan is the row an
experiment would store (:func:`rho_bench.experiments.rows.plan_json`) plus the obstacles and walls
the path was checked against.

Without ``--scenario`` the planners run on the built-in random 20 m × 20 m map of ``--seed`` (task
``random-map``; a static crowd field, no closed loop); with one (``--scenario case2 --crowd 100``)
on that scenario's instance (task ``plan``). Each planner plans on ``--memory`` if given, else on its
own (RHO + PPUM, CG1 + OLM, CG2 + PUM; A* reads no crowd). ``--backend`` may name several back-ends
(comma-separated): each planner that takes one runs once per back-end.

With ``--json`` stdout holds the JSON alone: whatever the solvers print while planning (from C too)
goes to stderr (:func:`rho_bench.commands.json_stdout.stdout_to_stderr`).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path
from typing import Any

from rho_bench.commands import COMMANDS
from rho_bench.commands.arguments import add_cache_arguments, nonneg_int, parse_option
from rho_bench.commands.json_stdout import stdout_to_stderr
from rho_bench.evaluation.yardsticks import DEFAULT_YARDSTICK, YARDSTICKS
from rho_bench.experiments.config import (
    MAX_CROWD,
    MAX_DURATION_S,
    MAX_N_A,
    MAX_SEED,
    MAX_T_PLAN_S,
    validate_specs,
)
from rho_bench.experiments.rows import SNAPSHOT_KEY, plan_json
from rho_bench.experiments.runner import make_row
from rho_bench.experiments.scenarios import RANDOM_MAP, scenario_kind
from rho_bench.experiments.spec import RunSpec
from rho_bench.experiments.tasks import TASKS, execute
from rho_bench.memory_lineup import OLMS
from rho_bench.planners.registry import PLANNERS, parse_planners
from rho_bench.planners.result import PROFILE_EXTRA, PROFILE_PARTS
from rho_bench.planners.rho_config import MAX_ITERATIONS, RHOConfig
from solvers import DEFAULT_BACKEND

__all__ = ["register", "main", "build_specs", "plan_rows"]

def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``plan`` sub-command."""
    p = subparsers.add_parser(
        "plan",
        help=COMMANDS["plan"][1],
        description=(
            "Plan a crowd-aware path and score it (length, eq. 31 cost, travel time under a yardstick, "
            "the ORCA closed loop on scenarios). Default: RHO on the built-in random 20 m x 20 m map "
            "(15 circular obstacles, a smooth crowd field, start (1, 1), goal (19, 19)). Back-ends, "
            "planners, memories, scenarios and yardsticks: see `rho-bench list`."
        ),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument(
        "--backend",
        default=DEFAULT_BACKEND,
        help="RHO's solver back-end; comma-separate for several (each RHO planner runs on each)",
    )
    p.add_argument("--seed", type=nonneg_int, default=0, help="seed of the map / scenario test")
    p.add_argument("--json", action="store_true", help="print JSON (an object; a list for several planners)")
    p.add_argument("--plot", metavar="FILE", default=None, help="also draw the map and paths to FILE (PNG)")
    p.add_argument(
        "--planner",
        action="append",
        default=None,
        metavar="NAME",
        help="rho, astar, cg1, cg2 (`rho-bench list`); repeat or comma-separate for several (default rho)",
    )
    p.add_argument(
        "--scenario",
        default=None,
        help="plan on a scenario instance (e.g. case2; `rho-bench list`) instead of the random map",
    )
    p.add_argument("--crowd", type=nonneg_int, default=None, help="Case 2 crowd size: 30, 60 or 100")
    p.add_argument(
        "--na", type=nonneg_int, default=None, help="Case 3.2 N_a: anomaly events in the run (paper: 0 .. 20)"
    )
    p.add_argument(
        "--memory",
        default=None,
        help="memory every planner plans on; default each planner's own (rho ppum, cg1 olm, cg2 pum)",
    )
    p.add_argument("--t-plan", type=float, default=None, help="planning time (s); scenario default")
    p.add_argument(
        "--duration",
        type=float,
        default=None,
        help="simulated time (s, at most 7200); scenario default (case2: 150 s, case2-roaming: 75 s). The "
        "closed loop needs the crowd table to outlast the drive",
    )
    p.add_argument(
        "--yardstick",
        default=DEFAULT_YARDSTICK,
        help="travel-time model: weidmann, robot-crowd, robot-crowd-astar (`rho-bench list` names them)",
    )
    p.add_argument(
        "--olm",
        default=None,
        help="the off-line memory's model: fremen (default), whyte, mean (`rho-bench list` names them)",
    )
    p.add_argument("--no-closed-loop", action="store_true", help="skip the ORCA closed-loop check")
    p.add_argument(
        "--max-iterations",
        type=nonneg_int,
        default=None,
        metavar="N",
        help="RHO's cap on receding-horizon iterations (default 400); a plan that hits it ends "
        "max_iterations",
    )
    p.add_argument(
        "--option",
        action="append",
        default=None,
        metavar="KEY=VALUE",
        help="a run option, as `options = {...}` of an experiment block, given to every --planner "
        "(e.g. init_samples=8 or alpha=1 for rho); repeat for several",
    )
    p.add_argument(
        "--profile",
        action="store_true",
        help="also print where each plan's time went: model building, solver, exact checks, the rest",
    )
    add_cache_arguments(p)
    p.set_defaults(func=main)


#: Run options the command sets from its own flags (``--option`` may not set them).
_OWN_FLAGS = {
    "yardstick": "--yardstick",
    "closed_loop": "--no-closed-loop",
    "duration": "--duration",
    "olm": "--olm",
}


def build_specs(args: argparse.Namespace) -> list[RunSpec]:
    """One run spec per requested planner, validated against the registries before anything runs.

    Raises
    ------
    ValueError
        Naming the first bad argument.
    """
    if args.seed > MAX_SEED:
        raise ValueError(f"--seed: must be in [0, {MAX_SEED}], got {args.seed}")
    if args.crowd is not None and args.crowd > MAX_CROWD:
        raise ValueError(f"--crowd: must be in [0, {MAX_CROWD}] people, got {args.crowd}")
    if args.na is not None and args.na > MAX_N_A:
        raise ValueError(f"--na: must be in [0, {MAX_N_A}] anomaly events, got {args.na}")
    planners = parse_planners(args.planner)
    backends = _parse_backends(args.backend)
    if args.scenario is None:
        for name in ("crowd", "na", "memory", "t_plan", "duration"):
            if getattr(args, name) is not None:
                raise ValueError(f"--{name.replace('_', '-')}: applies to --scenario runs only")
        task, scenario = "random-map", RANDOM_MAP
    else:
        kind, takes = scenario_kind(args.scenario), TASKS.get("plan").scenario_kinds
        if kind not in takes:
            wanted = " or ".join(takes)
            raise ValueError(f"--scenario: {args.scenario!r} is {kind}; plan takes a {wanted} scenario")
        task, scenario = "plan", args.scenario
    YARDSTICKS.get(args.yardstick)
    options: dict[str, Any] = {} if args.yardstick == DEFAULT_YARDSTICK else {"yardstick": args.yardstick}
    olm = getattr(args, "olm", None)
    if olm is not None:
        if task == "random-map":
            raise ValueError("--olm: applies to --scenario runs only")
        OLMS.get(olm)  # "olm: unknown ..." naming the kinds
        options["olm"] = olm
    if args.no_closed_loop or task == "random-map":
        options["closed_loop"] = False
    if args.duration is not None:
        if not (math.isfinite(args.duration) and 0 < args.duration <= MAX_DURATION_S):
            raise ValueError(f"--duration: must be in (0, {MAX_DURATION_S:g}] s, got {args.duration}")
        options["duration"] = float(args.duration)
    if args.t_plan is not None and not (math.isfinite(args.t_plan) and 0 <= args.t_plan <= MAX_T_PLAN_S):
        raise ValueError(f"--t-plan: must be in [0, {MAX_T_PLAN_S:g}] s, got {args.t_plan}")
    for text in getattr(args, "option", None) or ():
        key, value = parse_option(text)
        if key in _OWN_FLAGS:
            raise ValueError(f"--option: {key!r} has its own flag, {_OWN_FLAGS[key]}")
        options[key] = value
    cap = getattr(args, "max_iterations", None)
    if cap is not None:
        if not any(PLANNERS.get(name).takes_backend for name in planners):
            rho = ", ".join(n for n in PLANNERS.names() if PLANNERS.get(n).takes_backend)
            raise ValueError(f"--max-iterations: applies to the RHO planners only ({rho})")
        if not 1 <= cap <= MAX_ITERATIONS:
            raise ValueError(f"--max-iterations: must be in [1, {MAX_ITERATIONS}], got {cap}")
    specs = []
    for name in planners:
        takes = PLANNERS.get(name).takes_backend
        opts = {**options, "max_iterations": cap} if takes and cap is not None else options
        for backend in backends if takes else [None]:
            specs.append(
                RunSpec(
                    experiment="plan",
                    task=task,
                    scenario=scenario,
                    crowd=args.crowd,
                    n_a=args.na,
                    t_plan_s=args.t_plan,
                    memory=args.memory,
                    planner=name,
                    backend=backend,
                    seed=int(args.seed),
                    options=tuple(sorted(opts.items())),
                )
            )
    validate_specs(specs)
    return specs


def _parse_backends(text: str) -> list[str]:
    """``--backend``: one name or several, comma-separated, each once (order kept)."""
    names = [b.strip() for b in str(text).split(",")]
    if not all(names):
        raise ValueError(f"--backend: expected back-end names separated by commas, got {text!r}")
    return list(dict.fromkeys(names))


def plan_rows(specs: list[RunSpec]) -> list[dict[str, Any]]:
    """Execute every spec on the task road; each row is what ``rho-bench run`` would store (+ snapshot)."""
    rows = []
    for spec in specs:
        started = time.time()
        partial = execute(spec, catch=False)
        row = make_row(spec, partial, started, time.time(), {})
        row[SNAPSHOT_KEY] = partial.get(SNAPSHOT_KEY)
        rows.append(row)
    return rows


def _print_table(outs: list[dict[str, Any]], title: str) -> None:
    print(title)
    print(
        f"{'planner':<18} {'memory':<7} {'status':<10} {'length':>7} {'eq31':>7} {'plan':>8} "
        f"{'T':>7} {'T_static':>8} {'closed':>7} {'clear':>6}"
    )
    units = ("m", "m", "ms", "s", "s", "s", "m")
    widths = (7, 7, 8, 7, 8, 7, 6)
    print(" " * 37 + " ".join(f"{u:>{w}}" for u, w in zip(units, widths, strict=True)))

    def num(v: Any, w: int, d: int, scale: float = 1.0) -> str:
        return f"{v * scale:{w}.{d}f}" if isinstance(v, int | float) and math.isfinite(v) else f"{'–':>{w}}"

    for o in outs:
        note = f"  ({o['message']})" if o.get("message") else ""
        if o.get("closed_loop_status"):
            note += f"  closed loop: {o['closed_loop_status']}, {o.get('closed_loop_collisions')} collisions"
            if o.get("closed_loop_crowd_ended"):
                note += " (outlasted the crowd table: pass a longer --duration)"
        print(
            f"{o['label']:<18} {str(o.get('memory')):<7} {o['status']:<10} {num(o['path_length_m'], 7, 2)} "
            f"{num(o.get('eq31_cost'), 7, 2)} {num(o['plan_time_s'], 8, 1, 1e3)} "
            f"{num(o.get('travel_time_s'), 7, 2)} {num(o.get('travel_time_static_s'), 8, 2)} "
            f"{num(o.get('closed_loop_time_s'), 7, 1)} {num(o.get('min_clearance_m'), 6, 2)}{note}"
        )


#: Labels of the profile lines (:data:`PROFILE_PARTS` then :data:`PROFILE_EXTRA`).
_PROFILE_LABELS = {
    "model": "model building (back-end layer)",
    "solver": "solver calls",
    "checks": "exact checks (sub-problems)",
    "setup": "sub-problem set-up",
    "shift": "warm-start shift",
    "rest": "the rest of the loop",
    "solver_own": "  solver's own reported time",
    "path_check": "  exact check of the path (after the clock)",
}


def _print_profile(outs: list[dict[str, Any]]) -> None:
    """Per plan: each part of ``plan_time_s`` (rows' ``profile_*_s`` columns) in ms and %."""
    for o in outs:
        total = o.get("plan_time_s") or 0.0
        parts = {k: o.get(f"profile_{k}_s") for k in (*PROFILE_PARTS, *PROFILE_EXTRA)}
        print(f"profile  {o['label']}: plan {1e3 * total:.1f} ms")
        if all(v is None for v in parts.values()):
            print("  (this planner keeps no profile)")
            continue
        for k, v in parts.items():
            if isinstance(v, int | float) and math.isfinite(v):
                pct = f"{100 * v / total:5.1f} %" if total > 0 else "    – %"
                print(f"  {_PROFILE_LABELS[k]:<44} {1e3 * v:8.2f} ms  {pct}")
        calls = o.get("inner_iterations")
        if isinstance(calls, int) and calls > 0:
            layer, solver = 1e3 * (parts["model"] or 0.0) / calls, 1e3 * (parts["solver"] or 0.0) / calls
            print(f"  {'per inner iteration: layer / solver':<44} {layer:8.3f} ms / {solver:.3f} ms")


def main(args: argparse.Namespace) -> int:
    """Plan, print (text or JSON), optionally plot; exit code 0 if every planner reached the goal."""
    if args.plot and not Path(args.plot).resolve().parent.is_dir():
        raise ValueError(f"--plot: folder {str(Path(args.plot).parent)!r} does not exist")
    if args.scenario:
        crowd = f", crowd {args.crowd}" if args.crowd is not None else ""
        crowd += f", N_a {args.na}" if args.na is not None else ""
        title = f"{args.scenario}{crowd}, seed {args.seed}, yardstick {args.yardstick}"
    else:
        title = f"random map, seed {args.seed}, yardstick {args.yardstick}"
    with stdout_to_stderr(args.json):  # the JSON alone on stdout, whatever the solvers print
        specs = build_specs(args)
        rows = plan_rows(specs)
        outs = []
        for row in rows:
            o = plan_json(row)
            if row["planner"] in ("rho", "rho-warm"):
                o["d_s"] = RHOConfig().d_s
            outs.append(o)
        if not args.json:
            _print_table(outs, title)
            if args.profile:
                _print_profile(outs)
        if args.plot:
            snap = rows[0].get(SNAPSHOT_KEY)
            paths = {
                (f"{o['label']} ({o['travel_time_s']:.1f} s)" if o.get("travel_time_s") else o["label"]): (
                    o["path"]
                )
                for o in outs
            }
            # deferred: matplotlib (and the report package) cost ~0.6 s of every plan call without --plot
            from rho_bench.report.plots import plot_paths

            plot_paths(args.plot, snap, paths, title=title)
            if not args.json:
                print(f"plot     {args.plot}")
    if args.json:
        print(json.dumps(outs[0] if len(outs) == 1 else outs))
    return 0 if all(o["status"] == "reached" for o in outs) else 1
