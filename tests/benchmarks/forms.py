"""The forms a benchmark times: what users run by default, and the pinned forms as their own cases.

``tests/conftest.py`` pins every test to the numpy model of the sequential QP and to interpreted
CasADi (the reference plans pin those forms). A benchmark undoes that pin for its ``default`` case,
so it times what ``rho-bench plan`` runs (the C kernels of :mod:`solvers.qp.kernels` and CasADi's
generated C, each where a C compiler works), and sets it again for the labelled ``numpy``
(``qp-*``) and ``interpreted`` (``casadi-*``) cases. The form that really ran (a back-end's
``backend_form``, e.g. ``"C (gcc ...; 2 cached)"`` or ``"numpy"``) goes into ``extra_info["form"]``
beside ``extra_info["form_case"]``; ``rho-bench report --from-benchmark-json`` shows both.
"""

from __future__ import annotations

import pytest

from solvers.casadi.codegen import ENV_CODEGEN
from solvers.qp.kernels import ENV_KERNELS

__all__ = ["DEFAULT", "PINNED", "forms_of", "use_form", "compiles_c"]

#: The case that times the forms users run (no pin).
DEFAULT = "default"
#: The pinned form of each back-end family: case name and the environment that selects it.
PINNED: dict[str, tuple[str, dict[str, str]]] = {
    "qp": ("numpy", {ENV_KERNELS: "numpy"}),
    "casadi": ("interpreted", {ENV_CODEGEN: "0"}),
}


def _family(backend: str | None) -> str:
    return (backend or "").split("-", 1)[0]


def forms_of(backend: str | None) -> list[str]:
    """The form cases of ``backend``: ``default``, plus its family's pinned form if it has two."""
    pinned = PINNED.get(_family(backend))
    return [DEFAULT] if pinned is None else [DEFAULT, pinned[0]]


def compiles_c(backend: str | None, form: str) -> bool:
    """Whether this case compiles CasADi's C per sub-problem shape (seconds; the benchmarks run it
    only with timing enabled)."""
    return _family(backend) == "casadi" and form == DEFAULT


def use_form(monkeypatch: pytest.MonkeyPatch, backend: str | None, form: str) -> None:
    """Set the environment of case ``form`` for ``backend`` (for this test only): the default forms
    with every pin of ``tests/conftest.py`` removed, or the family's pinned form."""
    for _, env in PINNED.values():
        for name in env:
            monkeypatch.delenv(name, raising=False)
    if form == DEFAULT:
        return
    pinned = PINNED.get(_family(backend))
    if pinned is None or pinned[0] != form:
        raise ValueError(f"form: {backend!r} has no form {form!r}; it has {forms_of(backend)}")
    for name, value in pinned[1].items():
        monkeypatch.setenv(name, value)
