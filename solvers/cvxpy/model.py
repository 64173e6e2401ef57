"""The convex model of the CVXPY families (``cvxpy-*``, ``cvxpygen-*``): one DPP ``cvxpy.Problem`` per shape.

Internal to :mod:`solvers.cvxpy`: the SCP loop (:mod:`solvers.cvxpy.loop`) and the cvxpygen build
(:mod:`solvers.cvxpy.cvxpygen_scp`) import it. :class:`ConvexModel` builds the
parametrised model that one SCP iteration solves around the current iterate (see the family's
module docstring for the maths); :class:`Pack` keeps all its parameters in one vector.
"""

from __future__ import annotations

from typing import Any

import cvxpy as cp
import numpy as np
from numpy.typing import NDArray

from formulations.field import SplineField
from formulations.subproblem import Params

__all__ = ["ConvexModel", "Pack", "polygon_faces"]


class Pack:
    """All parameters of a model packed in ONE ``cvxpy.Parameter`` vector.

    Assigning ``Parameter.value`` costs CVXPY a validation pass (~0.2 ms) per parameter; one
    vector, filled in a numpy buffer and assigned once per solve, keeps the per-solve Python lean.
    """

    def __init__(self, shapes: dict[str, tuple[int, ...]]) -> None:
        self.layout: dict[str, tuple[int, int, tuple[int, ...]]] = {}
        size = 0
        for name, shape in shapes.items():
            k = int(np.prod(shape)) if shape else 1
            self.layout[name] = (size, k, shape)
            size += k
        self.theta = cp.Parameter(size, name="theta")
        self.buf = np.zeros(size)

    def expr(self, name: str) -> cp.Expression:
        """The named block as a CVXPY expression of its shape (C order)."""
        off, k, shape = self.layout[name]
        if not shape:
            return self.theta[off]
        piece = self.theta[off : off + k]
        return piece if len(shape) == 1 else cp.reshape(piece, shape, order="C")

    def __setitem__(self, name: str, value: Any) -> None:
        off, k, _ = self.layout[name]
        self.buf[off : off + k] = np.ravel(value)

    def push(self) -> None:
        """Hand the buffer to CVXPY (one validated assignment)."""
        self.theta.value = self.buf


def polygon_faces(p: int) -> tuple[NDArray, NDArray]:
    """Faces of an inscribed ``p``-gon whose vertices cluster around angle 0 (the current step).

    Vertices sit on the unit circle at ``±θ_j``, the gaps growing geometrically (ratio
    ``1 + 8/p``) from 0 to π, so the polygon hugs the circle near the current direction (a 16-gon
    has its first vertices 3.7° apart) and is coarse only behind it. Returns each face's normal
    angle (rad) and ``1/cos(half the face's angle)``: ``t ≥ scale·(n·s)`` for every face means
    ``t ≥ ‖s‖`` (inner approximation of the disc, exact at the vertices).
    """
    half = p // 2
    g = 1.0 + 8.0 / p
    gaps = g ** np.arange(half)
    theta = np.concatenate([[0.0], np.cumsum(gaps) / gaps.sum() * np.pi])  # 0 .. π
    verts = np.concatenate([theta, -theta[-2:0:-1]])  # p vertices, increasing then the mirror
    verts = np.sort(np.mod(verts, 2 * np.pi))
    nxt = np.roll(verts, -1)
    nxt[-1] += 2 * np.pi
    mid, hw = 0.5 * (verts + nxt), 0.5 * (nxt - verts)
    return mid, 1.0 / np.cos(hw)


