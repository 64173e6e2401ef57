"""The qpbenchmark test-set module that :func:`~rho_bench.experiments.qp_export.export_qps` writes.

qpbenchmark (``qpbenchmark <file>.py run``) imports the file by its stem and instantiates the
class named ``stem.title().replace("_", "")`` (``qpbenchmark.benchmark.load_test_set``), a
subclass of ``qpbenchmark.test_set.TestSet`` that defines ``description``, ``title``,
``sparse_only`` and ``__iter__`` (yielding ``qpbenchmark.problem.Problem``). The module written here
does that for the ``.npz`` files listed in the folder's ``index.csv``, read with
``qpsolvers.Problem.load`` (absent blocks come back as None), and keeps qpbenchmark's default
settings and tolerances (``default``, ``low_accuracy``, ``mid_accuracy``, ``high_accuracy``;
10 s per solve). It imports only qpbenchmark and qpsolvers, so the folder is usable where
rho-bench is not installed.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["TEST_SET_CLASS", "TEST_SET_MODULE", "module_source", "write_module"]

#: File name of the test-set module in an export folder.
TEST_SET_MODULE = "rho_qps.py"
#: Its class, as qpbenchmark derives it from the file name.
TEST_SET_CLASS = Path(TEST_SET_MODULE).stem.title().replace("_", "")

_TEMPLATE = '''\
"""qpbenchmark test set: {problems} QPs met by RHO along {plans} plans on rho-bench's random maps
(seeds 0..{last_seed}), back-end {backend}. Written by `rho-bench export-qps`; the file format is in
README.txt beside this file.

    qpbenchmark {module} --results-path results.csv run --author NAME
    python {module} run --author NAME          # results in {stem}.csv beside it
"""

import csv
import os
from typing import Iterator

import qpsolvers
from qpbenchmark.benchmark import main
from qpbenchmark.problem import Problem
from qpbenchmark.test_set import TestSet

HERE = os.path.dirname(os.path.abspath(__file__))


class {cls}(TestSet):
    """The QPs of the sequential-QP back-end of rho-bench's receding-horizon planner."""

    @property
    def description(self) -> str:
        return (
            "QPs of a sequential-QP receding-horizon path planner among crowds (rho-bench): "
            "{problems} problems, dense, inequality rows and finite bounds, no equality rows."
        )

    @property
    def title(self) -> str:
        return "rho-bench RHO QPs ({plans} plans, {backend})"

    @property
    def sparse_only(self) -> bool:
        return False

    def __iter__(self) -> Iterator[Problem]:
        with open(os.path.join(HERE, "index.csv"), newline="", encoding="utf-8") as fh:
            names = [row["name"] for row in csv.DictReader(fh)]
        for name in names:
            qp = qpsolvers.Problem.load(os.path.join(HERE, name + ".npz"))
            yield Problem.from_qpsolvers(qp, name)


if __name__ == "__main__":
    main(test_set_path=os.path.abspath(__file__), results_path=os.path.join(HERE, "{stem}.csv"))
'''


def module_source(problems: int, plans: int, backend: str) -> str:
    """Source text of the test-set module.

    Parameters
    ----------
    problems : int
        QPs in the folder (for the description).
    plans : int
        Plans exported (seeds ``0..plans-1``).
    backend : str
        The ``qp-<solver>`` back-end that met them.

    Returns
    -------
    str
        Python source defining :data:`TEST_SET_CLASS`.
    """
    stem = Path(TEST_SET_MODULE).stem
    return _TEMPLATE.format(
        problems=int(problems),
        plans=int(plans),
        last_seed=int(plans) - 1,
        backend=backend,
        module=TEST_SET_MODULE,
        stem=stem,
        cls=TEST_SET_CLASS,
    )


def write_module(folder: str | Path, problems: int, plans: int, backend: str) -> Path:
    """Write :data:`TEST_SET_MODULE` into ``folder``; returns its path."""
    path = Path(folder) / TEST_SET_MODULE
    path.write_text(module_source(problems, plans, backend), encoding="utf-8")
    return path
