"""The path-graph Laplacian of Eqs. (1)–(4).

A discretised path ``P = [p_1 … p_n]ᵀ`` is a graph whose vertex ``i`` has neighbours
``i − 1`` and ``i + 1`` (one neighbour at the ends). With umbrella weights ``w_ij``
(``1``, or ``1/l_ij`` with ``l_ij = ‖p_i − p_j‖`` for scale-dependent weights) the
Laplacian of Eq. (3) is the tridiagonal matrix

    L_ii = 1,   L_ij = −w_ij / Σ_{k∈N_i} w_ik  (j ∈ N_i),

and ``Δ = L P`` (Eq. (4)) are the Laplacian coordinates ``δ_i`` of Eq. (2). Internally the
matrix is kept as three bands ``(lo, di, up)`` (row ``i``: ``lo[i]·x[i−1] + di[i]·x[i] +
up[i]·x[i+1]``); :func:`laplacian` returns the same matrix as ``scipy.sparse``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp
from numba import njit

from wamopt._validate import as_points
from wamopt.deformation.geometry import edge_lengths
from wamopt.errors import InputError
from wamopt.registry import Registry

__all__ = ["WEIGHTS", "edge_weights", "laplacian", "laplacian_bands", "laplacian_coordinates"]

#: Umbrella weight schemes of §3.1, by name.
WEIGHTS: Registry[str] = Registry("weights")
WEIGHTS.register("uniform")("uniform")
WEIGHTS.register("scale")("scale")


def edge_weights(P: np.ndarray, weights: str, argument: str = "P") -> np.ndarray:
    """Weights ``w_{i,i+1}`` of the ``n − 1`` edges, ``array, shape (n − 1,)``.

    "uniform": ``1``; "scale": ``1/l_{i,i+1}`` [1/m]. A zero-length edge with "scale"
    weights is an :class:`~wamopt.errors.InputError` naming the edge.
    """
    WEIGHTS.check(weights)
    if weights == "uniform":
        return np.ones(P.shape[0] - 1)
    lengths = edge_lengths(P)
    zero = np.flatnonzero(lengths <= 1e-12 * max(1.0, float(np.abs(P).max())))
    if zero.size:
        k = int(zero[0])
        raise InputError(
            argument,
            'distinct consecutive points for weights="scale"',
            f"edge {k}–{k + 1} of length {lengths[k]:.3g}",
            index=k,
        )
    return 1.0 / lengths


@njit(cache=True)
def bands_from_edge_weights(w):
    """The bands ``(lo, di, up)`` of Eq. (3) from edge weights ``w``, shape (n − 1,)."""
    n = w.shape[0] + 1
    lo = np.zeros(n)
    up = np.zeros(n)
    di = np.ones(n)
    lo[n - 1] = -1.0
    up[0] = -1.0
    for i in range(1, n - 1):
        total = w[i - 1] + w[i]
        lo[i] = -w[i - 1] / total
        up[i] = -w[i] / total
    return lo, di, up


def laplacian_bands(
    P: np.ndarray, weights: str = "uniform"
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bands ``(lo, di, up)``, each ``array, shape (n,)``, of ``L`` for a validated path."""
    return bands_from_edge_weights(edge_weights(P, weights))


@njit(cache=True)
def apply_bands(lo, di, up, X):
    """``L X`` for the banded ``L``, ``X`` of shape (n, d)."""
    n, d = X.shape
    out = np.empty((n, d))
    for c in range(d):
        out[0, c] = di[0] * X[0, c] + up[0] * X[1, c]
        out[n - 1, c] = lo[n - 1] * X[n - 2, c] + di[n - 1] * X[n - 1, c]
    for i in range(1, n - 1):
        for c in range(d):
            out[i, c] = lo[i] * X[i - 1, c] + di[i] * X[i, c] + up[i] * X[i + 1, c]
    return out


def laplacian(P: Any, weights: str = "uniform") -> sp.csr_array:
    """The Laplacian matrix ``L`` of Eq. (3) of the path ``P``.

    Parameters
    ----------
    P : array_like, shape (n, d)
        Path samples [m], ``n ≥ 3``.
    weights : {"uniform", "scale"}
        Umbrella weights ``w_ij = 1`` or scale-dependent ``w_ij = 1/l_ij``.

    Returns
    -------
    scipy.sparse.csr_array, shape (n, n)
        Tridiagonal; every row sums to zero.
    """
    P = as_points(P)
    lo, di, up = laplacian_bands(P, weights)
    n = P.shape[0]
    return sp.diags_array([lo[1:], di, up[:-1]], offsets=[-1, 0, 1], shape=(n, n), format="csr")


def laplacian_coordinates(P: Any, weights: str = "uniform") -> np.ndarray:
    """``Δ = L P`` (Eq. (4)), ``array, shape (n, d)`` [m]."""
    P = as_points(P)
    return apply_bands(*laplacian_bands(P, weights), P)
