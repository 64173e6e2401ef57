"""Entry-point loading, written once (solvers.plugins) for the back-end registry and rho_bench's."""

from __future__ import annotations

import importlib.metadata

from rho_bench.registry import Registry
from solvers.plugins import collect, load_entry_points


def test_collect_keeps_first_registrations_and_names_each_failure():
    table: dict[str, object] = {"a": 1}
    errors: dict[str, str] = {}
    collect(table, errors, "one", lambda: {"a": 2, "b": 3, "c": 4}, taken={"c"})
    assert table == {"a": 1, "b": 3}  # "a" was in the table, "c" taken by a built-in
    assert set(errors) == {"one: a", "one: c"}
    collect(table, errors, "two", None, call="planners()")
    collect(table, errors, "three", lambda: 1 / 0, call="planners()")
    collect(table, errors, "four", lambda: 7)  # not a mapping
    assert errors["two"] == "has no callable planners()"
    assert errors["three"].startswith("planners() raised ZeroDivisionError")
    assert "raised TypeError" in errors["four"]
    assert table == {"a": 1, "b": 3}


class _EP:
    def __init__(self, name: str, value: str, obj: object) -> None:
        self.name, self.value, self._obj = name, value, obj

    def load(self) -> object:
        if isinstance(self._obj, Exception):
            raise self._obj
        return self._obj


def test_registry_loads_plugins_through_load_entry_points(monkeypatch):
    eps = [
        _EP("good", "pkg.mod:things", lambda: {"x": "plug-x", "builtin": "plug-b"}),
        _EP("broken", "pkg.gone:things", ModuleNotFoundError("No module named 'pkg.gone'")),
    ]
    monkeypatch.setattr(importlib.metadata, "entry_points", lambda group: eps if group == "t.things" else [])
    table, errors = load_entry_points("t.things", taken={"builtin"})
    assert table == {"x": "plug-x"}
    assert errors["entry point broken (pkg.gone:things)"].startswith("ModuleNotFoundError")
    assert "entry point good (pkg.mod:things): builtin" in errors

    reg: Registry[str] = Registry("thing", "t.things")
    reg.add("builtin", "b")
    assert reg.entries() == {"builtin": "b", "x": "plug-x"}  # the built-in keeps its name
    assert reg.load_errors() == errors
