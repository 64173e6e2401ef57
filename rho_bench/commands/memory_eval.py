"""``rho-bench memory-eval``: score the crowd memories against ground truth (paper Table I, Fig. 9).

Each seed is one run of the task ``memory-eval`` on the task road
(:func:`rho_bench.experiments.tasks.execute`), the function ``rho-bench run`` calls.

Examples::

    rho-bench memory-eval --scenario case1-anomaly1 --seed 0
    rho-bench memory-eval --scenario case1-anomaly2 --seed 0 --seeds 10      # mean ± 95 % CI
    rho-bench memory-eval --scenario case1-anomaly1 --seed 0 --json --plot fig9.png
    rho-bench memory-eval --scenario real-atc --fit-hours 13,14 --eval-hour 15
    rho-bench memory-eval --scenario recorded:eth_ucy/biwi_hotel --json         # a recorded scene
    rho-bench memory-eval --scenario case1-anomaly1 --olm whyte                  # Warped Hypertime OLM
    rho-bench memory-eval --scenario case1-anomaly1-paper --seed 0               # the paper's feed
    rho-bench memory-eval --scenario case1-anomaly1-paper-symmetric --seed 0     # our symmetric feed

``--olm`` picks the off-line memory's model (``rho-bench list``, ``olms``: ``fremen`` the default,
``whyte`` Warped Hypertime, ``mean`` the per-cell mean); every memory is built on it. The
``case1-*-paper`` scenarios feed the memories the paper's way (Section IV-A, as printed: PUM the
anomalous pedestrians' exact positions, PPUM the same plus white noise, over the whole window;
``evaluation.protocol = "paper"``), the ``case1-*-paper-symmetric`` ones our variant of it (both fed
the noisy positions; ``"paper-symmetric"``), the ``case1-*`` ones through the robot's sensor
(``"robot"``).

A recorded scene ``recorded:<dataset>/<scene>`` is any scene file of a dataset folder of the data
folder (``rho-bench list`` shows those found); its OLM is fitted on the first ``--fit-fraction``
(60 %) of the recording and the rest (or its first ``--eval-minutes``) is observed and scored
(:func:`rho_bench.evaluation.real_crowds.evaluate_recorded_errors`).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
import pandas as pd

from rho_bench.commands import COMMANDS
from rho_bench.commands.arguments import add_cache_arguments, nonneg_int
from rho_bench.commands.json_stdout import stdout_to_stderr
from rho_bench.experiments.config import MAX_SEED, MAX_SEEDS, validate_specs
from rho_bench.experiments.scenarios import scenario_entry
from rho_bench.experiments.spec import RunSpec
from rho_bench.experiments.tasks import execute
from rho_bench.memory_lineup import MEMORIES, MEMORY_NAMES, OLMS
from rho_bench.report.paper import table_i
from rho_bench.report.stats import mean_ci

__all__ = ["register", "run"]


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``memory-eval`` sub-command."""
    p = subparsers.add_parser(
        "memory-eval",
        help=COMMANDS["memory-eval"][1],
        description=(
            "Fit the OLM on regular runs, let the robot's sensor observe the evaluated run, and print "
            "each memory's average RMSE against ground truth over the evaluated window (both maps "
            "normalised to sum 1, Remark 1)."
        ),
    )
    p.add_argument(
        "--scenario",
        required=True,
        help="built-in scenario name, a .toml path, real-atc, or recorded:<dataset>/<scene>",
    )
    p.add_argument("--seed", type=nonneg_int, default=0, help="seed of the evaluated run (default 0)")
    p.add_argument(
        "--seeds", type=int, default=1, help="evaluate seeds seed … seed+K-1 and report mean ± 95 %% CI"
    )
    p.add_argument("--memories", default=None, help="comma-separated memory names (default: all five)")
    p.add_argument(
        "--olm",
        default=None,
        metavar="NAME",
        help="the off-line memory's model: fremen (default), whyte (Warped Hypertime), mean (per-cell mean)",
    )
    p.add_argument("--json", action="store_true", help="print a JSON object {memory: average RMSE}")
    p.add_argument("--plot", default=None, metavar="FILE", help="write the error-over-time figure (PNG)")
    p.add_argument("--fit-hours", default="13,14", help="real-atc: ATC hours that fit the OLM")
    p.add_argument("--eval-hour", type=int, default=15, help="real-atc: ATC hour that is evaluated")
    p.add_argument(
        "--eval-minutes",
        type=float,
        default=None,
        help="real-atc: minutes of the hour evaluated (default 20); "
        "recorded:...: minutes evaluated after the split (default: the whole rest)",
    )
    p.add_argument(
        "--fit-fraction",
        type=float,
        default=None,
        help="recorded:...: share of the recording's span that fits the OLM (default 0.6)",
    )
    p.add_argument(
        "--fremen-order",
        type=int,
        default=None,
        help="recorded:...: FreMEn components per cell of the OLM (default 2; 0 = per-cell mean)",
    )
    add_cache_arguments(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the evaluation on the task road (task ``memory-eval``) and print the table (or JSON)."""
    if not 1 <= args.seeds <= MAX_SEEDS:
        raise ValueError(f"--seeds: must be in [1, {MAX_SEEDS}], got {args.seeds}")
    if args.seed + args.seeds - 1 > MAX_SEED:
        last = args.seed + args.seeds - 1
        raise ValueError(f"--seed: seeds {args.seed}..{last} pass the largest seed {MAX_SEED}")
    if args.plot and not Path(args.plot).resolve().parent.is_dir():
        raise ValueError(f"--plot: folder {str(Path(args.plot).parent)!r} does not exist")
    names = tuple(MEMORY_NAMES) if not args.memories else tuple(s.strip() for s in args.memories.split(","))
    for n in names:
        MEMORIES.get(n)
    options: dict[str, object] = {"memories": ",".join(names)}
    if args.olm is not None:
        OLMS.get(args.olm)  # "olm: unknown ..." naming the known kinds
        options["olm"] = args.olm
    given = {
        "fit_hours": args.fit_hours,
        "eval_hour": args.eval_hour,
        "minutes": args.eval_minutes,
        "fit_fraction": args.fit_fraction,
        "fremen_order": args.fremen_order,
    }
    reads = scenario_entry(args.scenario).memory_options  # the options this scenario's evaluation reads
    options.update({k: v for k, v in given.items() if v is not None and k in reads})
    specs = [
        RunSpec(
            experiment="memory-eval",
            task="memory-eval",
            scenario=args.scenario,
            seed=seed,
            options=tuple(sorted(options.items())),
        )
        for seed in range(args.seed, args.seed + args.seeds)
    ]
    with stdout_to_stderr(args.json):  # the JSON alone on stdout, whatever C code prints meanwhile
        validate_specs(specs)
        rows = [execute(spec, catch=False) for spec in specs]
        if args.plot:
            _plot(rows, names, args.plot, args.scenario)
    means = {k: np.array([float(r[f"rmse_{k}"]) for r in rows]) for k in names}
    if args.json:
        print(json.dumps({k: float(v.mean()) for k, v in means.items()}))
    else:
        seeds = f"seed {args.seed}" if args.seeds == 1 else f"seeds {args.seed}-{args.seed + args.seeds - 1}"
        olm = f", olm {args.olm}" if args.olm else ""
        print(f"memory-eval {args.scenario} ({seeds}{olm}): average RMSE over the evaluated window")
        print("(estimate and ground truth both normalised to sum 1 over the grid, Remark 1)")
        print(f"{'memory':<28}{'RMSE':>12}{'± 95% CI':>12}{'paper':>10}")
        for k, v in means.items():
            ci = mean_ci(v)[1]
            paper = table_i(k, args.scenario)
            ps = f"{paper:.4f}" if paper is not None else "-"
            cis = "-" if math.isnan(ci) else f"{ci:.5f}"
            print(f"{k:<28}{v.mean():>12.5f}{cis:>12}{ps:>10}")
    return 0


def _plot(rows: list[dict], names: tuple[str, ...], path: str, scenario: str) -> None:
    """Error over time per memory, mean over the rows' seeds (paper Fig. 9)."""
    import matplotlib  # noqa: PLC0415 - plotting only when asked

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    from rho_bench.report.figures import error_curves  # noqa: PLC0415 - matplotlib only when asked

    fig, ax = plt.subplots(figsize=(7, 4))
    error_curves(ax, pd.DataFrame(rows), names)
    ax.set_xlabel("time since the anomaly was observed (s)")
    ax.set_ylabel("RMSE (normalised maps)")
    n = len(rows)
    ax.set_title(f"{scenario}: estimation error over time" + (f" (mean of {n} seeds)" if n > 1 else ""))
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
