"""Sequential QP back-ends over :mod:`qpsolvers` (``qp-daqp``, ``qp-quadprog``, ``qp-osqp``, ...).

Each outer iteration builds one small *dense* QP in the step ``Δ`` of the free waypoints (plus one
slack ``σ``) and hands it to ``qpsolvers.solve_problem``:

* **cost model**: the exact gradient of eq. 31 and a positive semidefinite Hessian of the
  Lagrangian: goal-distance Hessians ``(I − uuᵀ)/‖wp − goal‖``, the density Hessian ``β ∇²P``
  projected onto PSD per waypoint, and the curvature ``λ (I − uuᵀ)/‖d‖`` of the step and length
  constraints with their multipliers ``λ`` from the previous QP (so active step bounds get their
  lateral curvature), plus a small ridge;
* **step and length bounds** (eq. 33–34): linearised, ``u_s·(d_s + Δd_s) ≤ step_max − κ + σ`` and
  ``Σ_s u_s·(d_s + Δd_s) ≤ length_max − κ + σ`` with ``u_s = d_s/‖d_s‖``; the shared slack ``σ ≥ 0`` costs
  ``μ σ`` so every QP is feasible;
* **clearance** (eq. 36–37, exact segment form): for segment ``s`` and circle ``j`` whose closest
  point ``c`` to the centre ``O_j`` is within reach of the trust region, both end points must stay in
  the half-plane ``v·(p − O_j) ≥ min(R_j + κ, ‖c − O_j‖)``, ``v = (c − O_j)/‖c − O_j‖``. The whole
  segment then lies in that half-plane, which misses the inflated disc: a clearance-feasible iterate
  stays *exactly* clearance-feasible;
* **trust region**: a box ``|Δ| ≤ ρ`` on every coordinate, intersected with the map bounds; a step is
  accepted if it achieves at least 10 % of the predicted decrease of the merit
  ``φ = cost + μ · max violation`` (exact ℓ∞ penalty of the exact violations); ``ρ`` grows after very
  good steps and shrinks after rejected ones.

A warm start that violates clearance is replaced by ``SubProblem.initial_guess`` (which is
feasible). ``κ`` (``margin``, default 1e-6 m) absorbs the QP solvers' own tolerances so that the
returned point passes the exact 1e-6 m check. Dense matrices are used throughout: at n = 10 and
≤ 20 nearby obstacles (≤ 19 variables, a few dozen rows) dense beats sparse; sparse-only solvers get
``scipy.sparse`` copies. The per-iteration model (geometry, cost model, rows) is built by
:mod:`solvers.qp.kernels`, in compiled C where a C compiler works, else in numpy (option
``compiled``; the form is in ``backend_form``). With DAQP, the C kernels and no recorder, each QP
is one C call to build, DAQP, one C call to use the answer, their arguments kept in one C struct
(:mod:`solvers.qp.fused`: the same kernels on the same numbers).

**Recording the QPs.** Every QP this family hands to ``qpsolvers`` is reported to the recorder
of :func:`solvers.qp.recording.recording`, if one is active (``rho-bench export-qps``).
"""

from __future__ import annotations

import ctypes
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import qpsolvers
import scipy.sparse as spa
from numpy.typing import NDArray

from formulations.field import SplineField
from formulations.subproblem import Params
from solvers.contract import SubSolution
from solvers.family_kit import (
    BackendBase,
    CompiledBase,
    SolveClock,
    WarmMemory,
    check_float,
    check_int,
    check_mapping,
    finish,
    freeze,
    prepare_warm_start,
    silence_highs_banner,
)
from solvers.qp import kernels
from solvers.qp.fused import FusedContext
from solvers.qp.recording import QPRecord, current_recorder
from solvers.qp.solver_settings import (  # noqa: F401 - re-exported: the family's settings
    _CLOSEST_FEASIBLE,
    _SPARSE_ONLY,
    EXCLUDED,
    SOLVER_DEFAULTS,
    SOLVER_MARGIN,
    SUPPORTED,
)

__all__ = [
    "QPOptions",
    "QPBackend",
    "QPCompiled",
    "backends",
    "SOLVER_DEFAULTS",
    "SOLVER_MARGIN",
    "SUPPORTED",
    "EXCLUDED",
    "excluded",
]

_I2 = np.eye(2)


