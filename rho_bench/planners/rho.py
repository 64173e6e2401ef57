"""The receding-horizon planner (paper Algorithm 2) over any solver back-end.

Each iteration solves one sub-problem (:mod:`formulations.subproblem`, eq. 31–37) from the current
position ``wp_1``, keeps its second waypoint ``wp_2`` as the next point of the path, and moves on. It
stops when the sub-path's end is within ``d_s`` of the goal (the rest of the sub-path and the goal
are appended). The path is ``reached`` only if :func:`formulations.is_path_clear` passes on the
whole path against the world's real obstacles (circles and wall segments).

**Initialisation** (``RHOConfig.rho_init``):

- ``"random"`` — *as printed*: Algorithm 2 "creates a series of random waypoints" for every
  sub-problem. Here each sub-problem is solved from ``init_samples`` = K random initial sub-paths
  (:mod:`rho_bench.planners.random_starts`; the sampling rule — a straight sub-path at a uniformly
  random heading, a random length within the clear reach and the step / length bounds — is *ours*:
  the paper says only "random waypoints") **plus the warm start of ``"warm"`` as one more
  candidate** (*ours*: it makes a plan never worse, sub-problem by sub-problem, than the warm
  start's). Every candidate is solved by the back-end; the lowest eq. 31 cost among the candidates
  whose solution passes the formulation's exact check wins (ties: the warm start, then draw order).
  The samples come from one :class:`numpy.random.Generator` per plan, seeded by the run's seed
  (``plan(world, seed)``), so the same world and seed give the same path. The random candidates are
  solved first and the warm start last, so the solver state a back-end carries between solves
  (multipliers) comes from the warm start when it wins again. Registered as ``rho``.
- ``"warm"`` — *ours*: one solve per sub-problem, warm-started from the shifted previous sub-path
  (:meth:`RHOPlanner._shift`); the formulation's initial guess (straight towards the goal,
  deflected around obstacles) on the first iteration, near the goal (the bounds shrink, eq. 33–34,
  and the shifted path no longer fits) and on restarts. A local continuation: faster, but it stays
  in the straight-line basin in front of a crowd patch larger than the horizon. The default of
  :class:`RHOConfig` (library callers keep today's numbers); registered as ``rho-warm``.

**As printed**: the sub-problem (eq. 31 cost with ``p(d_e2g) = α d_e2g``, Remark 3; eq. 33–34 step
and length bounds with their near-goal shrink; eq. 36 waypoint clearance; eq. 37 as the exact
segment–disc clearance, an exact equivalent of the law-of-cosines threshold), ``d_e2g`` of the
previous sub-path as a parameter, the commit of ``wp_2``, the stop rule ``‖wp_n − goal‖ ≤ d_s``, and
(with ``"random"``) the random initial waypoints.

**Our additions** (the paper does not say; each is a field of :class:`RHOConfig` or stated here):

- the iteration cap (``max_iterations``) and the stall rule (``stall_window``, ``stall_tol``): the
  loop must end, with an honest status (``stalled``, ``max_iterations``, ``infeasible``,
  ``solver_error``);
- restarts (``restart_after``): a warm start stuck without progress is replaced by the initial guess;
- the fallback of a failed sub-problem (``fallback``): a cold retry, then a known feasible tail;
- the bounds box: every free waypoint stays inside the map ``World.bounds`` (``Params.bounds``);
- the final exact check of the whole path (and of the map bounds) before ``reached``;
- walls as chains of circles (``wall_spacing``, ``wall_radius``), and only the reachable circles per
  sub-problem on large maps (``max_circles``: the same solution set);
- the density scaled to its map maximum (``density_scale="max"``) so that α means the same for every
  memory; the scaling is folded into α (``α / max``), which is exactly equivalent and saves refitting
  the spline;
- the back-ends' SQP design (:mod:`solvers`): the ``qp-*`` family projects the density Hessian
  ``β ∇²P`` onto PSD per waypoint, ``casadi-sqp`` eigen-clips the Lagrangian Hessian to positive
  definite (``casadi-ipopt`` keeps the exact Hessian), which removes the lateral push on a crowd
  patch's centreline; the paper names CasADi and no method;
- the guide route (``guide="route"``, ``rho-guided``): sub-problems aim at a carrot on a grid route.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

import solvers
from formulations.obstacles import is_path_clear, outside_bounds, path_clearance
from formulations.subproblem import Params, Shape, SubProblem
from rho_bench.planners.guide import GuideRoute, guide_route
from rho_bench.planners.random_starts import random_subpaths
from rho_bench.planners.result import IterationRecord, PlanResult, profile_from_iterations
from rho_bench.planners.rho_config import RHOConfig
from rho_bench.worlds.snapshot import World
from solvers.contract import Backend, Compiled, SubSolution

__all__ = ["RHOConfig", "RHOPlanner", "plan_rho"]


#: Mixed with the run seed into the plan's generator, so its stream differs from the world's own
#: ``default_rng(seed)`` (e.g. ``random_world``'s).
SEED_STREAM: int = 0x52484F  # "RHO"


class RHOPlanner:
    """Algorithm 2 over one back-end; compiles once per sub-problem shape and reuses it.

    Parameters
    ----------
    backend : str or Backend
        A registered name (``solvers.available()``) or a :class:`solvers.Backend`.
    config : RHOConfig, optional
    **backend_options
        Passed to ``solvers.get`` when ``backend`` is a name.
    """

    def __init__(self, backend: str | Backend, config: RHOConfig | None = None, **backend_options) -> None:
        self.backend: Backend = (
            solvers.get(backend, **backend_options) if isinstance(backend, str) else backend
        )
        if not hasattr(self.backend, "compile"):
            raise ValueError(f"backend: expected a name or a solvers.Backend, got {type(backend).__name__}")
        self.config = config or RHOConfig()
        if not isinstance(self.config, RHOConfig):
            raise ValueError(f"config: expected an RHOConfig, got {type(self.config).__name__}")
        self._compiled: dict[Shape, Compiled] = {}

    @property
    def name(self) -> str:
        """The back-end's name."""
        return self.backend.name

    def compiled(self, shape: Shape) -> tuple[Compiled, float]:
        """The back-end compiled for ``shape`` and the time it took now (0 if cached), s."""
        c = self._compiled.get(shape)
        if c is not None:
            return c, 0.0
        t0 = time.perf_counter()
        c = self.backend.compile(SubProblem(shape))
        self._compiled[shape] = c
        return c, time.perf_counter() - t0

    # ------------------------------------------------------------------------------------------
    def plan(self, world: World, seed: int = 0) -> PlanResult:
        """Plan a path in ``world``.

        Parameters
        ----------
        world : World
        seed : int
            Seed (≥ 0) of the random initial sub-paths (``rho_init="random"``; the run's seed): the
            same world and seed give the same path. Unused with ``"warm"``.

        Raises
        ------
        ValueError
            Bad input, before any work: a start or goal outside the map bounds or inside an
            obstacle (:meth:`World.check`), a world whose density holds NaN, a bad seed, or bad bounds.
        """
        cfg = self.config
        setup = self._prepare(world, seed)
        start = world.start

        t0 = time.perf_counter()
        for c in self._compiled.values():  # a plan starts from no carried solver state
            reset = getattr(c, "reset", None)  # (a third-party Compiled may have none)
            if callable(reset):
                reset()
        route = None
        if cfg.guide == "route":
            route = guide_route(world, cfg.guide_beta, cfg.guide_cell)
            if route is None:
                return PlanResult(
                    planner="rho-guided", status="no_path", path=start[None, :].copy(), backend=self.name,
                    plan_time_s=time.perf_counter() - t0,
                    message="guide route: the grid search found no path from start to goal",
                )
        path, records, status, message, build, compiled = self._iterate(world, setup, route)
        used = [r.fallback for r in records if r.fallback]
        if used:
            kinds = ", ".join(f"{k} {used.count(k)}" for k in ("cold", "tail", "guess") if k in used)
            message = (message + "; " if message else "") + f"{len(used)} sub-problems fell back ({kinds})"
        P = _dedupe(np.asarray(path))
        plan_time = time.perf_counter() - t0 - build  # compiling a new shape is set-up, not planning
        t_check = time.perf_counter()
        if status == "reached":
            status, message = _exact_check(P, world, setup.bounds, status, message)
        path_check = time.perf_counter() - t_check
        return PlanResult(
            planner="rho-guided" if route is not None else ("rho" if setup.rng is not None else "rho-warm"),
            status=status,
            path=P,
            plan_time_s=plan_time,
            backend=self.name,
            backend_form=str(getattr(compiled, "form", "") or ""),
            build_time_s=build,
            iterations=records,
            message=message,
            profile=profile_from_iterations(records, plan_time, path_check),
            rho_init=cfg.rho_init,
            init_samples=cfg.init_samples if setup.rng is not None else 0,
        )

    def _prepare(self, world: World, seed: int) -> _Setup:
        """Check the input of :meth:`plan` and gather what its sub-problems share."""
        cfg = self.config
        if not isinstance(world, World):
            raise ValueError(f"world: expected a rho_bench.worlds.World, got {type(world).__name__}")
        world.check()
        if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
            raise ValueError(f"seed: must be an integer >= 0, got {seed!r}")
        rng = np.random.default_rng([SEED_STREAM, int(seed)]) if cfg.rho_init == "random" else None
        dens = world.density
        if not np.isfinite(dens.values).all():
            raise ValueError("density: the world's density holds NaN or infinity")
        circles = world.obstacles.circles
        if world.obstacles.n_segments:
            circles = np.vstack(
                [circles, world.obstacles.walls_as_circles(cfg.wall_spacing, cfg.wall_radius)]
            )
        alpha = cfg.alpha
        if cfg.density_scale == "max":
            vmax = float(dens.values.max())
            alpha = alpha / vmax if vmax > 0 else 0.0
        R = circles[:, 2] + world.d_safe
        # the wall circles must not swallow start or goal
        for name, p in (("start", world.start), ("goal", world.goal)):
            if circles.shape[0]:
                d = np.linalg.norm(circles[:, :2] - p, axis=1) - R
                if np.min(d) < 0:
                    j = int(np.argmin(d))
                    raise ValueError(
                        f"{name}: ({p[0]:.3f}, {p[1]:.3f}) m is within {R[j]:.3f} m of obstacle circle "
                        f"{j} at ({circles[j, 0]:.3f}, {circles[j, 1]:.3f}) (walls count as circle chains)"
                    )
        bounds = np.asarray(world.bounds, dtype=float)
        return _Setup(circles, R, alpha, bounds, circles.shape[0] > cfg.max_circles, rng)

    def _iterate(
        self, world: World, setup: _Setup, route: GuideRoute | None
    ) -> tuple[list[NDArray], list[IterationRecord], str, str, float, Compiled | None]:
        """Algorithm 2's loop: ``(path points, records, status, message, build time s, last compiled)``."""
        cfg = self.config
        start, goal, dens, d_safe = world.start, world.goal, world.density, world.d_safe
        circles, R, rng = setup.circles, setup.R, setup.rng
        build = 0.0
        compiled: Compiled | None = None
        path: list[NDArray] = [start.copy()]
        records: list[IterationRecord] = []
        cur = start.copy()
        d_e2g = float(np.linalg.norm(goal - start))
        togo = d_e2g if route is None else route.length  # progress measure (m) for the stall rule
        warm: NDArray | None = None
        status, message = "stalled", ""
        best = togo
        best_at = 0
        for c in range(cfg.max_iterations):
            t_setup = time.perf_counter()
            aim = goal if route is None else route.aim(cur, world, cfg.guide_lookahead, cfg.d_l + cfg.d_I)
            near_goal = d_e2g <= cfg.d_r
            reach = d_e2g if near_goal else cfg.d_l
            sub = _circles_in_reach(circles, R, cur, reach) if setup.local else circles
            compiled, took = self.compiled(Shape(cfg.n, sub.shape[0], dens.grid))
            build += took
            params = Params(
                start=cur, goal=aim, d_e2g=d_e2g, alpha=setup.alpha, d_I=cfg.d_I, d_l=cfg.d_l, d_r=cfg.d_r,
                d_safe=d_safe, circles=sub, density=dens, n=cfg.n, bounds=setup.bounds,
            )  # fmt: skip
            starts = (
                [] if rng is None else random_subpaths(compiled.subproblem, params, cfg.init_samples, rng)
            )
            try:
                # the random candidates first, the warm start last (the module docstring)
                sols = [compiled.solve(params, x) for x in starts]
                sols.append(compiled.solve(params, warm))
            except ValueError:
                raise
            except Exception as exc:  # a back-end that raises is a solver error, never a crash
                status, message = "solver_error", f"{self.name} raised {type(exc).__name__}: {exc}"
                break
            n_cand = len(sols)  # (a fallback may append its solve)
            win, W, usable, fallback, chosen, t_rank = self._choose(compiled, params, warm, sols)
            t_back = time.perf_counter()
            end_dist = float(np.linalg.norm(W[-1] - goal)) if np.isfinite(W).all() else float("nan")
            rank = t_rank if n_cand > 1 else 0.0
            rec = _iteration_record(sols, win, end_dist, fallback, n_cand, chosen, rank, t_back - t_setup)
            sol = sols[-1]
            records.append(rec)
            if not usable:
                status, message = _failure(sol, W, c)
                break
            if end_dist <= cfg.d_s:
                path.extend(W[1:])
                path.append(goal.copy())
                status = "reached"
                break
            cur = W[1].copy()
            path.append(cur)
            d_e2g = end_dist
            togo = end_dist if route is None else route.remaining(W[-1])
            if togo < best - cfg.stall_tol:
                best, best_at = togo, c
            elif c - best_at >= cfg.stall_window:
                status = "stalled"
                what = "end-to-goal distance" if route is None else "route length left"
                message = (
                    f"no progress: best {what} {best:.3f} m did not improve by "
                    f"{cfg.stall_tol} m in {cfg.stall_window} iterations"
                )
                break
            # Near the goal the bounds shrink (eq. 33-34) and the shifted sub-path no longer fits them;
            # and a sub-path stuck in a local minimum (no progress for `restart_after` iterations) is
            # restarted once per stall from the formulation's initial guess (straight towards the goal,
            # deflected around obstacles), a different basin. Both: no warm start.
            stuck = c - best_at >= cfg.restart_after and (c - best_at) % cfg.restart_after == 0
            near = d_e2g <= cfg.d_r
            t_shift = time.perf_counter()
            warm = None if (near or stuck) else self._shift(W, aim, d_e2g, R, circles)
            rec.shift_time_s = time.perf_counter() - t_shift
        else:
            status = "max_iterations"
            message = f"iteration cap {cfg.max_iterations} reached before the goal"
        return path, records, status, message, build, compiled

    def _choose(
        self, compiled: Compiled, params: Params, warm: NDArray | None, sols: list[SubSolution]
    ) -> tuple[SubSolution, NDArray, bool, str, int, float]:
        """The winning candidate: ``(solution, waypoints, usable, fallback, chosen, ranking time s)``.

        ``chosen`` is 0 for the warm start, ``i`` for the i-th random start, -1 for none (then the
        fallback of ``RHOConfig.fallback`` may still give usable waypoints; it may append to ``sols``).
        """
        t_rank = time.perf_counter()
        if len(sols) == 1:  # the warm start alone: the back-end's verdict, as it always was
            chosen = 0 if _usable(sols[0]) else -1
        else:
            chosen = _best_candidate([sols[-1], *sols[:-1]], compiled.subproblem, params)
        t_rank = time.perf_counter() - t_rank
        if chosen >= 0:
            win = sols[-1] if chosen == 0 else sols[chosen - 1]
            W, usable, fallback = win.waypoints, True, ""
        else:
            W, usable, fallback = sols[-1].waypoints, False, ""
            if self.config.fallback:
                W, usable, fallback = self._fallback(compiled, params, warm, sols)
            win = sols[-1]
        return win, W, usable, fallback, chosen, t_rank

    def _fallback(
        self, compiled: Compiled, params: Params, warm: NDArray | None, sols: list[SubSolution]
    ) -> tuple[NDArray, bool, str]:
        """The safeguard of ``RHOConfig.fallback``: (waypoints, usable, which) after a failed solve.

        A second solve from the initial guess (if the failed one was warm-started) is appended to
        ``sols``; then the warm start and the initial guess are tried, each only if exactly feasible.
        """
        sp = compiled.subproblem
        if warm is not None:
            try:
                again = compiled.solve(params, None)
            except ValueError:
                raise
            except Exception:  # noqa: BLE001 - a raising back-end: fall through to the feasible points
                again = None
            if again is not None:
                sols.append(again)
                if _usable(again):
                    return again.waypoints, True, "cold"
        for which, x in (("tail", warm), ("guess", sp.initial_guess(params))):
            if x is not None and sp.is_feasible(x, params):
                return sp.waypoints(x, params), True, which
        return sols[-1].waypoints, False, ""

    def _shift(self, W: NDArray, goal: NDArray, d_e2g: float, R: NDArray, circles: NDArray):
        """Warm start for the next sub-problem: wp_3..wp_n and one more point (a step towards the goal
        if that segment is clear, else a copy of the last point)."""
        cfg = self.config
        last = W[-1]
        step = cfg.d_I / cfg.n if d_e2g <= cfg.d_r else cfg.d_I
        v = goal - last
        dist = float(np.hypot(v[0], v[1]))
        nxt = last
        if dist > 1e-12:
            h = min(step, dist) * (1 - 1e-9)
            u = v / dist
            rel = circles[:, :2] - last
            proj = rel @ u
            t = np.minimum(np.maximum(proj, 0.0), h)
            d2 = (rel * rel).sum(axis=1) - 2.0 * t * proj + t * t  # centre to segment, squared
            if (d2 >= (R + 1e-6) ** 2).all():
                nxt = last + h * u
        return np.concatenate([W[2:].reshape(-1), nxt])


