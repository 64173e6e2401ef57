"""The fidelity section: every variant it names is registered, every parameter reads from the code."""

from __future__ import annotations

import pandas as pd
import pytest

from rho_bench.report.fidelity import (
    AS_PRINTED,
    ELEMENTS,
    PARAMETERS,
    Element,
    fidelity_tables,
    missing_variants,
    used_parameters,
)


def test_every_named_variant_is_registered():
    assert missing_variants() == []


def test_a_missing_variant_is_reported():
    fake = (Element("eq. 0", "x", AS_PRINTED, "y", ("planner:no-such-planner", "memory:ppum")),)
    assert missing_variants(fake) == ["eq. 0: planner:no-such-planner"]


def test_bad_status_is_refused():
    with pytest.raises(ValueError, match="status"):
        Element("eq. 0", "x", "roughly", "y")


def test_parameters_read_the_code():
    from rho_bench.planners.cg1 import DEFAULT_BETA
    from rho_bench.planners.rho import RHOConfig

    values = {p.name: p.value() for p in PARAMETERS}
    assert values["RHO α (Remark 3)"] == f"{RHOConfig().alpha:g}"
    assert values["CG1 β"] == f"{DEFAULT_BETA:g}"


def test_the_method_is_covered_equation_by_equation():
    where = " ".join(e.where for e in ELEMENTS)
    for eq in ("eq. 14", "eq. 19", "eq. 25–26", "eq. 29", "eq. 30", "eq. 31", "eq. 33–34", "eq. 36", "eq. 37",
               "Algorithm 1", "Algorithm 2"):  # fmt: skip
        assert eq in where, eq


def test_used_parameters_come_from_the_rows():
    df = pd.DataFrame(
        {
            "task": ["plan", "plan", "plan"],
            "planner": ["rho", "rho", "cg1"],
            "memory": ["truth", "truth", "olm"],
            "options": ['{"alpha": 3.0, "d_l": 10.0}', '{"alpha": 3.0}', '{"beta": 16.0}'],
        }
    )
    used = used_parameters(df).set_index(["planner", "memory"])
    assert used.loc[("rho", "truth"), "alpha"] == "3"
    assert used.loc[("rho", "truth"), "d_l"] == "10"
    assert used.loc[("cg1", "olm"), "beta"] == "16"
    assert len(fidelity_tables(df)) == 3
