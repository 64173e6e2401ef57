"""Entry-point plug-ins, loaded the one way every registry of the project loads them.

A plug-in registers, under an entry-point group (``rho_bench.backends``, ``rho_bench.planners``,
...), an object that is a callable returning ``{name: entry}``::

    [project.entry-points."rho_bench.planners"]
    myplanner = "my_package.rho_plugin:planners"

:func:`load_entry_points` loads every entry point of a group and :func:`collect` merges one such
``{name: entry}`` table; neither raises for a broken plug-in: what failed, and why, is returned
as ``{label: reason}`` so that a broken plug-in never breaks the others (``rho-bench list`` prints
the reasons). Used by :mod:`solvers.registry` (back-ends, and the built-in families' ``backends()``)
and by :mod:`rho_bench.registry` (every other extension point). Imports nothing of ours.
"""

from __future__ import annotations

import importlib.metadata
from collections.abc import Container
from typing import Any

__all__ = ["collect", "load_entry_points"]


def collect(
    table: dict[str, Any],
    errors: dict[str, str],
    label: str,
    fn: object,
    call: str = "backends()",
    taken: Container[str] = (),
) -> None:
    """Add the entries of ``fn()`` (a mapping ``name → entry``) to ``table``, in place.

    Parameters
    ----------
    table : dict
        Name → entry, extended in place; a name already in it or in ``taken`` keeps its first
        registration (the repeat is recorded in ``errors``).
    errors : dict
        ``{label: reason}`` of what failed, extended in place: ``fn`` not callable, raising, or not
        returning a mapping, and every duplicate name.
    label : str
        Who ``fn`` belongs to, as the key of its errors (a module name, ``"entry point NAME (VALUE)"``).
    fn : object
        The callable returning ``{name: entry}``.
    call : str
        How ``fn``'s call is named in the reasons (``"backends()"``).
    taken : container of str
        Names registered elsewhere first (e.g. a registry's built-ins).
    """
    if not callable(fn):
        errors[label] = f"has no callable {call}"
        return
    try:
        found = dict(fn())
    except Exception as exc:  # a broken plug-in must not break the others
        errors[label] = f"{call} raised {type(exc).__name__}: {exc}"
        return
    for name, entry in found.items():
        if name in table or name in taken:
            errors[f"{label}: {name}"] = "duplicate name, first registration kept"
            continue
        table[str(name)] = entry


def load_entry_points(group: str, taken: Container[str] = ()) -> tuple[dict[str, Any], dict[str, str]]:
    """Every entry registered by the plug-ins of the entry-point ``group``, and what failed.

    Parameters
    ----------
    group : str
        The entry-point group (``"rho_bench.planners"``).
    taken : container of str
        Names registered before the plug-ins (built-ins): a plug-in's repeat of one is refused.

    Returns
    -------
    table : dict
        Name → entry, in entry-point order; a name registered twice keeps its first registration.
    errors : dict
        ``{label: reason}`` for each entry point that did not load or whose callable failed, and
        each refused duplicate (labels ``"entry point NAME (VALUE)"``).
    """
    table: dict[str, Any] = {}
    errors: dict[str, str] = {}
    for ep in importlib.metadata.entry_points(group=group):
        label = f"entry point {ep.name} ({ep.value})"
        try:
            fn = ep.load()
        except Exception as exc:  # a plug-in that does not import must not break the others
            errors[label] = f"{type(exc).__name__}: {exc}"
            continue
        collect(table, errors, label, fn, call=f"{ep.value}()", taken=taken)
    return table, errors
