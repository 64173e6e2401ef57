"""``rho-bench memory-eval``: score the crowd memories against ground truth (paper Table I, Fig. 9).

Examples::

    rho-bench memory-eval --scenario case1-anomaly1 --seed 0
    rho-bench memory-eval --scenario case1-anomaly2 --seed 0 --seeds 10      # mean ± 95 % CI
    rho-bench memory-eval --scenario case1-anomaly1 --seed 0 --json --plot fig9.png
    rho-bench memory-eval --scenario real-atc --fit-hours 13,14 --eval-hour 15
"""

from __future__ import annotations

import argparse
import json
import math

import numpy as np

__all__ = ["register", "run"]


def register(subparsers) -> None:
    """Add the ``memory-eval`` sub-command."""
    p = subparsers.add_parser(
        "memory-eval",
        help="average RMSE of OLM / PUM / PPUM against ground truth (Table I)",
        description=(
            "Fit the OLM on regular runs, let the robot's sensor observe the evaluated run, and print "
            "each memory's average RMSE against ground truth over the evaluated window (both maps "
            "normalised to sum 1, Remark 1)."
        ),
    )
    p.add_argument("--scenario", required=True, help="built-in scenario name, a .toml path, or real-atc")
    p.add_argument("--seed", type=int, default=0, help="seed of the evaluated run (default 0)")
    p.add_argument(
        "--seeds", type=int, default=1, help="evaluate seeds seed … seed+K-1 and report mean ± 95 %% CI"
    )
    p.add_argument("--memories", default=None, help="comma-separated memory names (default: all five)")
    p.add_argument("--json", action="store_true", help="print a JSON object {memory: average RMSE}")
    p.add_argument("--plot", default=None, metavar="FILE", help="write the error-over-time figure (PNG)")
    p.add_argument("--fit-hours", default="13,14", help="real-atc: ATC hours that fit the OLM")
    p.add_argument("--eval-hour", type=int, default=15, help="real-atc: ATC hour that is evaluated")
    p.add_argument(
        "--eval-minutes",
        type=float,
        default=20.0,
        help="real-atc: minutes of the hour evaluated (default 20)",
    )
    p.set_defaults(func=run)


def _ci95(v: np.ndarray) -> float:
    if v.size < 2:
        return float("nan")
    from scipy import stats

    return float(stats.t.ppf(0.975, v.size - 1) * v.std(ddof=1) / math.sqrt(v.size))


def run(args: argparse.Namespace) -> int:
    """Run the evaluation and print the table (or JSON)."""
    from rho_bench.evaluation.memory_errors import PAPER_TABLE_I, memory_errors
    from rho_bench.worlds.memories import MEMORY_NAMES

    if args.seeds < 1:
        raise ValueError(f"--seeds: must be >= 1, got {args.seeds}")
    names = tuple(MEMORY_NAMES) if not args.memories else tuple(s.strip() for s in args.memories.split(","))
    results = []
    for seed in range(args.seed, args.seed + args.seeds):
        if args.scenario == "real-atc":
            from rho_bench.evaluation.real_crowds import evaluate_real_atc_errors

            try:
                fit = tuple(int(h) for h in args.fit_hours.split(","))
            except ValueError:
                raise ValueError(
                    f"--fit-hours: expected comma-separated hours, got {args.fit_hours!r}"
                ) from None
            res = evaluate_real_atc_errors(
                seed, fit_hours=fit, eval_hour=args.eval_hour, memories=names, minutes=args.eval_minutes
            )
        else:
            res = memory_errors(args.scenario, seed, memories=names)
        results.append(res)
    means = {k: np.array([r.mean()[k] for r in results]) for k in names}
    if args.json:
        out = {k: float(v.mean()) for k, v in means.items()}
        print(json.dumps(out))
    else:
        col = None
        if args.scenario.startswith("case1-anomaly"):
            col = 0 if args.scenario.endswith("1") else 1
        seeds = f"seed {args.seed}" if args.seeds == 1 else f"seeds {args.seed}-{args.seed + args.seeds - 1}"
        print(f"memory-eval {args.scenario} ({seeds}): average RMSE over the evaluated window")
        print("(estimate and ground truth both normalised to sum 1 over the grid, Remark 1)")
        print(f"{'memory':<22}{'RMSE':>12}{'± 95% CI':>12}{'paper':>10}")
        for k, v in means.items():
            ci = _ci95(v)
            paper = PAPER_TABLE_I.get(k)
            ps = f"{paper[col]:.4f}" if (paper and col is not None) else "-"
            cis = "-" if math.isnan(ci) else f"{ci:.5f}"
            print(f"{k:<22}{v.mean():>12.5f}{cis:>12}{ps:>10}")
    if args.plot:
        _plot(results, names, args.plot, args.scenario)
    return 0


def _plot(results, names, path: str, scenario: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    r0 = results[0]
    tau = r0.times - r0.observe_at
    for k in names:
        e = np.mean([r.errors[k] for r in results], axis=0)
        ax.plot(tau, e, label=k)
    ax.set_xlabel("time since the anomaly was observed (s)")
    ax.set_ylabel("RMSE (normalised maps)")
    n = len(results)
    ax.set_title(f"{scenario}: estimation error over time" + (f" (mean of {n} seeds)" if n > 1 else ""))
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
