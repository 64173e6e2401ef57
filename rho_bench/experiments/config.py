"""Experiments as TOML files: load, validate, expand into run specs.

An experiment is a union of blocks; each block is the Cartesian product of its axes times the seeds::

    name = "case2"                 # optional, defaults to the file's stem
    description = "Paper Case 2"
    time_limit_s = 120.0           # per run (s)
    seeds = 30                     # N -> seeds seed_start .. seed_start + N - 1, or a list of ints
    seed_start = 0

    [[runs]]
    task = "plan"                  # a registered task: plan | random-map | memory-eval (rho-bench list)
    scenario = "case2"
    crowd = [30, 60, 100]
    memory = "ppum"
    planner = ["rho", "astar", "cg1", "cg2"]
    backend = ["qp-daqp", "casadi-ipopt"]   # applies to rho only; "all" = every available back-end
    options = { alpha = 1.0 }      # task options (closed_loop, duration, yardstick, ...) and planner options

Every value of an axis may be a scalar or a list. The back-end axis only multiplies planners that take
one (RHO); the others get ``backend = None``. Unknown keys are a ``ValueError`` that names the key and
lists the allowed ones; nothing runs before the whole file is valid.
"""

from __future__ import annotations

import itertools
import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import solvers
from rho_bench.evaluation.yardsticks import YARDSTICKS
from rho_bench.experiments.spec import RunSpec
from rho_bench.experiments.tasks import RESERVED_OPTIONS, TASKS, scenario_of
from rho_bench.memory_lineup import MEMORIES, OLMS
from rho_bench.planners.registry import PLANNERS, check_planner_options
from rho_bench.worlds.scenario import MAX_DURATION_S as SCENARIO_MAX_DURATION_S

__all__ = [
    "Block",
    "Experiment",
    "builtin_experiments",
    "load_experiment",
    "parse_experiment",
    "validate_specs",
]


#: Documented maxima: nothing beyond them is run (a typo of a few zeros must not start a year-long
#: sweep or exhaust memory). Evaluated seeds stay below 1,000,000 so that no training run of the OLM
#: (:func:`rho_bench.worlds.olm_fitting.training_seed`) reuses an evaluated run.
MAX_SEED: int = 999_999
#: Seeds per block, and runs per experiment after expansion.
MAX_SEEDS: int = 10_000
MAX_RUNS: int = 1_000_000
#: Per-run wall-time limit (s): one day.
MAX_TIME_LIMIT_S: float = 86_400.0
#: People in a crowd, observed anomalies (Case 3.2), simulated time of a scenario (s), planning time (s).
MAX_CROWD: int = 10_000
MAX_N_A: int = 1_000
MAX_DURATION_S: float = SCENARIO_MAX_DURATION_S
MAX_T_PLAN_S: float = MAX_DURATION_S

_TOP_KEYS = ("name", "description", "time_limit_s", "seeds", "seed_start", "runs")
_BLOCK_KEYS = (
    "task",
    "scenario",
    "crowd",
    "n_a",
    "t_plan_s",
    "memory",
    "planner",
    "backend",
    "seeds",
    "seed_start",
    "time_limit_s",
    "options",
)
_AXIS_TYPES: dict[str, tuple[type, ...]] = {
    "scenario": (str,),
    "crowd": (int,),
    "n_a": (int,),
    "t_plan_s": (int, float),
    "memory": (str,),
    "planner": (str,),
    "backend": (str,),
}


@dataclass(frozen=True)
class Block:
    """One ``[[runs]]`` table: the product of its axes (lists, ``[None]`` when absent) and seeds."""

    task: str
    axes: dict[str, tuple[Any, ...]]
    seeds: tuple[int, ...]
    time_limit_s: float
    options: tuple[tuple[str, Any], ...] = ()