class ConvexModel:
    """The parametrised convex model of one shape, for one model kind ("conic" or "qp")."""

    def __init__(
        self, kind: str, m: int, n_circles: int, slots: int, polygon_sides: int, penalty: float
    ) -> None:
        c = min(n_circles, slots)
        self.kind, self.m, self.c, self.p = kind, m, c, polygon_sides
        self.face_mid, self.face_scale = polygon_faces(polygon_sides)
        self.penalty = penalty
        shapes: dict[str, tuple[int, ...]] = {
            "start": (1, 2),
            "center": (m, 2),  # trust-region centre = current iterate
            # half-widths of the trust box up and down, cut by the map bounds
            "radius_up": (m, 2),
            "radius_down": (m, 2),
            "step_max": (),
            "length_max": (),
            "dens": (m, 2),  # α·d_e2g·∇P at the iterate
            # convex part of α·d_e2g·∇²P at the iterate, as two rank-one squares per waypoint
            "hc1": (m, 2),
            "hoff1": (m,),
            "hc2": (m, 2),
            "hoff2": (m,),
        }
        if kind == "conic":
            shapes["goal"] = (1, 2)
        else:
            shapes.update(lin=(m, 2), curv=(m, 2), curv_off=(m,))
            shapes.update(ex=(m, polygon_sides), ey=(m, polygon_sides), poly_off=(m, polygon_sides))
        if c:
            shapes.update(nx=(m, c), ny=(m, c), off=(m, c))
        self.pack = pk = Pack(shapes)
        E = pk.expr
        self.W = W = cp.Variable((m, 2), name="W")
        self.sigma = sigma = cp.Variable(nonneg=True, name="sigma")
        start = E("start")
        steps = cp.vstack([W[0:1] - start, W[1:] - W[:-1]]) if m > 1 else W - start
        # trust region ∩ map bounds as two linear blocks (cp.abs would add an epigraph variable per entry)
        cons = [W - E("center") <= E("radius_up"), E("center") - W <= E("radius_down")]
        obj = cp.sum(cp.multiply(E("dens"), W)) + penalty * sigma
        for j in ("1", "2"):
            hc = E("hc" + j)
            obj = obj + cp.sum_squares(
                cp.multiply(hc[:, 0], W[:, 0]) + cp.multiply(hc[:, 1], W[:, 1]) - E("hoff" + j)
            )
        step_max, length_max = E("step_max"), E("length_max")
        if kind == "conic":
            obj = obj + cp.sum(cp.norm(W - np.ones((m, 1)) @ E("goal"), 2, axis=1))
            lengths = cp.norm(steps, 2, axis=1)
            cons += [lengths <= step_max + sigma, cp.sum(lengths) <= length_max + sigma]
        else:
            # Taylor model of Σ‖w_i − goal‖ at the iterate: u·w + (c·w − c·w_k)², up to a constant.
            curv = E("curv")
            quad = cp.multiply(curv[:, 0], W[:, 0]) + cp.multiply(curv[:, 1], W[:, 1])
            obj = obj + cp.sum(cp.multiply(E("lin"), W)) + cp.sum_squares(quad - E("curv_off"))
            # Polygonal epigraph of each step length: t_i ≥ e_k·s_i / cos(π/p) ≥ ‖s_i‖.
            t = cp.Variable(m, name="t")
            ones = np.ones((1, polygon_sides))
            # steps with wp_1 left out (e·wp_1 is a product of parameters: precomputed in poly_off)
            free = cp.vstack([W[0:1], W[1:] - W[:-1]]) if m > 1 else W
            proj = cp.multiply(E("ex"), free[:, 0:1] @ ones) + cp.multiply(E("ey"), free[:, 1:2] @ ones)
            cons += [
                proj - E("poly_off") <= cp.reshape(t, (m, 1), order="C") @ ones,
                t <= step_max + sigma,
                cp.sum(t) <= length_max + sigma,
            ]
        if c:
            nx_, ny_, off = E("nx"), E("ny"), E("off")
            ones = np.ones((1, c))
            X, Y = W[:, 0:1] @ ones, W[:, 1:2] @ ones
            # end point wp_{k+2} of segment k, then end point wp_{k+1} of segments k >= 1
            cons.append(cp.multiply(nx_, X) + cp.multiply(ny_, Y) >= off - sigma)
            if m > 1:
                cons.append(cp.multiply(nx_[1:], X[:-1]) + cp.multiply(ny_[1:], Y[:-1]) >= off[1:] - sigma)
        self.t = t if kind == "qp" else None
        self.problem = cp.Problem(cp.Minimize(obj), cons)
        if not self.problem.is_dpp():  # pragma: no cover - a programming error, caught by the tests
            raise RuntimeError("cvxpy_scp: the convex model is not DPP")

    def objective_value(self, W: NDArray, sigma: float) -> float:
        """The model's objective at a solution ``W`` ``(m, 2)`` (m), ``sigma`` (m), at the current
        parameter values — what ``problem.objective.value`` gives after a solve, in numpy
        (without storing the solution in CVXPY's variables and walking the expression tree)."""
        pk, buf = self.pack, self.pack.buf

        def get(name: str) -> NDArray:
            off, k, shape = pk.layout[name]
            return buf[off : off + k].reshape(shape) if shape else buf[off]

        value = float(np.sum(get("dens") * W)) + self.penalty * float(sigma)
        for j in ("1", "2"):
            hc = get("hc" + j)
            value += float(np.sum((hc[:, 0] * W[:, 0] + hc[:, 1] * W[:, 1] - get("hoff" + j)) ** 2))
        if self.kind == "conic":
            value += float(np.sum(np.linalg.norm(W - get("goal"), axis=1)))
        else:
            curv = get("curv")
            quad = curv[:, 0] * W[:, 0] + curv[:, 1] * W[:, 1]
            value += float(np.sum(get("lin") * W)) + float(np.sum((quad - get("curv_off")) ** 2))
        return value

    # ---- parameter values at an iterate ------------------------------------------------------
    def set_point(
        self, Wk: NDArray, params: Params, step_max: float, length_max: float, radius: float, margin: float
    ) -> float:
        """Set every parameter for the model at ``Wk`` (m, 2) and return the model value at ``Wk``.

        The value judges the slack against the *untightened* bounds, so that a point exactly on a
        bound is not seen as violating by ``margin`` (which would predict a spurious decrease).
        """
        start = np.asarray(params.start, dtype=float).reshape(1, 2)
        goal = np.asarray(params.goal, dtype=float).reshape(2)
        pk = self.pack
        pk["start"] = start
        lo, hi = params.box(self.m)
        pk["center"] = Wk
        up = np.minimum(radius, hi.reshape(self.m, 2) - Wk)
        pk["radius_up"] = up
        pk["radius_down"] = np.maximum(np.minimum(radius, Wk - lo.reshape(self.m, 2)), -up)  # never empty
        R = max(step_max - margin, 0.0)
        L = max(length_max - margin, 0.0)
        pk["step_max"] = R
        pk["length_max"] = L
        beta = params.alpha * params.d_e2g
        _, grad, hess = SplineField.of(params.density).derivatives(Wk)  # = DensityMap's, batched numpy
        dens = beta * grad
        pk["dens"] = dens
        # ½ dᵀ(β∇²P)⁺d = Σ_j (c_j·d)², c_j = sqrt(λ_j⁺/2) v_j: a Newton model of the convex part
        lam, vec = np.linalg.eigh(beta * hess)  # ascending eigenvalues, eigenvectors in columns
        coef = np.sqrt(np.maximum(lam, 0.0) / 2.0)  # (m, 2)
        for j, name in ((0, "1"), (1, "2")):
            cj = vec[:, :, j] * coef[:, j : j + 1]
            pk["hc" + name] = cj
            pk["hoff" + name] = np.sum(cj * Wk, axis=1)
        value = float(np.sum(dens * Wk))
        A = np.vstack([start, Wk[:-1]])  # segment k runs from A[k] to Wk[k]
        S = Wk - A
        if self.kind == "conic":
            pk["goal"] = goal
            value += float(np.linalg.norm(Wk - goal, axis=1).sum())
            lengths = np.linalg.norm(S, axis=1)
        else:
            d = Wk - goal
            r = np.linalg.norm(d, axis=1)
            rs = np.maximum(r, 1e-6)
            u = d / rs[:, None]
            u[r < 1e-12] = 0.0
            v = np.stack([-u[:, 1], u[:, 0]], axis=1) / np.sqrt(2.0 * np.maximum(rs, 1e-2))[:, None]
            pk["lin"] = u
            pk["curv"] = v
            pk["curv_off"] = np.sum(v * Wk, axis=1)
            value += float(np.sum(u * Wk))
            p = self.p
            ang = np.arctan2(S[:, 1], S[:, 0])
            ang = np.where(np.linalg.norm(S, axis=1) > 1e-12, ang, 0.0)
            phi = ang[:, None] + self.face_mid[None, :]
            ex, ey = np.cos(phi) * self.face_scale, np.sin(phi) * self.face_scale
            pk["ex"] = ex
            pk["ey"] = ey
            poly_off = np.zeros((self.m, p))
            poly_off[0] = ex[0] * start[0, 0] + ey[0] * start[0, 1]
            pk["poly_off"] = poly_off
            lengths = np.max(ex * S[:, 0:1] + ey * S[:, 1:2], axis=1)
        viol = max(float(lengths.max()) - step_max, float(lengths.sum()) - length_max, 0.0)
        if self.c:
            circ = np.asarray(params.circles, dtype=float)
            k = circ.shape[0]
            nrm = np.zeros((self.m, self.c, 2))
            off = np.full((self.m, self.c), -1.0)  # an unused slot: 0 ≥ −1 − σ, always true
            if k:
                O, need = circ[:, :2], circ[:, 2] + params.d_safe + margin
                AB = S[:, None, :]  # (m, 1, 2)
                AO = O[None, :, :] - A[:, None, :]  # (m, k, 2)
                den = np.sum(AB * AB, axis=2)
                t = np.where(den > 0, np.sum(AO * AB, axis=2) / np.where(den > 0, den, 1.0), 0.0)
                near = A[:, None, :] + np.clip(t, 0.0, 1.0)[..., None] * AB  # nearest points (m, k, 2)
                dvec = near - O[None, :, :]
                dist = np.linalg.norm(dvec, axis=2)
                if self.c < k:  # keep, per segment, the circles of least clearance
                    pick = np.argpartition(dist - need[None, :], self.c - 1, axis=1)[:, : self.c]
                    rows = np.arange(self.m)[:, None]
                    dvec, dist = dvec[rows, pick], dist[rows, pick]
                    O, need = O[pick], need[pick]  # (m, c, 2), (m, c)
                else:
                    O, need = np.broadcast_to(O, (self.m, k, 2)), np.broadcast_to(need, (self.m, k))
                used = min(k, self.c)
                unit = np.where(dist[..., None] > 1e-12, dvec / np.maximum(dist, 1e-300)[..., None], 0.0)
                unit[dist <= 1e-12] = (1.0, 0.0)
                nrm[:, :used] = unit
                off[:, :used] = need + np.sum(unit * O, axis=2)
            pk["nx"] = nrm[..., 0]
            pk["ny"] = nrm[..., 1]
            pk["off"] = off
            off0 = off - margin
            gB = off0 - (nrm[..., 0] * Wk[:, 0:1] + nrm[..., 1] * Wk[:, 1:2])
            viol = max(viol, float(gB.max()))
            if self.m > 1:
                gA = off0[1:] - (nrm[1:, :, 0] * Wk[:-1, 0:1] + nrm[1:, :, 1] * Wk[:-1, 1:2])
                viol = max(viol, float(gA.max()))
        pk.push()
        return value + self.penalty * viol
