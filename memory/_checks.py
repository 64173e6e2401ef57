"""Input checks shared by the :mod:`memory` package.

Every public function and constructor of :mod:`memory` validates its arguments with these helpers,
so that bad input always ends in a :class:`ValueError` (or :class:`ArgumentTypeError`, a
:class:`TypeError`, for a value of the wrong type) whose message starts with the argument's name,
``"<name>: <what is wrong>, got <what was given>"``. No numpy broadcast error, ``OverflowError`` or
``MemoryError`` should reach a caller.

The checks are cheap on purpose (these functions run at sensor rate): a scalar check is a few
``isinstance`` tests and comparisons (well under a microsecond for a ``float``), and an array range
check is two reductions (``min``, ``max``; NaN propagates through both, so a separate ``isfinite``
pass is only made on the error path).

Size limits
-----------
MAX_GRID_CELLS : int
    Largest number of cells ``ny · nx`` of a :class:`memory.grid.Grid`: 20 000 000 (one float64 map
    of that size is 160 MB, and a memory keeps several).
MAX_SCALE : float
    Largest noise scale accepted where its square (or cube) is taken: a standard deviation
    (m, m/s) or a noise density (m²/s³) of at most 1e100, so r², q·dt³ and the like stay finite.
MAX_ARRAY_ELEMENTS : int
    Largest array (number of elements) a memory function allocates for its own results or
    intermediates: 100 000 000 (800 MB in float64). Inputs that would need more are refused
    with a ``ValueError`` naming the argument that makes them so large.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "MAX_GRID_CELLS",
    "MAX_ARRAY_ELEMENTS",
    "MAX_SCALE",
    "ArgumentTypeError",
    "describe",
    "scalar",
    "integer",
    "boolean",
    "instance",
    "float_array",
    "in_range",
    "all_finite",
    "broadcastable",
    "max_elements",
]

MAX_GRID_CELLS = 20_000_000
"""Largest number of cells ``ny · nx`` a :class:`memory.grid.Grid` may have."""

MAX_SCALE = 1e100
"""Largest standard deviation (m, m/s) or noise density (m²/s³) accepted (its square stays finite)."""

MAX_ARRAY_ELEMENTS = 100_000_000
"""Largest array (elements) a :mod:`memory` function allocates for a result or an intermediate."""


class ArgumentTypeError(TypeError, ValueError):
    """An argument of the wrong type.

    A :class:`TypeError`; it also derives from :class:`ValueError` so that callers which catch
    ``ValueError`` for any bad input (as the memory package raised before) keep working.
    """


_REAL_TYPES = (int, float, np.integer, np.floating)
_BOOL_TYPES = (bool, np.bool_)


def describe(x: Any) -> str:
    """A short description of ``x`` for an error message (an array by its shape, not its values)."""
    if isinstance(x, np.ndarray):
        if x.ndim == 0:
            return f"{x.item()!r}"
        return f"array of shape {x.shape}" + ("" if x.dtype.kind in "biuf" else f" and dtype {x.dtype}")
    if isinstance(x, (list, tuple)):
        return f"{type(x).__name__} of length {len(x)}"
    if x is None or isinstance(x, (*_REAL_TYPES, *_BOOL_TYPES, complex)):
        return repr(x)
    if isinstance(x, str):
        r = repr(x)
        return r if len(r) <= 40 else r[:37] + "...'"
    return f"an object of type {type(x).__name__}"


def _condition(gt, ge, lt, le) -> str:
    parts = []
    if gt is not None:
        parts.append(f"> {gt:g}")
    if ge is not None:
        parts.append(f">= {ge:g}")
    if lt is not None:
        parts.append(f"< {lt:g}")
    if le is not None:
        parts.append(f"<= {le:g}")
    return (" " + " and ".join(parts)) if parts else ""


def scalar(
    x: Any,
    name: str,
    unit: str = "",
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
) -> float:
    """Return ``x`` as a finite ``float`` after checking the bounds given (strict ``gt``/``lt``).

    Accepts Python and numpy real numbers and 0-d real arrays; not ``bool``.

    Raises
    ------
    ArgumentTypeError
        ``x`` is not a real number (a string, ``None``, a bool, a complex, an object).
    ValueError
        ``x`` is an array of more than one value, NaN, infinite, or out of bounds.
    """
    if type(x) is float:
        v = x
    elif isinstance(x, _REAL_TYPES) and not isinstance(x, _BOOL_TYPES):
        v = float(x)
    elif isinstance(x, np.ndarray) and x.ndim == 0 and x.dtype.kind in "iuf":
        v = float(x)
    elif isinstance(x, (np.ndarray, list, tuple)):
        raise ValueError(
            f"{name}: must be a finite scalar{_condition(gt, ge, lt, le)}{f' ({unit})' if unit else ''}, "
            f"got {describe(x)}"
        )
    else:
        raise ArgumentTypeError(
            f"{name}: must be a real number{_condition(gt, ge, lt, le)}{f' ({unit})' if unit else ''}, "
            f"got {describe(x)}"
        )
    if (
        math.isfinite(v)
        and (gt is None or v > gt)
        and (ge is None or v >= ge)
        and (lt is None or v < lt)
        and (le is None or v <= le)
    ):
        return v
    raise ValueError(
        f"{name}: must be a finite number{_condition(gt, ge, lt, le)}{f' ({unit})' if unit else ''}, "
        f"got {describe(x)}"
    )


def integer(x: Any, name: str, *, ge: int | None = None, le: int | None = None) -> int:
    """Return ``x`` as an ``int`` (an integral float such as ``3.0`` is accepted), within bounds.

    Raises
    ------
    ArgumentTypeError
        ``x`` is not a number (or is a bool).
    ValueError
        ``x`` is not integral, not finite, or out of bounds.
    """
    if isinstance(x, (int, np.integer)) and not isinstance(x, _BOOL_TYPES):
        v = int(x)
    elif isinstance(x, (float, np.floating)) or (isinstance(x, np.ndarray) and x.ndim == 0):
        f = scalar(x, name)
        if f != int(f):
            raise ValueError(f"{name}: must be an integer{_condition(None, ge, None, le)}, got {describe(x)}")
        v = int(f)
    elif isinstance(x, (np.ndarray, list, tuple)):
        raise ValueError(f"{name}: must be an integer{_condition(None, ge, None, le)}, got {describe(x)}")
    else:
        raise ArgumentTypeError(
            f"{name}: must be an integer{_condition(None, ge, None, le)}, got {describe(x)}"
        )
    if (ge is not None and v < ge) or (le is not None and v > le):
        raise ValueError(f"{name}: must be an integer{_condition(None, ge, None, le)}, got {describe(x)}")
    return v


def boolean(x: Any, name: str) -> bool:
    """Return ``x`` as a ``bool``; only ``bool`` and ``numpy.bool_`` are accepted."""
    if isinstance(x, _BOOL_TYPES):
        return bool(x)
    raise ArgumentTypeError(f"{name}: must be True or False, got {describe(x)}")


def instance(x: Any, cls: type | tuple[type, ...], name: str, what: str) -> Any:
    """Return ``x`` after checking ``isinstance(x, cls)``; ``what`` names the expected type."""
    if not isinstance(x, cls):
        raise ArgumentTypeError(f"{name}: expected {what}, got {describe(x)}")
    return x


def float_array(x: ArrayLike, name: str) -> NDArray[np.float64]:
    """``np.asarray(x, dtype=float)``, with a named error for what cannot be converted.

    A float64 array is returned as is (no copy), like ``np.asarray``.

    Raises
    ------
    ArgumentTypeError
        ``x`` holds strings, complex numbers, objects or ``None``.
    ValueError
        ``x`` is ragged (nested sequences of unequal lengths).
    """
    if isinstance(x, np.ndarray):
        k = x.dtype.kind
        if k == "f":
            return x if x.dtype == np.float64 else x.astype(np.float64)
        if k in "biu":
            return x.astype(np.float64)
        raise ArgumentTypeError(f"{name}: must be an array of real numbers, got {describe(x)}")
    try:
        return np.asarray(x, dtype=float)
    except TypeError:
        raise ArgumentTypeError(f"{name}: must be an array of real numbers, got {describe(x)}") from None
    except ValueError:
        # ragged nesting, or strings that are not numbers
        raise ValueError(
            f"{name}: must be a (rectangular) array of real numbers, got {describe(x)}"
        ) from None
    except OverflowError:
        raise ValueError(f"{name}: holds a number too large for a float, got {describe(x)}") from None


def all_finite(a: NDArray[np.float64], name: str, what: str = "") -> None:
    """Raise ``ValueError`` if ``a`` holds NaN or infinity (one vectorised pass)."""
    if not np.isfinite(a).all():
        raise ValueError(f"{name}: {what + ' ' if what else ''}must be finite (NaN or infinity found)")


def in_range(
    a: NDArray[np.float64],
    name: str,
    lo: float | None = None,
    hi: float | None = None,
    unit: str = "",
    what: str = "",
) -> NDArray[np.float64]:
    """Return ``a`` after checking every value is finite and in ``[lo, hi]`` (bounds optional).

    Two reductions (``min``, ``max``); NaN propagates through both, so an ``isfinite`` pass is
    only made to word the error.
    """
    if a.size == 0:
        return a
    mn = a.min()
    mx = a.max()
    if (mn >= lo if lo is not None else mn > -np.inf) and (mx <= hi if hi is not None else mx < np.inf):
        return a
    w = f"{what} " if what else ""
    if not np.isfinite(a).all():
        raise ValueError(f"{name}: {w}must be finite (NaN or infinity found)")
    u = f" {unit}" if unit else ""
    if lo is not None and hi is not None:
        rng = f"lie in [{lo:g}, {hi:g}]{u}"
    elif lo is not None:
        rng = f"be >= {lo:g}{u}"
    else:
        rng = f"be <= {hi:g}{u}"
    raise ValueError(f"{name}: {w}must {rng} (range found [{mn:.6g}, {mx:.6g}])")


def broadcastable(*named: tuple[str, NDArray]) -> None:
    """Raise a named ``ValueError`` unless the arrays ``(name, array), ...`` broadcast together."""
    first = named[0][1].shape
    if all(a.shape == first for _, a in named[1:]):
        return
    try:
        np.broadcast_shapes(*(a.shape for _, a in named))
    except ValueError:
        pass
    else:
        return
    shapes = {n: a.shape for n, a in named}
    for i in range(1, len(named)):
        try:
            np.broadcast_shapes(*(a.shape for _, a in named[: i + 1]))
        except ValueError:
            others = ", ".join(f"{n} {s}" for n, s in list(shapes.items())[:i])
            raise ValueError(
                f"{named[i][0]}: shape {named[i][1].shape} does not broadcast against {others}"
            ) from None


def max_elements(n: float, name: str, what: str, limit: int = MAX_ARRAY_ELEMENTS) -> None:
    """Raise a named ``ValueError`` if ``n`` (elements of an array to allocate) exceeds ``limit``."""
    if not n <= limit:  # also catches NaN and inf
        raise ValueError(f"{name}: {what} would need {n:.3g} array elements, more than the maximum {limit:,}")