@dataclass(frozen=True)
class Experiment:
    """A validated experiment.

    Attributes
    ----------
    name : str
    description : str
    time_limit_s : float
        Default wall-time limit per run (s).
    blocks : tuple of Block
    source : str
        Where it was loaded from (a path or ``builtin:NAME``).
    """

    name: str
    description: str
    time_limit_s: float
    blocks: tuple[Block, ...]
    source: str = ""
    raw: dict[str, Any] = field(default_factory=dict, compare=False, repr=False)

    def expand(self, seeds: int | None = None) -> list[RunSpec]:
        """The deterministic list of runs (no duplicates), in block, axis and seed order.

        Parameters
        ----------
        seeds : int, optional
            Override every block's seeds with ``seed_start .. seed_start + seeds - 1``.

        Returns
        -------
        list of RunSpec
        """
        if seeds is not None and (
            isinstance(seeds, bool) or not isinstance(seeds, int) or not 1 <= seeds <= MAX_SEEDS
        ):
            raise ValueError(f"--seeds: must be an integer in [1, {MAX_SEEDS}], got {seeds!r}")
        out: list[RunSpec] = []
        seen: set[str] = set()
        for block in self.blocks:
            seed_list = block.seeds if seeds is None else tuple(range(block.seeds[0], block.seeds[0] + seeds))
            backends = _resolve_backends(block.axes["backend"])
            names = ("scenario", "crowd", "n_a", "t_plan_s", "memory", "planner")
            for values in itertools.product(*(block.axes[n] for n in names)):
                combo = dict(zip(names, values, strict=True))
                takes = (
                    TASKS.get(block.task).plans
                    and combo["planner"] is not None
                    and PLANNERS.get(combo["planner"]).takes_backend
                )
                blist = backends if takes else (None,)
                if takes and blist == (None,):
                    raise ValueError(
                        f"backend: planner {combo['planner']!r} needs a back-end in experiment {self.name!r}"
                    )
                for backend in blist:
                    for seed in seed_list:
                        spec = RunSpec(
                            experiment=self.name,
                            task=block.task,
                            backend=backend,
                            seed=seed,
                            time_limit_s=block.time_limit_s,
                            options=block.options,
                            **combo,
                        )
                        if spec.key not in seen:
                            seen.add(spec.key)
                            out.append(spec)
                            if len(out) > MAX_RUNS:
                                raise ValueError(f"experiment {self.name!r}: more than {MAX_RUNS:,} runs")
        return out


def validate_specs(specs: list[RunSpec]) -> None:
    """Check every run's names against the registries and this machine, before anything runs.

    Tasks, planners, memories, scenarios and yardsticks must be registered; a planner's options must
    pass its own check (RHO: every :class:`~rho_bench.planners.rho_config.RHOConfig` field); back-ends in
    ``solvers.available()``; a run's scenario must be of a kind its task accepts
    (:attr:`~rho_bench.experiments.tasks.TaskKind.scenario_kinds`; a recorded scene
    ``recorded:<dataset>/<scene>`` is checked to exist in the data folder).

    Raises
    ------
    ValueError
        Naming the first unknown value, the run and the allowed values.
    """
    backends = {s.backend for s in specs if s.backend is not None}
    # only the families of the named back-ends are imported (all of them only to list them on error)
    missing = {b for b in backends if not solvers.has(b)}
    if missing:
        ok = solvers.available()
        for s in specs:
            if s.backend in missing:
                raise ValueError(
                    f"backend: {s.backend!r} (run {s.key}) is not available here; available: {', '.join(ok)}"
                )
    for s in specs:
        task = TASKS.get(s.task)
        if task.scenario_kinds:  # a task that declares no kinds checks its own scenario
            scenario_of(s, task.scenario_kinds)
        if s.memory is not None:
            MEMORIES.get(s.memory)
        if task.plans and s.planner is None:
            raise ValueError(f"planner: run {s.key} needs one of {', '.join(PLANNERS.names())}")
        if task.plans and s.planner is not None:
            PLANNERS.get(s.planner)
            opts = {k: v for k, v in s.options_dict().items() if k not in RESERVED_OPTIONS}
            check_planner_options(s.planner, opts)  # e.g. "rho_init: ..." before anything runs
        y = s.options_dict().get("yardstick")
        if y is not None:
            YARDSTICKS.get(str(y))
        olm = s.options_dict().get("olm")
        if olm is not None:
            OLMS.get(str(olm))  # "olm: unknown ..." before anything runs


def _resolve_backends(values: tuple[Any, ...]) -> tuple[Any, ...]:
    if "all" not in values:
        return values
    out: list[Any] = []
    for v in values:
        for name in solvers.available() if v == "all" else [v]:
            if name not in out:
                out.append(name)
    return tuple(out)