@dataclass(frozen=True)
class QPOptions:
    """Settings of the sequential QP (frozen; built by :class:`QPBackend` from its keywords).

    Attributes
    ----------
    max_iter : int
        Outer (QP) iterations per sub-problem (≥ 1).
    penalty : float
        ``μ``, weight of the exact ℓ∞ violation in the merit (m of cost per m of violation), > 0.
    trust_radius : float or None
        Initial half-width of the trust box (m), > 0; None: ``step_max / 2``.
    xtol : float
        Stop when an accepted step is shorter than this (m, ∞-norm), > 0.
    ftol : float
        Stop when the predicted merit decrease is below ``ftol · (1 + |cost|)``, > 0.
    accept_tol : float
        Also stop after an accepted step whose predicted merit decrease was below
        ``accept_tol · (1 + |cost|)`` (and confirmed by the true merit), saving one QP; > 0.
    margin : float or None
        ``κ`` (m, ≥ 0): the linearised constraints are tightened by this much; None: 1e-6 m, or
        the solver's entry in :data:`SOLVER_MARGIN`.
    ridge : float
        Added to the Hessian's diagonal (1/m), > 0.
    reach : float
        Extra distance (m, ≥ 0) beyond the trust box within which obstacles get half-plane rows.
    polygon : tuple of float
        Vertex angles (degrees, increasing in (0, 180)) of the polygon inscribed in the step disc,
        mirrored, plus 0° (the current direction of the segment) and 180°. Fine near 0° so that
        turning a segment costs little length; it bounds the step and (as a gauge) the length.
    solver_options : mapping
        Passed to ``qpsolvers.solve_problem`` (over :data:`SOLVER_DEFAULTS`); stored read-only.
    compiled : bool or None
        The per-iteration model (geometry, cost model, rows) in compiled C
        (:mod:`solvers.qp.kernels`): True requires it, False uses numpy, None (default) uses C
        when a C compiler works and ``RHO_BENCH_QP_KERNELS`` is not ``numpy``. The result row's
        ``backend_form`` says which ran.
    """

    max_iter: int = 40
    penalty: float = 100.0
    trust_radius: float | None = None
    xtol: float = 1e-5
    ftol: float = 1e-4
    accept_tol: float = 1e-3
    margin: float | None = None
    ridge: float = 1e-4
    reach: float = 1e-3
    polygon: tuple[float, ...] = (4.0, 20.0, 60.0, 120.0)
    solver_options: Mapping[str, Any] = field(default_factory=dict)
    compiled: bool | None = None

    def __post_init__(self) -> None:
        freeze(self, "max_iter", check_int("max_iter", self.max_iter, 1))
        for name in ("penalty", "xtol", "ftol", "accept_tol", "ridge"):
            freeze(self, name, check_float(name, getattr(self, name), 0.0, strict=True))
        freeze(self, "trust_radius", check_float("trust_radius", self.trust_radius, 0.0, True, True, "m"))
        freeze(self, "margin", check_float("margin", self.margin, 0.0, none=True, unit="m"))
        freeze(self, "reach", check_float("reach", self.reach, 0.0, unit="m"))
        if not isinstance(self.polygon, (tuple, list)) or not all(_is_angle(a) for a in self.polygon):
            raise TypeError(f"polygon: must be a tuple of angles in degrees, got {self.polygon!r}")
        poly = tuple(float(a) for a in self.polygon)
        if not poly or any(not 0.0 < a < 180.0 for a in poly) or any(np.diff(poly) <= 0):
            raise ValueError(f"polygon: angles must increase strictly within (0, 180) degrees, got {poly}")
        freeze(self, "polygon", poly)
        freeze(self, "solver_options", check_mapping("solver_options", self.solver_options))
        if self.compiled is not None and not isinstance(self.compiled, bool):
            raise TypeError(f"compiled: must be True, False or None, got {self.compiled!r}")


def _is_angle(a: object) -> bool:
    return isinstance(a, (int, float, np.integer, np.floating)) and not isinstance(a, bool)


