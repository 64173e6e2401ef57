"""Every installed qpsolvers solver on the QPs RHO meets (``rho-bench export-qps``), scored like qpbenchmark.

A module fixture exports ``RHO_BENCH_QP_PLANS`` plans (default 3, seeds 0..N-1, back-end ``qp-daqp``,
about 55 QPs per plan: n = 19 variables, 60-90 inequality rows, finite bounds) into a temporary
folder; each solver in ``qpsolvers.available_solvers`` then solves every problem once with its
qpsolvers *default* settings (qpbenchmark's "default" settings), each solve guarded: an exception,
no finite ``x`` or a time past :data:`TIME_LIMIT_S` is a failure. Matrices are converted outside the
timer to the form the solver takes (dense, or ``scipy.sparse`` CSC for sparse-only solvers; HiGHS
gets the lower triangle of ``P``, the workaround :mod:`solvers.qp.sqp` documents).

Success (per problem):

* primal residual ``max(0, max(Gx − h), max(lb − x), max(x − ub)) ≤`` :data:`PRIMAL_TOL` (1e-6, in
  the problem's scaled units), and
* objective error ``|f(x) − f_ref| ≤`` :data:`COST_ABS_TOL` ``+`` :data:`COST_REL_TOL` ``· |f_ref|``
  (1e-7 + 1e-4 · |f_ref|) against the reference (DAQP at ``primal_tol = 1e-10``, the back-end's setting).

Reported per solver: success rate, the shifted geometric mean of solve time (shift 10 ms, failures
charged :data:`TIME_LIMIT_S`), also normalised so the best solver is 1.00, and the largest primal
residual over its successful solves (and over all finite answers). Full numbers::

    pytest tests/benchmarks/test_bench_qps.py --benchmark-enable -s      # the table on stdout

In the normal suite (``--benchmark-disable``) the table is still computed (and printed with
``-s``), and the tests check that DAQP with the back-end's settings reproduces every stored reference
solution, and with its defaults succeeds on all of them.
"""

from __future__ import annotations

import math
import os
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import qpsolvers
import scipy.sparse as spa

from rho_bench.experiments.qp_export import QPCase, export_qps, load_problem, read_index
from solvers.qp.sqp import SOLVER_DEFAULTS

#: Plans exported for the benchmark (seeds 0..N-1).
PLANS = int(os.environ.get("RHO_BENCH_QP_PLANS", "3"))
#: Largest primal residual of a success (scaled units of the exported QPs).
PRIMAL_TOL = 1e-6
#: Objective tolerance: |f − f_ref| ≤ COST_ABS_TOL + COST_REL_TOL · |f_ref|.
COST_ABS_TOL = 1e-7
COST_REL_TOL = 1e-4
#: Time (s) charged to a failure in the shifted geometric mean, and past which a solve fails.
TIME_LIMIT_S = 1.0
#: Shift (s) of the shifted geometric mean.
SHIFT_S = 0.010
SPARSE_ONLY = {"clarabel", "osqp", "highs", "scs"}
SOLVERS = list(qpsolvers.available_solvers)
RESULTS: dict[str, SolverScore] = {}


@dataclass
class SolverScore:
    """One solver over the test set.

    Attributes
    ----------
    solver : str
    problems : int
    successes : int
    sgm_s : float
        Shifted geometric mean of the solve times (s), failures charged ``TIME_LIMIT_S``.
    max_residual_success : float
        Largest primal residual of a successful solve (NaN if none).
    max_residual : float
        Largest primal residual of any finite answer (inf if none).
    errors : int
        Solves that raised.
    """

    solver: str
    problems: int
    successes: int
    sgm_s: float
    max_residual_success: float
    max_residual: float
    errors: int

    @property
    def success_rate(self) -> float:
        return self.successes / self.problems if self.problems else float("nan")


def primal_residual(case: QPCase, x: np.ndarray) -> float:
    """``max(0, max(Gx − h), max(lb − x), max(x − ub))`` (scaled units)."""
    p = case.problem
    r = 0.0
    if p.G is not None and p.G.shape[0]:
        r = max(r, float(np.max(p.G @ x - p.h)))
    return max(r, float(np.max(p.lb - x)), float(np.max(x - p.ub)))


def objective(case: QPCase, x: np.ndarray) -> float:
    """``½ xᵀPx + qᵀx``."""
    p = case.problem
    return float(0.5 * x @ p.P @ x + p.q @ x)


def shifted_geometric_mean(times_s: list[float], shift_s: float = SHIFT_S) -> float:
    """``exp(mean(log(t + shift))) − shift`` (s)."""
    t = np.asarray(times_s, dtype=float)
    return float(np.exp(np.mean(np.log(t + shift_s))) - shift_s)


def solver_problem(case: QPCase, solver: str) -> qpsolvers.Problem:
    """The case's problem in the matrix form ``solver`` takes (built outside the timer)."""
    p = case.problem
    if solver == "highs":
        return qpsolvers.Problem(spa.csc_matrix(np.tril(p.P)), p.q, spa.csc_matrix(p.G), p.h, None, None,
                                 p.lb, p.ub)  # fmt: skip
    if solver in SPARSE_ONLY:
        return qpsolvers.Problem(spa.csc_matrix(p.P), p.q, spa.csc_matrix(p.G), p.h, None, None, p.lb, p.ub)
    return p


