"""The exact Jacobian of the multiresolution deformation w.r.t. the support points.

In the optimiser's setting (§4.2) every support point is a hard constraint, so the
adaption returns ``P̂ = Y`` — every Table 1 iterate is ``Y``, whatever the iteration count
(fixed ``u`` or the adaptive default, which then takes one round), so there is no count to
differentiate through — and the deformed path is

    X(Y) = reconstruct(Y, R̂(Y), ŝ(Y), T̂(Y))        (§3.5, Eqs. (14)–(18)).

:meth:`MultiresPlan.support_weights` is ``∂X/∂Y`` for *frozen* ``R̂, ŝ, T̂``; this module
adds how they move with ``Y``. Rotation perturbations are world-frame vectors ``ξ``,
``R → exp([ξ]×) R``, and ``M(u, v) = I − (u + v)(u + v)ᵀ/(1 + u·v) + 2 v uᵀ`` is the
minimal rotation taking unit ``u`` to unit ``v``.

* A well-determined 1-ring fit (the rotation of Eq. (8)) satisfies the optimality condition
  ``F = Σ_j w_j r_j × b_j = 0`` with ``r_j = R̂_k a_j`` (``a_j``, ``b_j`` the original and new
  ring edges). The implicit function theorem gives
  ``A ξ_k = −Σ_j w_j r_j × db_j`` with ``A = Σ_j w_j (r_j b_jᵀ − (r_j·b_j) I)``.
* A rank-deficient ring takes a neighbour's rotation and corrects its tangent,
  ``R̂_k = M(R̂_j t'_k, t̂_k) R̂_j``; a coarse edge that is one fine edge re-aligns
  ``R̂_k ← M(R̂_k e, ê) R̂_k``. Both differentiate through ``M``.
* ``T̂`` (Eqs. (11)–(12)) and ``ŝ`` (Eq. (13)) are normalised differences of ``Y``.
* The reconstruction is linear in its boundary values (the C¹ handles of Eq. (18)) and in
  the rotated Laplacian coordinates ``R_i δ_i``, with ``R_i = exp(τ_i ψ) R̂_k`` the SLERP,
  ``ψ = log(R̂_{k+1} R̂_kᵀ)``. With ``J_l`` the left Jacobian of SO(3),
  ``ξ_i = exp(τ_i ψ) ξ_k + τ_i J_l(τ_i ψ) J_l(ψ)⁻¹ (ξ_{k+1} − exp(ψ) ξ_k)``.

Each segment's response to its 12 (21 with scaling) local parameters is one linear segment
solve with that many right-hand sides, so the whole Jacobian costs O(n). The c2 join is one
global solve, linear in ``Y`` and in the rotated coordinates: its Jacobian (dense, every
support point moves every sample) is one solve with ``9m`` right-hand sides, O(n m); its
VJP one adjoint solve, O(n). Branch changes
(a ring becoming rank-deficient, a tangent reversal) are not differentiable; the
derivative is that of the branch taken at ``Y``.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp
from numba import njit

from wamopt.deformation._multires_kernels import (
    JOIN_C1,
    JOIN_C2,
    RING_FIT,
    TANGENT_ONLY,
    align_unit_edges,
    c2_closed_form,
    fix_degenerate,
    join_rows,
    join_scale,
    mean_stretch,
    mean_stretch_edges,
    segment_banded,
    segment_closed_form,
    slerp_apply,
    stretch,
)
from wamopt.deformation.banded import banded_lstsq, banded_normal_solve
from wamopt.deformation.geometry import tangents
from wamopt.deformation.multires import MultiresPlan
from wamopt.deformation.rings import ring_rotations
from wamopt.deformation.rotations import log_rotation, matmul_into, minimal_rotation
from wamopt.errors import InputError
from wamopt.jit import await_background
from wamopt.so3 import rodrigues_into, skew_into

__all__ = ["multires_jacobian", "multires_jacobian_dense", "multires_vjp"]

#: Most support points one rotation depends on (its ring, a neighbour's ring, its tangent).
_G = 8
#: Most support points one segment depends on.
_U = 32

# The helpers of the c2 kernel's deep call tree are inlined into it (numba's
# ``inline="always"``, no change in the arithmetic): as kernels of their own, each would be a
# code library that its caller links in and LLVM optimises and compiles to machine code once
# more, level by level: about a fifth of this kernel's first-run compile time.


@njit(cache=True, inline="always")
def _segment_work(scale):
    """A segment's number of local parameters ``NP`` (12: its end points' positions and
    rotations, 3 each; 21 with scaling, which adds the tangents and stretches) and its
    scratch: the support indices ``U (_U,)`` it depends on and the parameters' derivatives
    ``D (NP, _U, 3)`` with respect to them."""
    NP = 21 if scale else 12
    return NP, np.empty(_U, dtype=np.int64), np.zeros((NP, _U, 3))


@njit(cache=True)
def _cross_into(a, b, out):
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@njit(cache=True)
def _minimal_rotation_jacobians(u, v, M, Ju_out, Jv_out):
    """``ξ = Ju du + Jv dv`` for ``M(u, v)`` and tangent ``du ⊥ u``, ``dv ⊥ v``."""
    c = u[0] * v[0] + u[1] * v[1] + u[2] * v[2]
    f = 1.0 / (1.0 + c)
    s = u + v
    dM = np.empty((3, 3))
    for which in range(2):
        base = u if which == 0 else v
        other = v if which == 0 else u
        J = Ju_out if which == 0 else Jv_out
        for col in range(3):
            dx = -base[col] * base
            dx[col] += 1.0  # the tangent direction (I − xxᵀ) e_col
            dc = dx[0] * other[0] + dx[1] * other[1] + dx[2] * other[2]
            for i in range(3):
                for j in range(3):
                    val = -f * (dx[i] * s[j] + s[i] * dx[j]) + f * f * s[i] * s[j] * dc
                    val += 2.0 * (v[i] * dx[j] if which == 0 else dx[i] * u[j])
                    dM[i, j] = val
            W = dM @ np.ascontiguousarray(M.T)
            J[0, col] = 0.5 * (W[2, 1] - W[1, 2])
            J[1, col] = 0.5 * (W[0, 2] - W[2, 0])
            J[2, col] = 0.5 * (W[1, 0] - W[0, 1])


@njit(cache=True)
def _add_block(idx_out, blk_out, k, j, B):
    """``blk_out[k, slot(j)] += B`` in a per-row sparse block list (``idx_out`` −1 = free slot)."""
    for q in range(idx_out.shape[1]):
        if idx_out[k, q] == j or idx_out[k, q] < 0:
            idx_out[k, q] = j
            for a in range(B.shape[0]):  # element loops: array `+=` compiles shape checks
                for b in range(B.shape[1]):
                    blk_out[k, q, a, b] += B[a, b]
            return
    raise RuntimeError("multires_jacobian: block list overflow")


@njit(cache=True)
def _unit_jacobian(x, out):
    """``∂(x/‖x‖)/∂x = (I − x̂x̂ᵀ)/‖x‖`` into ``out``; returns ``x̂``."""
    nrm = math.sqrt(x[0] ** 2 + x[1] ** 2 + x[2] ** 2)
    xh = x / nrm
    for i in range(3):
        for j in range(3):
            out[i, j] = ((1.0 if i == j else 0.0) - xh[i] * xh[j]) / nrm
    return xh


@njit(cache=True, inline="always")
def _tangent_jacobians(Y, T, tidx_out, tblk_out):
    """``dt̂_k = Σ_q tblk[k, q] dY_{tidx[k, q]}`` for the tangents of Eqs. (11)–(12)
    (:func:`wamopt.deformation.geometry.tangents`, including its reversal fallback)."""
    m = Y.shape[0]
    N = np.empty((3, 3))
    Pt = np.empty((3, 3))
    for k in range(m):
        s = np.zeros(3)
        ein = Y[k] - Y[k - 1] if k > 0 else np.zeros(3)
        eout = Y[k + 1] - Y[k] if k < m - 1 else np.zeros(3)
        nin = math.sqrt(ein @ ein)
        nout = math.sqrt(eout @ eout)
        if nin > 0.0:
            s += ein / nin
        if nout > 0.0:
            s += eout / nout
        if math.sqrt(s @ s) < 1e-12:  # reversal: the outgoing (last: incoming) edge alone
            j = k if k < m - 1 else k - 1
            _unit_jacobian(Y[j + 1] - Y[j], N)
            _add_block(tidx_out, tblk_out, k, j + 1, N)
            _add_block(tidx_out, tblk_out, k, j, -N)
            continue
        _unit_jacobian(s, Pt)
        if nin > 0.0:
            _unit_jacobian(ein, N)
            B = Pt @ N
            _add_block(tidx_out, tblk_out, k, k, B)
            _add_block(tidx_out, tblk_out, k, k - 1, -B)
        if nout > 0.0:
            _unit_jacobian(eout, N)
            B = Pt @ N
            _add_block(tidx_out, tblk_out, k, k + 1, B)
            _add_block(tidx_out, tblk_out, k, k, -B)


@njit(cache=True, inline="always")
def _rotation_jacobians(P, S, Pc, Y, w, Tc, ring, That, R, gidx_out, gblk_out, tidx, tblk):  # noqa: C901 - a compiled kernel (pyproject.toml, [tool.ruff.lint.mccabe])
    """Adaption rotations ``R̂`` (m, 3, 3) at ``P̂ = Y`` and their derivatives,
    ``ξ_k = Σ_q gblk[k, q] dY_{gidx[k, q]}`` (module docstring). ``ring`` selects the
    1-ring fits ("arun"/"arap", weights ``w``) over the tangent rotations ("tangent")."""
    m = Y.shape[0]
    cond = np.zeros(m)
    origin = np.full(m, TANGENT_ONLY, dtype=np.int64)
    if ring:
        ring_rotations(Pc, Y, w, R, cond)
        fix_degenerate(R, cond, Tc, That, origin)
    else:
        for k in range(m):
            minimal_rotation(Tc[k], That[k], R[k])
    Ju = np.empty((3, 3))
    Jv = np.empty((3, 3))
    K = np.empty((3, 3))
    M = np.empty((3, 3))
    for k in range(m):  # well-determined ring fits: the implicit function theorem
        if origin[k] != RING_FIT:
            continue
        A = np.zeros((3, 3))
        for j in (k - 1, k + 1):
            wj = w[min(j, k)]
            a = Pc[j] - Pc[k]
            b = Y[j] - Y[k]
            r = R[k] @ a
            rb = r @ b
            for p in range(3):
                for q in range(3):
                    A[p, q] += wj * (r[p] * b[q] - (rb if p == q else 0.0))
        Ainv = np.linalg.inv(A)
        for j in (k - 1, k + 1):
            r = R[k] @ (Pc[j] - Pc[k])
            skew_into(r, K)
            B = -w[min(j, k)] * (Ainv @ K)
            _add_block(gidx_out, gblk_out, k, j, B)
            _add_block(gidx_out, gblk_out, k, k, -B)
    for k in range(m):  # fallbacks: a neighbour's rotation, or the tangent alone
        if origin[k] == RING_FIT:
            continue
        j = origin[k]
        if j == TANGENT_ONLY:
            u = Tc[k].copy()
        else:
            u = R[j] @ Tc[k]
            u /= math.sqrt(u @ u)
        minimal_rotation(u, That[k], M)
        _minimal_rotation_jacobians(u, That[k], M, Ju, Jv)
        if j != TANGENT_ONLY:
            skew_into(u, K)
            C = M - Ju @ K  # d(R̂_j t'_k) = ξ_j × u
            for q in range(gidx_out.shape[1]):
                if gidx_out[j, q] >= 0:
                    _add_block(gidx_out, gblk_out, k, gidx_out[j, q], C @ gblk_out[j, q])
        for q in range(tidx.shape[1]):
            if tidx[k, q] >= 0:
                _add_block(gidx_out, gblk_out, k, tidx[k, q], Jv @ tblk[k, q])
    Rfix = R.copy()
    side = np.empty(m, dtype=np.int64)
    align_unit_edges(R, Y, P, S, side)
    N = np.empty((3, 3))
    for k in range(m):  # unit coarse edges: R̂_k ← M(R̂_k e, ê) R̂_k
        j = side[k]
        if j < 0:
            continue
        u = Rfix[k] @ (P[S[j]] - P[S[k]])
        u /= math.sqrt(u @ u)
        v = _unit_jacobian(Y[j] - Y[k], N)
        minimal_rotation(u, v, M)
        _minimal_rotation_jacobians(u, v, M, Ju, Jv)
        skew_into(u, K)
        C = M - Ju @ K
        for q in range(gidx_out.shape[1]):
            if gidx_out[k, q] >= 0:
                G = C @ gblk_out[k, q]
                for a in range(3):  # element loops: a slice assignment compiles shape checks
                    for b in range(3):
                        gblk_out[k, q, a, b] = G[a, b]
        B = Jv @ N
        _add_block(gidx_out, gblk_out, k, j, B)
        _add_block(gidx_out, gblk_out, k, k, -B)


@njit(cache=True, inline="always")
def _left_jacobian_into(x, inverse, out):
    """``J_l(x)`` of SO(3), or its inverse, for a rotation vector ``x`` (3,):
    ``I + c₁ [x]× + c₂ [x]×²`` with ``[x]×² = x xᵀ − ‖x‖² I``."""
    th2 = x[0] ** 2 + x[1] ** 2 + x[2] ** 2
    th = math.sqrt(th2)
    if inverse:
        c1 = -0.5
        if th < 1e-4:
            c2 = 1.0 / 12.0 + th2 / 720.0
        else:
            c2 = 1.0 / th2 - (1.0 + math.cos(th)) / (2.0 * th * math.sin(th))
    elif th < 1e-4:
        c1 = 0.5 - th2 / 24.0
        c2 = 1.0 / 6.0 - th2 / 120.0
    else:
        c1 = (1.0 - math.cos(th)) / th2
        c2 = (th - math.sin(th)) / (th2 * th)
    for i in range(3):
        for j in range(3):
            out[i, j] = c2 * x[i] * x[j] + ((1.0 - c2 * th2) if i == j else 0.0)
    out[0, 1] -= c1 * x[2]
    out[0, 2] += c1 * x[1]
    out[1, 0] += c1 * x[2]
    out[1, 2] -= c1 * x[0]
    out[2, 0] -= c1 * x[1]
    out[2, 1] += c1 * x[0]


@njit(cache=True)
def _handle_jvp(sigma, t, sbar, dbase, dsigma, dt, dsbar, out):
    """Derivative of :func:`wamopt.deformation._multires_kernels.handle`,
    ``p̂ + σ + (s̄ − 1)(σ·t) t``."""
    st = sigma @ t
    dst = dsigma @ t + sigma @ dt
    for r in range(3):
        out[r] = dbase[r] + dsigma[r] + dsbar * st * t[r] + (sbar - 1.0) * (dst * t[r] + st * dt[r])


@njit(cache=True)
def _slot(U_out, nU, j):
    """Position of support point ``j`` in the list ``U_out[:nU]`` (appended if new)."""
    for u in range(nU):
        if U_out[u] == j:
            return u, nU
    if nU == U_out.shape[0]:
        raise RuntimeError("multires_jacobian: segment support list overflow")
    U_out[nU] = j
    return nU, nU + 1


@njit(cache=True, inline="always")
def _segment_parameters(P, S, Y, R, That, ec, k, scale, gidx, gblk, tidx, tblk, U_out, D_out):  # noqa: C901 - a compiled kernel (pyproject.toml, [tool.ruff.lint.mccabe])
    """The local parameters θ of segment ``k`` and ``D_out = ∂θ/∂Y`` over the support points
    ``U_out``: θ = (p̂_k, p̂_{k+1}, ξ_k, ξ_{k+1}[, t̂_k, t̂_{k+1}, s̄_k, s̄_{k+1}, ŝ_k]).
    Returns ``len(U)``."""
    nU = np.int64(0)  # not the literal 0: one specialisation of _slot
    D_out[:] = 0.0
    m1 = Y.shape[0] - 1
    for c in range(2):  # p̂_k, p̂_{k+1}
        u, nU = _slot(U_out, nU, k + c)
        for r in range(3):
            D_out[3 * c + r, u, r] = 1.0
    for c in range(2):  # ξ_k, ξ_{k+1}
        for q in range(gidx.shape[1]):
            j = gidx[k + c, q]
            if j >= 0:
                u, nU = _slot(U_out, nU, j)
                for a in range(3):  # element loops: array `+=` compiles shape checks
                    for b in range(3):
                        D_out[6 + 3 * c + a, u, b] += gblk[k + c, q, a, b]
    if scale:
        for c in range(2):  # t̂_k, t̂_{k+1}
            for q in range(tidx.shape[1]):
                j = tidx[k + c, q]
                if j >= 0:
                    u, nU = _slot(U_out, nU, j)
                    for a in range(3):
                        for b in range(3):
                            D_out[12 + 3 * c + a, u, b] += tblk[k + c, q, a, b]
        for p in range(3):  # s̄_k, s̄_{k+1} (mean stretch), ŝ_k
            if p < 2:
                e1, e2 = mean_stretch_edges(m1, k + p)
            else:
                e1, e2 = k, k
            for e in (e1, e2):
                x = Y[e + 1] - Y[e]
                g = 0.5 * x / (math.sqrt(x @ x) * ec[e])
                u, nU = _slot(U_out, nU, e + 1)
                for b in range(3):
                    D_out[18 + p, u, b] += g[b]
                u, nU = _slot(U_out, nU, e)
                for b in range(3):
                    D_out[18 + p, u, b] -= g[b]
    return nU


@njit(cache=True, inline="always")
def _coordinate_response(delta, tau, S, R, shat, k, scale, join, dDs_out):
    """Rows ``join_rows`` of ``dDs_out`` (·, 3·NP): the rotated Laplacian coordinates of
    segment ``k`` (:func:`~wamopt.deformation.multires.rotated_coordinates`) differentiated
    w.r.t. its local parameters ``ξ_k, ξ_{k+1}`` (6 … 11) and stretch (c1: ``ŝ_k``, 20;
    c2: ``s̄_k, s̄_{k+1}``, 18 and 19), with the SLERP's ``R_i = exp(τ_i ψ) R̂_k`` and
    ``ξ_i = exp(τ_i ψ) ξ_k + τ_i J_l(τ_i ψ) J_l(ψ)⁻¹ (ξ_{k+1} − exp(ψ) ξ_k)`` (module
    docstring); ``dR_i δ_i = ξ_i × R_i δ_i``. Row ``i`` is sample ``S[k] + i``."""
    a = S[k]
    Rr = np.ascontiguousarray(R[k].T) @ R[k + 1]
    axis = np.zeros(3)
    th = log_rotation(Rr, axis)
    wax = R[k] @ axis
    psi = th * wax
    Mk = R[k + 1] @ np.ascontiguousarray(R[k].T)
    Jinv = np.empty((3, 3))
    _left_jacobian_into(psi, True, Jinv)
    Jl = np.empty((3, 3))
    E = np.empty((3, 3))
    Bm = np.empty((3, 3))
    BM = np.empty((3, 3))
    v = np.empty(3)
    xi = np.empty(3)
    w = np.empty(3)
    phiw = np.empty(3)
    i0, i1 = join_rows(S, k, join)
    for i in range(i0, i1):
        ti = tau[a + i] if a + i < S[k + 1] else 1.0
        f = join_scale(shat, k, ti, scale, join)
        phi = ti * th
        slerp_apply(R[k], axis, phi, delta[a + i], v)
        for r in range(3):
            phiw[r] = phi * wax[r]
        _left_jacobian_into(phiw, False, Jl)
        rodrigues_into(wax[0], wax[1], wax[2], math.cos(phi), math.sin(phi), E)
        matmul_into(Jl, Jinv, Bm)
        Bm *= ti
        matmul_into(Bm, Mk, BM)
        Am = E
        Am -= BM
        for c in range(3):
            for which in range(2):
                for r in range(3):
                    xi[r] = Am[r, c] if which == 0 else Bm[r, c]
                _cross_into(xi, v, w)
                p = 6 + 3 * which + c
                for r in range(3):
                    dDs_out[i, 3 * p + r] = f * w[r]
        if scale and join == JOIN_C1:
            for r in range(3):
                dDs_out[i, 3 * 20 + r] = v[r]
        elif scale:
            for r in range(3):
                dDs_out[i, 3 * 18 + r] = (1.0 - ti) * v[r]
                dDs_out[i, 3 * 19 + r] = ti * v[r]


@njit(cache=True)
def _segment_response(
    P, S, delta, tau, Y, R, That, shat, k, scale, uniform, lo, di, up, dX_out, dDs_out, work
):
    """``dX_out[:ℓ + 1]`` (·, 3·NP): segment ``k``'s samples ``a … b`` differentiated w.r.t. each
    of its ``NP`` local parameters (column ``3p + c``: coordinate ``c``, parameter ``p``);
    ``dDs_out`` and ``work`` are scratch of the same shape."""
    a = S[k]
    b = S[k + 1]
    ell = b - a
    NP = dX_out.shape[1] // 3
    dX_out[: ell + 1] = 0.0
    for c in range(3):
        dX_out[0, 3 * c + c] = 1.0
        dX_out[ell, 3 * (3 + c) + c] = 1.0
    sa = mean_stretch(shat, k) if scale else 1.0
    sb = mean_stretch(shat, k + 1) if scale else 1.0
    sig_a = R[k] @ (P[a + 1] - P[a])
    sig_b = R[k + 1] @ (P[b - 1] - P[b])
    dbase = np.zeros(3)
    dsig = np.zeros(3)
    dt = np.zeros(3)
    e = np.zeros(3)
    hp = np.empty(3)
    hm = np.empty(3)
    for p in range(NP):
        # the two C¹ handles (Eq. (18)); parameter p moves at most one of them
        for side in range(2):
            sig = sig_a if side == 0 else sig_b
            sbar = sa if side == 0 else sb
            t = That[k + side]
            dbase[:] = 0.0
            dsig[:] = 0.0
            dt[:] = 0.0
            ds = 0.0
            if p // 3 == side:
                dbase[p % 3] = 1.0
            elif p // 3 == 2 + side:
                e[:] = 0.0
                e[p % 3] = 1.0
                _cross_into(e, sig, dsig)
            elif p // 3 == 4 + side:  # only with scaling (NP = 21)
                dt[p % 3] = 1.0
            elif p == 18 + side:
                ds = 1.0
            _handle_jvp(sig, t, sbar, dbase, dsig, dt, ds, hp if side == 0 else hm)
        for r in range(3):
            if ell == 2:
                dX_out[1, 3 * p + r] = 0.5 * (hp[r] + hm[r])
            elif ell >= 3:
                dX_out[1, 3 * p + r] = hp[r]
                dX_out[ell - 1, 3 * p + r] = hm[r]
    if ell < 4:
        return 0
    dDs_out[: ell + 1] = 0.0
    _coordinate_response(delta, tau, S, R, shat, k, scale, JOIN_C1, dDs_out)
    if uniform:
        segment_closed_form(dX_out, dDs_out, 0, ell)
        return 0
    seg = work[: ell + 1]
    rc = segment_banded(
        lo[a : b + 1],
        di[a : b + 1],
        up[a : b + 1],
        dDs_out[: ell + 1],
        dX_out[: ell + 1],
        0,
        ell,
        seg,
    )
    for i in range(2, ell - 1):
        dX_out[i] = seg[i]
    return rc


@njit(cache=True, inline="always")
def _adaption_jacobians(P, S, Pc, Y, w, Tc, ec, ring):
    """``T̂, ŝ, R̂`` at ``P̂ = Y`` and the block lists of ``dT̂`` and ``ξ`` w.r.t. ``Y``."""
    m = S.shape[0]
    # with every support point fixed, P̂ = Y: the adaption's T̂ and ŝ are those of Y
    That = np.empty((m, 3))
    tangents(Y, That)
    shat = np.empty(m - 1)
    stretch(Y, ec, shat)
    R = np.empty((m, 3, 3))
    gidx = np.full((m, _G), -1, dtype=np.int64)
    gblk = np.zeros((m, _G, 3, 3))
    tidx = np.full((m, 3), -1, dtype=np.int64)
    tblk = np.zeros((m, 3, 3, 3))
    _tangent_jacobians(Y, That, tidx, tblk)
    _rotation_jacobians(P, S, Pc, Y, w, Tc, ring, That, R, gidx, gblk, tidx, tblk)
    return That, shat, R, gidx, gblk, tidx, tblk


@njit(cache=True)
def _c2_kernel(  # noqa: C901 - a compiled kernel (pyproject.toml, [tool.ruff.lint.mccabe])
    P, S, delta, tau, Pc, Y, w, Tc, ec, ring, scale, lo, di, up, row_w, on_support, gX
):
    """The right-hand sides ``rhs`` (n, 9m) of the c2 join's Jacobian — the ``9m`` columns of
    ``∂D̃/∂Y``, column ``3m c + col`` for coordinate ``c`` — or, if ``gX`` (n, 3) is not
    empty, ``Jᵀ gX`` (3m,) by one adjoint solve. Returns ``(rhs, JᵀgX, rc)``.

    The c2 solve is linear in the support positions and in the rotated coordinates
    ``D̃``: ``dX = G(dD̃, dY)``. The Jacobian pushes these columns (and the unit support
    moves) through one multi-column solve, O(n m), which :func:`_c2_solve` runs; the VJP
    applies ``Gᵀ`` to ``gX`` (:func:`~wamopt.deformation.banded.banded_normal_solve`), O(n).
    """
    n = P.shape[0]
    m = S.shape[0]
    vjp = gX.shape[0] > 0
    That, shat, R, gidx, gblk, tidx, tblk = _adaption_jacobians(P, S, Pc, Y, w, Tc, ec, ring)
    NP, U, D = _segment_work(scale)
    longest = 1
    for k in range(m - 1):
        longest = max(longest, S[k + 1] - S[k] + 1)
    dDs = np.zeros((longest, 3 * NP))
    m3 = 3 * m
    gY = np.zeros(3 * m)
    lam = np.zeros((n, 3))
    rc = 0
    if vjp:
        # x_f = M⁻¹ A_fᵀ (D̃ − A_s Y): ∂/∂D̃ = A_f M⁻¹ g_f = λ, ∂/∂Y_k = g_{S_k} − (A_sᵀ λ)_k
        g = gX.copy()
        for k in range(m):
            g[S[k]] = 0.0
        z = np.empty((n, 3))
        rc = banded_normal_solve(lo, di, up, row_w, on_support, g, z)
        for i in range(n):  # λ = W_r A z: the gradient w.r.t. the rows' unweighted targets
            for c in range(3):
                acc = di[i] * z[i, c]
                if i > 0:
                    acc += lo[i] * z[i - 1, c]
                if i < n - 1:
                    acc += up[i] * z[i + 1, c]
                lam[i, c] = row_w[i] * row_w[i] * acc
        for k in range(m):
            j = S[k]
            for c in range(3):
                acc = di[j] * lam[j, c]
                if j > 0:
                    acc += up[j - 1] * lam[j - 1, c]
                if j < n - 1:
                    acc += lo[j + 1] * lam[j + 1, c]
                gY[3 * k + c] = gX[j, c] - acc
        rhs = np.zeros((0, 0))
    else:
        rhs = np.zeros((n, 9 * m))
    for k in range(m - 1):
        a = S[k]
        nU = _segment_parameters(P, S, Y, R, That, ec, k, scale, gidx, gblk, tidx, tblk, U, D)
        dDs[:] = 0.0
        _coordinate_response(delta, tau, S, R, shat, k, scale, JOIN_C2, dDs)
        i0, i1 = join_rows(S, k, JOIN_C2)
        for i in range(i0, i1):
            for u in range(nU):
                for cc in range(3):
                    for c in range(3):
                        # the rotated coordinates depend on ξ_k, ξ_{k+1} (parameters
                        # 6 … 11) and, with scaling, s̄_k, s̄_{k+1} (18, 19) only
                        acc = 0.0
                        for p in range(6, 12):
                            acc += dDs[i, 3 * p + c] * D[p, u, cc]
                        if scale:
                            acc += dDs[i, 54 + c] * D[18, u, cc]
                            acc += dDs[i, 57 + c] * D[19, u, cc]
                        if vjp:
                            gY[3 * U[u] + cc] += acc * lam[a + i, c]
                        else:
                            rhs[a + i, m3 * c + 3 * U[u] + cc] += acc
    return rhs, gY, rc


def _c2_solve(plan: MultiresPlan, rhs: np.ndarray) -> tuple[np.ndarray, int]:
    """The c2 join's Jacobian as a dense ``(n, 9m)`` array ``out`` with
    ``J[3i + c, col] = out[i, 3m c + col]`` (so ``out.reshape(3n, 3m)`` is ``J``): the c2
    solve (banded QR, or the closed form for uniform weights) of the right-hand sides ``rhs``
    of :func:`_c2_kernel` with the unit support moves fixed. Returns ``(out, rc)``. Called
    from Python, not inside the kernel: the solve kernels are those the reconstruction has
    compiled already, so that a first run does not compile them into the kernel again."""
    n, m = plan.P.shape[0], plan.S.size
    fixval = np.zeros((n, 9 * m))
    cols = 3 * np.arange(m)
    for c in range(3):
        fixval[plan.S, 3 * m * c + cols + c] = 1.0
    if plan.uniform:
        c2_closed_form(fixval, rhs, plan.S)  # in place: the fixed rows are its input
        return fixval, 0
    out = np.empty((n, 9 * m))
    rc = banded_lstsq(*plan.bands, rhs, plan.row_w, plan.on_support, fixval,
                      np.zeros(0, dtype=np.int64), rhs[:0], 1.0, out)  # fmt: skip
    return out, rc


@njit(cache=True)
def _jacobian_kernel(P, S, delta, tau, Pc, Y, w, Tc, ec, ring, scale, uniform, lo, di, up, gX):
    """The Jacobian as COO triplets ``(rows, cols, vals)`` — or, if ``gX`` (3n,) is not
    empty, only ``Jᵀ gX`` (3m,) (the triplets then empty). Returns ``(rows, cols, vals,
    JᵀgX, rc)``."""
    m = S.shape[0]
    vjp = gX.shape[0] > 0
    That, shat, R, gidx, gblk, tidx, tblk = _adaption_jacobians(P, S, Pc, Y, w, Tc, ec, ring)
    NP, U, D = _segment_work(scale)
    nnz = 3 * m
    longest = 1
    for k in range(m - 1):
        ell = S[k + 1] - S[k]
        longest = max(longest, ell)
        if not vjp:
            nU = _segment_parameters(P, S, Y, R, That, ec, k, scale, gidx, gblk, tidx, tblk, U, D)
            nnz += 9 * (ell - 1) * nU
    if vjp:
        nnz = 0
    rows = np.empty(nnz, dtype=np.int64)
    cols = np.empty(nnz, dtype=np.int64)
    vals = np.empty(nnz)
    gY = np.zeros(3 * m)
    z = 0
    for k in range(m):  # X[S_k] = Y_k
        for c in range(3):
            if vjp:
                gY[3 * k + c] += gX[3 * S[k] + c]
            else:
                rows[z] = 3 * S[k] + c
                cols[z] = 3 * k + c
                vals[z] = 1.0
                z += 1
    dX = np.empty((longest + 1, 3 * NP))
    dDs = np.empty_like(dX)
    out = np.empty_like(dX)
    rc = 0
    for k in range(m - 1):
        ell = S[k + 1] - S[k]
        if ell == 1:
            continue
        nU = _segment_parameters(P, S, Y, R, That, ec, k, scale, gidx, gblk, tidx, tblk, U, D)
        rc |= _segment_response(
            P, S, delta, tau, Y, R, That, shat, k, scale, uniform, lo, di, up, dX, dDs, out
        )
        for i in range(1, ell):
            row = 3 * (S[k] + i)
            for c in range(3):
                for u in range(nU):
                    for cc in range(3):
                        acc = 0.0
                        for p in range(NP):
                            acc += dX[i, 3 * p + c] * D[p, u, cc]
                        if vjp:
                            gY[3 * U[u] + cc] += acc * gX[row + c]
                        else:
                            rows[z] = row + c
                            cols[z] = 3 * U[u] + cc
                            vals[z] = acc
                            z += 1
    return rows, cols, vals, gY, rc


def _run(plan: MultiresPlan, Y: np.ndarray, gX: np.ndarray) -> tuple:
    d = plan.P.shape[1]
    m = plan.S.size
    if d != 3:
        raise InputError("path", "3-D points for the deformation Jacobian", f"{d}-D")
    if not (math.isinf(plan.omega) and plan.cpos.size == m):
        raise InputError(
            "indices",
            "every support point a hard constraint (omega = inf) for the Jacobian",
            f"{plan.cpos.size} of {m} support points constrained, omega = {plan.omega}",
        )
    Y = np.ascontiguousarray(Y, dtype=np.float64)
    if Y.shape != (m, 3):
        raise InputError("Y", f"an array of shape ({m}, 3)", Y.shape)
    ring = plan.variant != 0
    w = plan.wa if plan.variant == 2 else plan.wc
    if plan.join == JOIN_C2:
        g = gX.reshape(-1, 3) if gX.size else np.zeros((0, 3))
        await_background()  # a first run may compile this kernel in a second process
        out, gY, rc = _c2_kernel(
            plan.P, plan.S, plan.delta, plan.tau, plan.Pc, Y, w, plan.Tc, plan.ec, ring,
            plan.scale_recon, *plan.bands, plan.row_w, plan.on_support, g,
        )  # fmt: skip
        if rc == 0 and not gX.size:
            out, rc = _c2_solve(plan, out)
        if rc != 0:  # pragma: no cover - fixed support points make the solve regular
            raise InputError("Y", "a non-singular reconstruction solve", rc)
        return out, gY
    rows, cols, vals, gY, rc = _jacobian_kernel(
        plan.P, plan.S, plan.delta, plan.tau, plan.Pc, Y, w, plan.Tc, plan.ec, ring,
        plan.scale_recon, plan.uniform, *plan.bands, gX,
    )  # fmt: skip
    if rc != 0:  # pragma: no cover - segments with fixed ends are never singular
        raise InputError("Y", "a non-singular reconstruction segment", rc)
    return rows, cols, vals, gY


def multires_jacobian(plan: MultiresPlan, Y: np.ndarray) -> sp.csr_array:
    """``∂X/∂Y`` of the multiresolution deformation with every support point a hard
    constraint (module docstring).

    Parameters
    ----------
    plan : MultiresPlan
        A 3-D plan whose constraints are all its support points, ``omega = inf``.
    Y : array, shape (m, 3)
        Support point positions [m] (``P̂ = Y``).

    Returns
    -------
    scipy.sparse.csr_array, shape (3n, 3m)
        Row ``3i + c`` is coordinate ``c`` of sample ``i``, column ``3k + c'`` coordinate
        ``c'`` of support point ``k``: ``dX.ravel() = J @ dY.ravel()`` to first order.
    """
    n, m = plan.P.shape[0], plan.S.size
    if plan.join == JOIN_C2:  # dense: stored row by row, without a COO pass
        J = _run(plan, Y, np.zeros(0))[0].ravel()
        indptr = np.arange(0, 9 * n * m + 1, 3 * m)
        return sp.csr_array((J, np.tile(np.arange(3 * m), 3 * n), indptr), shape=(3 * n, 3 * m))
    rows, cols, vals, _ = _run(plan, Y, np.zeros(0))
    return sp.csr_array((vals, (rows, cols)), shape=(3 * n, 3 * m))


def multires_jacobian_dense(plan: MultiresPlan, Y: np.ndarray) -> np.ndarray:
    """:func:`multires_jacobian` as a dense ``array, shape (n, 3, 3m)``: ``[i, c, 3k + c']``
    is ``∂x_ic/∂y_kc'``. For the c2 join, whose Jacobian is dense, without a sparse pass
    (an optimiser that slices columns saves the sparse indexing)."""
    n, m = plan.P.shape[0], plan.S.size
    if plan.join == JOIN_C2:
        return _run(plan, Y, np.zeros(0))[0].reshape(n, 3, 3 * m)
    return multires_jacobian(plan, Y).toarray().reshape(n, 3, 3 * m)


def multires_vjp(plan: MultiresPlan, Y: np.ndarray, gX: np.ndarray) -> np.ndarray:
    """``Jᵀ gX`` without forming ``J`` (:func:`multires_jacobian`): the gradient w.r.t.
    the support points, ``array, shape (m, 3)``, of a function of the path with gradient
    ``gX``, ``array, shape (n, 3)``."""
    n, m = plan.P.shape[0], plan.S.size
    gX = np.ascontiguousarray(gX, dtype=np.float64)
    if gX.shape != (n, 3):
        raise InputError("gX", f"an array of shape ({n}, 3)", gX.shape)
    return _run(plan, Y, gX.ravel())[-1].reshape(m, 3)
