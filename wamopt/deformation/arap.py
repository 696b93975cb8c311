"""As-rigid-as-possible (ARAP) deformation of a path graph (Sorkine & Alexa 2007).

The baseline of the paper's Fig. 4 and 5. ARAP minimises

    E(X, R) = Σ_i Σ_{j∈N_i} w_ij ‖(x_i − x_j) − R_i (p_i − p_j)‖²  (+ ω² Σ_c ‖x_c − c‖²)

by alternating a *local step* (each ``R_i`` is the Arun rotation of vertex ``i``'s 1-ring,
:mod:`wamopt.deformation.rings`) and a *global step* (the weighted graph Laplacian system
``K X = b`` with ``b_i = Σ_j w_ij (R_i + R_j)(p_i − p_j)/2``). ``K`` depends only on the
path and the constrained indices, so its tridiagonal LDLᵀ factorisation is computed once
and each global step is a forward/back substitution. Every step can only lower ``E``, so
the measure E2 (= min over R of E) never increases over the iterations.

The first global solve uses ``R_i = I`` (the membrane deformation); ``iterations`` counts
the local/global rounds after it.

This module holds the kernel; the public :func:`wamopt.arap` is in :mod:`.deformer`, whose
:class:`~wamopt.deformation.Deformer` it runs (magnitude normalisation included).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from wamopt.deformation.rings import ring_rotations

__all__ = ["arap_factor", "arap_kernel"]


@njit(cache=True)
def arap_factor(w, fixed, soft_w2):
    """LDLᵀ of the ARAP system ``K`` (tridiagonal), fixed unknowns as identity rows.

    Parameters
    ----------
    w : array, shape (n − 1,)
        Edge weights.
    fixed : bool array, shape (n,)
        Hard-constrained unknowns.
    soft_w2 : array, shape (n,)
        ``ω²`` at softly constrained unknowns, 0 elsewhere.

    Returns
    -------
    D : array, shape (n,)
        Pivots (a non-positive one means the system is singular).
    Lsub : array, shape (n,)
        Multipliers, ``Lsub[i]`` couples ``i`` to ``i − 1``.
    off : array, shape (n,)
        The off-diagonal of the modified ``K`` (``off[i]`` = ``K[i, i−1]``).
    """
    n = fixed.shape[0]
    diag = np.zeros(n)
    off = np.zeros(n)
    for i in range(n - 1):
        diag[i] += w[i]
        diag[i + 1] += w[i]
        if not fixed[i] and not fixed[i + 1]:
            off[i + 1] = -w[i]
    for i in range(n):
        if fixed[i]:
            diag[i] = 1.0
        else:
            diag[i] += soft_w2[i]
    D = np.empty(n)
    Lsub = np.zeros(n)
    D[0] = diag[0]
    for i in range(1, n):
        Lsub[i] = off[i] / D[i - 1]
        D[i] = diag[i] - Lsub[i] * off[i]
    return D, Lsub, off


# inlined into its one compiled caller (the coarse adaption): one code library fewer to
# optimise and compile again there; Python calls it as a kernel of its own as before
@njit(cache=True, inline="always")
def arap_kernel(P, w, fixed, fixval, soft_w2, soft_val, iterations, X_out, R_out, warm=False):  # noqa: C901 - a compiled kernel (pyproject.toml, [tool.ruff.lint.mccabe])
    """Run ARAP; writes the result into ``X_out`` (n, d) and the last rotations into ``R_out``.

    ``soft_val`` (n, d) holds soft targets where ``soft_w2 > 0``. With ``warm`` the initial
    ``X_out`` is taken as given (the first round starts with a local step) instead of the
    membrane solve with ``R_out = I``. Returns 0, or -1 if the system is singular.
    """
    n, d = P.shape
    D, Lsub, _ = arap_factor(w, fixed, soft_w2)
    for i in range(n):
        if D[i] <= 0.0:
            return -1
    b = np.empty((n, d))
    cond = np.empty(n)
    e = np.empty(d)
    for i in range(n):
        for r in range(d):
            for c in range(d):
                R_out[i, r, c] = 1.0 if r == c else 0.0
    for it in range(iterations + 1):
        if warm and it == 0:
            continue
        if it > 0:
            ring_rotations(P, X_out, w, R_out, cond)
        # b_i = Σ_j w_ij (R_i + R_j)(p_i − p_j) / 2, minus couplings to fixed neighbours.
        for i in range(n):
            for r in range(d):
                b[i, r] = soft_w2[i] * soft_val[i, r]
        for i in range(n - 1):
            for r in range(d):
                e[r] = P[i + 1, r] - P[i, r]
            for r in range(d):
                acc = 0.0
                for c in range(d):
                    acc += (R_out[i, r, c] + R_out[i + 1, r, c]) * e[c]
                acc *= 0.5 * w[i]
                b[i + 1, r] += acc
                b[i, r] -= acc
        for i in range(n):
            if fixed[i]:
                for r in range(d):
                    b[i, r] = fixval[i, r]
        for i in range(n - 1):
            if fixed[i] and not fixed[i + 1]:
                for r in range(d):
                    b[i + 1, r] += w[i] * fixval[i, r]
            elif fixed[i + 1] and not fixed[i]:
                for r in range(d):
                    b[i, r] += w[i] * fixval[i + 1, r]
        # Forward / back substitution with the factor computed once.
        for i in range(1, n):
            for r in range(d):
                b[i, r] -= Lsub[i] * b[i - 1, r]
        for r in range(d):
            X_out[n - 1, r] = b[n - 1, r] / D[n - 1]
        for i in range(n - 2, -1, -1):
            for r in range(d):
                X_out[i, r] = b[i, r] / D[i] - Lsub[i + 1] * X_out[i + 1, r]
    return 0
