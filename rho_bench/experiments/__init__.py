"""Experiments, the fourth floor of :mod:`rho_bench`: the task registry (the one road from a run spec
to a scored row, :mod:`~rho_bench.experiments.tasks`), TOML definitions, run specs, the runner with its
executors, the result store and the map snapshots figures draw. Imports worlds, planners, evaluation.

>>> from rho_bench.experiments import load_experiment, run_experiment
>>> exp = load_experiment("quick")            # or a path to a .toml file
>>> specs = exp.expand()                      # deterministic list of RunSpec, stable .key
>>> run_experiment("quick", out="results/")   # doctest: +SKIP
"""

from rho_bench.experiments.config import (
    Block,
    Experiment,
    builtin_experiments,
    load_experiment,
    parse_experiment,
)
from rho_bench.experiments.runner import EXECUTORS, RunSummary, run_experiment, run_specs
from rho_bench.experiments.spec import AXES, RunSpec
from rho_bench.experiments.store import COLUMNS, ResultStore, read_results
from rho_bench.experiments.tasks import TASKS, TaskKind, execute

__all__ = [
    "AXES",
    "Block",
    "COLUMNS",
    "EXECUTORS",
    "Experiment",
    "ResultStore",
    "RunSpec",
    "RunSummary",
    "TASKS",
    "TaskKind",
    "builtin_experiments",
    "execute",
    "load_experiment",
    "parse_experiment",
    "read_results",
    "run_experiment",
    "run_specs",
]
