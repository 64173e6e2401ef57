"""A QP test set from RHO: every QP the sequential-QP back-end meets along plans on the random maps.

:func:`export_qps` plans RHO (``run_planner("rho-warm", random_world(seed), backend)``, the ``random-map``
task's planner call) for seeds ``0..plans-1`` under :func:`solvers.qp.recording.recording` and writes each
QP the back-end handed to its solver, with that solver's answer as the reference. The warm-start form
(one solve per sub-problem, so a record's outer iteration 1 starts the next sub-problem) keeps the set
what it was before ``rho`` took Algorithm 2's random starts.

Format (read by ``qpsolvers.Problem.load`` and by :func:`load_problem`)
------------------------------------------------------------------------
One ``<name>.npz`` per QP, written with ``numpy.savez``. The problem is

    minimise ½ xᵀ P x + qᵀ x   subject to   G x ≤ h,   A x = b,   lb ≤ x ≤ ub

=========== ============= ================================================================
key         shape / dtype meaning
=========== ============= ================================================================
P           (n, n) f8     dense, symmetric positive definite Hessian
q           (n,) f8       linear cost
G, h        (m, n), (m,)  inequality rows (``m_ineq = m > 0``)
A, b        ``None``      equality rows: none in this family (``m_eq = 0``)
lb, ub      (n,) f8       variable bounds (all finite)
x           (n,) f8       reference solution (the recording solver's), empty if it found none
obj         () f8         ½ xᵀPx + qᵀx at ``x`` (NaN if none)
status      () str        ``optimal`` (found and used by the back-end), ``rejected`` (found but
                          outside the back-end's row tolerance), ``not_found``
solver      () str        the reference solver (qpsolvers name)
seed        () i8         random map seed of the plan
subproblem  () i8         sub-problem (receding-horizon step) within the plan, from 0
iteration   () i8         outer SQP iteration within the sub-problem, from 1
scale       () f8         unit of the variables (m): the waypoint step is ``scale · x[:2k]``
=========== ============= ================================================================

The absent block is stored as ``qpsolvers.Problem.save`` stores None: a 0-d object array, which
``np.load(..., allow_pickle=False)`` refuses to read (``ValueError``) and ``qpsolvers.Problem.load``
therefore returns as None. Read the files with ``allow_pickle=False`` (no reader needs pickle):
every other entry is a plain array. ``rho_qps.py`` beside the files is a qpbenchmark test set over
them (:mod:`rho_bench.experiments.qpbenchmark_set`)::

    qpbenchmark DIR/rho_qps.py --results-path DIR/results.csv run --author NAME

(without ``--author`` qpbenchmark asks, after the run, for the name its report gives).

Variables: ``x = [Δ_2, ..., Δ_n, (t_1..t_k,) σ] / scale`` (see :class:`solvers.qp.recording.QPRecord`).
Names are ``rho-s{seed:04d}-p{subproblem:03d}-i{iteration:02d}``. ``index.csv`` lists one row per
file: ``name, n, m_ineq, m_eq, seed, subproblem, iteration, solver, status, ref_objective``; a
``README.txt`` in the folder repeats this format.
"""

from __future__ import annotations

import csv
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import qpsolvers
from numpy.typing import NDArray

import solvers
from rho_bench.experiments.config import MAX_SEED
from rho_bench.experiments.qpbenchmark_set import write_module
from rho_bench.planners.registry import run_planner
from rho_bench.worlds.random_map import random_world
from solvers.qp.recording import QPRecord, recording

__all__ = [
    "ABSENT",
    "INDEX_COLUMNS",
    "INDEX_FILE",
    "MAX_PLANS",
    "ExportSummary",
    "QPCase",
    "check_qp_backend",
    "export_qps",
    "load_problem",
    "read_index",
]

#: Columns of ``index.csv``, in order.
INDEX_COLUMNS: tuple[str, ...] = (
    "name", "n", "m_ineq", "m_eq", "seed", "subproblem", "iteration", "solver", "status", "ref_objective"
)  # fmt: skip
INDEX_FILE = "index.csv"
#: Largest number of plans one export may run (seeds 0..MAX_PLANS-1).
MAX_PLANS = min(1000, MAX_SEED + 1)
_PREFIX = "rho-s"
#: How the absent equality block is stored: what ``qpsolvers.Problem.save`` writes for None.
ABSENT = np.array(None, dtype=object)


