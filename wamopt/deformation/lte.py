"""Laplacian trajectory editing (LTE) with positional constraints, Eq. (5)–(7).

Solves, independently per coordinate,

    P_s = argmin_X ‖L X − Δ‖² + ω² ‖P̄ X − C‖²,

where ``Δ`` are target Laplacian coordinates (``Δ = L P`` keeps the local shape of ``P``),
``P̄`` selects the constrained samples and ``C`` holds their positions. ``ω = ∞`` means hard
constraints: the constrained samples are eliminated and met exactly. The solve is the
banded Givens QR of :mod:`wamopt.deformation.banded` — O(n), accurate for any ``n`` and
``ω`` (the normal equations are never formed).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from wamopt.deformation.banded import SINGULAR, banded_lstsq
from wamopt.errors import SolverError

__all__ = ["lte", "solve_lte"]

_NO_IDX = np.zeros(0, dtype=np.int64)


def solve_lte(
    bands: tuple[np.ndarray, np.ndarray, np.ndarray],
    delta: np.ndarray,
    idx: np.ndarray,
    pos: np.ndarray,
    omega: float,
    row_w: np.ndarray | None = None,
) -> np.ndarray:
    """Eq. (5) for validated inputs: bands of ``L``, targets ``Δ`` (n, d), constraints.

    Returns ``array, shape (n, d)``. Raises :class:`SolverError` if the system is singular
    (no constraint at all).
    """
    lo, di, up = bands
    n, d = delta.shape
    out = np.empty((n, d))
    fixed = np.zeros(n, dtype=np.bool_)
    fixval = np.zeros((n, d))
    if row_w is None:
        row_w = np.ones(n)
    if math.isinf(omega):
        fixed[idx] = True
        fixval[idx] = pos
        rc = banded_lstsq(lo, di, up, delta, row_w, fixed, fixval, _NO_IDX, pos[:0], 1.0, out)
    else:
        rc = banded_lstsq(lo, di, up, delta, row_w, fixed, fixval, idx, pos, omega, out)
    if rc == SINGULAR:
        raise SolverError(
            "the LTE system is singular: at least one positional constraint is needed"
        )
    return out


def lte(
    P: Any,
    indices: Any,
    positions: Any,
    *,
    omega: float = math.inf,
    weights: str = "uniform",
) -> np.ndarray:
    """Deform a path by Laplacian trajectory editing, Eq. (5).

    Parameters
    ----------
    P : array_like, shape (n, d)
        Original path [m], ``n ≥ 3``.
    indices : array_like of int, shape (p,)
        Constrained samples, ``p ≥ 1``.
    positions : array_like, shape (p, d)
        Their new positions [m].
    omega : float, optional
        Constraint weight ``ω > 0``; ``numpy.inf`` (default) = hard constraints, met exactly
        (as is any ``ω ≥ 1e8``, see :class:`Deformer`).
    weights : {"uniform", "scale"}
        Umbrella weights of the Laplacian (Eq. (1)).

    Returns
    -------
    array, shape (n, d)
        The deformed path ``P_s`` [m].
    """
    # The Deformer normalises extreme magnitudes and hardens a huge ω; it imports this
    # module's solver.
    from wamopt.deformation.deformer import Deformer

    return Deformer(P, indices, method="lte", omega=omega, weights=weights).deform(positions)