def builtin_experiments() -> dict[str, str]:
    """Names of the shipped experiments, mapped to their one-line descriptions."""
    out: dict[str, str] = {}
    folder = resources.files("rho_bench.experiments") / "builtin"
    for entry in sorted(folder.iterdir(), key=lambda e: e.name):
        if entry.name.endswith(".toml"):
            data = tomllib.loads(entry.read_text(encoding="utf-8"))
            lines = str(data.get("description", "")).strip().splitlines()
            out[entry.name[: -len(".toml")]] = lines[0] if lines else ""
    return out


def load_experiment(name_or_path: str | Path) -> Experiment:
    """Load a built-in experiment by name, or a TOML file by path.

    Parameters
    ----------
    name_or_path : str or Path
        ``"quick"``, ``"case2"``, ... (see :func:`builtin_experiments`) or a path to a ``.toml`` file.

    Raises
    ------
    ValueError
        Unknown name, unreadable file, TOML syntax error, or an invalid key/value (named).
    """
    p = Path(name_or_path)
    if p.suffix == ".toml" or (p.is_file() and str(name_or_path) not in builtin_experiments()):
        if not p.is_file():
            raise ValueError(f"experiment: no such file {str(p)!r}")
        try:
            text = p.read_text(encoding="utf-8")
        except UnicodeDecodeError as exc:
            raise ValueError(f"{p}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
        except OSError as exc:
            raise ValueError(f"{p}: cannot be read ({exc.strerror})") from None
        default_name, source = p.stem, str(p)
    else:
        names = builtin_experiments()
        if str(name_or_path) not in names:
            raise ValueError(
                f"experiment: unknown name {str(name_or_path)!r}; built-in experiments are "
                f"{', '.join(names)}, or give a path to a .toml file"
            )
        res = resources.files("rho_bench.experiments") / "builtin" / f"{name_or_path}.toml"
        text = res.read_text(encoding="utf-8")
        default_name, source = str(name_or_path), f"builtin:{name_or_path}"
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"experiment {source}: TOML syntax error: {exc}") from None
    return parse_experiment(data, default_name=default_name, source=source)


def parse_experiment(data: dict[str, Any], default_name: str = "experiment", source: str = "") -> Experiment:
    """Validate a parsed TOML document and build an :class:`Experiment` (see the module docstring)."""
    where = f"experiment {source or default_name}"
    _check_keys(data, _TOP_KEYS, where)
    name = data.get("name", default_name)
    if not isinstance(name, str) or not name or "|" in name:
        raise ValueError(f"{where}: name: must be a non-empty string without '|', got {name!r}")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise ValueError(f"{where}: description: must be a string")
    time_limit = _positive(data.get("time_limit_s", 60.0), "time_limit_s", where)
    seed_start = _nonneg_int(data.get("seed_start", 0), "seed_start", where)
    seeds = _seeds(data.get("seeds", 1), seed_start, "seeds", where)
    runs = data.get("runs")
    if not isinstance(runs, list) or not runs:
        raise ValueError(f"{where}: runs: needs at least one [[runs]] table")
    blocks = []
    for i, raw in enumerate(runs):
        bw = f"{where}: runs[{i}]"
        if not isinstance(raw, dict):
            raise ValueError(f"{bw}: must be a table")
        _check_keys(raw, _BLOCK_KEYS, bw)
        task = raw.get("task", "plan")
        if not isinstance(task, str) or task not in TASKS:
            raise ValueError(f"{bw}: task: must be one of {', '.join(TASKS.names())}, got {task!r}")
        axes: dict[str, tuple[Any, ...]] = {}
        for axis, types in _AXIS_TYPES.items():
            axes[axis] = _axis(raw.get(axis), axis, types, bw)
        for p in axes["planner"]:
            if p is not None and TASKS.get(task).plans and p not in PLANNERS:
                raise ValueError(f"{bw}: planner: unknown {p!r}; allowed: {', '.join(PLANNERS.names())}")
        for c in axes["crowd"]:
            if c is not None and not 0 <= c <= MAX_CROWD:
                raise ValueError(f"{bw}: crowd: must be in [0, {MAX_CROWD}] people, got {c}")
        for c in axes["n_a"]:
            if c is not None and not 0 <= c <= MAX_N_A:
                raise ValueError(f"{bw}: n_a: must be in [0, {MAX_N_A}], got {c}")
        for c in axes["t_plan_s"]:
            if c is not None and not (math.isfinite(c) and 0 <= c <= MAX_T_PLAN_S):
                raise ValueError(f"{bw}: t_plan_s: must be in [0, {MAX_T_PLAN_S:g}] s, got {c}")
        b_start = _nonneg_int(raw.get("seed_start", seed_start), "seed_start", bw)
        b_seeds = (
            _seeds(raw["seeds"], b_start, "seeds", bw)
            if "seeds" in raw
            else _shift(seeds, b_start, seed_start)
        )
        limit = _positive(raw.get("time_limit_s", time_limit), "time_limit_s", bw)
        options = raw.get("options", {})
        if not isinstance(options, dict):
            raise ValueError(f"{bw}: options: must be a table")
        for k, v in options.items():
            if not isinstance(v, str | int | float | bool):
                raise ValueError(f"{bw}: options.{k}: must be a string, number or boolean, got {v!r}")
            if isinstance(v, float) and not math.isfinite(v):
                raise ValueError(f"{bw}: options.{k}: must be finite, got {v!r}")
        if "duration" in options:
            d = options["duration"]
            if isinstance(d, bool) or not isinstance(d, int | float) or not 0 < d <= MAX_DURATION_S:
                raise ValueError(f"{bw}: options.duration: must be in (0, {MAX_DURATION_S:g}] s, got {d!r}")
        blocks.append(Block(task, axes, b_seeds, limit, tuple(sorted(options.items()))))
    return Experiment(name, description.strip(), time_limit, tuple(blocks), source, data)