def guarded_solve(
    problem: qpsolvers.Problem, solver: str, **settings: object
) -> tuple[np.ndarray | None, float, bool]:
    """``(x or None, solve time (s), raised)``: never raises."""
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            sol = qpsolvers.solve_problem(problem, solver=solver, **settings)
    except Exception:  # a solver crash is a failure, as in qpbenchmark
        return None, time.perf_counter() - t0, True
    dt = time.perf_counter() - t0
    x = None if sol.x is None else np.asarray(sol.x, dtype=float)
    if not sol.found or x is None or x.shape != problem.q.shape or not np.isfinite(x).all():
        return None, dt, False
    return x, dt, False


def score(solver: str, cases: list[QPCase]) -> SolverScore:
    """Solve every case once with ``solver``'s default settings and score it (module docstring)."""
    problems = [solver_problem(c, solver) for c in cases]
    times, ok, res_ok, res_all, errors = [], 0, [], [], 0
    for case, problem in zip(cases, problems, strict=True):
        x, dt, raised = guarded_solve(problem, solver)
        errors += raised
        success = False
        if x is not None and dt <= TIME_LIMIT_S:
            r = primal_residual(case, x)
            res_all.append(r)
            f = objective(case, x)
            success = r <= PRIMAL_TOL and abs(f - case.obj) <= COST_ABS_TOL + COST_REL_TOL * abs(case.obj)
            if success:
                res_ok.append(r)
        ok += success
        times.append(dt if success else TIME_LIMIT_S)
    return SolverScore(
        solver,
        len(cases),
        ok,
        shifted_geometric_mean(times),
        max(res_ok) if res_ok else float("nan"),
        max(res_all) if res_all else float("inf"),
        errors,
    )


@pytest.fixture(scope="module")
def qp_cases(tmp_path_factory) -> list[QPCase]:
    """The exported test set (only problems whose reference is ``optimal``)."""
    out: Path = tmp_path_factory.mktemp("rho_qps")
    export_qps(out, plans=PLANS, backend="qp-daqp")
    cases = [load_problem(out / f"{r['name']}.npz") for r in read_index(out)]
    assert cases
    return [c for c in cases if c.status == "optimal"]


def test_daqp_reproduces_the_references(qp_cases):
    """DAQP with the back-end's own settings gives every stored reference x (the recording is faithful)."""
    for case in qp_cases:
        x, _, raised = guarded_solve(case.problem, "daqp", **SOLVER_DEFAULTS["daqp"])
        assert not raised and x is not None, case.name
        assert np.abs(x - case.x).max() <= 1e-9, case.name
        assert primal_residual(case, x) <= 1e-9 and objective(case, x) == pytest.approx(case.obj, abs=1e-12)


@pytest.mark.parametrize("solver", SOLVERS)
def test_solver_on_rho_qps(benchmark, qp_cases, solver):
    benchmark.group = "rho-qps"
    s = benchmark.pedantic(score, args=(solver, qp_cases), rounds=1, iterations=1)
    RESULTS[solver] = s
    benchmark.extra_info.update(
        {
            "kind": "qp-set",
            "label": f"qpsolvers/{solver}",
            "status": "ok" if s.successes == s.problems else "failed",
            "problems": s.problems,
            "success_rate": s.success_rate,
            "sgm_s": s.sgm_s,
            "max_primal_residual": s.max_residual_success,
            "time_limit_s": TIME_LIMIT_S,
        }
    )
    assert s.problems == len(qp_cases)
    assert 0.0 <= s.success_rate <= 1.0 and math.isfinite(s.sgm_s) and s.sgm_s > 0
    if solver == "daqp":  # the reference solver, at its defaults, succeeds everywhere
        assert s.successes == s.problems


def test_table(qp_cases, capsys):
    """Print the qpbenchmark-style table (visible with ``-s``); every solver was scored."""
    assert set(RESULTS) == set(SOLVERS)
    best = min(s.sgm_s for s in RESULTS.values())
    lines = [
        f"RHO QP test set: {len(qp_cases)} problems from {PLANS} plans; success = primal residual <= "
        f"{PRIMAL_TOL:g} and |f - f_ref| <= {COST_ABS_TOL:g} + {COST_REL_TOL:g}|f_ref|; SGM shift "
        f"{SHIFT_S * 1e3:g} ms, failures charged {TIME_LIMIT_S:g} s",
        f"{'solver':<10} {'success':>8} {'SGM (ms)':>9} {'SGM (norm)':>10} {'max res (ok)':>12} "
        f"{'max res (all)':>13} {'errors':>6}",
    ]
    for s in sorted(RESULTS.values(), key=lambda s: (-s.success_rate, s.sgm_s)):
        lines.append(
            f"{s.solver:<10} {100 * s.success_rate:7.1f}% {1e3 * s.sgm_s:9.3f} {s.sgm_s / best:10.2f} "
            f"{s.max_residual_success:12.1e} {s.max_residual:13.1e} {s.errors:6d}"
        )
    with capsys.disabled():
        print("\n" + "\n".join(lines))
