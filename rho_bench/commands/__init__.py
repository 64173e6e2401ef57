"""Sub-commands of the ``rho-bench`` CLI, one module each (see :mod:`rho_bench.cli`)."""

#: Sub-commands, in the order ``--help`` lists them: name → (module in :mod:`rho_bench.commands`, help).
#: The help strings live here so that ``rho-bench --help`` imports no command (and so no solver).
COMMANDS: dict[str, tuple[str, str]] = {
    "run": ("run", "run an experiment (built-in name or TOML file) into a result store"),
    "merge": ("merge", "merge finished result stores into one (rows, map snapshots, every sweep's record)"),
    "report": ("report", "write the Markdown + PNG report of stored results"),
    "plan": ("plan", "plan with RHO and/or the baselines on a random map or a scenario instance, and score"),
    "memory-eval": ("memory_eval", "average RMSE of OLM / PUM / PPUM against ground truth (Table I)"),
    "export-qps": ("export_qps", "write every QP met along RHO plans (.npz each + index.csv): a QP test set"),
    "data": ("data", "fetch the recorded crowds (download or copy --from DIR, verified), or list them"),
    "list": ("list", "list back-ends, planners, memories, yardsticks, scenarios, experiments and tasks"),
}
