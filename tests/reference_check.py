"""What a stored reference plan pins, on any CPU, and why (``tests/reference/plans.json``).

A receding-horizon plan is a chain of thresholded tests: each sub-problem's solver accepts a step,
stops, or restarts by comparing a merit against a threshold, and the loop stops when the sub-path's
end is within ``d_s`` of the goal. Round-off that differs between CPUs (BLAS kernels picked for the
CPU, FMA, the number of BLAS threads, the numpy or the C form of a model) can flip such a test, and
from there a plan follows another of the paths its stop rules accept. So a reference pins what the
stop rules make machine-independent, not the last bit of the machine that wrote it:

- **status**, exactly, and **exact feasibility on this machine**: every segment of the path clears
  every obstacle by ``d_safe`` (:func:`formulations.obstacles.is_path_clear`, tolerance 1e-6 m) and
  the path starts at the start and ends at the goal;
- **receding-horizon iterations** within ±:data:`ITERATION_BAND`: the loop's stop test (``d_s``) and
  the stall window may fire one iteration earlier or later; a flip changes the waypoint count, so
  waypoints are compared on the common prefix;
- **waypoints**: ``|Δwp_i| <= i · d_I · ε`` (m), and **eq. 31 cost** and **length** within
  ``ε`` relative. ε = :data:`EPSILON` = 1e-3 is the loosest relative acceptance threshold of the
  back-end families' stop rules (the sequential QP's ``accept_tol``: a sub-problem is accepted once the
  predicted merit decrease is below ``accept_tol · (1 + |cost|)``; the CVXPY family stops at
  ``ftol`` 1e-5, IPOPT at ``tol`` 1e-8, ``sqpmethod`` at 1e-8). A sub-problem is thus settled to relative
  precision ε, and so is the step of length ≤ ``d_I`` that the loop commits from it: one committed step
  may differ by ``d_I · ε`` between two machines, and ``i`` committed steps by at most ``i · d_I · ε``
  (first order, the deviations of successive steps adding in the worst case). Path cost and length are
  sums of the committed steps' contributions, each settled to relative ε, so they are settled to relative ε.
  Measured (issue 19): on an AMD EPYC against references made on an Intel Xeon, the largest waypoint
  move was 0.42 of that bound (random map 1, ``qp-quadprog``: 7.9 mm at waypoint 51, where the
  bound is 25.5 mm), path cost 1e-6 and length 1.6e-4 relative, iterations equal;
- **no case sits on a cap**: every sub-problem ends on its solver's own optimality test (none
  stops early as ``feasible`` on an iteration or time cap), no safeguard fallback is used, and the
  plan ends before :attr:`RHOConfig.max_iterations`. A case on a cap is a coin toss between
  machines (IPOPT's ``max_iter`` on random map 2 was one; it was replaced by map 3).

**Bit-level pins** remain where the computation has no thresholded floating-point decision that
round-off can flip, across x86-64 CPUs: the grid planners (``astar``, ``cg1``, ``cg2``: a graph
search whose costs are sums of products of the same doubles, no BLAS) are pinned to
:data:`GRID_TOL` = 1e-9 m; the memory fingerprints (``tests/test_memory_pinned.py``: smooth maps, no
thresholds) to 1e-9 relative.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from formulations.obstacles import is_path_clear
from rho_bench.evaluation.metrics import eq31_cost, path_length
from rho_bench.planners.result import PlanResult
from rho_bench.planners.rho import RHOConfig
from rho_bench.worlds.snapshot import World
from solvers.qp.sqp import QPOptions

#: Relative precision ε a plan is settled to: the sequential QP's acceptance threshold (the loosest).
EPSILON: float = QPOptions().accept_tol
#: Receding-horizon iterations may differ by this many between machines.
ITERATION_BAND: int = 2
#: Grid planners: no thresholded floating-point test, pinned to this (m).
GRID_TOL: float = 1e-9

PLANS_FILE = Path(__file__).parent / "reference" / "plans.json"


def load_cases() -> list[dict[str, Any]]:
    """The stored reference cases (``plans.json``'s ``cases``)."""
    return json.loads(PLANS_FILE.read_text())["cases"]


def case_id(c: dict[str, Any]) -> str:
    """``<world>-<seed>-<memory>-<planner>-<backend>``."""
    return f"{c['world']}-{c['seed']}-{c['memory']}-{c['planner']}-{c['backend']}"


def waypoint_bound(n: int, config: RHOConfig | None = None) -> np.ndarray:
    """``i · d_I · ε`` (m) for waypoints ``i = 0 … n−1``, shape ``(n,)``, floored at 1e-6 m."""
    d_I = (config or RHOConfig()).d_I
    return np.maximum(np.arange(n) * d_I * EPSILON, 1e-6)


def mismatches(result: PlanResult, case: dict[str, Any], world: World) -> list[str]:
    """Every way ``result`` fails the reference ``case`` (empty when it holds), as sentences."""
    bad: list[str] = []
    ref = np.asarray(case["path"], dtype=float)
    got = np.asarray(result.path, dtype=float)
    if result.status != case["status"]:
        bad.append(f"status {result.status!r}, reference {case['status']!r}")
    if got.ndim != 2 or got.shape[0] < 2:
        return [*bad, f"path of shape {got.shape}"]
    if not is_path_clear(got, world.obstacles, world.d_safe):
        bad.append("a segment is closer than d_safe to an obstacle (exact check)")
    for name, end, want in (("start", got[0], world.start), ("end", got[-1], world.goal)):
        if np.abs(end - np.asarray(want)).max() > 1e-9:
            bad.append(f"path {name} {end.tolist()} is not {np.asarray(want).tolist()}")
    if case["backend"] is None:  # grid planners: bit-level
        if got.shape != ref.shape or np.abs(got - ref).max() > GRID_TOL:
            dev = np.abs(got - ref).max() if got.shape == ref.shape else float("nan")
            bad.append(f"grid path moved (shape {got.shape} vs {ref.shape}, max {dev:.3g} m > {GRID_TOL} m)")
        return bad
    if "iterations" in case and abs(result.n_iterations - case["iterations"]) > ITERATION_BAND:
        bad.append(f"{result.n_iterations} iterations, reference {case['iterations']} ± {ITERATION_BAND}")
    m = min(len(got), len(ref))
    dev = np.linalg.norm(got[:m] - ref[:m], axis=1)
    bound = waypoint_bound(m)
    if (dev > bound).any():
        i = int(np.argmax(dev / bound))
        bad.append(f"waypoint {i} moved {dev[i]:.3g} m > bound {bound[i]:.3g} m (i · d_I · ε)")
    alpha = RHOConfig().alpha
    for name, f in (("eq31 cost", lambda p: eq31_cost(p, world.goal, world.density, alpha)),
                    ("length", path_length)):  # fmt: skip
        a, b = f(got), f(ref)
        if abs(a - b) > EPSILON * abs(b):
            rel = abs(a - b) / abs(b)
            bad.append(f"{name} {a:.6g}, reference {b:.6g} (relative {rel:.2g} > ε = {EPSILON})")
    return bad


def cap_findings(result: PlanResult) -> list[str]:
    """Why ``result`` is not fit to be a reference: it sits on a cap or used a safeguard."""
    out = []
    for k, it in enumerate(result.iterations):
        if it.status != "optimal":  # "feasible" is an early stop (a cap) at a feasible point
            out.append(f"sub-problem {k} ended {it.status!r}, not on its solver's own optimality test")
        if it.fallback:
            out.append(f"sub-problem {k} used the safeguard ({it.fallback})")
    if result.n_iterations >= RHOConfig().max_iterations:
        out.append("the plan hit the receding-horizon iteration cap")
    return out


def main(argv: list[str] | None = None) -> int:
    """``python tests/reference_check.py``: every reference case planned here, its largest waypoint
    move as a fraction of the bound, cost and length moves, and any mismatch or cap (exit 1 if any)."""
    import argparse

    from rho_bench.planners.registry import run_planner
    from rho_bench.worlds.random_map import random_world

    ap = argparse.ArgumentParser(description=main.__doc__)
    ap.add_argument("--compiled", action="store_true", help="the C forms (qp kernels, CasADi codegen)")
    args = ap.parse_args(argv)
    failed = 0
    for c in load_cases():
        if c["world"] != "random":
            continue
        world = random_world(c["seed"])
        opts = dict(c.get("options", {}))
        if args.compiled and c["backend"] and c["backend"].split("-")[0] in ("qp", "casadi"):
            opts["compiled"] = True
        r = run_planner(c["planner"], world, c["backend"], **opts)
        ref = np.asarray(c["path"])
        m = min(len(ref), len(r.path))
        ratio = float((np.linalg.norm(r.path[:m] - ref[:m], axis=1) / waypoint_bound(m)).max())
        bad = mismatches(r, c, world) + (cap_findings(r) if c["backend"] else [])
        failed += bool(bad)
        print(f"{case_id(c):40s} {r.backend_form[:12]:12s} iterations {r.n_iterations:3d} "
              f"move/bound {ratio:6.3f}  " + ("; ".join(bad) if bad else "ok"), flush=True)
    print(f"{failed} case(s) failed")
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
