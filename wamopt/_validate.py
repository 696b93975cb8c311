"""Input validation shared by every public entry point and every file reader.

The one dialect of wamopt's checks: function arguments, scenario and sweep files and the
viewer's ``result.json`` all go through these helpers. Each returns the clean value (an
array helper a C-contiguous float64/int64 copy, never a view that the caller's data could
be written through) or raises an :class:`~wamopt.errors.InputError` naming the argument
and the expected form, in one line. ``error=`` chooses the subclass raised (a file
reader's own error class); choices come from a :class:`~wamopt.registry.Registry` or any
iterable of names, so a newly registered variant is accepted everywhere at once.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Iterable
from typing import Any

import numpy as np

from wamopt.errors import (
    ConstraintConflictError,
    InputError,
    NonFiniteError,
    ShapeError,
    UnknownNameError,
)

__all__ = [
    "OMEGA_HARD",
    "as_array",
    "as_bool",
    "as_choice",
    "as_constraints",
    "as_float",
    "as_indices",
    "as_int",
    "as_name",
    "as_number_list",
    "as_points",
    "as_positive",
    "as_str",
    "as_vector",
    "from_normalised",
    "json_summary",
    "scale_exponent",
    "to_normalised",
]

#: Paths whose largest coordinate magnitude lies in ``[2**-MAGNITUDE_BAND, 2**MAGNITUDE_BAND]``
#: are used as given; others are divided by a power of two to unit magnitude first. Inside
#: the band the kernels' squares and products of squares (Arun's fit, its Jacobi sweeps)
#: neither overflow nor underflow.
MAGNITUDE_BAND = 20

#: Largest coordinate magnitude accepted in normalised units (e.g. a constraint position
#: far beyond its path): fourth powers of it stay finite.
MAX_NORMALISED = 2.0**60

#: A constraint weight ``ω`` at or above this acts as a hard constraint. The soft solution
#: of Eq. (5) then differs from the hard one by about ``1/ω² ≤ 1e-16`` relative — below
#: double precision — while soft rows of such weight would swamp the Laplacian rows in the
#: QR's rank test (and the system would be reported singular).
OMEGA_HARD = 1e8


def _as_float_array(value: Any, argument: str) -> np.ndarray:
    try:
        arr = np.array(value, dtype=np.float64, copy=True, order="C")
    except (TypeError, ValueError) as exc:
        raise ShapeError(
            argument, "a numeric array", type(value).__name__, detail=str(exc)
        ) from None
    return arr


def _first_nonfinite(arr: np.ndarray) -> int:
    flat = np.flatnonzero(~np.isfinite(arr.reshape(arr.shape[0], -1)).all(axis=1))
    return int(flat[0])


def as_points(
    value: Any,
    argument: str = "P",
    *,
    min_points: int = 3,
    dims: tuple[int, ...] | None = None,
) -> np.ndarray:
    """A path or point set, ``array, shape (n, d)``, finite, with ``n >= min_points``.

    Returns a private float64 copy, so callers' arrays are never modified.
    """
    arr = _as_float_array(value, argument)
    if arr.ndim != 2:
        raise ShapeError(argument, "an array of shape (n, d)", f"shape {arr.shape}")
    n, d = arr.shape
    if d < 1 or (dims is not None and d not in dims):
        want = "d >= 1" if dims is None else "d in " + "/".join(map(str, dims))
        raise ShapeError(argument, f"an array of shape (n, d) with {want}", f"shape {arr.shape}")
    if n < min_points:
        raise ShapeError(argument, f"at least {min_points} points (rows)", f"{n} rows")
    if not np.isfinite(arr).all():
        i = _first_nonfinite(arr)
        raise NonFiniteError(argument, "finite values", arr[i].tolist(), index=i)
    return arr


def as_vector(value: Any, argument: str, n: int | None = None) -> np.ndarray:
    """A finite float vector, ``array, shape (n,)``."""
    arr = _as_float_array(value, argument)
    if arr.ndim != 1 or (n is not None and arr.shape[0] != n):
        want = "shape (n,)" if n is None else f"shape ({n},)"
        raise ShapeError(argument, f"an array of {want}", f"shape {arr.shape}")
    if not np.isfinite(arr).all():
        i = int(np.flatnonzero(~np.isfinite(arr))[0])
        raise NonFiniteError(argument, "finite values", float(arr[i]), index=i)
    return arr


def as_indices(
    indices: Any, n: int, *, min_count: int = 0, argument: str = "indices"
) -> np.ndarray:
    """Sample indices in ``[0, n)``, ``array of int64, shape (p,)`` (order and repeats kept)."""
    try:
        raw = np.array(indices, copy=True)
    except (TypeError, ValueError):
        raise ShapeError(
            argument, "an integer array of shape (p,)", type(indices).__name__
        ) from None
    if raw.ndim == 0:
        raw = raw.reshape(1)
    if raw.ndim != 1:
        raise ShapeError(argument, "an integer array of shape (p,)", f"shape {raw.shape}")
    if raw.size and not (
        np.issubdtype(raw.dtype, np.integer)
        or (np.issubdtype(raw.dtype, np.floating) and np.all(np.mod(raw, 1) == 0))
    ):
        raise InputError(argument, "integers", raw.tolist()[:5])
    idx = raw.astype(np.int64)
    if idx.size < min_count:
        raise ShapeError(argument, f"at least {min_count} constrained index", f"{idx.size}")
    bad = np.flatnonzero((idx < 0) | (idx >= n))
    if bad.size:
        k = int(bad[0])
        raise InputError(argument, f"indices in [0, {n - 1}]", int(idx[k]), index=k)
    return idx


def as_constraints(
    indices: Any, positions: Any, n: int, d: int, *, min_count: int = 1
) -> tuple[np.ndarray, np.ndarray]:
    """Validated positional constraints ``p_i = c_i``.

    Parameters
    ----------
    indices : array_like of int, shape (p,)
        Constrained sample indices in ``[0, n)``; negative indices are not accepted.
    positions : array_like, shape (p, d)
        Target positions ``c_i``.

    Returns
    -------
    idx : array, shape (q,), int64, sorted and unique
    pos : array, shape (q, d)
        Duplicated indices with identical positions are merged; duplicates with different
        positions raise :class:`ConstraintConflictError`.
    """
    idx = as_indices(indices, n, min_count=min_count)
    pos = _as_float_array(positions, "positions")
    if pos.ndim == 1 and d == 1 and pos.shape[0] == idx.size:
        pos = pos.reshape(-1, 1)
    if pos.ndim != 2 or pos.shape != (idx.size, d):
        raise ShapeError("positions", f"an array of shape ({idx.size}, {d})", f"shape {pos.shape}")
    if not np.isfinite(pos).all():
        i = _first_nonfinite(pos)
        raise NonFiniteError("positions", "finite values", pos[i].tolist(), index=i)
    order = np.argsort(idx, kind="stable")
    idx, pos = idx[order], pos[order]
    dup = np.flatnonzero(idx[1:] == idx[:-1])
    if dup.size:
        same = np.all(pos[dup + 1] == pos[dup], axis=1)
        if not same.all():
            k = int(dup[np.flatnonzero(~same)[0]])
            raise ConstraintConflictError(
                "indices",
                "each index at most once, or repeated with the same position",
                int(idx[k]),
                detail=f"positions {pos[k].tolist()} and {pos[k + 1].tolist()}",
            )
        keep = np.ones(idx.size, dtype=bool)
        keep[dup + 1] = False
        idx, pos = idx[keep], pos[keep]
    return np.ascontiguousarray(idx), np.ascontiguousarray(pos)


def as_positive(value: Any, argument: str, *, allow_inf: bool = False) -> float:
    """A float ``> 0`` (``inf`` allowed only with ``allow_inf``)."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InputError(argument, "a positive number", value) from None
    if math.isnan(x) or x <= 0 or (math.isinf(x) and not allow_inf):
        want = "a number > 0 (or inf)" if allow_inf else "a finite number > 0"
        raise InputError(argument, want, value)
    return x


