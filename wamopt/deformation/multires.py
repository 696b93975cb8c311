"""Multiresolution Laplacian trajectory editing, §3.3–3.5 of the paper.

Notation (the paper's; see also :mod:`wamopt.deformation`):

* ``P`` (n, d) original path, ``P'`` (m, d) its support sampling points ``P[S]``;
* ``L'``, ``Δ' = L'P'`` (Eq. (9)): the scale-dependent Laplacian of the support points and
  their Laplacian coordinates; ``T'`` tangents (Eqs. (11)–(12)), ``e'`` edge lengths (Eq. (13));
* the adaption (§3.4) returns ``P̂`` (retargeted support points), ``T̂``, the rotations
  ``R̂_k`` (m, d, d) and the stretch ``ŝ_k = ê_k / e'_k`` of every coarse edge;
* the reconstruction (§3.5) fills in the samples between support points: per segment an
  LTE solve whose Laplacian coordinates are rotated by ``R̂`` interpolated along the segment
  (SLERP), with the two end points and their neighbours fixed by the C¹ boundary
  constraints of Eqs. (14)–(18).

Adaption variants (``adaption=``):

* ``"tangent"`` — the paper's Table 1: alternate the LTE solve of the support points with
  rotating each ``δ'_k`` by the minimal rotation between ``t'_k`` and ``t̂_k``;
* ``"arun"`` — the journal's variant: the same iteration, but each rotation is Arun's fit of
  the support point's 1-ring (fixes the twist a tangent cannot see, journal §3.2);

  both run ``u`` rounds as printed, or (``adaptive``) as long as the coarse E2 of Eq. (8)
  strictly decreases — the iteration's fixed point can be worse than its first iterates on
  strongly turning paths, so the adaptive count keeps the last iterate that lowered it;
* ``"arap"`` — ARAP on the support points (local Arun fits / global solve). Laplacian
  coordinates do not control edge lengths, so the two LTE iterations settle with
  compressed coarse edges; ARAP keeps them, at a cost that is independent of ``n``.

Where a 1-ring cannot fix a rotation (3-D end points, collinear neighbours) the rotation is
the nearest well-determined neighbour's, corrected by the minimal rotation that takes the
rotated tangent onto ``t̂_k``.

Joins (``join=``, how the reconstruction meets at the support points):

* ``"c1"`` — the paper's §3.5: independent segment solves, each with its two ends and the
  C¹ handles of Eq. (18) fixed. The first differences match across a support point, but
  each segment's least-squares residual is its own linear function, so the second
  differences (curvature, and acceleration along a uniformly timed path) jump there.
* ``"c2"`` — one LTE solve (Eq. (5)) of the whole path with every interior row of ``L``,
  the support samples' own rows included, and the support points as hard constraints (no
  handles). The rotated coordinates are continuous across support points (the SLERP ends
  at ``R̂_k`` from both sides; the stretch is interpolated, :func:`join_scale`). The
  residual ``r = L X − D̃`` is then orthogonal to every free column, i.e. its second
  difference vanishes on free samples: ``r`` is one continuous piecewise-linear function
  with kinks only at support points, and the second differences ``−2(D̃ + r)`` (uniform
  weights) are continuous across them. O(n): the banded QR, or for uniform weights the
  closed form of :func:`_c2_closed_form` (a cubic spline's moment equations). The
  displacement a support point causes is a discrete cubic spline's cardinal function:
  it decays by about 0.27 per segment with alternating sign. The two end rows of ``L``
  are left out: they are first differences (``p_0 − p_1``) and would pin the original end
  speed of a path sampled at uniform times, however much its first and last segments
  shrink (on ``wam4_ball`` that was a joint-acceleration peak at both ends with
  ``scaling="none"``); without them ``r`` vanishes at the ends (a natural boundary) and
  the end speed follows the segment, so "none" and "reconstruction" nearly agree.

Scaling (``scaling=``, the paper's Fig. 3): ``"none"``; ``"reconstruction"`` (Scaling1: the
segment's Laplacian coordinates are scaled by ``ŝ_k`` and the tangential part of the C¹
handles by the mean stretch of the two edges at the support point, Eq. (18); with the c2
join the coordinates are scaled by :func:`join_scale`, continuous across support points);
``"both"`` (Scaling2: the support points' Laplacian coordinates are also scaled during the
adaption — only meaningful for the two Laplacian-coordinate adaptions).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp
from numba import njit

from wamopt.deformation.arap import arap_kernel
from wamopt.deformation.banded import SINGULAR, banded_lstsq
from wamopt.deformation.geometry import arc_length, edge_lengths, tangents
from wamopt.deformation.laplacian import apply_bands, bands_from_edge_weights
from wamopt.deformation.rings import ring_energy, ring_rotations
from wamopt.deformation.rotations import (
    RANK1_TOL,
    log_rotation,
    matmul_into,
    minimal_rotation,
    tmatmul_into,
)
from wamopt.errors import InputError, SolverError
from wamopt.registry import Registry

__all__ = ["ADAPTIONS", "JOINS", "SCALINGS", "MultiresPlan"]

#: Adaption variants by name → kernel code.
ADAPTIONS: Registry[int] = Registry("adaption")
ADAPTIONS.register("tangent")(0)
ADAPTIONS.register("arun")(1)
ADAPTIONS.register("arap")(2)

#: Scaling variants by name → (scale in reconstruction, scale in adaption).
SCALINGS: Registry[tuple[bool, bool]] = Registry("scaling")
SCALINGS.register("none")((False, False))
SCALINGS.register("reconstruction")((True, False))
SCALINGS.register("both")((True, True))

#: Reconstruction joins by name → kernel code (module docstring).
JOINS: Registry[int] = Registry("join")
JOIN_C1 = JOINS.register("c1")(0)
JOIN_C2 = JOINS.register("c2")(1)

_NO_IDX = np.zeros(0, dtype=np.int64)

#: Provenance codes of the adaption rotations (see :func:`_fix_degenerate`).
RING_FIT = -2
TANGENT_ONLY = -1


@njit(cache=True)
def _fix_degenerate(R, cond, Tc, That, origin):
    """Replace rotations whose 1-ring fit is rank-deficient (see module docstring).

    Records in ``origin`` (m,) where each rotation came from: :data:`RING_FIT` (kept),
    the index of the neighbour it was taken from, or :data:`TANGENT_ONLY` (no neighbour has
    a well-determined fit: the minimal rotation ``t'_k → t̂_k``).
    """
    m, d = Tc.shape
    good = np.empty(m, dtype=np.bool_)
    for k in range(m):
        good[k] = cond[k] >= RANK1_TOL
    src = R.copy()
    v = np.empty(d)
    M = np.empty((d, d))
    for k in range(m):
        if good[k]:
            origin[k] = RING_FIT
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
            origin[k] = TANGENT_ONLY
            minimal_rotation(Tc[k], That[k], R[k])
            continue
        origin[k] = j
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
        matmul_into(M, src[j], R[k])


@njit(cache=True)
def _align_unit_edges(Rhat, Phat, P, S, side):
    """Make ``R̂_k`` honour a coarse edge that is a single fine edge (C¹ at support ``k``).

    Where the neighbouring support point is the adjacent sample, no handle of Eq. (18) is
    free on that side: the fine edge is the coarse edge ``p̂_{k±1} − p̂_k`` itself. The C¹
    handle on the other side uses ``R̂_k``, so ``R̂_k`` must map the original edge onto it;
    the minimal correction does that (left edge first, as both sides cannot be honoured).
    Records in ``side`` (m,) the neighbour whose edge was honoured, or −1.
    """
    m, d = Phat.shape
    u = np.empty(d)
    v = np.empty(d)
    M = np.empty((d, d))
    tmp = np.empty((d, d))
    for k in range(m):
        side[k] = -1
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
                acc += Rhat[k, r, c] * (P[S[j], c] - P[S[k], c])
            u[r] = acc
            v[r] = Phat[j, r] - Phat[k, r]
            nu += u[r] * u[r]
            nv += v[r] * v[r]
        if nu == 0.0 or nv == 0.0:
            continue
        side[k] = j
        nu = math.sqrt(nu)
        nv = math.sqrt(nv)
        for r in range(d):
            u[r] /= nu
            v[r] /= nv
        minimal_rotation(u, v, M)
        matmul_into(M, Rhat[k], tmp)
        for r in range(d):  # element loops: a slice assignment compiles numba's shape checks
            for c in range(d):
                Rhat[k, r, c] = tmp[r, c]


@njit(cache=True)
def _stretch(Phat, ec, shat):
    eh = edge_lengths(Phat)
    for k in range(ec.shape[0]):
        shat[k] = eh[k] / ec[k]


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
def _mean_stretch(shat, k):
    """Mean stretch of the (one or two) coarse edges at support point ``k``."""
    e1, e2 = mean_stretch_edges(shat.shape[0], k)
    return 0.5 * (shat[e1] + shat[e2])


@njit(cache=True)
def adapt(
    Pc,
    wc,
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
    variant,
    iterations,
    adaptive,
    scale_adaption,
    warm_start,
    Phat,
    Rhat,
    shat,
    That,
    taken,
):
    """Trajectory adaption of §3.4 (Table 1) on the support points.

    Inputs are the support points ``Pc`` (m, d), their edge weights ``wc`` (m − 1,) (and
    ``wa`` for the coarse ARAP energy),
    Laplacian bands ``lo, di, up`` and coordinates ``delta_c`` (Eq. (9)), tangents ``Tc``,
    edge lengths ``ec`` and the constraints (hard: ``fixed``/``fixval``; soft: ``cidx``,
    ``cval`` with weight ``cw``). Writes ``P̂``, ``R̂``, ``ŝ`` and ``T̂``, and into
    ``taken`` (1,) the number of iterations whose result they are. Returns 0 or
    :data:`~wamopt.deformation.banded.SINGULAR`.

    ``iterations`` is ``u`` for ARAP and for the two Laplacian-coordinate variants with
    ``adaptive`` false (Table 1 as printed). With ``adaptive`` true it is a cap: the
    iteration goes on while the coarse E2 (Eq. (8) between ``P'`` and ``P̂``, weights
    ``wc``) strictly decreases, and the first iterate that does not lower it is discarded,
    so the result is the iterate of least coarse E2 before the first increase.
    """
    m, d = Pc.shape
    cond = np.empty(m)
    origin = np.empty(m, dtype=np.int64)
    if variant == 2:
        soft_w2 = np.zeros(m)
        soft_val = np.zeros((m, d))
        for k in range(cidx.shape[0]):
            soft_w2[cidx[k]] = cw * cw
            for c in range(d):
                soft_val[cidx[k], c] = cval[k, c]
        # Warm start from the coarse LTE solution: it already bends the right way, where
        # ARAP's own membrane start does not, so far fewer local/global rounds are needed.
        rc = banded_lstsq(lo, di, up, delta_c, np.ones(m), fixed, fixval, cidx, cval, cw, Phat)
        if rc != 0:
            return rc
        rc = arap_kernel(
            Pc, wa, fixed, fixval, soft_w2, soft_val, iterations, Phat, Rhat, warm_start
        )
        if rc != 0:
            return SINGULAR
        taken[0] = iterations
        tangents(Phat, That)
        ring_rotations(Pc, Phat, wa, Rhat, cond)
        _fix_degenerate(Rhat, cond, Tc, That, origin)
        _stretch(Phat, ec, shat)
        return 0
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
                Phat[k, c] = trial[k, c]
        taken[0] = it + 1
        tangents(Phat, That)
        _stretch(Phat, ec, shat)
        if variant == 0:
            for k in range(m):
                minimal_rotation(Tc[k], That[k], Rhat[k])
        else:
            ring_rotations(Pc, Phat, wc, Rhat, cond)
            _fix_degenerate(Rhat, cond, Tc, That, origin)
        for k in range(m):
            f = _mean_stretch(shat, k) if scale_adaption else 1.0
            for r in range(d):
                acc = 0.0
                for c in range(d):
                    acc += Rhat[k, r, c] * delta_c[k, c]
                delta_hat[k, r] = f * acc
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
def _handle(R, e, t, sbar, base, out):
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
def _segment_closed_form(X, Ds, a, b):
    """Uniform-weight segment solve in closed form (exactly Eq. (5) on the segment).

    With uniform weights row ``i`` of ``L`` is ``−h_i/2`` for the second difference
    ``h_i = x_{i−1} − 2x_i + x_{i+1}``, so the segment problem is ``min ‖h + 2Δ‖²`` subject to
    the two linear conditions that the fixed ends impose on ``h`` (total turn of the first
    difference and total displacement). Its solution is ``h = −2Δ + λ₁ 1 + λ₂ (c − c̄)``,
    ``c_i = b − i``, with ``λ`` in closed form; cumulative sums give ``x``. O(ℓ), no
    factorisation, and accurate for any segment length (checked against the banded QR).
    """
    d = X.shape[1]
    ell = b - a
    N = ell - 1
    C1 = 0.5 * N * (N + 1)
    cbar = 0.5 * (N + 1)
    var = N * (N * N - 1) / 12.0
    for c in range(d):
        ga = X[a + 1, c] - X[a, c]
        gb = X[b, c] - X[b - 1, c]
        alpha = gb - ga
        beta = (X[b, c] - X[a, c]) - ell * ga
        sd = 0.0
        scd = 0.0
        for i in range(a + 1, b):
            sd += Ds[i, c]
            scd += (b - i) * Ds[i, c]
        lam1 = (alpha + 2.0 * sd) / N
        lam2 = (beta + 2.0 * scd - lam1 * C1) / var
        g = ga
        x = X[a + 1, c]
        for i in range(a + 1, b - 2):
            g += -2.0 * Ds[i, c] + lam1 + lam2 * ((b - i) - cbar)
            x += g
            X[i + 1, c] = x


@njit(cache=True)
def _c2_closed_form(X, Ds, S):
    """Uniform-weight c2 solve in closed form (exactly the banded solve of the c2 join).

    With uniform weights row ``i`` of ``L`` is ``−h_i/2`` (``h_i`` the second difference),
    so ``h_i = −2(D̃_i + r_i)`` with the residual ``r`` piecewise linear between its values
    ``ρ_k`` at the support points and ``ρ = 0`` at both ends (module docstring). Each
    segment's fixed ends give its first difference ``g`` in terms of ``ρ_k, ρ_{k+1}``; equal
    first differences at every interior support point (``g_out = g_in + h``) are a
    tridiagonal system in ``ρ`` — the moment equations of a cubic spline — solved by
    elimination, then cumulative sums give ``X`` (n, d) between the support samples set in
    ``X``. O(n), no factorisation of the n × n system.
    """
    d = X.shape[1]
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
            gfree[k, c] = (X[b, c] - X[a, c] - ck[c]) / ell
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
            x[c] = X[a, c]
        for i in range(a + 1, b):
            for c in range(d):
                x[c] += g[c]
                X[i, c] = x[c]
                r = (rho[k, c] * (b - i) + rho[k + 1, c] * (i - a)) / ell
                g[c] += -2.0 * (Ds[i, c] + r)


@njit(cache=True)
def _segment_banded(lo, di, up, Ds, X, a, b, out):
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
    return (1.0 - t) * _mean_stretch(shat, k) + t * _mean_stretch(shat, k + 1)


@njit(cache=True, inline="always")
def join_rows(S, k, join):
    """Local rows ``lo … hi − 1`` of segment ``k`` (of ``a … b``) whose rotated Laplacian
    coordinates the join uses: c1 the interior ``1 … ℓ − 1``; c2 also the support sample
    ``a`` (and ``b`` for the last segment), whose own Laplacian row joins the segments."""
    ell = S[k + 1] - S[k]
    if join == JOIN_C1:
        return 1, ell
    return 0, ell + 1 if k == S.shape[0] - 2 else ell


@njit(cache=True)
def rotated_coordinates(delta, tau, S, Rhat, shat, scale, join, Ds):
    """Rotated (and stretched) Laplacian coordinates of §3.5 into ``Ds`` (n, d).

    Rotations are SLERPed along each segment, ``R_i δ_i = R̂_k exp(τ_i θ [a]×) δ_i`` (the
    exponential applied by Rodrigues), so they are continuous across support points. The
    stretch is ``ŝ_k`` per segment for c1 (only interior rows of segments with ℓ ≥ 4 are
    written) and :func:`join_scale` for c2 (every row is written).
    """
    d = Ds.shape[1]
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
                Ds[i, r] = f * v[r]


@njit(cache=True)
def _reconstruct_c2(
    P, S, delta, tau, Phat, Rhat, shat, That, scale, uniform, join, on_support, row_w, lo, di,
    up, X,
):  # fmt: skip
    """Trajectory reconstruction of §3.5 with the c2 join, writing the full path into
    ``X`` (n, d): one LTE solve (Eq. (5)) of the whole path with the rows of ``L`` weighted
    by ``row_w`` (n,) (the interior ones, the support samples' own included) and the support
    points (``on_support`` (n,) marks them) as hard constraints.

    ``delta`` (n, d) are the fine Laplacian coordinates ``Δ = L P``; ``tau`` (n,) the
    arc-length fraction of every sample within its segment; ``lo, di, up`` the fine
    Laplacian bands (used when ``uniform`` is false). Returns 0 or ``SINGULAR``. The
    arguments are those of :func:`_reconstruct_c1` (one call for both joins); a kernel per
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
                X[i, c] = fixval[i, c]
        _c2_closed_form(X, Ds, S)
        return 0
    no_idx = np.zeros(0, dtype=np.int64)  # not the global: read-only in a kernel
    return banded_lstsq(lo, di, up, Ds, row_w, on_support, fixval, no_idx, Ds[:0], 1.0, X)


@njit(cache=True)
def _reconstruct_c1(
    P, S, delta, tau, Phat, Rhat, shat, That, scale, uniform, join, on_support, row_w, lo, di,
    up, X,
):  # fmt: skip
    """Trajectory reconstruction of §3.5 with the c1 join (the paper), writing the full path
    into ``X`` (n, d): per segment an LTE solve with the two ends and the C¹ handles of
    Eq. (18) fixed. Arguments as in :func:`_reconstruct_c2` (``on_support`` and ``row_w``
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
            X[a, c] = Phat[k, c]
            X[b, c] = Phat[k + 1, c]
        ell = b - a
        if ell == 1:
            continue
        sa = _mean_stretch(shat, k) if scale else 1.0
        sb = _mean_stretch(shat, k + 1) if scale else 1.0
        for c in range(d):
            e[c] = P[a + 1, c] - P[a, c]
        _handle(Rhat[k], e, That[k], sa, Phat[k], cp)
        for c in range(d):
            e[c] = P[b - 1, c] - P[b, c]
        _handle(Rhat[k + 1], e, That[k + 1], sb, Phat[k + 1], cm)
        if ell == 2:
            for c in range(d):
                X[a + 1, c] = 0.5 * (cp[c] + cm[c])
            continue
        for c in range(d):
            X[a + 1, c] = cp[c]
            X[b - 1, c] = cm[c]
        if ell == 3:
            continue
        if uniform:
            _segment_closed_form(X, Ds, a, b)
        else:
            out = np.empty((ell + 1, d))
            rc = _segment_banded(lo, di, up, Ds, X, a, b, out)
            if rc != 0:
                return rc
            for i in range(a + 2, b - 1):
                for c in range(d):
                    X[i, c] = out[i - a, c]
    return 0


@njit(cache=True)
def _support_weight_values(S, n, uniform, lo, di, up):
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
            _segment_closed_form(col, zero, a, b)
            for i in range(a + 2, b - 1):
                alpha[i] = col[i, 0]
        else:
            out = np.empty((ell + 1, 1))
            _segment_banded(lo, di, up, zero, col, a, b, out)
            for i in range(a + 2, b - 1):
                alpha[i] = out[i - a, 0]
    return alpha


@njit(cache=True)
def _segment_tau(P, S):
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


class MultiresPlan:
    """Everything of the multiresolution method that depends only on the path, the
    constraint indices and the options; :meth:`deform` does the rest.

    Parameters
    ----------
    P : array, shape (n, d)
        Validated path [m], ``d`` in {2, 3}.
    idx : array of int64, shape (p,)
        Validated constraint indices (sorted, unique).
    S : array of int64, shape (m,)
        Support indices (contain 0, n − 1 and ``idx``).
    adaption, scaling, weights, join : str
        Variant names (validated by the caller).
    iterations : int
        Adaption iterations: ARAP rounds, or ``u`` of Table 1 — its cap if ``adaptive``.
    omega : float
        Constraint weight (``inf`` = hard).
    bands : tuple of arrays
        The fine Laplacian bands for ``weights``.
    adaptive : bool
        "tangent"/"arun" only: stop the Table 1 iteration when the coarse E2 stops
        decreasing (:func:`adapt`) instead of running ``iterations`` rounds.

    Attributes
    ----------
    last_iterations : int
        Iterations whose result the last :meth:`adapt` returned (0 before the first).
    """

    def __init__(
        self,
        P: np.ndarray,
        idx: np.ndarray,
        S: np.ndarray,
        *,
        adaption: str,
        scaling: str,
        weights: str,
        iterations: int,
        omega: float,
        bands: tuple[np.ndarray, np.ndarray, np.ndarray],
        join: str = "c1",
        adaptive: bool = False,
    ) -> None:
        self.P = P
        self.S = S
        n, d = P.shape
        m = S.shape[0]
        self.variant = ADAPTIONS.get(adaption)
        self.scale_recon, self.scale_adapt = SCALINGS.get(scaling)
        if self.scale_adapt and self.variant == ADAPTIONS.get("arap"):
            raise InputError(
                "scaling",
                '"none" or "reconstruction" with adaption="arap" (ARAP keeps edge lengths itself)',
                scaling,
            )
        self.join = JOINS.get(join)
        self.on_support = np.zeros(n, dtype=np.bool_)
        self.on_support[S] = True
        # c2 rows: all of L but the two end rows, which are first differences and would hold
        # the original end speed however much the first and last segments stretch
        self.row_w = np.ones(n)
        self.row_w[0] = self.row_w[-1] = 0.0
        self.adaptive = adaptive and self.variant != ADAPTIONS.get("arap")
        self.iterations = iterations
        self.last_iterations = 0
        self.warm_start = True
        self.omega = omega
        self.uniform = weights == "uniform"
        self.bands = bands
        self.delta = apply_bands(*bands, P)
        self.tau = _segment_tau(P, S)
        # Coarse level: scale-dependent weights as in Eq. (9).
        Pc = np.ascontiguousarray(P[S])
        ec = edge_lengths(Pc)
        tiny = np.flatnonzero(ec <= 1e-12 * max(1.0, float(np.abs(Pc).max())))
        if tiny.size:
            k = int(tiny[0])
            raise InputError(
                "n_support",
                "support points at distinct positions",
                f"samples {int(S[k])} and {int(S[k + 1])} coincide",
            )
        self.Pc = Pc
        self.ec = ec
        self.wc = 1.0 / ec
        # Coarse ARAP weighs relative edge errors (1/l²): coarse edges range from one fine
        # edge (adjacent constrained samples) to a whole segment, and with 1/l weights the
        # short ones — which carry the end orientations a user fixes — would not count.
        self.wa = self.wc * self.wc
        self.cbands = bands_from_edge_weights(self.wc)
        self.delta_c = apply_bands(*self.cbands, Pc)
        self.Tc = np.empty_like(Pc)
        tangents(Pc, self.Tc)
        self.cpos = np.searchsorted(S, idx).astype(np.int64)
        self.fixed = np.zeros(m, dtype=np.bool_)
        if math.isinf(omega):
            self.fixed[self.cpos] = True
        if self.adaptive and self.fixed.all():
            # every iterate is the hard positions (the optimiser's setting, where the
            # Jacobian takes P̂ = Y): the second would only confirm the first
            self.iterations = 1
        self._out_shape = (n, d)
        self._weights: sp.csr_array | None = None

    def adapt(self, pos: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Run the adaption for constraint positions ``pos`` (p, d): ``P̂, R̂, ŝ, T̂``."""
        m, d = self.Pc.shape
        Phat = np.empty((m, d))
        Rhat = np.empty((m, d, d))
        shat = np.ones(m - 1)
        That = np.empty((m, d))
        taken = np.zeros(1, dtype=np.int64)
        fixval = np.zeros((m, d))
        if math.isinf(self.omega):
            fixval[self.cpos] = pos
            cidx, cval, cw = _NO_IDX, pos[:0], 1.0
        else:
            cidx, cval, cw = self.cpos, pos, self.omega
        rc = adapt(
            self.Pc,
            self.wc,
            self.wa,
            *self.cbands,
            self.delta_c,
            self.Tc,
            self.ec,
            self.fixed,
            fixval,
            cidx,
            cval,
            cw,
            self.variant,
            self.iterations,
            self.adaptive,
            self.scale_adapt,
            self.warm_start,
            Phat,
            Rhat,
            shat,
            That,
            taken,
        )
        if rc != 0:
            raise SolverError("the support-point system is singular")
        self.last_iterations = int(taken[0])
        _align_unit_edges(Rhat, Phat, self.P, self.S, np.empty(m, dtype=np.int64))
        return Phat, Rhat, shat, That

    def support_weights(self) -> sp.csr_array:
        """The linear map from support points to the path for fixed rotations.

        The reconstruction (§3.5) is linear in ``P̂`` once ``R̂, ŝ, T̂`` are fixed: every
        sample of segment ``k`` is ``X_i = α_i p̂_k + (1 − α_i) p̂_{k+1} + r_i(R̂, ŝ)``, the
        same scalar weights in every coordinate (the C¹ handles move with their support
        point). With the c2 join every ``X_i`` is a combination of all ``p̂_k`` (one global
        solve; the weights decay away from sample ``i``). Returns ``W``,
        ``scipy.sparse.csr_array, shape (n, m)``, with
        ``X(P̂ + dP̂) − X(P̂) = W dP̂`` exactly for fixed rotations — what an optimiser moving
        the support points needs for its gradient (``∂c/∂P̂ = Wᵀ ∂c/∂X``).
        """
        if self._weights is None and self.join == JOIN_C2:
            # one global solve: every support point moves the whole path (the columns of
            # the c2 solve's response to unit support positions, Laplacian coordinates 0)
            n, m = self._out_shape[0], self.S.size
            fixval = np.zeros((n, m))
            fixval[self.S, np.arange(m)] = 1.0
            W = np.empty((n, m))
            zero = np.zeros((n, m))
            banded_lstsq(*self.bands, zero, self.row_w, self.on_support, fixval, _NO_IDX,
                         zero[:0], 1.0, W)  # fmt: skip
            self._weights = sp.csr_array(W)
        if self._weights is None:
            n = self._out_shape[0]
            alpha = _support_weight_values(self.S, n, self.uniform, *self.bands)
            seg = np.searchsorted(self.S, np.arange(n), side="right") - 1
            seg = np.minimum(seg, self.S.size - 2)
            is_support = np.zeros(n, dtype=bool)
            is_support[self.S] = True
            rows = np.arange(n)
            left = np.where(is_support, 0.0, alpha)
            left[self.S[:-1]] = 1.0
            right = np.where(is_support, 0.0, 1.0 - alpha)
            right[-1] = 1.0
            data = np.concatenate([left, right])
            r = np.concatenate([rows, rows])
            c = np.concatenate([seg, seg + 1])
            keep = data != 0.0
            self._weights = sp.csr_array((data[keep], (r[keep], c[keep])), shape=(n, self.S.size))
        return self._weights

    def reconstruct(
        self, Phat: np.ndarray, Rhat: np.ndarray, shat: np.ndarray, That: np.ndarray
    ) -> np.ndarray:
        """§3.5 for given adaption outputs: the full path, ``array, shape (n, d)`` [m]."""
        X = np.empty(self._out_shape)
        reconstruct = _reconstruct_c2 if self.join == JOIN_C2 else _reconstruct_c1
        rc = reconstruct(
            self.P,
            self.S,
            self.delta,
            self.tau,
            np.ascontiguousarray(Phat, dtype=np.float64),
            np.ascontiguousarray(Rhat, dtype=np.float64),
            np.ascontiguousarray(shat, dtype=np.float64),
            np.ascontiguousarray(That, dtype=np.float64),
            self.scale_recon,
            self.uniform,
            self.join,
            self.on_support,
            self.row_w,
            *self.bands,
            X,
        )
        if rc != 0:  # pragma: no cover - fixed segment ends make every solve regular
            raise SolverError("a reconstruction solve is singular")
        return X

    def deform(self, pos: np.ndarray) -> np.ndarray:
        """The deformed path, ``array, shape (n, d)`` [m], for validated ``pos`` (p, d)."""
        return self.reconstruct(*self.adapt(pos))