@dataclass(frozen=True)
class _Setup:
    """What the sub-problems of one :meth:`RHOPlanner.plan` share."""

    circles: NDArray  # (k, 3) obstacle circles, walls as circle chains: x, y, radius (m)
    R: NDArray  # (k,) their clearances radius + d_safe (m)
    alpha: float  # α of eq. 31, divided by the density's maximum with density_scale="max"
    bounds: NDArray  # the map bounds (m)
    local: bool  # only the circles within reach per sub-problem (more than max_circles)
    rng: np.random.Generator | None  # the random initial sub-paths' (rho_init="random")


def _iteration_record(
    sols: list[SubSolution],
    win: SubSolution,
    end_dist: float,
    fallback: str,
    n_cand: int,
    chosen: int,
    rank_s: float,
    elapsed_s: float,
) -> IterationRecord:
    """One sub-problem's record from its solves ``sols`` (candidates, then any fallback solve).

    ``rank_s`` is the time spent ranking the candidates (s; 0 for one candidate), ``elapsed_s`` the
    sub-problem's wall time up to the choice (s): what the solves and the ranking leave is set-up.
    """
    inner = sum(s.solve_time_s + s.final_check_time_s for s in sols)  # the rest is set-up
    own = [s.solver_own_time_s for s in sols if np.isfinite(s.solver_own_time_s)]
    return IterationRecord(
        sum(s.solve_time_s for s in sols),
        sum(s.iterations for s in sols),
        end_dist,
        win.status,
        model_time_s=sum(s.model_time_s for s in sols),
        solver_time_s=sum(s.solver_time_s for s in sols),
        solver_own_time_s=sum(own) if own else float("nan"),
        check_time_s=sum(s.check_time_s for s in sols) + rank_s,
        solver_calls=sum(s.solver_calls for s in sols),
        setup_time_s=max(elapsed_s - inner - rank_s, 0.0),
        fallback=fallback,
        candidates=n_cand,
        solves=len(sols),
        chosen=chosen,
    )