class QPCompiled(CompiledBase):
    """A :class:`QPBackend` ready for sub-problems of one shape (preallocated index arrays).

    The only state carried between solves are the step/length multipliers of the last QP (their
    curvature enters the next model); :class:`solvers.family_kit.WarmMemory` replays them for a
    repeated ``(params, warm_start)``, so solving the same question twice gives the same ``x``.
    """

    backend: QPBackend
    options: QPOptions

    def _build(self) -> None:
        self.opt = opt = self.options
        self.solver_kwargs = {**SOLVER_DEFAULTS.get(self.solver, {}), **opt.solver_options}
        if self.solver == "highs":
            silence_highs_banner()
        self.margin = SOLVER_MARGIN.get(self.solver, 1e-6) if opt.margin is None else opt.margin
        self.row_tol = 0.5 * self.margin
        n = self.subproblem.n
        self.k = n - 1  # segments == free waypoints
        self._lam = np.zeros(self.k + 1)  # step multipliers (k) and length multiplier
        self._memory = WarmMemory()
        self._edges = _polygon_edges(opt.polygon)
        phi_e, c_e = self._edges
        self._kern = kernels.make(
            self.k, self.subproblem.m, np.cos(phi_e), np.sin(phi_e), c_e, opt.compiled
        )
        self.form = self._kern.form
        self._clock = SolveClock()  # the current solve's (replaced at the start of each)
        # DAQP is called directly (same arrays as through qpsolvers); buffers for its bounds
        self._daqp = _daqp_solve_function() if self.solver == "daqp" else None
        self._ctx: FusedContext | None = None
        k = self.k
        self._bounds_buffers(3 * k + 1 + 2 * k * self._edges[0].size + 1 + 2 * k * self.subproblem.m)

    def _reset(self) -> None:
        self._lam = np.zeros(self.k + 1)
        self._memory.clear()

    def _bounds_buffers(self, rows: int) -> None:
        """(Re)allocate DAQP's bound and sense vectors for up to ``rows`` entries (boxes + rows)."""
        self._bu = np.empty(rows)
        self._bl = np.full(rows, -1e30)
        self._sense = np.zeros(rows, dtype=ctypes.c_int)

    # ---- the solve -------------------------------------------------------------------------
    def _solve(self, params: Params, warm_start, t0: float) -> SubSolution:
        sp = self.subproblem
        opt = self.opt
        k = self.k
        x = prepare_warm_start(sp, params, warm_start)
        self._clock = clock = SolveClock()
        beta = params.beta
        S, L = params.step_max, params.length_max
        O = np.ascontiguousarray(params.circles[:, :2])
        R = np.ascontiguousarray(params.clearance)
        goal = np.ascontiguousarray(params.goal, dtype=float)
        kappa = self.margin
        mu = opt.penalty
        field_ = SplineField.of(params.density)
        # the length bound matters only if the steps alone cannot keep it
        use_len = k * S > L - kappa
        nt = k if use_len else 0
        nv = 2 * k + nt + 1
        isig = nv - 1
        c_e = self._edges[1]
        kern = self._kern
        density = params.density
        cur = 0  # the kernels' buffer slot holding the current iterate's geometry

        lo, hi = params.box(k)  # the map bounds on the free waypoints (±inf if none)
        # DAQP with the C kernels and no recorder: one C call builds the QP, one uses the answer,
        # their arguments kept in one C struct (solvers.qp.fused)
        fused = self._daqp is not None and isinstance(kern, kernels.CKernels) and current_recorder() is None
        ctx = None
        if fused:
            ctx = self._fused_context()
            ctx.begin(
                goal, O, R, S, L, beta, field_, opt.ridge, kappa, opt.reach, use_len, nv, lo, hi, mu, S,
                self.row_tol, kernels._GOAL_EPS,
            )  # fmt: skip
        W, (D, ell, E, dist, V, f) = self._first_point(params, np.clip(x, lo, hi), goal, O, R, field_, ctx)
        phi = f + mu * V
        rho = 0.5 * S if opt.trust_radius is None else opt.trust_radius
        rho_max = 2.0 * S
        lam = np.array(self._memory.recall(params, warm_start, self._lam), dtype=float)
        status, message = "max_iterations", ""
        it = 0
        need_model = True
        qp_failures = 0
        if not fused:
            P = np.zeros((nv, nv))
            P[2 * k :, 2 * k :] = np.eye(nt + 1) * opt.ridge
            q = np.zeros(nv)
            q[isig] = mu
            lb = np.empty(nv)
            ub = np.empty(nv)
        for it in range(1, opt.max_iter + 1):  # noqa: B007 - it is reported
            reach = 2.0 * np.sqrt(2.0) * rho
            if fused:
                step = self._fused_step(ctx, need_model, W, cur, lam, reach, rho, V)
                need_model = False
                if step is not None:
                    z, lam_new, Wn, sigma, dq, v_model, pred, step_inf = step
                    dx = z[: 2 * k]
            else:
                if need_model:
                    g, B = kern.model(W, D, ell, goal, beta, field_, lam, opt.ridge)
                    P[: 2 * k, : 2 * k] = B
                    q[: 2 * k] = g
                    need_model = False
                G, h, ss, ee, i_len = kern.rows(
                    W, D, ell, E, dist, goal, O, R, S, L, kappa, reach, opt.reach, use_len, nv
                )
                _step_bounds(lb, ub, W, lo, hi, rho, S, V, use_len)
                z, zrow = self._qp(P, q, G, h, lb, ub, S, it)
                step = None if z is None else z
                if z is not None:
                    dx = z[: 2 * k]
                    sigma = max(float(z[isig]), 0.0)
                    dq = float(g @ dx + 0.5 * dx @ B @ dx)
                    v_model = max(sigma, float((R[None, :] - dist).max()) if dist is not None else 0.0, 0.0)
                    pred = -dq + mu * (V - v_model)
                    step_inf = float(np.max(np.abs(dx))) if dx.size else 0.0
                    lam_new = (
                        None if zrow is None else _row_duals(zrow, ss, ee, c_e, i_len if use_len else None, k)
                    )
                    Wn = None
            if step is None:
                qp_failures += 1
                if qp_failures >= 4 or rho < opt.xtol:
                    status = "feasible" if V <= 1e-9 and it > qp_failures else "solver_error"
                    message = f"{self.solver}: {qp_failures} QP solves failed (last trust radius {rho:.2e} m)"
                    break
                rho *= 0.25
                continue
            if pred <= opt.ftol * (1.0 + abs(f)) or step_inf <= opt.xtol:
                status = "optimal" if V <= 1e-9 else "infeasible"
                if lam_new is not None:
                    lam = lam_new.copy() if fused else lam_new
                break
            if Wn is None:
                Wn = W.copy()
                Wn[1:] += dx.reshape(k, 2)
            if fused:
                Dn, elln, En, distn, Vn, fn = ctx.point(Wn, 1 - cur)
            else:
                Dn, elln, En, distn, Vn, fn = kern.point(Wn, 1 - cur, O, R, S, L, goal, beta, density, field_)
            phin = fn + mu * Vn
            ratio = (phi - phin) / pred
            if ratio >= 0.1:
                W, D, ell, E, dist, V, f, phi = Wn, Dn, elln, En, distn, Vn, fn, phin
                cur = 1 - cur
                if lam_new is not None:
                    lam = lam_new.copy() if fused else lam_new
                need_model = True
                if ratio > 0.75 and step_inf >= 0.9 * rho:
                    rho = min(2.0 * rho, rho_max)
                # converged: a tiny step, or a step whose (model-predicted) decrease was already
                # below the acceptance tolerance and that the true merit confirmed (ratio ~ 1)
                if V <= 1e-9 and (
                    step_inf <= 10 * opt.xtol or (pred <= opt.accept_tol * (1.0 + abs(f)) and ratio > 0.5)
                ):
                    status = "optimal"
                    break
            else:
                rho = 0.25 * min(rho, step_inf)
                if rho < opt.xtol:  # no progress possible at this resolution
                    status = "feasible" if V <= 1e-9 else "infeasible"
                    break
        # warm duals for the next (shifted) sub-problem
        self._lam = np.concatenate([lam[1:k], lam[k - 1 : k], lam[k:]])
        xs = W[1:].reshape(-1).copy()  # (W may be a buffer of the kernels)
        if status == "max_iterations" and V <= 1e-9:
            status = "feasible"
        # cost and exact violation of the returned point: the kernels' exact values at W (point
        # evaluates every accepted iterate with SubProblem.evaluate's formulas) and its distance
        # outside the map bounds, which the trust box keeps to the QP's tolerance
        v_box = _box_excess(xs, lo, hi)
        return finish(
            sp, params, xs, status, it, t0, self.build_time_s, message, clock=clock,
            evaluated=(f, max(V, v_box)),
        )  # fmt: skip

    def _first_point(
        self, params: Params, x: NDArray, goal: NDArray, O: NDArray, R: NDArray, field_: SplineField,
        ctx: FusedContext | None = None,
    ) -> tuple[NDArray, tuple]:  # fmt: skip
        """The SQP's first iterate ``W`` (n, 2) (m) from the clipped warm start ``x`` (or the
        formulation's initial guess if ``x`` violates a constraint) and its geometry from
        ``kern.point`` (or the same kernel through ``ctx``) in buffer slot 0: ``(D, ell, E, dist, V, f)``."""
        k, kern = self.k, self._kern
        S, L, beta, density = params.step_max, params.length_max, params.beta, params.density

        def point(W: NDArray) -> tuple:
            return ctx.point(W, 0) if ctx else kern.point(W, 0, O, R, S, L, goal, beta, density, field_)

        W = np.vstack([params.start, x.reshape(k, 2)])
        geometry = point(W)
        if geometry[4] > 0:  # infeasible warm start (e.g. the bounds shrank near the goal): start afresh
            x = self.subproblem.initial_guess(params)
            W = np.vstack([params.start, x.reshape(k, 2)])
            geometry = point(W)
        return W, geometry

    def _fused_context(self) -> FusedContext:
        """The :class:`solvers.qp.fused.FusedContext` over this shape's C kernels (made once)."""
        ctx = self._ctx
        if ctx is None or ctx.kern is not self._kern:
            ctx = self._ctx = FusedContext(self._kern)
        return ctx

    def _fused_step(self, ctx: FusedContext, need_model, W, cur: int, lam, reach, rho, V):
        """One outer iteration's QP through DAQP with the C kernels (``ctx.prepare`` at ``W``, whose
        geometry is in buffer ``cur``: model, rows, bounds, DAQP's arrays scaled as
        :meth:`_daqp_solve` scales them; DAQP; ``ctx.after``: the row check, the step's figures,
        the next iterate in buffer ``1 - cur``). None when the QP gave no usable step."""
        H, fq, G, bu, bl, sense = ctx.prepare(need_model, W, cur, lam, reach, rho, V)
        clock = self._clock
        with clock.solver():
            x, _, exitflag, info = self._daqp(H, fq, G, bu, bl, sense, **self.solver_kwargs)
        clock.add_own(info["solve_time"] + info["setup_time"])
        return ctx.after(exitflag, x, info["lam"], 1 - cur)

    def _qp(self, P, q, G, h, lb, ub, scale: float = 1.0, iteration: int = 0):
        """Solve the QP in units of ``scale`` (m): ``Δ = scale · z``; rows divided by ``scale``.

        Returns the step and the row multipliers of the unscaled problem, or ``(None, None)``.
        Reports the QP to the active :func:`solvers.qp.recording.recording` recorder, if any.
        """
        recorder = current_recorder()
        if recorder is None:
            if self._daqp is not None:
                return self._daqp_solve(P, q, G, h, lb, ub, scale)
            return self._qp_solve(P, q, G, h, lb, ub, scale)[:2]
        z, zd, problem, sol = self._qp_solve(P, q, G, h, lb, ub, scale)
        dense = qpsolvers.Problem(
            problem.P.toarray() if spa.issparse(problem.P) else np.array(problem.P),
            np.array(problem.q),
            np.array(G),
            np.array(problem.h),
            None,
            None,
            np.array(problem.lb),
            np.array(problem.ub),
        )
        if self.solver == "highs":  # it was handed the lower triangle (see _qp_solve); record the QP
            dense.P = P * (scale * scale)
        recorder(QPRecord(self.solver, int(iteration), dense, sol, z is not None, float(scale)))
        return z, zd

    def _daqp_solve(self, P, q, G, h, lb, ub, scale: float):
        """:meth:`_qp_solve` for DAQP, calling ``daqp.solve`` directly.

        It hands DAQP exactly the arrays ``qpsolvers``' DAQP interface builds (``H = P``, ``f = q``,
        ``A = G``, ``bupper = [ub, h]``, ``blower = [lb, -1e30]``, all rows inequalities) and reads
        the answer the same way, so the numbers are the same; it skips the ``Problem`` object and its
        checks (~0.1 ms per QP). DAQP's own set-up + solve time goes to the solve clock.
        """
        nv, m = lb.size, h.size
        if nv + m > self._bu.size:
            self._bounds_buffers(nv + m)
        Ps = P * (scale * scale)
        qs = q * scale
        bu = self._bu[: nv + m]
        bl = self._bl[: nv + m]
        np.divide(ub, scale, out=bu[:nv])
        np.divide(h, scale, out=bu[nv:])
        np.divide(lb, scale, out=bl[:nv])
        bl[nv:] = -1e30  # rows: no lower bound (a previous QP may have had more variables)
        sense = self._sense[: nv + m]
        sense[:] = 0  # all inequalities (DAQP would read other flags as a warm active set)
        clock = self._clock
        with clock.solver():
            x, _, exitflag, info = self._daqp(Ps, qs, G, bu, bl, sense, **self.solver_kwargs)
        clock.add_own(info["solve_time"] + info["setup_time"])
        if exitflag <= 0 or not np.isfinite(x).all():
            return None, None
        z = x * scale
        tol = self.row_tol
        if (G @ z - h > tol).any() or (z < lb - tol).any() or (z > ub + tol).any():
            return None, None
        zz = info["lam"][nv : nv + m] / scale
        return z, (np.maximum(zz, 0.0) if np.isfinite(zz).all() else None)

    def _qp_solve(self, P, q, G, h, lb, ub, scale: float):
        """:meth:`_qp`'s work; also returns the ``qpsolvers`` problem and solution."""
        Ps = P * (scale * scale)
        qs = q * scale
        hs = h / scale
        lbs = lb / scale
        ubs = ub / scale
        if self.solver == "highs":
            # qpsolvers 4.11 hands HiGHS the full square P as its (lower-)triangular Hessian format,
            # which makes HiGHS solve the wrong QP or fail; give it the lower triangle.
            Pm, Gm = spa.csc_matrix(np.tril(Ps)), spa.csc_matrix(G)
        elif self.solver in _SPARSE_ONLY:
            Pm, Gm = spa.csc_matrix(Ps), spa.csc_matrix(G)
        else:
            Pm, Gm = Ps, G
        problem = qpsolvers.Problem(Pm, qs, Gm, hs, None, None, lbs, ubs)
        with self._clock.solver(), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            sol = qpsolvers.solve_problem(problem, solver=self.solver, **self.solver_kwargs)
        found = sol.found or (self.solver == "proxqp" and _proxqp_status(sol) == _CLOSEST_FEASIBLE)
        if not found or sol.x is None or not np.isfinite(sol.x).all():
            return None, None, problem, sol
        z = sol.x * scale
        # reject clearly infeasible returns (some solvers report found with loose tolerances)
        tol = self.row_tol
        if (G @ z - h > tol).any() or (z < lb - tol).any() or (z > ub + tol).any():
            return None, None, problem, sol
        zd = None
        if sol.z is not None and np.size(sol.z) == G.shape[0]:
            zz = np.asarray(sol.z, dtype=float) / scale
            if np.isfinite(zz).all():
                zd = np.maximum(zz, 0.0)
        return z, zd, problem, sol