@dataclass
class ExportSummary:
    """What an export wrote.

    Attributes
    ----------
    out : Path
        The folder.
    backend : str
        The ``qp-<solver>`` back-end that met the QPs (its solver is the reference).
    plans : int
        Plans run (seeds ``0..plans-1``).
    problems : int
        QP files written.
    statuses : dict
        Count per reference ``status``.
    plan_statuses : dict
        Count per plan status (``reached``, ...).
    """

    out: Path
    backend: str
    plans: int
    problems: int = 0
    statuses: dict[str, int] = field(default_factory=dict)
    plan_statuses: dict[str, int] = field(default_factory=dict)


@dataclass(frozen=True)
class QPCase:
    """One exported QP, as :func:`load_problem` reads it.

    Attributes
    ----------
    name : str
    problem : qpsolvers.Problem
        ``A``, ``b`` are None (absent).
    x : ndarray, shape (n,) or None
        Reference solution, None if the reference solver found none.
    obj : float
        Reference objective (NaN if none).
    status : str
    solver : str
    meta : dict
        ``seed``, ``subproblem``, ``iteration`` (int) and ``scale`` (float, m).
    """

    name: str
    problem: qpsolvers.Problem
    x: NDArray[np.float64] | None
    obj: float
    status: str
    solver: str
    meta: dict[str, Any]


def check_qp_backend(backend: str) -> str:
    """``backend`` must be a ``qp-<solver>`` back-end available here.

    Raises
    ------
    ValueError
        Naming the back-end and the available ``qp-*`` ones.
    """
    have = [b for b in solvers.available() if b.startswith("qp-")]
    if backend not in have:
        raise ValueError(f"backend: {backend!r} is not a sequential-QP back-end here; available: {have}")
    return backend


def _status(rec: QPRecord) -> str:
    if rec.accepted:
        return "optimal"
    sol = rec.solution
    if sol.found and sol.x is not None and np.isfinite(sol.x).all():
        return "rejected"
    return "not_found"


def _arrays(rec: QPRecord, seed: int, subproblem: int) -> dict[str, NDArray]:
    pb = rec.problem
    n = pb.q.shape[0]
    P, q = np.asarray(pb.P, dtype=float), np.asarray(pb.q, dtype=float)
    status = _status(rec)
    if status == "not_found":
        x, obj = np.zeros(0), float("nan")
    else:
        x = np.asarray(rec.solution.x, dtype=float).copy()
        obj = float(0.5 * x @ P @ x + q @ x)
    return {
        "P": P,
        "q": q,
        "G": np.asarray(pb.G, dtype=float).reshape(-1, n),
        "h": np.asarray(pb.h, dtype=float).reshape(-1),
        "A": ABSENT,
        "b": ABSENT,
        "lb": np.asarray(pb.lb, dtype=float),
        "ub": np.asarray(pb.ub, dtype=float),
        "x": x,
        "obj": np.array(obj),
        "status": np.array(status),
        "solver": np.array(rec.solver),
        "seed": np.array(seed, dtype=np.int64),
        "subproblem": np.array(subproblem, dtype=np.int64),
        "iteration": np.array(rec.iteration, dtype=np.int64),
        "scale": np.array(rec.scale),
    }


