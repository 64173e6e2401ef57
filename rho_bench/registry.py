"""Name → entry tables for what users extend: planners, memories, yardsticks, scenarios, tasks.

Each extension point of :mod:`rho_bench` is one :class:`Registry`: built-in entries are added by the
module that defines them (one line each), third parties add theirs through an entry-point group
``rho_bench.<plural kind>`` whose object is a callable returning ``{name: entry}``::

    [project.entry-points."rho_bench.planners"]
    myplanner = "my_package.rho_plugin:planners"

A built-in entry may have more than one name: :meth:`Registry.alias` declares ``name`` as another
name of ``target`` (the same entry; :meth:`Registry.aliases` lists them, ``rho-bench list`` shows
"alias of ...").

Back-ends have their own registry in :mod:`solvers.registry` (group ``rho_bench.backends``); both
load plug-ins the one way, :func:`solvers.plugins.load_entry_points`. This module imports nothing
of :mod:`rho_bench`, so every floor of it may use it.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Generic, TypeVar

from solvers.plugins import load_entry_points

__all__ = ["Registry", "Alias"]

T = TypeVar("T")


@dataclass(frozen=True)
class Alias:
    """Another name of a registered entry.

    Attributes
    ----------
    target : str
        The name the entry is registered under (never itself an alias).
    note : str
        Why the second name exists, one line for ``rho-bench list`` (may be empty).
    """

    target: str
    note: str = ""


class Registry(Generic[T]):
    """An ordered name → entry table with entry-point plug-ins, loaded on first lookup.

    Parameters
    ----------
    kind : str
        Singular noun used in error messages (``"planner"``).
    group : str
        Entry-point group of third-party entries (``"rho_bench.planners"``).
    """

    def __init__(self, kind: str, group: str) -> None:
        self.kind = kind
        self.group = group
        self._builtin: dict[str, T | Alias] = {}
        self._plugins: dict[str, T] | None = None
        self._errors: dict[str, str] = {}

    def _check_new(self, name: str) -> None:
        if not isinstance(name, str) or not name:
            raise ValueError(f"{self.kind}: a registry name must be a non-empty string, got {name!r}")
        if name in self._builtin:
            raise ValueError(f"{self.kind}: {name!r} is registered twice")

    def add(self, name: str, entry: T) -> T:
        """Register a built-in ``entry`` under ``name`` (a second registration of a name is an error)."""
        self._check_new(name)
        self._builtin[name] = entry
        return entry

    def alias(self, name: str, target: str, note: str = "") -> None:
        """Register ``name`` as another name of the built-in ``target`` (looked up as ``target``).

        ``target`` may be added after the alias (it is resolved on lookup), must be a built-in and
        must not be an alias itself; a broken alias fails the first lookup, naming it.
        """
        self._check_new(name)
        self._builtin[name] = Alias(str(target), str(note))

    def _load_plugins(self) -> dict[str, T]:
        if self._plugins is None:
            self._plugins, self._errors = load_entry_points(self.group, taken=self._builtin)
        return self._plugins

    def _resolve(self, name: str, entry: T | Alias) -> T:
        if not isinstance(entry, Alias):
            return entry
        target = self._builtin.get(entry.target)
        if target is None or isinstance(target, Alias):
            why = "an alias itself" if target is not None else "not a built-in"
            raise ValueError(f"{self.kind}: alias {name!r} points at {entry.target!r}, which is {why}")
        return target

    def entries(self) -> dict[str, T]:
        """Every entry by every name (an alias maps to its target's entry), built-ins first, in
        registration order."""
        builtin = {n: self._resolve(n, e) for n, e in self._builtin.items()}
        return {**builtin, **self._load_plugins()}

    def aliases(self) -> dict[str, Alias]:
        """The built-in names that are aliases, with their targets, in registration order."""
        return {n: e for n, e in self._builtin.items() if isinstance(e, Alias)}

    def names(self) -> list[str]:
        """Every registered name, built-ins first."""
        return list(self.entries())

    def get(self, name: str) -> T:
        """The entry called ``name``.

        Raises
        ------
        ValueError
            If ``name`` is not registered (the message names the kind and lists the known names).
        """
        table = self.entries()
        if name not in table:
            raise ValueError(f"{self.kind}: unknown {name!r}; known: {', '.join(table) or '(none)'}")
        return table[name]

    def refresh(self) -> None:
        """Forget the loaded plug-ins (after installing one, or in tests); built-ins stay."""
        self._plugins = None
        self._errors = {}

    def load_errors(self) -> dict[str, str]:
        """Plug-ins that failed to load, with the reason."""
        self._load_plugins()
        return dict(self._errors)

    def __contains__(self, name: object) -> bool:
        return name in self.entries()

    def __iter__(self) -> Iterator[str]:
        return iter(self.names())

    def __len__(self) -> int:
        return len(self.entries())

