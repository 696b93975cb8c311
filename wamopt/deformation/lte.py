"""Laplacian trajectory editing (LTE) with positional constraints, Eq. (5)–(7).

Solves, independently per coordinate,

    P_s = argmin_X ‖L X − Δ‖² + ω² ‖P̄ X − C‖²,

where ``Δ`` are target Laplacian coordinates (``Δ = L P`` keeps the local shape of ``P``),
``P̄`` selects the constrained samples and ``C`` holds their positions. ``ω = ∞`` means hard
constraints: the constrained samples are eliminated and met exactly. The solve is the
banded Givens QR of :mod:`wamopt.deformation.banded` — O(n), accurate for any ``n`` and
``ω`` (the normal equations are never formed).

This module holds the solver; the public :func:`wamopt.lte` is in :mod:`.deformer`, whose
:class:`~wamopt.deformation.Deformer` it runs (magnitude normalisation, ω ≥ 1e8 made hard).
"""

from __future__ import annotations

import math

import numpy as np

from wamopt.deformation.banded import SINGULAR, banded_lstsq
from wamopt.errors import SolverError

__all__ = ["solve_lte"]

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