def export_qps(
    out: str | Path,
    plans: int = 10,
    backend: str = solvers.DEFAULT_BACKEND,
    on_plan: Callable[[int, int, str], None] | None = None,
) -> ExportSummary:
    """Plan RHO on random maps ``0..plans-1`` and write every QP it met to ``out`` (module docstring),
    with ``index.csv``, ``README.txt`` and the qpbenchmark test-set module ``rho_qps.py``.

    Files of an earlier export in ``out`` (``rho-s*.npz``) are removed first, so the folder and
    ``index.csv`` agree.

    Parameters
    ----------
    out : str or Path
        Folder (created if missing).
    plans : int
        Number of plans, in ``[1, MAX_PLANS]``.
    backend : str
        A ``qp-<solver>`` back-end (``rho-bench list``); its solver gives the reference answers.
    on_plan : callable, optional
        ``on_plan(seed, qps_of_this_plan, plan_status)`` after each plan (progress).

    Returns
    -------
    ExportSummary

    Raises
    ------
    ValueError
        ``plans`` out of range or ``backend`` not a sequential-QP back-end here.
    """
    if isinstance(plans, bool) or not isinstance(plans, int | np.integer) or not 1 <= plans <= MAX_PLANS:
        raise ValueError(f"plans: must be an integer in [1, {MAX_PLANS}], got {plans!r}")
    check_qp_backend(backend)
    root = Path(out)
    root.mkdir(parents=True, exist_ok=True)
    for old in root.glob(f"{_PREFIX}*.npz"):
        old.unlink()
    summary = ExportSummary(out=root, backend=backend, plans=int(plans))
    rows: list[dict[str, Any]] = []
    for seed in range(int(plans)):
        records: list[QPRecord] = []
        with recording(records.append):
            result = run_planner("rho-warm", random_world(seed), backend)
        sub = -1
        for rec in records:
            if rec.iteration == 1:
                sub += 1
            name = f"{_PREFIX}{seed:04d}-p{sub:03d}-i{rec.iteration:02d}"
            arrays = _arrays(rec, seed, sub)
            np.savez(root / f"{name}.npz", **arrays)
            status = str(arrays["status"])
            rows.append(
                {
                    "name": name,
                    "n": arrays["q"].shape[0],
                    "m_ineq": arrays["G"].shape[0],
                    "m_eq": 0,
                    "seed": seed,
                    "subproblem": sub,
                    "iteration": rec.iteration,
                    "solver": rec.solver,
                    "status": status,
                    "ref_objective": repr(float(arrays["obj"])),
                }
            )
            summary.statuses[status] = summary.statuses.get(status, 0) + 1
        summary.problems += len(records)
        summary.plan_statuses[result.status] = summary.plan_statuses.get(result.status, 0) + 1
        if on_plan is not None:
            on_plan(seed, len(records), result.status)
    tmp = root / f".{INDEX_FILE}.tmp"
    with tmp.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.DictWriter(fh, fieldnames=INDEX_COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    tmp.replace(root / INDEX_FILE)
    (root / "README.txt").write_text(_readme(summary), encoding="utf-8")
    write_module(root, summary.problems, summary.plans, summary.backend)
    return summary


def _readme(summary: ExportSummary) -> str:
    doc = __doc__ or ""
    fmt = doc[doc.index("Format") :]
    return (
        f"QP test set from RHO: {summary.problems} QPs met along {summary.plans} plans on the random maps "
        f"(seeds 0..{summary.plans - 1}) by back-end {summary.backend}.\n"
        f"Written by `rho-bench export-qps` (rho_bench.experiments.qp_export).\n\n{fmt}"
    )


def read_index(folder: str | Path) -> list[dict[str, Any]]:
    """Rows of ``folder/index.csv`` with ``n``, ``m_ineq``, ``m_eq``, ``seed``, ``subproblem``,
    ``iteration`` as int and ``ref_objective`` as float."""
    with (Path(folder) / INDEX_FILE).open(newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    for r in rows:
        for k in ("n", "m_ineq", "m_eq", "seed", "subproblem", "iteration"):
            r[k] = int(r[k])
        r["ref_objective"] = float(r["ref_objective"])
    return rows


def load_problem(path: str | Path) -> QPCase:
    """Read one exported ``.npz`` (``allow_pickle=False``; absent blocks are None) into a :class:`QPCase`."""
    path = Path(path)
    a: dict[str, Any] = {}
    with np.load(path, allow_pickle=False) as d:
        for k in d.files:
            try:
                a[k] = d[k]
            except ValueError:  # an absent block (ABSENT), as qpsolvers.Problem.load reads it
                a[k] = None
    problem = qpsolvers.Problem(a["P"], a["q"], a["G"], a["h"], a["A"], a["b"], a["lb"], a["ub"])
    x = a["x"] if a["x"].size else None
    meta = {k: int(a[k]) for k in ("seed", "subproblem", "iteration")}
    meta["scale"] = float(a["scale"])
    return QPCase(path.stem, problem, x, float(a["obj"]), str(a["status"]), str(a["solver"]), meta)
