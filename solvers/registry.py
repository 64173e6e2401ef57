"""Find back-ends by name: built-in families and third-party entry points.

A *family* is a module (or any object) exposing ``backends() -> dict[str, Callable[..., Backend]]``
that returns only the names that work on this machine. Built-in families are the modules in
:data:`BUILTIN`; a family that is missing or fails to import is skipped (see
:func:`load_errors`). Third parties register a family under the entry-point group
:data:`ENTRY_POINT_GROUP`, e.g. in their ``pyproject.toml``::

    [project.entry-points."rho_bench.backends"]
    mysolver = "my_package.rho_backend:backends"

where ``backends`` is the callable returning the name → factory dict.
"""

from __future__ import annotations

import importlib
import importlib.metadata
from collections.abc import Callable

from solvers.base import Backend

__all__ = ["BUILTIN", "ENTRY_POINT_GROUP", "available", "get", "factories", "load_errors", "refresh"]

#: Built-in family modules, in the order their names are listed.
BUILTIN: tuple[str, ...] = ("solvers.qp_sqp", "solvers.casadi_backend", "solvers.cvxpy_scp")
#: Entry-point group through which third parties add back-end families.
ENTRY_POINT_GROUP = "rho_bench.backends"

_cache: dict[str, Callable[..., Backend]] | None = None
_errors: dict[str, str] = {}


def _collect() -> dict[str, Callable[..., Backend]]:
    out: dict[str, Callable[..., Backend]] = {}
    _errors.clear()
    for modname in BUILTIN:
        try:
            module = importlib.import_module(modname)
        except ModuleNotFoundError as exc:
            if exc.name == modname:  # family not written / not shipped: silently absent
                continue
            _errors[modname] = f"{type(exc).__name__}: {exc}"
            continue
        except Exception as exc:  # a broken family must not break the others
            _errors[modname] = f"{type(exc).__name__}: {exc}"
            continue
        _merge(out, modname, getattr(module, "backends", None))
    for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
        label = f"entry point {ep.name} ({ep.value})"
        try:
            fn = ep.load()
        except Exception as exc:
            _errors[label] = f"{type(exc).__name__}: {exc}"
            continue
        _merge(out, label, fn)
    return out


def _merge(out: dict, label: str, fn: object) -> None:
    if not callable(fn):
        _errors[label] = "has no callable backends()"
        return
    try:
        found = dict(fn())
    except Exception as exc:
        _errors[label] = f"backends() raised {type(exc).__name__}: {exc}"
        return
    for name, factory in found.items():
        if name in out:
            _errors[f"{label}: {name}"] = "duplicate back-end name, first registration kept"
            continue
        out[str(name)] = factory


def factories() -> dict[str, Callable[..., Backend]]:
    """Name → factory of every back-end that loaded (cached; see :func:`refresh`)."""
    global _cache
    if _cache is None:
        _cache = _collect()
    return dict(_cache)


def refresh() -> None:
    """Forget the cached discovery (after installing a plug-in, or in tests)."""
    global _cache
    _cache = None


def available() -> list[str]:
    """Names of the back-ends that work on this machine, built-in families first."""
    return list(factories())


def load_errors() -> dict[str, str]:
    """Families or entry points that failed to load, with the reason (after discovery)."""
    factories()
    return dict(_errors)


def get(name: str, **options: object) -> Backend:
    """The back-end called ``name``, built with ``options`` (passed to its factory).

    Raises
    ------
    ValueError
        If no back-end of that name is registered (the message lists the known names).
    """
    table = factories()
    if name not in table:
        known = ", ".join(table) or "(none)"
        raise ValueError(f"backend: unknown back-end {name!r}; known back-ends: {known}")
    return table[name](**options)
