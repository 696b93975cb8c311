"""Input validation shared by every public entry point.

Each helper returns a clean, C-contiguous float64/int64 array (never a view that the
caller's data could be written through) or raises an :class:`~wamopt.errors.InputError`
subclass naming the argument.
"""

from __future__ import annotations

import math
import re
from typing import Any

import numpy as np

from wamopt.errors import (
    ConstraintConflictError,
    InputError,
    NonFiniteError,
    ShapeError,
)

__all__ = [
    "as_constraints",
    "as_indices",
    "as_int",
    "as_name",
    "as_points",
    "as_positive",
    "as_vector",
]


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


def as_int(value: Any, argument: str, *, lo: int | None = None, hi: int | None = None) -> int:
    """An integer in ``[lo, hi]`` (bools rejected)."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise InputError(argument, "an integer", value)
    x = int(value)
    if (lo is not None and x < lo) or (hi is not None and x > hi):
        lo_s = "-inf" if lo is None else str(lo)
        hi_s = "inf" if hi is None else str(hi)
        raise InputError(argument, f"an integer in [{lo_s}, {hi_s}]", x)
    return x


_NAME = re.compile(r"\w[\w.+\- ]*")


def as_name(value: Any, argument: str, *, error: type[InputError] = InputError) -> str:
    """A name that is safe as one folder name (``results/<name>``): letters, digits, spaces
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
