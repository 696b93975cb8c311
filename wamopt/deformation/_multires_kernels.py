"""The numba kernels of the multiresolution method (:mod:`wamopt.deformation.multires`):
the adaption of the support points (§3.4, Table 1 and its variants), the segments'
reconstruction (§3.5, Eqs. 14–18, and the curvature-continuous join), and the helpers they
share with the exact Jacobian (:mod:`wamopt.deformation.jacobian`). The notation is the
package's (:mod:`wamopt.deformation`); :class:`~wamopt.deformation.multires.MultiresPlan`
prepares their arguments.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from wamopt.deformation.arap import arap_kernel
from wamopt.deformation.banded import SINGULAR, banded_lstsq
from wamopt.deformation.geometry import arc_length, edge_lengths, tangents
from wamopt.deformation.rings import ring_energy, ring_rotations
from wamopt.deformation.rotations import (
    RANK1_TOL,
    log_rotation,
    matmul_into,
    minimal_rotation,
    tmatmul_into,
)

#: Reconstruction joins (kernel codes; registered by name in ``multires.JOINS``).
JOIN_C1 = 0
JOIN_C2 = 1

NO_IDX = np.zeros(0, dtype=np.int64)

#: Provenance codes of the adaption rotations (see :func:`fix_degenerate`).
RING_FIT = -2
TANGENT_ONLY = -1


@njit(cache=True)
def fix_degenerate(R_out, cond, Tc, That, origin_out):
    """Replace rotations whose 1-ring fit is rank-deficient (see module docstring).

    Records in ``origin_out`` (m,) where each rotation came from: :data:`RING_FIT` (kept),
    the index of the neighbour it was taken from, or :data:`TANGENT_ONLY` (no neighbour has
    a well-determined fit: the minimal rotation ``t'_k → t̂_k``).
    """
    m, d = Tc.shape
    good = np.empty(m, dtype=np.bool_)
    for k in range(m):
        good[k] = cond[k] >= RANK1_TOL
    src = R_out.copy()
    v = np.empty(d)
    M = np.empty((d, d))
    for k in range(m):
        if good[k]:
            origin_out[k] = RING_FIT
            continue
        j = -1
        for off in range(1, m):
            if k - off >= 0 and good[k - off]:
                j = k - off
                break
            if k + off < m and good[k + off]:
                j = k + off
                break
        if j < 0:
            origin_out[k] = TANGENT_ONLY
            minimal_rotation(Tc[k], That[k], R_out[k])
            continue
        origin_out[k] = j
        nrm = 0.0
        for r in range(d):
            acc = 0.0
            for c in range(d):
                acc += src[j, r, c] * Tc[k, c]
            v[r] = acc
            nrm += acc * acc
        nrm = math.sqrt(nrm)
        for r in range(d):
            v[r] /= nrm
        minimal_rotation(v, That[k], M)
        matmul_into(M, src[j], R_out[k])


@njit(cache=True)
def align_unit_edges(Rhat_out, Phat, P, S, side_out):
    """Make ``R̂_k`` honour a coarse edge that is a single fine edge (C¹ at support ``k``).

    Where the neighbouring support point is the adjacent sample, no handle of Eq. (18) is
    free on that side: the fine edge is the coarse edge ``p̂_{k±1} − p̂_k`` itself. The C¹
    handle on the other side uses ``R̂_k``, so ``R̂_k`` must map the original edge onto it;
    the minimal correction does that (left edge first, as both sides cannot be honoured).
    Records in ``side_out`` (m,) the neighbour whose edge was honoured, or −1.
    """
    m, d = Phat.shape
    u = np.empty(d)
    v = np.empty(d)
    M = np.empty((d, d))
    tmp = np.empty((d, d))
    for k in range(m):
        side_out[k] = -1
        if k > 0 and S[k] - S[k - 1] == 1:
            j = k - 1
        elif k < m - 1 and S[k + 1] - S[k] == 1:
            j = k + 1
        else:
            continue
        nu = 0.0
        nv = 0.0
        for r in range(d):
            acc = 0.0
            for c in range(d):
                acc += Rhat_out[k, r, c] * (P[S[j], c] - P[S[k], c])
            u[r] = acc
            v[r] = Phat[j, r] - Phat[k, r]
            nu += u[r] * u[r]
            nv += v[r] * v[r]
        if nu == 0.0 or nv == 0.0:
            continue
        side_out[k] = j
        nu = math.sqrt(nu)
        nv = math.sqrt(nv)
        for r in range(d):
            u[r] /= nu
            v[r] /= nv
        minimal_rotation(u, v, M)
        matmul_into(M, Rhat_out[k], tmp)
        for r in range(d):  # element loops: a slice assignment compiles numba's shape checks
            for c in range(d):
                Rhat_out[k, r, c] = tmp[r, c]


@njit(cache=True)
def stretch(Phat, ec, shat_out):
    eh = edge_lengths(Phat)
    for k in range(ec.shape[0]):
        shat_out[k] = eh[k] / ec[k]


@njit(cache=True, inline="always")
def mean_stretch_edges(m1, k):
    """The coarse edges ``(e₁, e₂)`` whose stretch is averaged at support point ``k`` (of
    ``m1`` edges); ``e₁ == e₂`` at the ends."""
    if k == 0:
        return 0, 0
    if k == m1:
        return m1 - 1, m1 - 1
    return k - 1, k


@njit(cache=True, inline="always")
def mean_stretch(shat, k):
    """Mean stretch of the (one or two) coarse edges at support point ``k``."""
    e1, e2 = mean_stretch_edges(shat.shape[0], k)
    return 0.5 * (shat[e1] + shat[e2])


@njit(cache=True)
def adapt_kernel(
    Pc,
    wc,
    lo,
    di,
    up,
    delta_c,
    Tc,
    ec,
    fixed,
    fixval,
    cidx,
    cval,
    cw,
    variant,
    iterations,
    adaptive,
    scale_adaption,
    Phat_out,
    Rhat_out,
    shat_out,
    That_out,
    taken_out,
):
    """Trajectory adaption of §3.4 (Table 1) on the support points, the two
    Laplacian-coordinate variants (``variant`` 0: tangent rotations, 1: Arun's ring fits;
    ARAP is :func:`arap_adapt_kernel`, a kernel of its own so that a run without it does
    not compile it).

    Inputs are the support points ``Pc`` (m, d), their edge weights ``wc`` (m − 1,),
    Laplacian bands ``lo, di, up`` and coordinates ``delta_c`` (Eq. (9)), tangents ``Tc``,
    edge lengths ``ec`` and the constraints (hard: ``fixed``/``fixval``; soft: ``cidx``,
    ``cval`` with weight ``cw``). Writes ``P̂``, ``R̂``, ``ŝ`` and ``T̂``, and into
    ``taken_out`` (1,) the number of iterations whose result they are. Returns 0 or
    :data:`~wamopt.deformation.banded.SINGULAR`.

    With ``adaptive`` false ``iterations`` is ``u`` (Table 1 as printed). With ``adaptive``
    true it is a cap: the iteration goes on while the coarse E2 (Eq. (8) between ``P'`` and
    ``P̂``, weights ``wc``) strictly decreases, and the first iterate that does not lower it
    is discarded, so the result is the iterate of least coarse E2 before the first increase.
    """
    m, d = Pc.shape
    cond = np.empty(m)
    origin = np.empty(m, dtype=np.int64)
    delta_hat = delta_c.copy()
    ones = np.ones(m)
    trial = np.empty((m, d))
    best = np.inf
    for it in range(iterations):
        rc = banded_lstsq(lo, di, up, delta_hat, ones, fixed, fixval, cidx, cval, cw, trial)
        if rc != 0:
            return rc
        if adaptive:
            # a bool, not the literal False: the specialisation Python calls too
            e2 = ring_energy(Pc, trial, wc, np.bool_(False))
            if not e2 < best:  # grew, stalled or not finite: keep the previous iterate
                break
            best = e2
        for k in range(m):  # element loops: a slice assignment compiles numba's shape checks
            for c in range(d):
                Phat_out[k, c] = trial[k, c]
        taken_out[0] = it + 1
        tangents(Phat_out, That_out)
        stretch(Phat_out, ec, shat_out)
        if variant == 0:
            for k in range(m):
                minimal_rotation(Tc[k], That_out[k], Rhat_out[k])
        else:
            ring_rotations(Pc, Phat_out, wc, Rhat_out, cond)
            fix_degenerate(Rhat_out, cond, Tc, That_out, origin)
        for k in range(m):
            f = mean_stretch(shat_out, k) if scale_adaption else 1.0
            for r in range(d):
                acc = 0.0
                for c in range(d):
                    acc += Rhat_out[k, r, c] * delta_c[k, c]
                delta_hat[k, r] = f * acc
    return 0


@njit(cache=True)
def arap_adapt_kernel(
    Pc,
    wa,
    lo,
    di,
    up,
    delta_c,
    Tc,
    ec,
    fixed,
    fixval,
    cidx,
    cval,
    cw,
    iterations,
    warm_start,
    Phat_out,
    Rhat_out,
    shat_out,
    That_out,
    taken_out,
):
    """The ARAP variant of :func:`adapt_kernel`: ``iterations`` (``u``) local/global
    rounds of ARAP on the support points with the coarse ARAP weights ``wa``
    (:func:`~wamopt.deformation.arap.arap_kernel`), the same outputs."""
    m, d = Pc.shape
    cond = np.empty(m)
    origin = np.empty(m, dtype=np.int64)
    soft_w2 = np.zeros(m)
    soft_val = np.zeros((m, d))
    for k in range(cidx.shape[0]):
        soft_w2[cidx[k]] = cw * cw
        for c in range(d):
            soft_val[cidx[k], c] = cval[k, c]
    # Warm start from the coarse LTE solution: it already bends the right way, where
    # ARAP's own membrane start does not, so far fewer local/global rounds are needed.
    rc = banded_lstsq(lo, di, up, delta_c, np.ones(m), fixed, fixval, cidx, cval, cw, Phat_out)
    if rc != 0:
        return rc
    rc = arap_kernel(
        Pc, wa, fixed, fixval, soft_w2, soft_val, iterations, Phat_out, Rhat_out, warm_start
    )
    if rc != 0:
        return SINGULAR
    taken_out[0] = iterations
    tangents(Phat_out, That_out)
    ring_rotations(Pc, Phat_out, wa, Rhat_out, cond)
    fix_degenerate(Rhat_out, cond, Tc, That_out, origin)
    stretch(Phat_out, ec, shat_out)
    return 0


@njit(cache=True)
def slerp_apply(Rk, axis, phi, x, out):
    """``out = R̂_k exp(φ [a]×) x`` — a SLERPed rotation applied to ``x`` (d,) by Rodrigues
    (``axis`` the unit body-frame axis ``a`` of ``R̂_kᵀ R̂_{k+1}``; 2-D: ``φ`` the angle)."""
    d = x.shape[0]
    cphi = math.cos(phi)
    sphi = math.sin(phi)
    if d == 3:
        x0 = x[0]
        x1 = x[1]
        x2 = x[2]
        ad = (axis[0] * x0 + axis[1] * x1 + axis[2] * x2) * (1.0 - cphi)
        v0 = x0 * cphi + (axis[1] * x2 - axis[2] * x1) * sphi + axis[0] * ad
        v1 = x1 * cphi + (axis[2] * x0 - axis[0] * x2) * sphi + axis[1] * ad
        v2 = x2 * cphi + (axis[0] * x1 - axis[1] * x0) * sphi + axis[2] * ad
        for r in range(3):
            out[r] = Rk[r, 0] * v0 + Rk[r, 1] * v1 + Rk[r, 2] * v2
    else:
        v0 = cphi * x[0] - sphi * x[1]
        v1 = sphi * x[0] + cphi * x[1]
        for r in range(2):
            out[r] = Rk[r, 0] * v0 + Rk[r, 1] * v1


@njit(cache=True)
def handle(R, e, t, sbar, base, out):
    """C¹ boundary point of Eqs. (14)–(18): ``p̂_k + σ⊥ + s̄ σ∥`` with ``σ = R̂_k e``."""
    d = e.shape[0]
    par = 0.0
    for r in range(d):
        acc = 0.0
        for c in range(d):
            acc += R[r, c] * e[c]
        out[r] = acc
        par += acc * t[r]
    for r in range(d):
        out[r] = base[r] + out[r] + (sbar - 1.0) * par * t[r]


@njit(cache=True)
def segment_closed_form(X_out, Ds, a, b):
    """Uniform-weight segment solve in closed form (exactly Eq. (5) on the segment).

    With uniform weights row ``i`` of ``L`` is ``−h_i/2`` for the second difference
    ``h_i = x_{i−1} − 2x_i + x_{i+1}``, so the segment problem is ``min ‖h + 2Δ‖²`` subject to
    the two linear conditions that the fixed ends impose on ``h`` (total turn of the first
    difference and total displacement). Its solution is ``h = −2Δ + λ₁ 1 + λ₂ (c − c̄)``,
    ``c_i = b − i``, with ``λ`` in closed form; cumulative sums give ``x``. O(ℓ), no
    factorisation, and accurate for any segment length (checked against the banded QR).
    """
    d = X_out.shape[1]
    ell = b - a
    N = ell - 1
    C1 = 0.5 * N * (N + 1)
    cbar = 0.5 * (N + 1)
    var = N * (N * N - 1) / 12.0
    for c in range(d):
        ga = X_out[a + 1, c] - X_out[a, c]
        gb = X_out[b, c] - X_out[b - 1, c]
        alpha = gb - ga
        beta = (X_out[b, c] - X_out[a, c]) - ell * ga
        sd = 0.0
        scd = 0.0
        for i in range(a + 1, b):
            sd += Ds[i, c]
            scd += (b - i) * Ds[i, c]
        lam1 = (alpha + 2.0 * sd) / N
        lam2 = (beta + 2.0 * scd - lam1 * C1) / var
        g = ga
        x = X_out[a + 1, c]
        for i in range(a + 1, b - 2):
            g += -2.0 * Ds[i, c] + lam1 + lam2 * ((b - i) - cbar)
            x += g
            X_out[i + 1, c] = x


@njit(cache=True)
def c2_closed_form(X_out, Ds, S):
    """Uniform-weight c2 solve in closed form (exactly the banded solve of the c2 join).

    With uniform weights row ``i`` of ``L`` is ``−h_i/2`` (``h_i`` the second difference),
    so ``h_i = −2(D̃_i + r_i)`` with the residual ``r`` piecewise linear between its values
    ``ρ_k`` at the support points and ``ρ = 0`` at both ends (module docstring). Each
    segment's fixed ends give its first difference ``g`` in terms of ``ρ_k, ρ_{k+1}``; equal
    first differences at every interior support point (``g_out = g_in + h``) are a
    tridiagonal system in ``ρ`` — the moment equations of a cubic spline — solved by
    elimination, then cumulative sums give ``X_out`` (n, d) between the support samples set in
    ``X_out``. O(n), no factorisation of the n × n system.
    """
    d = X_out.shape[1]
    m = S.shape[0]
    # coefficients of the moment equations at support points q = 1 … m − 2
    lo = np.zeros(m)
    di = np.ones(m)
    up = np.zeros(m)
    rhs = np.zeros((m, d))
    gfree = np.zeros((m - 1, d))  # (Δx_k − c_k)/ℓ_k: segment k's first difference at ρ = 0
    sumh = np.zeros((m - 1, d))  # e_k = Σ −2D̃_i over its interior rows
    # ∂g/∂ρ_k, ∂g/∂ρ_{k+1} of segment k: 2 Σ j²/ℓ², 2 Σ j(ℓ − j)/ℓ², j = 1 … ℓ − 1
    cA = np.zeros(m - 1)
    cB = np.zeros(m - 1)
    # the columns are independent: loops run row by row with the column innermost (the
    # Jacobian solves 9m columns at once), each column's arithmetic in the same order
    ck = np.empty(d)
    for k in range(m - 1):
        a = S[k]
        b = S[k + 1]
        ell = b - a
        A2 = (ell - 1) * ell * (2 * ell - 1) / 6.0
        cA[k] = 2.0 * A2 / (ell * ell)
        cB[k] = 2.0 * (0.5 * ell * ell * (ell - 1) - A2) / (ell * ell)
        ck[:] = 0.0
        for i in range(a + 1, b):
            for c in range(d):
                ck[c] -= 2.0 * (b - i) * Ds[i, c]
                sumh[k, c] -= 2.0 * Ds[i, c]
        for c in range(d):
            gfree[k, c] = (X_out[b, c] - X_out[a, c] - ck[c]) / ell
    for q in range(1, m - 1):
        k = q - 1
        lk = S[q] - S[k]
        lo[q] = -cA[k] + (lk - 1)
        di[q] = cA[q] - cB[k] + (lk - 1) + 2.0
        up[q] = cB[q]
        for c in range(d):
            rhs[q, c] = -(gfree[q, c] - gfree[k, c] - sumh[k, c] + 2.0 * Ds[S[q], c])
    lo[m - 1] = 0.0
    up[0] = 0.0
    rho = np.zeros((m, d))
    for q in range(2, m - 1):  # forward elimination (ρ_0 = ρ_{m−1} = 0 stay out)
        w = lo[q] / di[q - 1]
        di[q] -= w * up[q - 1]
        for c in range(d):
            rhs[q, c] -= w * rhs[q - 1, c]
    for q in range(m - 2, 0, -1):
        for c in range(d):
            nxt = rho[q + 1, c] if q + 1 < m - 1 else 0.0
            rho[q, c] = (rhs[q, c] - up[q] * nxt) / di[q]
    g = np.empty(d)
    x = np.empty(d)
    for k in range(m - 1):
        a = S[k]
        b = S[k + 1]
        ell = b - a
        for c in range(d):
            g[c] = gfree[k, c] + cA[k] * rho[k, c] + cB[k] * rho[k + 1, c]
            x[c] = X_out[a, c]
        for i in range(a + 1, b):
            for c in range(d):
                x[c] += g[c]
                X_out[i, c] = x[c]
                r = (rho[k, c] * (b - i) + rho[k + 1, c] * (i - a)) / ell
                g[c] += -2.0 * (Ds[i, c] + r)


@njit(cache=True)
def segment_banded(lo, di, up, Ds, X, a, b, out):
    """General-weight segment solve: rows ``a+1 … b−1`` of ``L``, samples ``a, a+1, b−1, b``
    fixed at their values in ``X``; writes the segment ``a … b`` into ``out`` (b − a + 1, d).
    """
    ns = b - a + 1
    fixed = np.zeros(ns, dtype=np.bool_)
    fixed[0] = True
    fixed[1] = True
    fixed[ns - 2] = True
    fixed[ns - 1] = True
    row_w = np.ones(ns)
    row_w[0] = 0.0
    row_w[ns - 1] = 0.0
    no_idx = np.zeros(0, dtype=np.int64)  # not the global: frozen read-only in a kernel
    return banded_lstsq(
        lo[a : b + 1],
        di[a : b + 1],
        up[a : b + 1],
        Ds[a : b + 1],
        row_w,
        fixed,
        X[a : b + 1],
        no_idx,
        Ds[:0],
        1.0,
        out,
    )


@njit(cache=True, inline="always")
def join_scale(shat, k, t, scale, join):
    """Stretch factor of the rotated coordinates at fraction ``t`` of segment ``k``: 1
    without scaling; ``ŝ_k`` for c1 (Scaling1); for c2 linear between the mean stretches at
    the segment's two support points, so the scaled coordinates stay continuous."""
    if not scale:
        return 1.0
    if join == JOIN_C1:
        return shat[k]
    return (1.0 - t) * mean_stretch(shat, k) + t * mean_stretch(shat, k + 1)


@njit(cache=True, inline="always")
def join_rows(S, k, join):
    """Local rows ``lo … hi − 1`` of segment ``k`` (of ``a … b``) whose rotated Laplacian
    coordinates the join uses: c1 the interior ``1 … ℓ − 1``; c2 also the support sample
    ``a`` (and ``b`` for the last segment), whose own Laplacian row joins the segments."""
    ell = S[k + 1] - S[k]
    if join == JOIN_C1:
        return 1, ell
    return 0, ell + 1 if k == S.shape[0] - 2 else ell


@njit(cache=True, inline="always")  # into the reconstruction kernels: one library fewer
def rotated_coordinates(delta, tau, S, Rhat, shat, scale, join, Ds_out):
    """Rotated (and stretched) Laplacian coordinates of §3.5 into ``Ds_out`` (n, d).

    Rotations are SLERPed along each segment, ``R_i δ_i = R̂_k exp(τ_i θ [a]×) δ_i`` (the
    exponential applied by Rodrigues), so they are continuous across support points. The
    stretch is ``ŝ_k`` per segment for c1 (only interior rows of segments with ℓ ≥ 4 are
    written) and :func:`join_scale` for c2 (every row is written).
    """
    d = Ds_out.shape[1]
    m = S.shape[0]
    axis = np.zeros(3)
    Rr = np.empty((d, d))
    v = np.empty(d)
    for k in range(m - 1):
        a = S[k]
        i0, i1 = join_rows(S, k, join)
        if join == JOIN_C1 and S[k + 1] - a < 4:
            continue
        tmatmul_into(Rhat[k], Rhat[k + 1], Rr)
        th = log_rotation(Rr, axis)
        for i in range(a + i0, a + i1):
            t = tau[i] if i < S[k + 1] else 1.0
            slerp_apply(Rhat[k], axis, t * th, delta[i], v)
            f = join_scale(shat, k, t, scale, join)
            for r in range(d):
                Ds_out[i, r] = f * v[r]


@njit(cache=True)
def reconstruct_c2_kernel(
    P, S, delta, tau, Phat, Rhat, shat, That, scale, uniform, join, on_support, row_w, lo, di,
    up, X_out,
):  # fmt: skip
    """Trajectory reconstruction of §3.5 with the c2 join, writing the full path into
    ``X_out`` (n, d): one LTE solve (Eq. (5)) of the whole path with the rows of ``L`` weighted
    by ``row_w`` (n,) (the interior ones, the support samples' own included) and the support
    points (``on_support`` (n,) marks them) as hard constraints.

    ``delta`` (n, d) are the fine Laplacian coordinates ``Δ = L P``; ``tau`` (n,) the
    arc-length fraction of every sample within its segment; ``lo, di, up`` the fine
    Laplacian bands (used when ``uniform`` is false). Returns 0 or ``SINGULAR``. The
    arguments are those of :func:`reconstruct_c1_kernel` (one call for both joins); a kernel per
    join, so that a run compiles only the one it uses.
    """
    n, d = P.shape
    m = S.shape[0]
    Ds = np.empty((n, d))  # only the rows the join reads are written
    rotated_coordinates(delta, tau, S, Rhat, shat, scale, join, Ds)
    fixval = np.empty((n, d))
    for k in range(m):
        for c in range(d):
            fixval[S[k], c] = Phat[k, c]
    if uniform:
        for i in range(n):
            for c in range(d):
                X_out[i, c] = fixval[i, c]
        c2_closed_form(X_out, Ds, S)
        return 0
    no_idx = np.zeros(0, dtype=np.int64)  # not the global: read-only in a kernel
    return banded_lstsq(lo, di, up, Ds, row_w, on_support, fixval, no_idx, Ds[:0], 1.0, X_out)


@njit(cache=True)
def reconstruct_c1_kernel(
    P, S, delta, tau, Phat, Rhat, shat, That, scale, uniform, join, on_support, row_w, lo, di,
    up, X_out,
):  # fmt: skip
    """Trajectory reconstruction of §3.5 with the c1 join (the paper), writing the full path
    into ``X_out`` (n, d): per segment an LTE solve with the two ends and the C¹ handles of
    Eq. (18) fixed. Arguments as in :func:`reconstruct_c2_kernel` (``on_support`` and ``row_w``
    unused). Returns 0 or ``SINGULAR``.
    """
    n, d = P.shape
    m = S.shape[0]
    Ds = np.empty((n, d))  # only the rows the join reads are written
    rotated_coordinates(delta, tau, S, Rhat, shat, scale, join, Ds)
    e = np.empty(d)
    cp = np.empty(d)
    cm = np.empty(d)
    for k in range(m - 1):
        a = S[k]
        b = S[k + 1]
        for c in range(d):
            X_out[a, c] = Phat[k, c]
            X_out[b, c] = Phat[k + 1, c]
        ell = b - a
        if ell == 1:
            continue
        sa = mean_stretch(shat, k) if scale else 1.0
        sb = mean_stretch(shat, k + 1) if scale else 1.0
        for c in range(d):
            e[c] = P[a + 1, c] - P[a, c]
        handle(Rhat[k], e, That[k], sa, Phat[k], cp)
        for c in range(d):
            e[c] = P[b - 1, c] - P[b, c]
        handle(Rhat[k + 1], e, That[k + 1], sb, Phat[k + 1], cm)
        if ell == 2:
            for c in range(d):
                X_out[a + 1, c] = 0.5 * (cp[c] + cm[c])
            continue
        for c in range(d):
            X_out[a + 1, c] = cp[c]
            X_out[b - 1, c] = cm[c]
        if ell == 3:
            continue
        if uniform:
            segment_closed_form(X_out, Ds, a, b)
        else:
            out = np.empty((ell + 1, d))
            rc = segment_banded(lo, di, up, Ds, X_out, a, b, out)
            if rc != 0:
                return rc
            for i in range(a + 2, b - 1):
                for c in range(d):
                    X_out[i, c] = out[i - a, c]
    return 0


@njit(cache=True)
def support_weight_values(S, n, uniform, lo, di, up):
    """Interior weights ``α_i`` of the left support point of each segment (see below)."""
    alpha = np.zeros(n)
    m = S.shape[0]
    col = np.zeros((n, 1))
    zero = np.zeros((n, 1))
    for k in range(m - 1):
        a = S[k]
        b = S[k + 1]
        ell = b - a
        if ell == 1:
            continue
        if ell == 2:
            alpha[a + 1] = 0.5
            continue
        alpha[a + 1] = 1.0
        if ell == 3:
            continue
        col[a, 0] = 1.0
        col[a + 1, 0] = 1.0
        col[b - 1, 0] = 0.0
        col[b, 0] = 0.0
        if uniform:
            segment_closed_form(col, zero, a, b)
            for i in range(a + 2, b - 1):
                alpha[i] = col[i, 0]
        else:
            out = np.empty((ell + 1, 1))
            segment_banded(lo, di, up, zero, col, a, b, out)
            for i in range(a + 2, b - 1):
                alpha[i] = out[i - a, 0]
    return alpha


@njit(cache=True)
def segment_tau(P, S):
    """Arc-length fraction of every sample within its segment (0 at support points)."""
    s = arc_length(P)
    tau = np.zeros(P.shape[0])
    for k in range(S.shape[0] - 1):
        a = S[k]
        b = S[k + 1]
        span = s[b] - s[a]
        for i in range(a + 1, b):
            tau[i] = (s[i] - s[a]) / span if span > 0 else (i - a) / (b - a)
    return tau
