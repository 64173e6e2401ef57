"""The report section "Crowd simulator throughput": JuPedSim's agent-steps per second from a benchmark.

The figures come from ``pytest --benchmark-json FILE`` output of ``tests/benchmarks/test_bench_crowd.py``
(:data:`RECIPE`), given to ``rho-bench report --benchmark-json FILE``; no published figure exists and
it bounds every sweep (each run simulates its crowd). Two tables:

- group ``jupedsim-models``: agent-steps/s (agents × iterations of one timed round / the fastest
  round's time, s) per operational model × crowd size (agents), the bare simulator in the Case 2
  room; a model whose benchmark was skipped (JuPedSim stopped it: an agent left the walkable area)
  has no entry in the file and is named as absent;
- group ``jupedsim-scenario``: ``simulate`` as the sweeps call it (control, sampling, the table),
  agent-steps/s per scenario.

Without a file the section says how to make one.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pandas as pd

from rho_bench.report.benchmark_json import load_benchmark_file
from rho_bench.report.table_kit import Table

__all__ = [
    "SECTION",
    "RECIPE",
    "MODELS_GROUP",
    "SCENARIO_GROUP",
    "read_throughput_json",
    "throughput_tables",
    "throughput_header_line",
    "throughput_section",
]

#: The section's heading.
SECTION = "Crowd simulator throughput"
#: The command that writes the benchmark file.
RECIPE = (
    "pytest tests/benchmarks/test_bench_crowd.py --benchmark-only --benchmark-enable --benchmark-json FILE"
)
#: pytest-benchmark groups of :mod:`tests.benchmarks.test_bench_crowd`.
MODELS_GROUP = "jupedsim-models"
SCENARIO_GROUP = "jupedsim-scenario"
#: The model every sweep simulates with (JuPedSim's collision-free speed model).
SWEEP_MODEL = "cfsm"
#: The models ``tests/benchmarks/test_bench_crowd.py`` times (a row each, '–' where the file has none).
BENCH_MODELS = ("cfsm", "cfsm-v2", "gcfm", "sfm", "avm")


def read_throughput_json(path: str | Path) -> dict[str, Any]:
    """The parsed benchmark file.

    Raises
    ------
    ValueError
        If the file is missing, not JSON, or has no ``benchmarks`` list.
    """
    p = Path(path)
    data = load_benchmark_file(p, "--benchmark-json")
    if not isinstance(data, dict) or not isinstance(data.get("benchmarks"), list):
        raise ValueError(
            f"--benchmark-json: {str(p)!r} has no 'benchmarks' list; not a --benchmark-json file"
        )
    return data


def _rate(b: dict[str, Any]) -> float | None:
    """Agent-steps/s of one benchmark: its own figure, else agents × iterations / the fastest round."""
    info = b.get("extra_info") or {}
    v = info.get("agent_steps_per_s")
    if isinstance(v, int | float) and not isinstance(v, bool):
        return float(v)
    stats = b.get("stats") or {}
    n, it, t = info.get("agents"), info.get("iterations"), stats.get("min")
    if all(isinstance(x, int | float) for x in (n, it, t)) and t > 0:
        return float(n) * float(it) / float(t)
    return None


def _load(data: dict[str, Any]) -> str:
    """``, load avg (1 min) 0.4–6.6`` over the benchmarks that recorded it (``extra_info["load_avg"]``)."""
    loads = []
    for b in data.get("benchmarks", []):
        v = (b.get("extra_info") or {}).get("load_avg")
        if isinstance(v, list | tuple) and v and isinstance(v[0], int | float):
            loads.append(float(v[0]))
    if not loads:
        return ", load not recorded"
    lo, hi = min(loads), max(loads)
    return f", load avg (1 min) {lo:.1f}" + (f"–{hi:.1f}" if hi - lo >= 0.05 else "")


def _machine(data: dict[str, Any]) -> str:
    m = data.get("machine_info") or {}
    cpu = m.get("cpu") or {}
    brand = cpu.get("brand_raw") or m.get("processor") or "unknown CPU"
    count = cpu.get("count")
    cores = f" ({count} logical cores)" if count else ""
    commit = (data.get("commit_info") or {}).get("id")
    when = str(data.get("datetime") or "?")[:16].replace("T", " ")
    where = f", commit {str(commit)[:10]}" if commit else ""
    return f"{brand}{cores}, Python {m.get('python_version', '?')}, at {when} UTC{where}{_load(data)}"


def throughput_tables(data: dict[str, Any]) -> list[Table]:
    """The model × crowd table and the scenario table of a parsed benchmark file (empty groups left out)."""
    models: dict[str, dict[int, float]] = {}
    scenes = []
    for b in data.get("benchmarks", []):
        info = b.get("extra_info") or {}
        rate = _rate(b)
        if rate is None:
            continue
        if b.get("group") == MODELS_GROUP and info.get("model") is not None and info.get("agents"):
            models.setdefault(str(info["model"]), {})[int(info["agents"])] = rate
        elif b.get("group") == SCENARIO_GROUP:
            scenes.append(
                {
                    "scenario": str(info.get("scenario", b.get("name"))),
                    "simulated (s)": f"{info['simulated_s']:g}" if info.get("simulated_s") else "–",
                    "agent-steps": f"{info['agent_steps']:,}" if info.get("agent_steps") else "–",
                    "agent-steps/s": f"{rate:,.0f}",
                }
            )
    machine = _machine(data)
    out: list[Table] = []
    if models:
        for m in BENCH_MODELS:
            models.setdefault(m, {})
        sizes = sorted({n for v in models.values() for n in v})
        order = sorted(models, key=lambda m: (m != SWEEP_MODEL, m))
        frame = pd.DataFrame(
            [
                {
                    "model": m + (" (the sweeps' model)" if m == SWEEP_MODEL else ""),
                    **{f"{n} agents": (f"{models[m][n]:,.0f}" if n in models[m] else "–") for n in sizes},
                }
                for m in order
            ]
        )
        out.append(
            Table(
                "JuPedSim agent-steps per second, per operational model × crowd size",
                frame,
                f"Machine: {machine}. Bare simulator in the Case 2 room of seed 0, step 0.1 s, the fastest "
                "of the timed rounds. '–': no figure in the file (a benchmark skipped because JuPedSim "
                "stopped the model, an agent having left the walkable area).",
            )
        )
    if scenes:
        out.append(
            Table(
                "The sweeps' crowd simulation (rho_bench.worlds.crowd_sim.simulate), agent-steps per second",
                pd.DataFrame(scenes),
                f"Machine: {machine}. One round each, the Python control every 0.25 s, attractors, "
                "sampling and the table included (the bare model's rates above exclude them).",
            )
        )
    return out


def throughput_header_line(path: str | Path | None) -> str:
    """The header line naming the benchmark file and the command that made it."""
    if path is None:
        return f"- Crowd simulator throughput: no benchmark file given (see the section; `{RECIPE}`)"
    return f"- Crowd simulator throughput: `{path}`, made by `{RECIPE.replace('FILE', str(path))}`"


def throughput_section(data: dict[str, Any] | None, render: Any) -> list[str]:
    """The section's Markdown lines; ``render(tables, absent)`` prints tables as the report does."""
    lines = [f"## {SECTION}", ""]
    if data is None:
        return lines + [
            "No benchmark file given. Make one with "
            f"`{RECIPE}` and pass it as `rho-bench report RESULTS --benchmark-json FILE`.",
            "",
        ]
    tables = throughput_tables(data)
    return lines + render(
        tables,
        "The benchmark file holds no JuPedSim throughput benchmarks "
        f"(groups {MODELS_GROUP}, {SCENARIO_GROUP}); make them with `{RECIPE}`.",
    )
