"""The receding-horizon planner's tunable parameters (:class:`RHOConfig`) and their checks.

The planner that reads them is :mod:`rho_bench.planners.rho` (its module docstring says which fields
are the paper's and which are ours); ``from rho_bench.planners.rho import RHOConfig`` works too.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from rho_bench.planners.cg1 import DEFAULT_BETA as CG1_BETA

__all__ = ["RHOConfig", "MAX_ITERATIONS", "GUIDES", "RHO_INITS", "MAX_INIT_SAMPLES"]


#: Largest iteration cap (and stall / restart window) :class:`RHOConfig` accepts.
MAX_ITERATIONS: int = 100_000
#: What a sub-problem aims at: the goal (the paper) or a carrot on a guide route.
GUIDES: tuple[str, ...] = ("none", "route")
#: How each sub-problem is started (:class:`RHOConfig` ``rho_init``; :mod:`rho_bench.planners.rho` says more).
RHO_INITS: dict[str, str] = {
    "random": "Algorithm 2 as printed: K random initial sub-paths plus the warm start, best exactly "
    "feasible eq. 31 cost wins",
    "warm": "ours: the shifted previous sub-path (the initial guess on the first iteration and restarts)",
}
#: Largest ``init_samples`` :class:`RHOConfig` accepts (each sample is one more solve per sub-problem).
MAX_INIT_SAMPLES: int = 256


@dataclass(frozen=True)
class RHOConfig:
    """Tunable parameters of the receding-horizon planner (defaults for a 20 m map, 0.1 m grid).

    Attributes
    ----------
    n : int
        Waypoints per sub-path, ``wp_1`` included (≥ 2).
    d_I : float
        Maximum step between waypoints (m); also the distance the robot's path advances per iteration.
    d_l : float
        Look-ahead: maximum sub-path length (m).
    d_r : float
        Distance to goal (m) below which the step bound shrinks to ``d_I / n`` and the length to
        ``d_e2g``.
    d_s : float
        Goal radius (m): stop when the sub-path's end is this close to the goal.
    alpha : float
        Density weight α (Remark 3), ≥ 0, for a density scaled to max 1. 0.3 for both forms, chosen by
        the rule of ``experiments/builtin/case2-dev.toml`` on Case 2's development seeds 100–109
        (PPUM, qp-daqp, robot-crowd; all 90 plans reached for every α in {0.1, 0.3, 1, 3, 10}):
        ``rho`` 167.1 / 166.7 / 170.4 / 168.3 / 170.6 s, ``rho-guided`` (β_g = 8) 153.1 / 154.6 /
        156.9 / 156.2 / 156.8 s — 0.1 and 0.3 tie within 1 %, the tie goes to the previous 0.3.
    max_iterations : int
        Cap on receding-horizon iterations.
    stall_window : int
        Iterations over which the best end-to-goal distance must improve by ``stall_tol``.
    stall_tol : float
        Minimum improvement (m) of the best end-to-goal distance per ``stall_window`` iterations.
    restart_after : int
        After this many iterations without that improvement (and every as many again), the next
        sub-problem starts from the formulation's initial guess instead of the shifted sub-path.
    wall_spacing, wall_radius : float
        Circle chains for walls (m): centres at most ``wall_spacing`` apart, radius ``wall_radius``.
    density_scale : str
        ``"max"`` (divide the density by its map maximum) or ``"none"`` (use the values as given).
    guide : str
        ``"none"`` (the paper's Algorithm 2: every sub-problem aims at the goal) or ``"route"`` (each
        sub-problem aims at a carrot on a congestion-aware grid route, :mod:`.guide`; ``rho-guided``).
    guide_beta : float
        Congestion weight β_g ≥ 0 of the guide route's grid search (ρ scaled to max 1); default CG1's
        β (the guide is CG1's search).
    guide_cell : float
        Cell side (m) of the guide route's grid search.
    guide_lookahead : float
        Route length (m) past the robot within which the carrot is sought.
    fallback : bool
        Safeguard of a failed sub-problem (not in the paper, which does not say what to do): retry
        once from the formulation's initial guess if it was warm-started, then use the warm start
        (the shifted previous sub-path) or the initial guess if either is exactly feasible — the
        receding-horizon fallback to a known feasible tail. The iteration records say which
        (``IterationRecord.fallback``); the plan fails only when none is feasible. False: the first
        failed sub-problem ends the plan.
    rho_init : str
        How each sub-problem is started: ``"warm"`` (ours, the default here; ``rho-warm``) or
        ``"random"`` (Algorithm 2 as printed; ``rho``): :data:`RHO_INITS`, the docstring of
        :mod:`rho_bench.planners.rho`.
    init_samples : int
        K ≥ 1, the random initial sub-paths per sub-problem with ``rho_init="random"`` (each is one
        more solve; the warm start is solved besides). Unused with ``"warm"``. 4 is provisional, to be
        chosen by the development-seed rule.
    max_circles : int
        A world with more obstacle circles than this (walls included) gives each sub-problem only
        the circles a sub-path can touch (centre within ``length_max + r + d_safe`` of ``wp_1``),
        padded with inactive circles to the next power of two so that few shapes are compiled; the
        others cannot be reached, so the sub-problem's solution set is the same.
    """

    n: int = 10
    d_I: float = 0.5
    d_l: float = 5.0
    d_r: float = 1.0
    d_s: float = 0.3
    alpha: float = 0.3
    max_iterations: int = 400
    stall_window: int = 20
    stall_tol: float = 0.05
    restart_after: int = 3
    wall_spacing: float = 0.1
    wall_radius: float = 0.1
    density_scale: str = "max"
    guide: str = "none"
    guide_beta: float = CG1_BETA
    guide_cell: float = 0.1
    guide_lookahead: float = 5.0
    fallback: bool = True
    max_circles: int = 64
    rho_init: str = "warm"
    init_samples: int = 4

    def __post_init__(self) -> None:
        if isinstance(self.n, bool) or int(self.n) != self.n or self.n < 2:
            raise ValueError(f"n: waypoints per sub-path must be an integer >= 2, got {self.n}")
        for name in ("d_I", "d_l", "d_r", "d_s", "stall_tol", "wall_spacing", "wall_radius", "guide_cell",
                     "guide_lookahead"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and np.isfinite(v) and v > 0):
                raise ValueError(f"{name}: must be a finite length > 0 m, got {v}")
        if not (isinstance(self.alpha, int | float) and np.isfinite(self.alpha) and self.alpha >= 0):
            raise ValueError(f"alpha: must be finite and >= 0, got {self.alpha}")
        for name in ("max_iterations", "stall_window", "restart_after"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not np.isfinite(v) or int(v) != v:
                raise ValueError(f"{name}: must be an integer >= 1, got {v!r}")
            if not 1 <= v <= MAX_ITERATIONS:
                raise ValueError(f"{name}: must lie in [1, {MAX_ITERATIONS}], got {v}")
        if self.density_scale not in ("max", "none"):
            raise ValueError(f"density_scale: must be 'max' or 'none', got {self.density_scale!r}")
        if self.guide not in GUIDES:
            raise ValueError(f"guide: must be one of {', '.join(GUIDES)}, got {self.guide!r}")
        g = self.guide_beta
        if isinstance(g, bool) or not (isinstance(g, int | float) and np.isfinite(g) and g >= 0):
            raise ValueError(f"guide_beta: must be finite and >= 0, got {g!r}")
        v = self.max_circles
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ValueError(f"max_circles: must be an integer >= 1, got {v!r}")
        if not isinstance(self.rho_init, str) or self.rho_init not in RHO_INITS:
            raise ValueError(f"rho_init: must be one of {', '.join(RHO_INITS)}, got {self.rho_init!r}")
        k = self.init_samples
        if isinstance(k, bool) or not isinstance(k, int | np.integer) or not 1 <= k <= MAX_INIT_SAMPLES:
            raise ValueError(f"init_samples: must be an integer in [1, {MAX_INIT_SAMPLES}], got {k!r}")

    @classmethod
    def from_dict(cls, d: dict) -> RHOConfig:
        """Build from a mapping; an unknown key is a ValueError naming it and the allowed keys."""
        allowed = {f.name for f in fields(cls)}
        for k in d:
            if k not in allowed:
                raise ValueError(f"rho config: unknown key {k!r}; allowed: {sorted(allowed)}")
        return cls(**d)
