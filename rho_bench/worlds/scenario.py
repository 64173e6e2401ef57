"""Scenario files: TOML parsed, validated against the schema and loaded.

The schema, one dataclass per section of a scenario file, is :mod:`rho_bench.worlds.scenario_schema`
(its names are importable from here too); this module turns a TOML table into it.

Every key is checked on load: an unknown or misspelt key, a missing required key, or a value of the
wrong type or range raises a :class:`ValueError` naming the key path (``flows[1].speed_mean``) and
what is allowed. Nothing is simulated from a file that did not validate.

Units: metres, seconds, radians unless a key ends in ``_deg`` (degrees).
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
import types
import typing
from importlib import resources
from pathlib import Path
from typing import Any

from rho_bench.worlds.scenario_schema import (
    MAX_DURATION_S,
    PROTOCOLS,
    Attractor,
    Evaluation,
    Flow,
    Gate,
    Gather,
    Geometry,
    GridSpec,
    RandomObstacles,
    Roam,
    Robot,
    Scenario,
    SensorSpec,
    _fail,
)

__all__ = [
    "MAX_DURATION_S",
    "PROTOCOLS",
    "Attractor",
    "Evaluation",
    "Flow",
    "Gate",
    "Gather",
    "Geometry",
    "GridSpec",
    "RandomObstacles",
    "Robot",
    "Roam",
    "Scenario",
    "SensorSpec",
    "list_scenarios",
    "load_scenario",
    "parse_scenario",
]


# ---------------------------------------------------------------------------------------------
# generic, schema-driven validation
# ---------------------------------------------------------------------------------------------
def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _convert(value: Any, tp: Any, path: str) -> Any:
    """Convert a TOML value to the annotated type ``tp`` or fail naming ``path``."""
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        inner = [a for a in args if a is not type(None)]
        return _convert(value, inner[0], path)
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            _fail(path, f"expected a table of keys {_allowed(tp)}, got {type(value).__name__}")
        return _build(tp, value, path)
    if tp is float:
        if not _is_number(value):
            _fail(path, f"expected a number, got {value!r}")
        v = float(value)
        if math.isnan(v):
            _fail(path, "must not be NaN")
        return v
    if tp is int:
        if not isinstance(value, int) or isinstance(value, bool):
            _fail(path, f"expected an integer, got {value!r}")
        return int(value)
    if tp is bool:
        if not isinstance(value, bool):
            _fail(path, f"expected true or false, got {value!r}")
        return value
    if tp is str:
        if not isinstance(value, str):
            _fail(path, f"expected a string, got {value!r}")
        return value
    if origin is tuple:
        if not isinstance(value, list | tuple):
            _fail(path, f"expected a list, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(v, args[0], f"{path}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            _fail(path, f"expected a list of {len(args)} values, got {len(value)}")
        return tuple(_convert(v, a, f"{path}[{i}]") for i, (v, a) in enumerate(zip(value, args, strict=True)))
    raise TypeError(f"unsupported annotation {tp!r} at {path}")  # pragma: no cover - programming error


def _allowed(cls: type) -> str:
    return ", ".join(f.name for f in dataclasses.fields(cls))


def _build(cls: type, data: dict, path: str) -> Any:
    hints = typing.get_type_hints(cls)
    names = {f.name: f for f in dataclasses.fields(cls)}
    prefix = f"{path}." if path else ""
    for key in data:
        if key not in names:
            _fail(f"{prefix}{key}", f"unknown key; allowed keys here: {_allowed(cls)}")
    kwargs = {}
    for name, f in names.items():
        if name in data:
            kwargs[name] = _convert(data[name], hints[name], f"{prefix}{name}")
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            _fail(f"{prefix}{name}", "required key is missing")
    obj = cls(**kwargs)
    check = getattr(obj, "_check", None)
    if check is not None:
        check(path or cls.__name__)
    return obj


# ---------------------------------------------------------------------------------------------
# loading
# ---------------------------------------------------------------------------------------------
def parse_scenario(data: dict, source: str = "<dict>") -> Scenario:
    """Validate a parsed TOML table and build the :class:`Scenario`.

    Raises
    ------
    ValueError
        Naming the key path and the allowed keys or values.
    """
    if not isinstance(data, dict):
        raise ValueError(f"scenario: expected a table, got {type(data).__name__}")
    d = dict(data)
    d.setdefault("source", source)
    try:
        return _build(Scenario, d, "")
    except ValueError as exc:
        raise ValueError(f"{source}: {exc}") from None


def _builtin_dir():
    return resources.files("rho_bench.worlds") / "scenarios"


def list_scenarios() -> list[str]:
    """Names of the built-in scenarios (files shipped in ``rho_bench/worlds/scenarios``)."""
    return sorted(p.name[:-5] for p in _builtin_dir().iterdir() if p.name.endswith(".toml"))


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a built-in scenario by name (see :func:`list_scenarios`) or a TOML file by path.

    Raises
    ------
    ValueError
        Unknown name, unreadable TOML, or any invalid key or value (the message names it).
    """
    s = str(name_or_path)
    path = Path(s)
    if s in list_scenarios():
        text = (_builtin_dir() / f"{s}.toml").read_text(encoding="utf-8")
        source = f"{s}.toml"
    elif path.suffix == ".toml" and path.is_file():
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError as exc:
            raise ValueError(f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
        except OSError as exc:
            raise ValueError(f"{path}: cannot be read ({exc.strerror})") from None
        source = str(path)
    else:
        raise ValueError(
            f"scenario: {s!r} is neither a built-in scenario ({', '.join(list_scenarios())}) nor a .toml file"
        )
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{source}: not valid TOML: {exc}") from None
    return parse_scenario(data, source)