def _failure(sol: SubSolution, W: NDArray, c: int) -> tuple[str, str]:
    """The plan's (status, message) when sub-problem ``c`` left no usable sub-path ``W``."""
    if sol.status in ("max_iterations", "timeout"):  # a cap is not a proof of infeasibility
        status = sol.status
    elif sol.status in ("infeasible",) or (np.isfinite(W).all() and not sol.feasible):
        status = "infeasible"
    else:
        status = "solver_error"
    message = f"iteration {c}: sub-problem {sol.status} (violation {sol.violation:.3g} m)" + (
        f": {sol.message}" if sol.message else ""
    )
    return status, message


def _exact_check(P: NDArray, world: World, bounds: NDArray, status: str, message: str) -> tuple[str, str]:
    """(status, message) after the exact check of a reached path ``P`` (N, 2): clearance, map bounds."""
    d_safe = world.d_safe
    if not is_path_clear(P, world.obstacles, d_safe):
        clr = path_clearance(P, world.obstacles)
        k = int(np.argmin(clr))
        return "infeasible", f"exact check failed: segment {k} keeps {clr[k]:.6f} m < d_safe = {d_safe} m"
    out = outside_bounds(P, bounds)
    if out > 1e-6:
        where = f"the path leaves the map bounds {tuple(bounds)} by {out:.6f} m"
        return "infeasible", f"exact check failed: {where}"
    return status, message


