"""Find back-ends by name: built-in families (imported lazily) and third-party entry points.

A *family* is a module (or any object) exposing ``backends() -> dict[str, Callable[..., Backend]]``
that returns only the names that work on this machine. Built-in families live in the sub-packages
:mod:`solvers.qp`, :mod:`solvers.casadi` and :mod:`solvers.cvxpy`; :data:`BUILTIN` maps each name
prefix to the family's face module: ``get("qp-daqp")`` imports only :mod:`solvers.qp.sqp` and its
helpers (CasADi and CVXPY are never loaded for it). :data:`DEFAULT_BACKEND` is the back-end every
command, planner and task uses when none is named. A built-in family is always shipped, so one that fails
to import (or has no ``backends()``) is a recorded load error (see :func:`load_errors`), never
silently absent. Third parties register a family under the entry-point group
:data:`ENTRY_POINT_GROUP`, e.g. in their ``pyproject.toml``::

    [project.entry-points."rho_bench.backends"]
    mysolver = "my_package.rho_backend:backends"

where ``backends`` is the callable returning the name → factory dict (loaded by
:func:`solvers.plugins.load_entry_points`, as every registry's plug-ins are). Entry points are loaded when
a name no built-in family has is asked for, or when :func:`available` lists everything. A name
registered twice keeps its first registration (built-in families first, in :data:`BUILTIN` order).
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable

from solvers.contract import Backend
from solvers.plugins import collect, load_entry_points

__all__ = [
    "BUILTIN",
    "DEFAULT_BACKEND",
    "ENTRY_POINT_GROUP",
    "available",
    "excluded",
    "get",
    "has",
    "factories",
    "load_errors",
    "refresh",
]

#: Built-in families: name prefix → module, in the order their names are listed.
BUILTIN: dict[str, str] = {
    "qp-": "solvers.qp.sqp",
    "casadi-": "solvers.casadi.backend",
    "cvxpy-": "solvers.cvxpy.scp",
    "cvxpygen-": "solvers.cvxpy.cvxpygen_scp",
}
#: The back-end used when none is named (``rho-bench plan``, ``export-qps``, the RHO planners' ``backend``).
DEFAULT_BACKEND = "qp-daqp"
#: Entry-point group through which third parties add back-end families.
ENTRY_POINT_GROUP = "rho_bench.backends"

#: Loaded sources (a built-in module name, or ``"entry points"``) → their name → factory tables.
_loaded: dict[str, dict[str, Callable[..., Backend]]] = {}
_errors: dict[str, str] = {}
_ENTRY_POINTS = "entry points"


def _family(modname: str) -> dict[str, Callable[..., Backend]]:
    """The factories of one built-in family, importing it on first use."""
    if modname not in _loaded:
        table: dict[str, Callable[..., Backend]] = {}
        try:
            module = importlib.import_module(modname)
        except Exception as exc:  # a broken family must not break the others
            _errors[modname] = f"{type(exc).__name__}: {exc}"
        else:
            collect(table, _errors, modname, getattr(module, "backends", None))
        _loaded[modname] = table
    return _loaded[modname]


def _entry_points() -> dict[str, Callable[..., Backend]]:
    """The factories of every third-party family (entry points loaded on first use)."""
    if _ENTRY_POINTS not in _loaded:
        table, errors = load_entry_points(ENTRY_POINT_GROUP)
        _errors.update(errors)
        _loaded[_ENTRY_POINTS] = table
    return _loaded[_ENTRY_POINTS]


def factories() -> dict[str, Callable[..., Backend]]:
    """Name → factory of every back-end that loaded (imports every family; cached, see
    :func:`refresh`)."""
    out: dict[str, Callable[..., Backend]] = {}
    for modname in BUILTIN.values():
        out.update({k: v for k, v in _family(modname).items() if k not in out})
    for name, factory in _entry_points().items():
        if name in out:
            _errors[f"entry points: {name}"] = "duplicate of a built-in back-end name, built-in kept"
            continue
        out[name] = factory
    return out


def refresh() -> None:
    """Forget what was loaded (after installing a plug-in, or in tests)."""
    _loaded.clear()
    _errors.clear()


def available() -> list[str]:
    """Names of the back-ends that work on this machine, built-in families first (imports every
    family to probe it)."""
    return list(factories())


def excluded() -> dict[str, str]:
    """Back-end names a built-in family knows but cannot offer on this machine, with the reason
    (from each family's optional ``excluded() -> {name: reason}``; imports every family)."""
    out: dict[str, str] = {}
    for modname in BUILTIN.values():
        _family(modname)
        module = sys.modules.get(modname)
        fn = getattr(module, "excluded", None)
        if callable(fn):
            try:
                out.update({str(k): str(v) for k, v in fn().items()})
            except Exception as exc:
                _errors[f"{modname}: excluded()"] = f"{type(exc).__name__}: {exc}"
    return out


def load_errors() -> dict[str, str]:
    """Families or entry points that failed to load, with the reason (after probing them all)."""
    factories()
    return dict(_errors)


def has(name: str) -> bool:
    """Whether a back-end called ``name`` works here, importing only the family that owns its
    prefix (and the entry points, for a name no built-in family has)."""
    for prefix, modname in BUILTIN.items():
        if name.startswith(prefix) and name in _family(modname):
            return True
    return name in _entry_points()


def get(name: str, **options: object) -> Backend:
    """The back-end called ``name``, built with ``options`` (passed to its factory).

    Only the family that owns ``name``'s prefix is imported; entry points are consulted for any
    other name (or a prefixed name the built-in family does not have).

    Raises
    ------
    ValueError
        If no back-end of that name is registered (the message lists the known names), or for bad
        ``options`` (from the back-end).
    """
    for prefix, modname in BUILTIN.items():
        if name.startswith(prefix):
            table = _family(modname)
            if name in table:
                return table[name](**options)
            break
    table = _entry_points()
    if name in table:
        return table[name](**options)
    known = ", ".join(factories()) or "(none)"
    raise ValueError(f"backend: unknown back-end {name!r}; known back-ends: {known}")