def _bound(x: float | None, default: str) -> str:
    if x is None:
        return default
    return str(x) if isinstance(x, int) else f"{x:g}"


def as_int(
    value: Any,
    argument: str,
    *,
    lo: int | None = None,
    hi: int | None = None,
    error: type[InputError] = InputError,
) -> int:
    """An integer in ``[lo, hi]`` (bools rejected)."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise error(argument, "an integer", value)
    x = int(value)
    if (lo is not None and x < lo) or (hi is not None and x > hi):
        raise error(argument, f"an integer in [{_bound(lo, '-inf')}, {_bound(hi, 'inf')}]", x)
    return x


def as_float(
    value: Any,
    argument: str,
    *,
    lo: float | None = None,
    hi: float | None = None,
    lo_open: bool = False,
    hi_open: bool = False,
    finite: bool = False,
    unit: str = "",
    error: type[InputError] = InputError,
) -> float:
    """A real number in ``[lo, hi]`` (``lo``/``hi`` excluded with ``lo_open``/``hi_open``),
    as a float.

    Bools, strings and NaN are rejected; ``±inf`` only if the range admits it and not with
    ``finite``. ``unit`` (``"m"``) is named in the message."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise error(argument, "a number" + (f" [{unit}]" if unit else ""), value)
    x = float(value)
    below = lo is not None and (x <= lo if lo_open else x < lo)
    above = hi is not None and (x >= hi if hi_open else x > hi)
    if math.isnan(x) or below or above or (finite and math.isinf(x)):
        interval = (
            f"{'(' if lo_open else '['}{_bound(lo, '-inf')}, {_bound(hi, 'inf')}"
            f"{')' if hi_open else ']'}"
        )
        what = "a finite number" if finite else "a number"
        raise error(argument, f"{what} in {interval}" + (f" [{unit}]" if unit else ""), value)
    return x