def _usable(sol: SubSolution) -> bool:
    """A sub-solution the planner may step along: finite, exactly feasible, optimal or feasible."""
    return bool(sol.feasible and np.isfinite(sol.waypoints).all() and sol.status in ("optimal", "feasible"))


def _best_candidate(sols: list[SubSolution], sp: SubProblem, params: Params) -> int:
    """Index of the candidate solution of lowest eq. 31 cost among those the formulation finds exactly
    feasible, the first on a tie; -1 if there is none. ``sols[0]`` is the warm start's, ``sols[i]`` the
    i-th random start's.

    Each solution is judged again by the formulation at its waypoints (cost
    :meth:`formulations.SubProblem.cost` and exact violation :meth:`~formulations.SubProblem.violation`
    ≤ 1e-6 m, the two numbers of :meth:`~formulations.SubProblem.evaluate`), besides the back-end's
    own verdict (:func:`_usable`): a back-end's reported cost is not trusted to rank candidates. The
    violation is computed only for a candidate whose cost would win (the same choice, fewer checks).
    """
    best, at = np.inf, -1
    nx = sp.nx
    for i, s in enumerate(sols):
        if not _usable(s):
            continue
        x = np.asarray(s.waypoints, dtype=float)[1:].reshape(-1)
        if x.shape != (nx,) or not np.isfinite(x).all():  # (evaluate's (nan, inf): never chosen)
            continue
        cost = sp.cost(x, params)
        if np.isfinite(cost) and cost < best and sp.violation(x, params) <= 1e-6:
            best, at = float(cost), i
    return at


