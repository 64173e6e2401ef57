"""QPALM's tolerance rule (``solvers/qp/solver_settings.py``) on development maps 100-102.

Each map is planned by ``rho-warm`` on qp-daqp, then on qp-qpalm at eps 1e-3 ... 1e-6 (margin twice
eps); a QPALM plan passes when it holds to qp-daqp's by the cross-CPU rule of
``tests/reference_check.py``. Run from the project root: ``python tests/benchmarks/qpalm_rule.py``.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from reference_check import cap_findings, mismatches  # noqa: E402

from rho_bench.planners.registry import run_planner  # noqa: E402
from rho_bench.worlds.random_map import random_world  # noqa: E402
from solvers.qp import solver_settings  # noqa: E402

DEV_MAPS = (100, 101, 102)
TOLERANCES = (1e-3, 1e-4, 1e-5, 1e-6)


def main() -> None:
    for seed in DEV_MAPS:
        world = random_world(seed)
        ref = run_planner("rho-warm", world, "qp-daqp")
        case = {
            "status": ref.status,
            "path": ref.path.tolist(),
            "iterations": ref.n_iterations,
            "backend": "qp-daqp",
        }
        for eps in TOLERANCES:
            solver_settings.SOLVER_DEFAULTS["qpalm"].update(eps_abs=eps, eps_rel=eps)
            solver_settings.SOLVER_MARGIN["qpalm"] = 2 * eps
            r = run_planner("rho-warm", world, "qp-qpalm")
            bad = mismatches(r, case, world) + cap_findings(r)
            print(seed, eps, "pass" if not bad else "fail: " + "; ".join(bad)[:150], flush=True)


if __name__ == "__main__":
    main()
