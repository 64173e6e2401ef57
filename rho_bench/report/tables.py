"""Report tables computed from the long-format result table.

Each builder returns a list of :class:`Table` (a one-line title and a DataFrame of display strings);
an empty list means the data is absent.

The builders live by case: :mod:`~rho_bench.report.tables_solvers` (runs, solvers, pytest-benchmark),
:mod:`~rho_bench.report.tables_memory` (Table I and memory RMSE), :mod:`~rho_bench.report.tables_case2`
(Table II, crowd met), :mod:`~rho_bench.report.tables_case3` (Tables III, IV, Case 3 crowd met), on
the pieces of :mod:`~rho_bench.report.table_kit`. They are re-exported here: this is the module the
report builder and the other report modules import them from.

Beside every travel-time table stands an outcome table (:mod:`~rho_bench.report.outcomes`: plan
reached, closed-loop arrived / collision / timeout rates, social metrics); labels whose plans are
identical are merged (:mod:`~rho_bench.report.identical_plans`); every table carries its
:class:`~rho_bench.report.provenance.Source` (seeds, experiments, code commits). The findings list
that opens the report is :mod:`~rho_bench.report.findings`.
"""

from __future__ import annotations

from rho_bench.report.table_kit import (
    PLAN_TASKS,
    UNNAMED_YARDSTICK,
    Table,
    plan_runs,
    reference_rho,
    row_yardsticks,
    run_options,
    to_markdown,
)
from rho_bench.report.tables_case2 import CLOSED_LOOP, RHO_FORMS, crowd_met, table_ii
from rho_bench.report.tables_case3 import case3_crowd_met, table_iii, table_iv
from rho_bench.report.tables_memory import memory_tables, real_olm_tables, rmse_columns, table_i
from rho_bench.report.tables_solvers import benchmark_tables, run_overview, solver_summary

__all__ = [
    "Table",
    "PLAN_TASKS",
    "plan_runs",
    "row_yardsticks",
    "UNNAMED_YARDSTICK",
    "run_overview",
    "solver_summary",
    "reference_rho",
    "table_i",
    "table_ii",
    "CLOSED_LOOP",
    "RHO_FORMS",
    "table_iii",
    "table_iv",
    "case3_crowd_met",
    "crowd_met",
    "run_options",
    "memory_tables",
    "real_olm_tables",
    "rmse_columns",
    "to_markdown",
    "benchmark_tables",
]