def as_bool(value: Any, argument: str, *, error: type[InputError] = InputError) -> bool:
    """``True`` or ``False`` (no 0/1, no strings)."""
    if not isinstance(value, bool):
        raise error(argument, "true or false", value)
    return value


def as_str(
    value: Any, argument: str, *, nonempty: bool = False, error: type[InputError] = InputError
) -> str:
    """A string (non-empty with ``nonempty``)."""
    if not isinstance(value, str) or (nonempty and not value):
        raise error(argument, "a non-empty string" if nonempty else "a string", value)
    return value


def as_choice(value: Any, argument: str, choices: Iterable[str]) -> str:
    """One of ``choices`` (a :class:`~wamopt.registry.Registry` or any iterable of names);
    otherwise an :class:`~wamopt.errors.UnknownNameError` listing them, with the closest
    name as a hint."""
    names = tuple(choices)
    if not isinstance(value, str) or value not in names:
        raise UnknownNameError(argument, value, names)
    return value


def as_number_list(
    value: Any,
    argument: str,
    *,
    length: int | None = None,
    min_length: int | None = None,
    max_length: int | None = None,
    bound: float | None = None,
    error: type[InputError] = InputError,
) -> tuple[float, ...]:
    """A list of finite numbers as a tuple of floats: exactly ``length`` of them (3 reads
    as a point ``[x, y, z]``), or between ``min_length`` and ``max_length``; with
    ``bound`` every component in ``[-bound, bound]``."""
    if not isinstance(value, list | tuple) or not all(
        isinstance(v, int | float) and not isinstance(v, bool) for v in value
    ):
        raise error(argument, "a list of numbers", value)
    out = tuple(float(v) for v in value)
    if not all(math.isfinite(v) for v in out):
        raise error(argument, "finite numbers", value)
    if length is not None and len(out) != length:
        raise error(argument, f"a list of {length} numbers" + (" [x, y, z]" * (length == 3)), value)
    if (min_length is not None and len(out) < min_length) or (
        max_length is not None and len(out) > max_length
    ):
        raise error(argument, f"a list of {min_length} to {max_length} numbers", value)
    if bound is not None and out and max(map(abs, out)) > bound:
        raise error(argument, f"coordinates in [-{bound:g}, {bound:g}]", value)
    return out