def _check_keys(d: dict[str, Any], allowed: tuple[str, ...], where: str) -> None:
    for k in d:
        if k not in allowed:
            raise ValueError(f"{where}: unknown key {k!r}; allowed keys: {', '.join(allowed)}")


def _axis(v: Any, name: str, types: tuple[type, ...], where: str) -> tuple[Any, ...]:
    if v is None:
        return (None,)
    values = v if isinstance(v, list) else [v]
    if not values:
        raise ValueError(f"{where}: {name}: an empty list would give no runs")
    for x in values:
        if isinstance(x, bool) or not isinstance(x, types):
            tn = " or ".join(t.__name__ for t in types)
            raise ValueError(f"{where}: {name}: expected {tn} (or a list of them), got {x!r}")
    if len(set(values)) != len(values):
        raise ValueError(f"{where}: {name}: duplicate values in {values!r}")
    return tuple(float(x) if name == "t_plan_s" else x for x in values)


def _positive(v: Any, name: str, where: str) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not 0 < v <= MAX_TIME_LIMIT_S:
        raise ValueError(f"{where}: {name}: must be a number in (0, {MAX_TIME_LIMIT_S:g}] s, got {v!r}")
    return float(v)


def _nonneg_int(v: Any, name: str, where: str) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= MAX_SEED:
        raise ValueError(f"{where}: {name}: must be an integer in [0, {MAX_SEED}], got {v!r}")
    return v


def _seeds(v: Any, start: int, name: str, where: str) -> tuple[int, ...]:
    if isinstance(v, list):
        if not v or any(isinstance(s, bool) or not isinstance(s, int) or not 0 <= s <= MAX_SEED for s in v):
            raise ValueError(f"{where}: {name}: seeds must be integers in [0, {MAX_SEED}], got {v!r}")
        if len(v) > MAX_SEEDS:
            raise ValueError(f"{where}: {name}: at most {MAX_SEEDS} seeds, got {len(v)}")
        if len(set(v)) != len(v):
            raise ValueError(f"{where}: {name}: duplicate seeds in {v!r}")
        return tuple(v)
    if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= MAX_SEEDS:
        raise ValueError(f"{where}: {name}: must be a count in [1, {MAX_SEEDS}] or a list, got {v!r}")
    if start + v - 1 > MAX_SEED:
        raise ValueError(f"{where}: {name}: seeds {start}..{start + v - 1} pass the largest seed {MAX_SEED}")
    return tuple(range(start, start + v))


def _shift(seeds: tuple[int, ...], new_start: int, old_start: int) -> tuple[int, ...]:
    if new_start == old_start:
        return seeds
    return tuple(s - old_start + new_start for s in seeds)