def _circles_in_reach(circles: NDArray, R: NDArray, centre: NDArray, reach: float) -> NDArray:
    """The circles ``(k, 3)`` a sub-path of length ≤ ``reach`` (m) from ``centre`` can touch
    (centre distance ≤ ``reach + R_j`` + 1 cm), padded to a power of two ≥ 16 with inactive circles
    (radius 0.01 m, ``reach + 10`` m away: no waypoint can get near them)."""
    d = np.linalg.norm(circles[:, :2] - centre, axis=1) - R
    near = circles[d <= reach + 0.01]
    size = 16
    while size < near.shape[0]:
        size *= 2
    far = centre[0] + reach + 10.0 + float(R.max(initial=0.0))
    pad = np.tile([far, centre[1], 0.01], (size - near.shape[0], 1))
    return np.vstack([near, pad])


def _dedupe(P: NDArray) -> NDArray:
    if P.shape[0] < 2:
        return P
    keep = np.ones(P.shape[0], dtype=bool)
    keep[1:] = np.linalg.norm(np.diff(P, axis=0), axis=1) > 1e-9
    return P[keep]


def plan_rho(
    world: World,
    backend: str | Backend = solvers.DEFAULT_BACKEND,
    config: RHOConfig | None = None,
    seed: int = 0,
    **backend_options,
) -> PlanResult:
    """Plan once with a fresh :class:`RHOPlanner` (compile time goes to ``build_time_s``); ``seed`` as in
    :meth:`RHOPlanner.plan`."""
    return RHOPlanner(backend, config, **backend_options).plan(world, seed)
