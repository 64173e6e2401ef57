"""One run of an experiment: :class:`RunSpec`, and its stable key."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from typing import Any

__all__ = ["RunSpec", "AXES"]

#: The axes an experiment block may sweep, in the order they appear in a run key.
AXES: tuple[str, ...] = ("scenario", "crowd", "n_a", "t_plan_s", "memory", "planner", "backend", "seed")


@dataclass(frozen=True)
class RunSpec:
    """Everything one run needs; picklable, hashable and JSON-ready.

    Parameters
    ----------
    experiment : str
        Name of the experiment the run belongs to.
    task : str
        Which run function executes it: a built-in kind (``"plan"``, ``"random-map"``,
        ``"memory-eval"``) or a plug-in registered in :data:`rho_bench.experiments.tasks.TASKS`.
    scenario : str or None
        Scenario name (:data:`rho_bench.experiments.scenarios.SCENARIOS`, e.g. ``case2``).
    crowd : int or None
        Number of people (Case 2), or None when the scenario fixes it.
    n_a : int or None
        Number of observed anomalies (Case 3.2), or None.
    t_plan_s : float or None
        Planning time in the scenario's clock (s), or None for the scenario's default.
    memory : str or None
        Crowd memory the planner reads (``"olm"``, ``"pum"``, ``"ppum"``, ...), or None.
    planner : str or None
        ``"rho"``, ``"astar"``, ``"cg1"``, ``"cg2"``, or None for memory-only runs.
    backend : str or None
        Solver back-end for RHO (``"qp-daqp"``, ...), None otherwise.
    seed : int
        Seed of every random choice of the run.
    time_limit_s : float
        Wall-time limit (s) of the run; past it the runner kills it and records ``timeout``.
    options : tuple of (str, value) pairs
        Extra keyword options for the run function (JSON scalars), sorted by name.
    """

    experiment: str
    task: str
    scenario: str | None = None
    crowd: int | None = None
    n_a: int | None = None
    t_plan_s: float | None = None
    memory: str | None = None
    planner: str | None = None
    backend: str | None = None
    seed: int = 0
    time_limit_s: float = 60.0
    options: tuple[tuple[str, Any], ...] = field(default_factory=tuple)

    @property
    def key(self) -> str:
        """Stable, human-readable identity of the run within a result store.

        The experiment name, the task, every axis that is set and, if any, the options; the
        time limit is not part of it (a rerun with another limit replaces the row).
        """
        parts = [self.experiment, self.task]
        for axis in AXES:
            v = getattr(self, axis)
            if v is not None:
                parts.append(f"{axis}={_fmt(v)}")
        if self.options:
            parts.append("options=" + json.dumps(dict(self.options), sort_keys=True, separators=(",", ":")))
        return "|".join(parts)

    @property
    def label(self) -> str:
        """Short solver label: ``"rho/qp-daqp"``, ``"astar"``, or the memory for memory runs."""
        if self.planner is None:
            return self.memory or self.task
        return f"{self.planner}/{self.backend}" if self.backend else self.planner

    def options_dict(self) -> dict[str, Any]:
        """The options as a plain dict."""
        return dict(self.options)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict (options as a dict)."""
        d = asdict(self)
        d["options"] = dict(self.options)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> RunSpec:
        """Inverse of :meth:`to_dict`."""
        d = dict(d)
        d["options"] = tuple(sorted(dict(d.get("options") or {}).items()))
        return cls(**d)


def _fmt(v: Any) -> str:
    if isinstance(v, float) and v.is_integer():
        return str(int(v))
    return str(v)
