"""Rotation kernels: Arun's fit, minimal rotations between tangents, SLERP.

All kernels are compiled with numba and work for ``d = 2`` and ``d = 3`` (rotations are
``array, shape (d, d)``). Conventions:

* :func:`arun` returns the proper rotation ``R`` minimising ``Σ_j w_j ‖R a_j − b_j‖²``
  given the covariance ``H = Σ_j w_j a_j b_jᵀ`` (Arun, Huang & Blostein 1987, with the
  determinant correction that excludes reflections).
* :func:`minimal_rotation` is the rotation of smallest angle taking unit vector ``a`` to
  unit vector ``b`` (it turns only the plane spanned by ``a`` and ``b``).
* :func:`slerp` interpolates along the geodesic of SO(d): ``R0 exp(τ log(R0ᵀ R1))``. A
  linear blend of two rotation matrices is not a rotation, hence this.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from wamopt.so3 import log_axis_angle, rodrigues_into

__all__ = ["arun", "arun2", "arun_batch", "arun_work", "minimal_rotation", "slerp"]

#: Ratio σ₂/σ₁ of the covariance below which a 3-D fit is rank 1 (twist undetermined).
RANK1_TOL = 1e-6


@njit(cache=True)
def _sym_eig3(a_work, V_out, lam_out):
    """Eigen-decomposition of a symmetric 3×3 ``a_work`` (overwritten) by cyclic Jacobi.

    Writes eigenvectors (columns of ``V_out``) and eigenvalues ``lam_out``, sorted descending.
    """
    for i in range(3):
        for j in range(3):
            V_out[i, j] = 1.0 if i == j else 0.0
    for _ in range(50):
        off = a_work[0, 1] ** 2 + a_work[0, 2] ** 2 + a_work[1, 2] ** 2
        if off <= 1e-30 * (a_work[0, 0] ** 2 + a_work[1, 1] ** 2 + a_work[2, 2] ** 2) or off == 0.0:
            break
        for p in range(2):
            for q in range(p + 1, 3):
                apq = a_work[p, q]
                if apq == 0.0:
                    continue
                theta = (a_work[q, q] - a_work[p, p]) / (2.0 * apq)
                t = (1.0 if theta >= 0 else -1.0) / (abs(theta) + math.sqrt(theta * theta + 1.0))
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for k in range(3):
                    akp = a_work[k, p]
                    akq = a_work[k, q]
                    a_work[k, p] = c * akp - s * akq
                    a_work[k, q] = s * akp + c * akq
                for k in range(3):
                    apk = a_work[p, k]
                    aqk = a_work[q, k]
                    a_work[p, k] = c * apk - s * aqk
                    a_work[q, k] = s * apk + c * aqk
                for k in range(3):
                    vkp = V_out[k, p]
                    vkq = V_out[k, q]
                    V_out[k, p] = c * vkp - s * vkq
                    V_out[k, q] = s * vkp + c * vkq
    for i in range(3):
        lam_out[i] = a_work[i, i]
    for i in range(1, 3):
        j = i
        while j > 0 and lam_out[j] > lam_out[j - 1]:
            lam_out[j], lam_out[j - 1] = lam_out[j - 1], lam_out[j]
            for k in range(3):
                V_out[k, j], V_out[k, j - 1] = V_out[k, j - 1], V_out[k, j]
            j -= 1


@njit(cache=True)
def arun_work():
    """Scratch space for :func:`arun` (allocate once per batch, not per fit)."""
    return np.empty((3, 3, 3)), np.empty(3)


@njit(cache=True)
def arun2(H, R_out):
    """:func:`arun` in 2-D, in closed form: the angle ``atan2(H₀₁ − H₁₀, H₀₀ + H₁₁)``;
    returns 1, or 0 (and the identity) when ``H`` is zero. A kernel of its own so that a
    caller that only fits 2-D rotations (besides 3-D ones in closed form) does not compile
    the 3-D fit."""
    y = H[0, 1] - H[1, 0]
    x = H[0, 0] + H[1, 1]
    if x == 0.0 and y == 0.0:
        R_out[0, 0] = 1.0
        R_out[0, 1] = 0.0
        R_out[1, 0] = 0.0
        R_out[1, 1] = 1.0
        return 0.0
    th = math.atan2(y, x)
    c = math.cos(th)
    s = math.sin(th)
    R_out[0, 0] = c
    R_out[0, 1] = -s
    R_out[1, 0] = s
    R_out[1, 1] = c
    return 1.0


@njit(cache=True)
def arun(H, R_out, work, lam_work):  # noqa: C901 - a compiled kernel (pyproject.toml, [tool.ruff.lint.mccabe])
    """Proper rotation ``R_out`` (written in place) maximising ``tr(R_out H)``.

    Parameters
    ----------
    H : array, shape (d, d)
        Covariance ``Σ_j w_j a_j b_jᵀ`` of source vectors ``a_j`` and targets ``b_j``.
    R_out : array, shape (d, d)
        Output.
    work, lam_work : arrays
        Scratch from :func:`arun_work`.

    Returns
    -------
    float
        A conditioning measure: ``σ₂/σ₁`` of ``H`` in 3-D (below :data:`RANK1_TOL` the fit
        cannot determine the twist about the single spanned direction), ``1`` or ``0`` in 2-D
        (0 when ``H`` is zero).
    """
    if H.shape[0] == 2:
        return arun2(H, R_out)
    # 3-D: H = U Σ Vᵀ from the eigen-decomposition of HᵀH; R = V diag(1, 1, det V) Uᵀ with
    # u₃ = u₁ × u₂ so that det U = +1 (this also covers rank-2 H, the 1-ring of a path).
    A = work[0]
    V = work[1]
    U = work[2]
    for i in range(3):
        for j in range(3):
            A[i, j] = H[0, i] * H[0, j] + H[1, i] * H[1, j] + H[2, i] * H[2, j]
    _sym_eig3(A, V, lam_work)
    s1 = math.sqrt(max(lam_work[0], 0.0))
    s2 = math.sqrt(max(lam_work[1], 0.0))
    if s1 == 0.0:
        for i in range(3):
            for j in range(3):
                R_out[i, j] = 1.0 if i == j else 0.0
        return 0.0
    for i in range(3):
        U[i, 0] = H[i, 0] * V[0, 0] + H[i, 1] * V[1, 0] + H[i, 2] * V[2, 0]
    nrm = math.sqrt(U[0, 0] ** 2 + U[1, 0] ** 2 + U[2, 0] ** 2)
    for i in range(3):
        U[i, 0] /= nrm
    for i in range(3):
        U[i, 1] = H[i, 0] * V[0, 1] + H[i, 1] * V[1, 1] + H[i, 2] * V[2, 1]
    # Re-orthogonalise u₂ against u₁ (it may be tiny when H is nearly rank 1).
    dot = U[0, 0] * U[0, 1] + U[1, 0] * U[1, 1] + U[2, 0] * U[2, 1]
    for i in range(3):
        U[i, 1] -= dot * U[i, 0]
    nrm = math.sqrt(U[0, 1] ** 2 + U[1, 1] ** 2 + U[2, 1] ** 2)
    if nrm <= 1e-300:
        # Rank 1: any unit vector ⊥ u₁ will do; the caller is told through the ratio 0.
        k = 0 if abs(U[0, 0]) < 0.9 else 1
        dot = U[k, 0]
        for i in range(3):
            U[i, 1] = (1.0 if i == k else 0.0) - dot * U[i, 0]
        nrm = math.sqrt(U[0, 1] ** 2 + U[1, 1] ** 2 + U[2, 1] ** 2)
        s2 = 0.0
    for i in range(3):
        U[i, 1] /= nrm
    # Second Gram–Schmidt pass ("twice is enough"): when H v₂ is nearly parallel to u₁ the
    # first pass leaves a vector dominated by rounding, and only a second one makes it ⊥ u₁.
    dot = U[0, 0] * U[0, 1] + U[1, 0] * U[1, 1] + U[2, 0] * U[2, 1]
    for i in range(3):
        U[i, 1] -= dot * U[i, 0]
    nrm = math.sqrt(U[0, 1] ** 2 + U[1, 1] ** 2 + U[2, 1] ** 2)
    for i in range(3):
        U[i, 1] /= nrm
    U[0, 2] = U[1, 0] * U[2, 1] - U[2, 0] * U[1, 1]
    U[1, 2] = U[2, 0] * U[0, 1] - U[0, 0] * U[2, 1]
    U[2, 2] = U[0, 0] * U[1, 1] - U[1, 0] * U[0, 1]
    detv = (
        V[0, 0] * (V[1, 1] * V[2, 2] - V[1, 2] * V[2, 1])
        - V[0, 1] * (V[1, 0] * V[2, 2] - V[1, 2] * V[2, 0])
        + V[0, 2] * (V[1, 0] * V[2, 1] - V[1, 1] * V[2, 0])
    )
    sgn = 1.0 if detv >= 0 else -1.0
    for i in range(3):
        for j in range(3):
            R_out[i, j] = V[i, 0] * U[j, 0] + V[i, 1] * U[j, 1] + sgn * V[i, 2] * U[j, 2]
    return s2 / s1


@njit(cache=True)
def matmul_into(A, B, out):
    """``out = A @ B`` for small square matrices, without BLAS or allocation."""
    d = A.shape[0]
    for i in range(d):
        for j in range(d):
            acc = 0.0
            for k in range(d):
                acc += A[i, k] * B[k, j]
            out[i, j] = acc


@njit(cache=True)
def tmatmul_into(A, B, out):
    """``out = Aᵀ @ B`` for small square matrices."""
    d = A.shape[0]
    for i in range(d):
        for j in range(d):
            acc = 0.0
            for k in range(d):
                acc += A[k, i] * B[k, j]
            out[i, j] = acc


@njit(cache=True)
def arun_batch(H, R_out, cond_out):
    """:func:`arun` for a stack ``H``, shape (m, d, d); writes ``R_out`` and ``cond_out`` (m,)."""
    work, lam = arun_work()
    for k in range(H.shape[0]):
        cond_out[k] = arun(H[k], R_out[k], work, lam)


@njit(cache=True)
def minimal_rotation(a, b, R_out):
    """Smallest rotation taking unit vector ``a`` to unit vector ``b`` (written into ``R_out``).

    ``R_out = I − (a + b)(a + b)ᵀ/(1 + a·b) + 2 b aᵀ`` — the product of two reflections, valid
    in any dimension. For ``b ≈ −a`` the half-turn about an axis ⊥ ``a`` is returned.
    """
    d = a.shape[0]
    c = 0.0
    for i in range(d):
        c += a[i] * b[i]
    if c > -1.0 + 1e-12:
        f = 1.0 / (1.0 + c)
        for i in range(d):
            for j in range(d):
                R_out[i, j] = (
                    (1.0 if i == j else 0.0) - f * (a[i] + b[i]) * (a[j] + b[j]) + 2.0 * b[i] * a[j]
                )
        return
    if d == 2:
        R_out[0, 0] = -1.0
        R_out[0, 1] = 0.0
        R_out[1, 0] = 0.0
        R_out[1, 1] = -1.0
        return
    # Half turn about a unit u ⊥ a: R = 2uuᵀ − I.
    k = 0
    for i in range(d):
        if abs(a[i]) < abs(a[k]):
            k = i
    u = np.zeros(d)
    u[k] = 1.0
    for i in range(d):
        u[i] -= a[k] * a[i]
    nrm = math.sqrt((u * u).sum())
    for i in range(d):
        u[i] /= nrm
    for i in range(d):
        for j in range(d):
            R_out[i, j] = 2.0 * u[i] * u[j] - (1.0 if i == j else 0.0)


@njit(cache=True)
def log_rotation(Rr, axis_out):
    """Axis (written into ``axis_out``, unit) and angle ∈ [0, π] of a rotation ``Rr``
    (:func:`wamopt.so3.log_axis_angle`). In 2-D ``axis_out`` is unused and the signed angle is
    returned."""
    if Rr.shape[0] == 2:
        return math.atan2(Rr[1, 0], Rr[0, 0])
    return log_axis_angle(Rr, axis_out)


@njit(cache=True)
def exp_rotation(axis, th, out):
    """Rotation of angle ``th`` about unit ``axis`` (Rodrigues); 2-D: angle ``th``."""
    d = out.shape[0]
    c = math.cos(th)
    s = math.sin(th)
    if d == 2:
        out[0, 0] = c
        out[0, 1] = -s
        out[1, 0] = s
        out[1, 1] = c
        return
    rodrigues_into(axis[0], axis[1], axis[2], c, s, out)


@njit(cache=True)
def slerp(R0, R1, tau, out):
    """Geodesic interpolation ``R0 exp(τ log(R0ᵀ R1))`` written into ``out``."""
    d = R0.shape[0]
    Rr = np.empty((d, d))
    tmatmul_into(R0, R1, Rr)
    axis = np.zeros(3)
    th = log_rotation(Rr, axis)
    E = np.empty((d, d))
    exp_rotation(axis, tau * th, E)
    matmul_into(R0, E, out)