def _proxqp_status(sol: qpsolvers.Solution) -> str:
    """ProxQP's status name from a qpsolvers solution ("" if absent)."""
    info = (sol.extras or {}).get("info")
    status = getattr(info, "status", None)
    return str(getattr(status, "name", "")) if status is not None else ""


def _daqp_solve_function() -> Callable[..., Any] | None:
    """``daqp.solve`` if the module imports, else None (then qpsolvers is used)."""
    try:
        import daqp
    except ImportError:  # pragma: no cover - qpsolvers lists daqp only when it imports
        return None
    return daqp.solve


def _box_excess(xs: NDArray, lo: NDArray, hi: NDArray) -> float:
    """Largest distance (m) of the coordinates ``xs`` (2k,) outside the map box ``[lo, hi]`` (≤ 0 inside)."""
    return float(max((lo - xs).max(), (xs - hi).max())) if xs.size else float("-inf")


def _step_bounds(
    lb: NDArray,
    ub: NDArray,
    W: NDArray,
    lo: NDArray,
    hi: NDArray,
    rho: float,
    S: float,
    V: float,
    use_len: bool,
) -> None:
    """Fill the QP's variable bounds ``lb``, ``ub`` (nv,) in place: the steps of the free waypoints
    of ``W`` (n, 2) within the trust box ``±rho`` (m) and the map bounds ``lo``, ``hi`` (2k,) (m); the
    step lengths (with ``use_len``) in ``[0, 2 S + 1]``; the violation slack (last) in ``[0, V + S + 1]``."""
    k = W.shape[0] - 1
    xw = W[1:].reshape(-1)
    np.maximum(lo - xw, -rho, out=lb[: 2 * k])  # trust box ∩ map bounds
    np.minimum(hi - xw, rho, out=ub[: 2 * k])
    if use_len:
        lb[2 * k : 2 * k + k] = 0.0
        ub[2 * k : 2 * k + k] = 2.0 * S + 1.0
    lb[-1] = 0.0
    ub[-1] = V + S + 1.0  # a bounded slack keeps interior-point solvers well scaled


