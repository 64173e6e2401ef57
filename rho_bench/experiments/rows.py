"""What a run's row holds, and the one JSON view of a plan row (``rho-bench plan --json``).

:func:`plan_columns` turns a :class:`~rho_bench.planners.result.PlanResult` into the planner's
columns; :func:`clean_row` makes a row storable (plain scalars, non-finite floats as None);
:func:`plan_json` is the JSON object of one plan row: every stored column, the path as a list, and
from the run's map snapshot the start, goal, ``d_safe``, every circle (``obstacles``, ``[x, y, r]``)
and every wall (``walls``, ``[x1, y1, x2, y2]``) the path was checked against, so anyone can verify a
path without our code.
"""

from __future__ import annotations

import json
import math
from typing import Any

from rho_bench.experiments.snapshots import MapSnapshot
from rho_bench.planners.result import PROFILE_EXTRA, PROFILE_PARTS, PlanResult

__all__ = ["plan_columns", "clean_row", "plan_json", "SNAPSHOT_KEY", "TIMING_COLUMNS", "PROFILE_COLUMNS"]

#: Row key under which a task hands its :class:`MapSnapshot` to the store.
SNAPSHOT_KEY = "_snapshot"
#: The plan's time split (s), one column per :attr:`PlanResult.profile` key (None for grid planners).
PROFILE_COLUMNS: tuple[str, ...] = tuple(f"profile_{k}_s" for k in (*PROFILE_PARTS, *PROFILE_EXTRA))
#: Columns that measure time and so differ from run to run of the same spec.
TIMING_COLUMNS: tuple[str, ...] = (
    *PROFILE_COLUMNS,
    "plan_time_s",
    "build_time_s",
    "solve_time_s",
    "instance_time_s",
    "evaluation_time_s",
    "wall_time_s",
    "started_at",
    "finished_at",
)


def plan_columns(result: PlanResult) -> dict[str, Any]:
    """The planner's columns: status, timings (s), iterations, length (m), the path as JSON.

    RHO rows also say how the sub-problems were started (``rho_init``, ``init_samples`` K, 0 for the
    warm start) and what it cost (``subproblem_solves``: back-end solves over the plan); None for grid
    planners.

    The path is stored as JSON ``[[x, y], ...]`` (m, 9 decimals, so the exact clearance check passes
    on the stored path too) for reports to draw and users to check. ``profile_<part>_s`` (s) is the
    plan's time split (:attr:`PlanResult.profile`; NaN where the planner keeps none).
    """
    keys = (*PROFILE_PARTS, *PROFILE_EXTRA)
    prof = {f"profile_{k}_s": float(result.profile.get(k, float("nan"))) for k in keys}
    return {
        "status": result.status,
        "message": result.message or "",
        "planner": result.planner,
        "backend_form": result.backend_form or "",
        "plan_time_s": float(result.plan_time_s),
        "build_time_s": float(result.build_time_s),
        "solve_time_s": float(result.solve_time_s),
        "iterations": int(result.n_iterations),
        "inner_iterations": int(result.inner_iterations),
        "rho_init": result.rho_init or None,
        "init_samples": int(result.init_samples) if result.rho_init else None,
        "subproblem_solves": int(result.subproblem_solves) if result.rho_init else None,
        "path_length_m": float(result.length_m),
        "path": json.dumps([[round(float(x), 9), round(float(y), 9)] for x, y in result.path]),
        **prof,
    }


def clean_row(out: dict[str, Any]) -> dict[str, Any]:
    """Plain Python scalars only (numpy scalars converted, non-finite floats to None).

    The snapshot under :data:`SNAPSHOT_KEY` passes through untouched.
    """
    clean: dict[str, Any] = {}
    for k, v in out.items():
        if k == SNAPSHOT_KEY:
            clean[k] = v
            continue
        if hasattr(v, "item") and not isinstance(v, str | bytes):
            try:
                v = v.item()
            except (ValueError, TypeError):
                v = json.dumps(v.tolist()) if hasattr(v, "tolist") else str(v)
        if isinstance(v, float) and not math.isfinite(v):
            v = None
        clean[k] = v
    return clean


def plan_json(row: dict[str, Any]) -> dict[str, Any]:
    """The JSON object of one plan row (module docstring); non-finite numbers become ``null``."""
    out = {k: v for k, v in row.items() if k != SNAPSHOT_KEY}
    if isinstance(out.get("path"), str):
        out["path"] = json.loads(out["path"])
    snap = row.get(SNAPSHOT_KEY)
    if isinstance(snap, MapSnapshot):
        out.update(
            start=snap.start.tolist(),
            goal=snap.goal.tolist(),
            d_safe=snap.d_safe,
            obstacles=snap.circles.tolist(),
            walls=snap.walls.tolist(),
            bounds=snap.bounds.tolist(),
        )
    return _finite(out)


def _finite(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {k: _finite(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_finite(x) for x in v]
    return v
