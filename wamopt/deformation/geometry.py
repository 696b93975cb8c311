"""Path geometry kernels: edge lengths, arc length, tangents (Eqs. (11)–(13)), turning.

Compiled loops rather than numpy reductions: for ``shape (n, 3)`` arrays a row-wise
``sum(axis=1)`` costs more than the arithmetic, and these run in every deformation.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["arc_length", "edge_lengths", "point_distances", "tangents", "turning_angles"]


@njit(cache=True)
def edge_lengths(P):
    """``e_k = ‖p_{k+1} − p_k‖``, ``array, shape (n − 1,)`` [m] (Eq. (13))."""
    n, d = P.shape
    out = np.empty(n - 1)
    for k in range(n - 1):
        acc = 0.0
        for c in range(d):
            t = P[k + 1, c] - P[k, c]
            acc += t * t
        out[k] = math.sqrt(acc)
    return out


@njit(cache=True)
def arc_length(P):
    """Cumulative arc length, ``array, shape (n,)`` [m], starting at 0."""
    e = edge_lengths(P)
    out = np.empty(P.shape[0])
    out[0] = 0.0
    for k in range(e.shape[0]):
        out[k + 1] = out[k] + e[k]
    return out


@njit(cache=True)
def point_distances(A, B):
    """``‖a_i − b_i‖``, ``array, shape (n,)`` [m]."""
    n, d = A.shape
    out = np.empty(n)
    for i in range(n):
        acc = 0.0
        for c in range(d):
            t = A[i, c] - B[i, c]
            acc += t * t
        out[i] = math.sqrt(acc)
    return out


@njit(cache=True)
def tangents(P, T_out):
    """Unit tangents of Eqs. (11)–(12) written into ``T_out`` (n, d).

    ``t_k ∝ (p_k − p_{k−1})/‖·‖ + (p_{k+1} − p_k)/‖·‖``; the end points use their single
    edge. A zero edge contributes nothing; a zero sum (a reversal) falls back to the
    outgoing edge.
    """
    n, d = P.shape
    e = edge_lengths(P)
    for k in range(n):
        for c in range(d):
            T_out[k, c] = 0.0
        if k > 0 and e[k - 1] > 0.0:
            for c in range(d):
                T_out[k, c] += (P[k, c] - P[k - 1, c]) / e[k - 1]
        if k < n - 1 and e[k] > 0.0:
            for c in range(d):
                T_out[k, c] += (P[k + 1, c] - P[k, c]) / e[k]
        nrm = 0.0
        for c in range(d):
            nrm += T_out[k, c] ** 2
        nrm = math.sqrt(nrm)
        if nrm < 1e-12:
            j = k if k < n - 1 else k - 1
            for c in range(d):
                T_out[k, c] = P[j + 1, c] - P[j, c]
            nrm = max(e[j], 1e-300)
        for c in range(d):
            T_out[k, c] /= nrm


@njit(cache=True)
def turning_angles(P):
    """Angle [rad] between consecutive edges at each interior sample, ``shape (n − 2,)``."""
    n, d = P.shape
    out = np.zeros(n - 2)
    for i in range(1, n - 1):
        dot = 0.0
        a2 = 0.0
        b2 = 0.0
        for c in range(d):
            a = P[i, c] - P[i - 1, c]
            b = P[i + 1, c] - P[i, c]
            dot += a * b
            a2 += a * a
            b2 += b * b
        den = math.sqrt(a2 * b2)
        out[i - 1] = math.acos(min(1.0, max(-1.0, dot / den))) if den > 0.0 else 0.0
    return out