def _shape_text(shape: tuple[int | None, ...]) -> str:
    dims = ", ".join("n" if s is None else str(s) for s in shape)
    return f"an array of shape ({dims}{',' if len(shape) == 1 else ''})"


def as_array(
    value: Any,
    argument: str,
    shape: tuple[int | None, ...],
    *,
    error: type[InputError] = InputError,
) -> np.ndarray:
    """A finite float64 array of ``shape`` (``None`` = any length on that axis), copied.
    For data read from files; function arguments use :func:`as_points`/:func:`as_vector`."""
    try:
        a = np.array(value, dtype=np.float64, copy=True, order="C")
    except (TypeError, ValueError):
        raise error(argument, _shape_text(shape) + " of numbers", json_summary(value)) from None
    if a.ndim != len(shape) or any(
        s is not None and s != d for s, d in zip(shape, a.shape, strict=True)
    ):
        raise error(argument, _shape_text(shape), f"shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise error(argument, "finite numbers", detail="contains NaN or infinity")
    return a


def json_summary(v: Any) -> str:
    """A short text (at most 60 characters) of a decoded JSON value, for messages."""
    text = json.dumps(v, default=str)
    return text if len(text) <= 60 else text[:57] + "..."


def scale_exponent(P: np.ndarray) -> int:
    """The exponent ``e`` of the power of two ``2**e`` the deformation methods divide
    coordinates by: 0 for ordinary magnitudes (see :data:`MAGNITUDE_BAND`), else the
    exponent that brings ``max |P|`` into ``[0.5, 1)``.

    The methods (Eq. (5), ARAP, §3.3–3.5) are scale-equivariant, ``f(sP, s·C) = s·f(P, C)``,
    and dividing by a power of two is exact, so paths of any finite magnitude (1e-300 …
    1e308) give the result of the unit-magnitude path, scaled.
    """
    m = max(float(P.max()), -float(P.min())) if P.size else 0.0
    if m == 0.0 or 2.0**-MAGNITUDE_BAND <= m <= 2.0**MAGNITUDE_BAND:
        return 0
    return math.frexp(m)[1]


def to_normalised(value: np.ndarray, e: int, argument: str) -> np.ndarray:
    """``value / 2**e``, ``array`` of ``value``'s shape (``value`` itself if ``e == 0``);
    :class:`InputError` naming ``argument`` if a coordinate is beyond
    :data:`MAX_NORMALISED`."""
    out = np.ldexp(value, -e) if e else value
    if out.size and max(float(out.max()), -float(out.min())) > MAX_NORMALISED:
        with np.errstate(over="ignore"):
            limit = float(np.ldexp(MAX_NORMALISED, e))
        raise InputError(
            argument,
            f"coordinates of magnitude at most {limit:.3g} for this path",
            value=float(np.abs(value).max()),
        )
    return out


def from_normalised(value: np.ndarray, e: int, argument: str) -> np.ndarray:
    """``value · 2**e``; :class:`InputError` naming ``argument`` if that overflows float64."""
    if e == 0:
        return value
    with np.errstate(over="ignore"):
        out = np.ldexp(value, e)
    if not np.isfinite(out).all():
        raise InputError(argument, "values whose deformed path stays within the float64 range")
    return out


_NAME = re.compile(r"\w[\w.+\- ]*")


def as_name(value: Any, argument: str, *, error: type[InputError] = InputError) -> str:
    """A name that is safe as one folder name (``runs/<name>``): letters, digits, spaces
    and ``_ . + -``, starting with a letter, digit or ``_``: never ``.``, ``..``, hidden, an
    option or a path."""
    if not isinstance(value, str) or not _NAME.fullmatch(value) or len(value) > 128:
        raise error(
            argument,
            "a folder name of letters, digits, spaces and _ . + - (no '/', not starting with "
            "'.' or '-', at most 128 characters)",
            value,
        )
    return value