def _row_duals(
    zrow: NDArray, ss: NDArray, ee: NDArray, c_e: NDArray, i_len: int | None, k: int
) -> NDArray:
    """The step multipliers (k) and the length multiplier (0 without the length row ``i_len``) from
    the QP's row multipliers ``zrow``: step rows ``ss`` (their segment) and ``ee`` (their polygon
    edge, of offset ``c_e``) come first."""
    lam = np.zeros(k + 1)
    n_step = ss.size
    if n_step:
        lam[:k] = np.bincount(ss, weights=zrow[:n_step] * c_e[ee], minlength=k)
    if i_len is not None:
        lam[k] = zrow[i_len]
    return lam


def _polygon_edges(vertex_angles_deg: tuple[float, ...]) -> tuple[NDArray, NDArray]:
    """Edges of the polygon inscribed in the unit circle with vertices at 0 and ±the given angles
    (degrees, increasing, < 180) and at 180: edge normal angles and offsets ``cos(half-angle)``."""
    a = np.deg2rad(np.asarray(vertex_angles_deg, dtype=float))
    verts = np.concatenate([-a[::-1], [0.0], a, [np.pi]])
    verts = np.concatenate([verts, [verts[0] + 2 * np.pi]]) if verts[0] > -np.pi else verts
    lo, hi = verts[:-1], verts[1:]
    # close the polygon from the last vertex back to the first one (+2π)
    lo = np.concatenate([lo, [verts[-1]]])
    hi = np.concatenate([hi, [verts[0] + 2 * np.pi]])
    keep = hi - lo > 1e-12
    lo, hi = lo[keep], hi[keep]
    return 0.5 * (lo + hi), np.cos(0.5 * (hi - lo))


