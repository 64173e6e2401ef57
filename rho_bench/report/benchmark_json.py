"""Turn ``pytest --benchmark-json FILE`` output into result-table rows, so the report's tables apply.

Recipe::

    pytest tests/benchmarks --benchmark-only --benchmark-json bench.json
    rho-bench report --from-benchmark-json bench.json --out reports/bench/

Each benchmark becomes one row: ``experiment = "benchmark"``, ``scenario`` = its group,
``label`` = ``extra_info["label"]``, else ``planner/backend`` from ``extra_info``, else the
benchmark's name, with `` [<form case>]`` appended for a case other than ``default``
(``extra_info["form_case"]``: the tests' pinned ``numpy`` / ``interpreted`` forms, so that two forms
never share a label); ``backend_form`` = ``extra_info["form"]``, the form that ran (e.g.
``"C (gcc ...)"``, ``"numpy"``; empty if not given); ``plan_time_s`` = the median round time (s);
``status`` = ``extra_info["status"]`` (``"ok"`` if absent); ``eq31_cost`` / ``path_length_m`` from
``extra_info["cost"]`` / ``["length"]``.
The charged time of a failed benchmark is ``extra_info["time_limit_s"]`` if given, else the largest
round time seen in its group.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pandas as pd

from rho_bench.experiments.store import SUCCESS_STATUSES

__all__ = ["benchmark_rows", "load_benchmark_file", "read_benchmark_json"]


def benchmark_rows(data: dict[str, Any]) -> pd.DataFrame:
    """Rows (a DataFrame in the store's column names) of a parsed pytest-benchmark JSON document.

    Raises
    ------
    ValueError
        If the document has no ``benchmarks`` list.
    """
    benches = data.get("benchmarks") if isinstance(data, dict) else None
    if not isinstance(benches, list):
        raise ValueError("benchmark json: no 'benchmarks' list; is this a --benchmark-json file?")
    machine = data.get("machine_info", {}) or {}
    cpu = (machine.get("cpu") or {}).get("brand_raw") or machine.get("processor") or ""
    py = machine.get("python_version", "")
    rows = []
    group_max: dict[str, float] = {}
    for b in benches:
        g = str(b.get("group") or "benchmark")
        group_max[g] = max(group_max.get(g, 0.0), float(b["stats"]["max"]))
    for b in benches:
        info = b.get("extra_info") or {}
        stats = b["stats"]
        group = str(b.get("group") or "benchmark")
        planner = info.get("planner")
        backend = info.get("backend")
        label = info.get("label") or (f"{planner}/{backend}" if planner and backend else planner or backend)
        label = label or str(b.get("name"))
        case = info.get("form_case")
        if case and case != "default" and not info.get("label"):
            label = f"{label} [{case}]"
        status = str(info.get("status", "ok"))
        rows.append(
            {
                "experiment": "benchmark",
                "run_key": str(b.get("fullname") or b.get("name")),
                "task": "benchmark",
                "scenario": group,
                "seed": int(info.get("seed", 0)),
                "planner": planner or label,
                "backend": backend,
                "label": label,
                "backend_form": str(info.get("form") or ""),
                "status": status,
                "success": status in SUCCESS_STATUSES or status in ("optimal", "feasible"),
                "time_limit_s": float(info.get("time_limit_s", group_max[group])),
                "plan_time_s": float(stats["median"]),
                "bench_mean_s": float(stats["mean"]),
                "bench_stddev_s": float(stats["stddev"]),
                "bench_rounds": int(stats["rounds"]),
                "eq31_cost": _num(info.get("cost")),
                "path_length_m": _num(info.get("length", info.get("length_m"))),
                "iterations": info.get("iterations"),
                "cpu": cpu,
                "python": py,
                "versions": json.dumps({"pytest-benchmark": data.get("version", "")}),
            }
        )
    df = pd.DataFrame(rows)
    for col in ("crowd", "n_a", "t_plan_s", "memory", "travel_time_s", "closed_loop_time_s", "path"):
        if col not in df:
            df[col] = None
    return df


def _num(v: Any) -> float | None:
    return float(v) if isinstance(v, int | float) and not isinstance(v, bool) else None


def load_benchmark_file(path: str | Path, what: str = "benchmark json") -> Any:
    """The parsed JSON of a ``--benchmark-json`` file; a ValueError starting with ``what`` if the file
    is missing or not JSON."""
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"{what}: no such file {str(p)!r}")
    try:
        return json.loads(p.read_text(encoding="utf-8"))
    except ValueError as exc:
        raise ValueError(f"{what}: {str(p)!r} is not JSON: {exc}") from None


def read_benchmark_json(path: str | Path) -> pd.DataFrame:
    """:func:`benchmark_rows` of a ``--benchmark-json`` file."""
    return benchmark_rows(load_benchmark_file(path))
