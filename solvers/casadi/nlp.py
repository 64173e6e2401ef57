"""CasADi-family internal: the RHO sub-problem of one shape as a CasADi NLP (:class:`CasadiNLP`).

Used only by :mod:`solvers.casadi.backend`; the density field comes from
:mod:`solvers.casadi.density`.

Built once per shape: cost and constraints from :mod:`formulations.expressions` over SX symbols
(:data:`CASADI_OPS`), the gathered knots/coefficients entering as inputs (their derivative is zero
almost everywhere), so gradient, Jacobian and Lagrangian Hessian are expanded SX functions handed to
``nlpsol`` (``grad_f``/``jac_g``/``hess_lag`` for IPOPT, ``jac_fg``/``hess_lag`` for sqpmethod); MX
only gathers. ``nlpsol``'s own ``expand=True`` is impossible here (see :mod:`solvers.casadi.density`)
and unnecessary.
Parameters: start, goal, ``α·d_e2g``, step and length bounds, obstacle centres and clearances, and a
*window* of B-spline coefficients around ``wp_1`` (option ``window_m``, default 6 m ≥ ``d_l``; it
is rebuilt larger on demand, and cut out of the whole coefficient vector inside CasADi), so a
function call costs the same on a 20 m or a 70 m map. Implied box bounds ``wp_1 ± length_max``
keep every iterate inside the window and SQP steps finite.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from formulations import expressions as ex
from memory import DensityMap
from solvers.casadi.codegen import DEFAULT_FLAGS, CodegenReport, Compiler, compile_functions
from solvers.casadi.density import CASADI_OPS, CasadiDensity
from solvers.casadi.hessian_clip import clip_source, numpy_lapack

__all__ = ["CasadiNLP"]


def _row_major(M: Any) -> Any:
    """A CasADi ``(k, m)`` matrix flattened row by row (numpy's ``reshape(-1)``)."""
    return ca.reshape(M.T, -1, 1)


class _EigenClip(ca.Callback):
    """``H ↦ V max(Λ, floor) Vᵀ`` for a dense symmetric ``(nx, nx)`` matrix (numpy ``eigh``)."""

    def __init__(self, nx: int, floor: float, cap: float = np.inf) -> None:
        ca.Callback.__init__(self)
        self.nx = nx
        self.floor = float(floor)
        self.cap = float(cap)
        #: How many Hessians passed unchanged / were clipped (diagnostics).
        self.n_pd = 0
        self.n_clipped = 0
        self._floor_eye = self.floor * np.eye(nx)
        self.construct("eigen_clip", {})

    def get_n_in(self) -> int:
        return 1

    def get_n_out(self) -> int:
        return 1

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(self.nx, self.nx)

    def get_sparsity_out(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(self.nx, self.nx)

    def eval(self, arg: list) -> list:
        H = arg[0].full()
        if not np.isfinite(self.cap):
            try:  # already safely positive definite: keep the exact Hessian (cheap test)
                np.linalg.cholesky(H - self._floor_eye)
                self.n_pd += 1
                return [H]
            except np.linalg.LinAlgError:
                pass
        self.n_clipped += 1
        w, V = np.linalg.eigh(0.5 * (H + H.T))
        return [(V * np.clip(w, self.floor, self.cap)) @ V.T]


class CasadiNLP:
    """The sub-problem of one shape as a CasADi NLP ``{x, p, f, g}`` with ``g ≤ 0``.

    Parameter vector ``p`` (length :attr:`n_p`): ``[start (2), goal (2), beta, step_max,
    length_max, cx (m), cy (m), R (m), i0, j0, coefficients]``. With ``reach`` (m) the
    coefficients are only a window of ``wx × wy`` around ``start`` (origin ``i0, j0``) that covers
    ``start ± reach``; without, all ``n_coef``. The window keeps every CasADi function call cheap
    whatever the map size (each call copies ``p``). The constraint rows follow
    :data:`formulations.CONSTRAINT_GROUPS` and the row order of ``SubProblem.constraint_values``.
    ``hessian_clip`` False hands ``sqpmethod`` the exact Lagrangian Hessian unclipped (for its own
    ``convexify_strategy``); True (default) eigen-clips it to ``hessian_floor`` in a callback.
    """

    def __init__(
        self,
        subproblem: Any,
        density_mode: str = "gather",
        point_clearance: bool = True,
        hessian_floor: float = 1e-6,
        hessian_cap: float = np.inf,
        reach: float | None = None,
        compiler: Compiler | None = None,
        compile_flags: tuple[str, ...] = DEFAULT_FLAGS,
        hessian_clip: bool = True,
        clip_in_c: bool = False,
    ) -> None:
        self.subproblem = subproblem
        n, m, nx = subproblem.n, subproblem.m, subproblem.nx
        self.n, self.m, self.nx = n, m, nx
        self.density = dens = CasadiDensity(subproblem.shape.grid, density_mode)
        self.n_small = 9 + 3 * m
        self.reach = None if reach is None else float(reach)
        self.window: tuple[int, int] | None = None
        if self.reach is not None and density_mode == "gather":
            w = dens.window_shape(self.reach)
            if w[0] * w[1] < dens.n_coef:
                self.window = w
        self.n_c = dens.n_coef if self.window is None else self.window[0] * self.window[1]
        self.n_p = self.n_small + self.n_c
        self.sizes = subproblem.constraint_sizes()
        if not point_clearance:
            self.sizes["point"] = 0
        self.ng = sum(self.sizes.values())

        xs, ps, Pv, f, g = self._core(point_clearance)

        #: Hand-built derivative functions per nlpsol plug-in (empty in "bspline" mode).
        self.derivatives: dict[str, dict[str, ca.Function]] = {}
        #: What compiling the SX functions as C did (None: interpreted).
        self.codegen: CodegenReport | None = None
        self._hessian_floor, self._hessian_cap = hessian_floor, hessian_cap
        self._hessian_clip = hessian_clip
        self._clip_in_c = hessian_clip and clip_in_c
        #: Where ``sqpmethod``'s Hessian is eigen-clipped: "C", "numpy callback" or "none".
        self.clip_form = "none" if not hessian_clip else "numpy callback"
        x = ca.MX.sym("x", nx)
        p = ca.MX.sym("p", self.n_p)
        if density_mode == "bspline":
            # MX graph, derivatives generated by nlpsol (slower; kept as a cross-check)
            W = ca.horzcat(p[0:2], ca.reshape(x, 2, n - 1))
            P = self.density.expr(W, p, offset=self.n_small)
            f_mx, g_mx = self.core(x, p[: self.n_small], P)
        else:
            f_mx, g_mx = self._gathered(xs, ps, Pv, f, g, x, p, compiler, compile_flags)
        self.problem = {"x": x, "p": p, "f": f_mx, "g": g_mx}
        self.lbg = ca.DM.inf(self.ng) * -1
        self.ubg = ca.DM.zeros(self.ng)
        self._c_density: DensityMap | None = None
        self._c_dm: ca.DM | None = None

    def _core(self, point_clearance: bool) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX, ca.SX]:
        """The SX core :attr:`core` ``(x, ps, P) -> (f, g)``: all maths except the density field,
        written once in :mod:`formulations.expressions`, ``P`` (n,) the density at the waypoints.
        Returns its symbols ``x`` (nx,), ``ps`` (:attr:`n_small`,), ``P`` and its expressions ``f``
        (scalar), ``g`` (:attr:`ng`,)."""
        n, m, nx = self.n, self.m, self.nx
        xs = ca.SX.sym("x", nx)
        ps = ca.SX.sym("ps", self.n_small)
        Pv = ca.SX.sym("P", n)
        start, goal = ps[0:2], ps[2:4]
        beta, step_max, length_max = ps[4], ps[5], ps[6]
        cx, cy, R = ps[7 : 7 + m], ps[7 + m : 7 + 2 * m], ps[7 + 2 * m : 7 + 3 * m]
        ops = CASADI_OPS
        X, Y = ex.split_waypoints(xs, start, ops)
        f = ex.cost(X, Y, goal, beta, lambda _X, _Y: Pv, ops)
        groups = [ex.step_constraint(X, Y, step_max, ops), ex.length_constraint(X, Y, length_max, ops)]
        if m:
            if point_clearance:
                groups.append(_row_major(ex.point_clearance_constraint(X, Y, cx, cy, R, m, ops)))
            groups.append(_row_major(ex.segment_clearance_constraint(X, Y, cx, cy, R, m, ops)))
        g = ca.vertcat(*groups)
        self.core = ca.Function("rho_core", [xs, ps, Pv], [f, g], ["x", "ps", "P"], ["f", "g"])
        return xs, ps, Pv, f, g

    def _gathered(
        self,
        xs: ca.SX,
        ps: ca.SX,
        Pv: ca.SX,
        f: ca.SX,
        g: ca.SX,
        x: ca.MX,
        p: ca.MX,
        compiler: Compiler | None,
        flags: tuple[str, ...],
    ) -> tuple[ca.MX, ca.MX]:
        """The "gather" NLP: ``(f, g)`` over ``x``, ``p`` (MX) and the derivative functions.

        All maths in SX with the gathered knots/coefficients as inputs (their derivative w.r.t. x is
        zero a.e.), so every derivative is an expanded SX function; MX only gathers the 28 numbers
        per waypoint out of the coefficient block of ``p``.
        """
        n = self.n
        Gs = ca.SX.sym("G", CasadiDensity.GATHER_ROWS, n)
        Ws = ca.horzcat(ps[0:2], ca.reshape(xs, 2, n - 1))
        Ps = self.density.local_value(self.density.clamp_sx(Ws), Gs)
        fs = ca.substitute(f, Pv, Ps)
        lam_f = ca.SX.sym("lam_f")
        lam_g = ca.SX.sym("lam_g", self.ng)
        lag = lam_f * fs + ca.dot(lam_g, g)
        H = ca.hessian(lag, xs)[0]
        grad = ca.gradient(fs, xs)
        jac = ca.jacobian(g, xs)
        sx_f = ca.Function("rho_f", [xs, ps, Gs], [fs])
        sx_g = ca.Function("rho_g", [xs, ps], [g])
        sx_grad = ca.Function("rho_grad_f", [xs, ps, Gs], [fs, grad])
        sx_jac = ca.Function("rho_jac_g", [xs, ps], [g, jac])
        sx_hess_triu = ca.Function("rho_hess_l_triu", [xs, ps, Gs, lam_f, lam_g], [ca.triu(H)])
        # the same triangle under its own name, wrapped by the C eigen-clip (its own library)
        sx_hess_sqp = ca.Function("rho_hess_l_triu_sqp", [xs, ps, Gs, lam_f, lam_g], [ca.triu(H)])
        Q = self.density.clamp_sx(ca.horzcat(p[0:2], ca.reshape(x, 2, n - 1)))  # the waypoints (2, n)
        win = None
        if self.window is not None:
            win = (*self.window, p[self.n_small - 2], p[self.n_small - 1])
        G = ca.vertcat(*self.density.gather(Q, p, offset=self.n_small, window=win))
        pss = p[: self.n_small]
        lf = ca.MX.sym("lam_f")
        lg = ca.MX.sym("lam_g", self.ng)
        if compiler is not None:
            sx = (sx_f, sx_g, sx_grad, sx_jac, sx_hess_triu) + ((sx_hess_sqp,) if self._clip_in_c else ())
            self._compiled_derivatives(compiler, flags, sx, x, p, pss, G, lf, lg)
            return self._f_mx, self._g_mx
        sx_jac_fg = ca.Function("rho_jac_fg", [xs, ps, Gs], [fs, grad, g, jac])
        sx_hess = ca.Function("rho_hess_l", [xs, ps, Gs, lam_f, lam_g], [H])
        sx = (sx_f, sx_g, sx_grad, sx_jac, sx_jac_fg, sx_hess, sx_hess_triu)
        return self._interpreted_derivatives(sx, x, p, pss, G, lf, lg)

    def _interpreted_derivatives(
        self,
        sx: tuple[ca.Function, ...],
        x: ca.MX,
        p: ca.MX,
        pss: ca.MX,
        G: ca.MX,
        lf: ca.MX,
        lg: ca.MX,
    ) -> tuple[ca.MX, ca.MX]:
        """The derivative functions over the seven SX functions ``sx`` (f, g, f + ∇f, g + Jg,
        f + ∇f + g + Jg, the Lagrangian Hessian and its upper triangle), called through MX;
        returns ``(f, g)`` in MX."""
        sx_f, sx_g, sx_grad, sx_jac, sx_jac_fg, sx_hess, sx_hess_triu = sx
        xp, hin = ["x", "p"], ["x", "p", "lam_f", "lam_g"]
        #: The expanded SX functions (for inspection).
        self.sx = {f.name(): f for f in sx}
        f_mx = sx_f(x, pss, G)
        g_mx = sx_g(x, pss)
        self.derivatives["ipopt"] = {
            "grad_f": ca.Function("nlp_grad_f", [x, p], sx_grad(x, pss, G), xp, ["f", "grad_f_x"]),
            "jac_g": ca.Function("nlp_jac_g", [x, p], sx_jac(x, pss), xp, ["g", "jac_g_x"]),
            "hess_lag": ca.Function(
                "nlp_hess_l",
                [x, p, lf, lg],
                [sx_hess_triu(x, pss, G, lf, lg)],
                hin,
                ["triu_hess_gamma_x_x"],
            ),
        }
        # sqpmethod needs a positive definite Hessian for its QP; CasADi's "regularize" (a
        # Gershgorin shift) is so conservative that convergence turns linear and slow, and
        # its "eigen-clip" misbehaves in 3.8.2, so the exact Hessian is eigen-clipped here.
        self._clip = self._hessian_clipper()
        self.derivatives["sqpmethod"] = {
            "jac_fg": ca.Function(
                "nlp_jac_fg", [x, p], sx_jac_fg(x, pss, G), xp, ["f", "grad_f_x", "g", "jac_g_x"]
            ),
            "hess_lag": ca.Function(
                "nlp_hess_l",
                [x, p, lf, lg],
                [self._clip(ca.densify(sx_hess(x, pss, G, lf, lg)))],
                hin,
                ["hess_gamma_x_x"],
            ),
        }
        return f_mx, g_mx

    def _hessian_clipper(self) -> Callable[[Any], Any]:
        """The eigen-clip of ``sqpmethod``'s Hessian (:class:`_EigenClip`), or the identity when
        ``hessian_clip`` is False (then ``sqpmethod``'s own ``convexify_strategy`` must make it
        positive definite)."""
        if not self._hessian_clip:
            return lambda H: H
        return _EigenClip(self.nx, self._hessian_floor, self._hessian_cap)

    def _compiled_derivatives(
        self,
        compiler: Compiler,
        flags: tuple[str, ...],
        sx: tuple[ca.Function, ...],
        x: ca.MX,
        p: ca.MX,
        pss: ca.MX,
        G: ca.MX,
        lf: ca.MX,
        lg: ca.MX,
    ) -> None:
        """The derivative functions over compiled C twins of the five SX functions ``sx`` (f, g,
        f + ∇f, g + Jg, upper triangle of the Lagrangian Hessian), shared by both plug-ins: the
        ``sqpmethod`` ones combine them in MX (``jac_fg`` from two calls, the full Hessian as
        ``U + Uᵀ − diag U`` before the eigen-clip), so one library set serves ``casadi-ipopt`` and
        ``casadi-sqp``. A sixth function in ``sx`` (the triangle again, with ``clip_in_c``) is
        compiled with the C eigen-clip around it (:mod:`solvers.casadi.hessian_clip`) and is then
        ``sqpmethod``'s Hessian. Raises ``RuntimeError`` if the compiler fails."""
        # sqpmethod builds (and never calls) a Lagrangian gradient from f and g: they carry their
        # reverse derivative so it can be built
        names = (sx[0].name(), sx[1].name())
        wrappers = {}
        if len(sx) > 5:
            lapack, why = numpy_lapack()
            if lapack is None:  # the numpy callback (bit-identical needs numpy's very LAPACK)
                sx = sx[:5]
                self.clip_form = f"numpy callback ({why})"
            else:
                code = clip_source(sx[5], "rho_hess_l_clip", self._hessian_floor, lapack)
                wrappers[sx[5].name()] = ("rho_hess_l_clip", code, lapack.link_args())
        compiled, self.codegen = compile_functions(sx, compiler, flags, reverse=names, wrappers=wrappers)
        c_f, c_g, c_grad, c_jac, c_hess = compiled[:5]
        xp, hin = ["x", "p"], ["x", "p", "lam_f", "lam_g"]
        self.sx = {f.name(): f for f in sx}
        self._f_mx = c_f(x, pss, G)
        self._g_mx = c_g(x, pss)
        U = c_hess(x, pss, G, lf, lg)
        self.derivatives["ipopt"] = {
            "grad_f": ca.Function("nlp_grad_f", [x, p], c_grad(x, pss, G), xp, ["f", "grad_f_x"]),
            "jac_g": ca.Function("nlp_jac_g", [x, p], c_jac(x, pss), xp, ["g", "jac_g_x"]),
            "hess_lag": ca.Function("nlp_hess_l", [x, p, lf, lg], [U], hin, ["triu_hess_gamma_x_x"]),
        }
        if len(compiled) > 5:  # the C eigen-clip: no Python inside sqpmethod's iterations
            H_pd = compiled[5](x, pss, G, lf, lg)
            self.clip_form = "C"
        else:
            Ud = ca.densify(U)
            self._clip = self._hessian_clipper()
            H_pd = self._clip(Ud + Ud.T - ca.diag(ca.diag(Ud)))
        self.derivatives["sqpmethod"] = {
            "jac_fg": ca.Function(
                "nlp_jac_fg",
                [x, p],
                [*c_grad(x, pss, G), *c_jac(x, pss)],
                xp,
                ["f", "grad_f_x", "g", "jac_g_x"],
            ),
            "hess_lag": ca.Function("nlp_hess_l", [x, p, lf, lg], [H_pd], hin, ["hess_gamma_x_x"]),
        }

    def runner(self, solver: ca.Function) -> ca.Function:
        """``run(x0, lam_g0, lam_x0, lbx, ubx, small, C) -> (x, f, lam_g, lam_x)`` around ``solver``.

        ``C`` is the whole coefficient vector (a DM cached per density map): cutting the window
        out of it happens inside CasADi, so no large array crosses from Python per solve.
        """
        nx, ng = self.nx, self.ng
        X0, LG, LX = ca.MX.sym("x0", nx), ca.MX.sym("lam_g0", ng), ca.MX.sym("lam_x0", nx)
        LBX, UBX = ca.MX.sym("lbx", nx), ca.MX.sym("ubx", nx)
        SM = ca.MX.sym("small", self.n_small)
        CF = ca.MX.sym("C", self.density.n_coef)
        if self.window is None:
            Cw = CF
        else:
            wx, wy = self.window
            base = ca.DM(np.add.outer(np.arange(wx) * self.density.ncy, np.arange(wy)).reshape(-1))
            Cw = CF[base + SM[self.n_small - 2] * self.density.ncy + SM[self.n_small - 1]]
        r = solver(
            x0=X0, p=ca.vertcat(SM, Cw), lbx=LBX, ubx=UBX, lbg=self.lbg, ubg=self.ubg, lam_g0=LG, lam_x0=LX
        )
        return ca.Function(
            "run",
            [X0, LG, LX, LBX, UBX, SM, CF],
            [r["x"], r["f"], r["lam_g"], r["lam_x"]],
            ["x0", "lam_g0", "lam_x0", "lbx", "ubx", "small", "C"],
            ["x", "f", "lam_g", "lam_x"],
        )

    def needs(self, params: Any) -> float:
        """Half-width (m) of the box the waypoints of ``params`` live in (``length_max``)."""
        return float(params.length_max) * (1 + 1e-9) + 1e-9

    def fits(self, params: Any) -> bool:
        """Whether the compiled window covers the waypoints' box for ``params``."""
        return self.window is None or self.needs(params) <= self.reach

    def parameters(self, params: Any) -> tuple[NDArray[np.float64], ca.DM]:
        """``(small, C)`` for :meth:`runner`: the small parameters ``(n_small,)`` and the whole
        coefficient vector as a DM (converted once per density map object)."""
        if params.density is not self._c_density:
            self._c_dm = ca.DM(self.density.coefficients(params.density).tolist())
            self._c_density = params.density
        c = params.circles
        i0 = j0 = 0
        if self.window is not None:
            i0, j0 = self.density.window_of(params.start, self.needs(params), self.window)
        small = np.concatenate(
            [
                params.start,
                params.goal,
                [params.beta, params.step_max, params.length_max],
                c[:, 0],
                c[:, 1],
                params.clearance,
                [i0, j0],
            ]
        )
        return small, self._c_dm

    def p_value(self, params: Any) -> NDArray[np.float64]:
        """The NLP's parameter vector ``p`` for ``params`` (numpy; for checks and inspection)."""
        small, _ = self.parameters(params)
        c = self.density.coefficients(params.density)
        if self.window is not None:
            wx, wy = self.window
            i0, j0 = int(small[-2]), int(small[-1])
            c = c.reshape(self.density.ncx, self.density.ncy)[i0 : i0 + wx, j0 : j0 + wy].reshape(-1)
        return np.concatenate([small, c])

    def shift_multipliers(self, lam_g: NDArray[np.float64]) -> NDArray[np.float64]:
        """Multipliers of the previous solve moved one waypoint on (to go with a shifted warm start:
        segment/waypoint ``s + 1`` becomes ``s``; the last row is repeated)."""
        out = []
        i = 0
        for name in ("step", "length", "point", "segment"):
            rows = self.sizes.get(name, 0)
            block = lam_g[i : i + rows]
            i += rows
            if name == "length" or rows == 0:
                out.append(block)
                continue
            width = 1 if name == "step" else self.m
            M = block.reshape(self.n - 1, width)
            out.append(np.vstack([M[1:], M[-1:]]).reshape(-1))
        return np.concatenate(out)