class QPBackend(BackendBase):
    """``qp-<solver>``: the sequential QP through one ``qpsolvers`` solver.

    Parameters
    ----------
    solver : str
        A name in ``qpsolvers.available_solvers``.
    **options
        Fields of :class:`QPOptions`.
    """

    family = "qp"
    Options = QPOptions
    Compiled = QPCompiled

    def check_solver(self, solver: str) -> str:
        if solver not in qpsolvers.available_solvers:
            raise ValueError(
                f"solver: {solver!r} is not installed for qpsolvers; available: {qpsolvers.available_solvers}"
            )
        return solver


def _factory(solver: str) -> Callable[..., QPBackend]:
    def make(**options: object) -> QPBackend:
        return QPBackend(solver, **options)

    make.__doc__ = f"The sequential QP through qpsolvers' {solver!r} (options: QPOptions fields)."
    return make


def backends() -> dict[str, Callable[..., QPBackend]]:
    """``qp-<solver>`` for every supported solver that qpsolvers has on this machine."""
    have = set(qpsolvers.available_solvers)
    return {f"qp-{s}": _factory(s) for s in SUPPORTED if s in have}


def excluded() -> dict[str, str]:
    """``qp-<solver>`` names this family knows but cannot offer here, with the reason."""
    have = set(qpsolvers.available_solvers)
    out = {f"qp-{s}": why for s, why in EXCLUDED.items()}
    for s in SUPPORTED:
        if s not in have:
            out[f"qp-{s}"] = f"qpsolvers {qpsolvers.__version__} finds no {s!r} solver installed"
    return out
