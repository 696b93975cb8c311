"""Banded least squares for path graphs, Eq. (5), by Givens QR in O(n).

The LTE system of Eq. (5) stacks the tridiagonal Laplacian rows of Eq. (3) on the
weighted positional-constraint rows ``ω P̄``. Its normal equations are pentadiagonal but
their condition number grows like ``n⁴ ω²`` (a normal-equation solve loses about 1e-3 of
the path's extent at n = 10⁴ and everything at ω = 1e9), so they are never formed.
Instead the rectangular system is reduced row by row with Givens rotations into an upper
triangular factor ``R`` of bandwidth 3 — a backward-stable QR that costs O(n) time and
memory, never builds a dense matrix and handles ``ω = 1e9`` as well as ``ω = 1``. Hard
constraints (``ω = ∞``) are eliminated exactly instead of weighted.

Row format
----------
Row ``i`` of the banded part reads ``lo[i]·x[i-1] + di[i]·x[i] + up[i]·x[i+1] ≈ rhs[i]``
(``lo[0]`` and ``up[n-1]`` are ignored), scaled by ``row_w[i]``; rows with ``row_w[i] == 0``
are skipped. Soft constraint rows read ``cw·x[cidx[k]] ≈ cw·cval[k]`` and fixed unknowns
``x[i] = fixval[i]`` where ``fixed[i]``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["SINGULAR", "banded_lstsq", "banded_normal_solve"]

#: Return code of :func:`banded_lstsq` when the system does not determine every unknown.
SINGULAR = -1


@njit(cache=True)
def _push_row(R_out, z_out, has_out, j, a0, a1, a2, b_work, n):
    """Rotate one row (coefficients at columns j, j+1, j+2; rhs ``b_work``, overwritten) into
    ``R_out``, ``z_out``."""
    d = b_work.shape[0]
    while j < n:
        if a0 == 0.0:  # exact zero: column absent from this row (or fixed)
            if a1 == 0.0 and a2 == 0.0:
                return
            j += 1
            a0, a1, a2 = a1, a2, 0.0
            continue
        if not has_out[j]:
            R_out[j, 0] = a0
            R_out[j, 1] = a1
            R_out[j, 2] = a2
            for k in range(d):
                z_out[j, k] = b_work[k]
            has_out[j] = True
            return
        r0 = R_out[j, 0]
        rho = math.hypot(r0, a0)
        c = r0 / rho
        s = a0 / rho
        r1 = R_out[j, 1]
        r2 = R_out[j, 2]
        R_out[j, 0] = rho
        R_out[j, 1] = c * r1 + s * a1
        R_out[j, 2] = c * r2 + s * a2
        n1 = c * a1 - s * r1
        n2 = c * a2 - s * r2
        for k in range(d):
            zk = z_out[j, k]
            z_out[j, k] = c * zk + s * b_work[k]
            b_work[k] = c * b_work[k] - s * zk
        j += 1
        a0, a1, a2 = n1, n2, 0.0


@njit(cache=True)
def banded_lstsq(lo, di, up, rhs, row_w, fixed, fixval, cidx, cval, cw, out):
    """Solve the banded least-squares problem described in the module docstring.

    Parameters
    ----------
    lo, di, up : array, shape (n,)
        Sub-, main and super-diagonal coefficients of the banded rows.
    rhs : array, shape (n, d)
        Right-hand sides of the banded rows.
    row_w : array, shape (n,)
        Row weights; 0 drops a row.
    fixed : bool array, shape (n,)
        Unknowns that are eliminated (hard constraints).
    fixval : array, shape (n, d)
        Their values (read only where ``fixed``).
    cidx : int array, shape (p,)
        Indices of soft constraints, sorted ascending.
    cval : array, shape (p, d)
        Their targets.
    cw : float
        Weight ``ω`` of every soft constraint row.
    out : array, shape (n, d)
        Receives the solution.

    Returns
    -------
    int
        0 on success, :data:`SINGULAR` if some unknown is not determined.
    """
    n = di.shape[0]
    d = rhs.shape[1]
    R = np.zeros((n, 3))
    z = np.zeros((n, d))
    has = np.zeros(n, dtype=np.bool_)
    b = np.empty(d)
    p = cidx.shape[0]
    kc = 0
    scale = 0.0
    for i in range(n):
        w = row_w[i]
        if w != 0.0:
            c_lo = w * lo[i] if i > 0 else 0.0
            c_di = w * di[i]
            c_up = w * up[i] if i < n - 1 else 0.0
            for k in range(d):
                b[k] = w * rhs[i, k]
            # Eliminated unknowns move to the right-hand side.
            if c_lo != 0.0 and fixed[i - 1]:
                for k in range(d):
                    b[k] -= c_lo * fixval[i - 1, k]
                c_lo = 0.0
            if fixed[i]:
                for k in range(d):
                    b[k] -= c_di * fixval[i, k]
                c_di = 0.0
            if c_up != 0.0 and fixed[i + 1]:
                for k in range(d):
                    b[k] -= c_up * fixval[i + 1, k]
                c_up = 0.0
            scale = max(scale, abs(c_lo), abs(c_di), abs(c_up))
            if i == 0:
                _push_row(R, z, has, i, c_di, c_up, 0.0, b, n)  # i == 0, typed int64
            else:
                _push_row(R, z, has, i - 1, c_lo, c_di, c_up, b, n)
        # Soft rows whose column has been reached (leading columns stay sorted).
        while kc < p and cidx[kc] <= i:
            for k in range(d):
                b[k] = cw * cval[kc, k]
            scale = max(scale, cw)
            _push_row(R, z, has, cidx[kc], cw, 0.0, 0.0, b, n)
            kc += 1
    return _back_substitute(R, has, fixed, fixval, z, 1e-13 * scale, out)


@njit(cache=True)
def _back_substitute(R, has, fixed, fixval, rhs, tol, out):
    """Solve ``R x = rhs`` (``R`` upper triangular of bandwidth 3, rows ``R[j] = (R_jj,
    R_j,j+1, R_j,j+2)``) for the free unknowns into ``out`` (n, d), with ``out[j] =
    fixval[j]`` at fixed ones. Returns 0, or :data:`SINGULAR` if a free unknown's pivot is
    missing or at most ``tol``."""
    n, d = out.shape
    for j in range(n - 1, -1, -1):
        if fixed[j]:
            for k in range(d):
                out[j, k] = fixval[j, k]
            continue
        if not has[j] or abs(R[j, 0]) <= tol:
            return SINGULAR
        for k in range(d):
            acc = rhs[j, k]
            if j + 1 < n:
                acc -= R[j, 1] * out[j + 1, k]
            if j + 2 < n:
                acc -= R[j, 2] * out[j + 2, k]
            out[j, k] = acc / R[j, 0]
    return 0


@njit(cache=True)
def banded_normal_solve(lo, di, up, row_w, fixed, g, out):
    """``z = (A_fᵀ A_f)⁻¹ g`` for the banded rows ``A`` (scaled by ``row_w``; the columns of
    ``fixed`` unknowns removed) — the adjoint of :func:`banded_lstsq` without soft rows.

    With ``x_f = (A_fᵀA_f)⁻¹ A_fᵀ (rhs_w − A_s x_s)`` (``rhs_w`` the rows' weighted right-hand
    sides), a function with gradient ``g`` (n, d) w.r.t. the free unknowns has gradient
    ``A z`` w.r.t. ``rhs_w``. Uses the same Givens
    factor ``R`` (``A_fᵀA_f = RᵀR``) and two banded triangular solves, O(n); ``out`` (n, d)
    is 0 at fixed unknowns. Returns 0 or :data:`SINGULAR`.
    """
    n = di.shape[0]
    d = g.shape[1]
    R = np.zeros((n, 3))
    none = np.zeros((n, 0))
    has = np.zeros(n, dtype=np.bool_)
    b = np.empty(0)
    scale = 0.0
    for i in range(n):
        w = row_w[i]
        if w == 0.0:
            continue
        c_lo = w * lo[i] if i > 0 and not fixed[i - 1] else 0.0
        c_di = w * di[i] if not fixed[i] else 0.0
        c_up = w * up[i] if i < n - 1 and not fixed[i + 1] else 0.0
        scale = max(scale, abs(c_lo), abs(c_di), abs(c_up))
        if i == 0:
            _push_row(R, none, has, i, c_di, c_up, 0.0, b, n)  # i == 0, typed int64
        else:
            _push_row(R, none, has, i - 1, c_lo, c_di, c_up, b, n)
    tol = 1e-13 * scale
    y = np.zeros((n, d))
    for j in range(n):  # Rᵀ y = g
        if fixed[j]:
            continue
        if not has[j] or abs(R[j, 0]) <= tol:
            return SINGULAR
        for k in range(d):
            acc = g[j, k]
            if j >= 1:
                acc -= R[j - 1, 1] * y[j - 1, k]
            if j >= 2:
                acc -= R[j - 2, 2] * y[j - 2, k]
            y[j, k] = acc / R[j, 0]
    # R z = y; y is 0 at the fixed unknowns, and so is z there
    return _back_substitute(R, has, fixed, y, y, tol, out)
