"""Per-vertex (1-ring) rotation fits on a path graph.

The 1-ring of vertex ``i`` is its edges ``e_ij = p_j − p_i``, ``j ∈ N_i = {i−1, i+1}``.
These kernels fit, for every vertex, the rotation that best maps the ring of one path
onto the ring of another (Arun's method, Eq. (8)/(10)); ARAP's local step, the similarity
measures E2/E3 and the journal's adaption variant all use them.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from wamopt.deformation.rotations import RANK1_TOL, arun2, minimal_rotation

__all__ = ["ring_energy", "ring_rotations"]


@njit(cache=True)
def _unit(x, y, z):
    n = math.sqrt(x * x + y * y + z * z)
    if n == 0.0:
        return 0.0, 0.0, 0.0, 0.0
    return x / n, y / n, z / n, n


@njit(cache=True)
def _ring_fit3(a1, a2, b1, b2, w1, w2, R_out):
    """Optimal proper rotation for a 3-D ring of at most two edges, in closed form.

    Maximises ``w₁ b₁ᵀ R a₁ + w₂ b₂ᵀ R a₂`` (pass ``w₂ = 0`` for a one-edge ring). The
    covariance has rank ≤ 2, so the optimum maps the plane of ``a₁, a₂`` onto the plane of
    ``b₁, b₂`` — with the normals matched either way round — followed by the optimal
    in-plane turn, a 2-D Procrustes problem with the closed form ``cos θ = A/√(A²+B²)``,
    ``sin θ = B/√(A²+B²)``. The larger of the two candidates is the Kabsch/Arun optimum;
    no SVD, no iteration. Returns the sine of the smaller of the two ring angles (0 when
    the twist about a single direction is undetermined).
    """
    ex, ey, ez, na1 = _unit(a1[0], a1[1], a1[2])
    gx, gy, gz, sa = _unit(
        a1[1] * a2[2] - a1[2] * a2[1], a1[2] * a2[0] - a1[0] * a2[2], a1[0] * a2[1] - a1[1] * a2[0]
    )
    px, py, pz, nb1 = _unit(b1[0], b1[1], b1[2])
    qx, qy, qz, sb = _unit(
        b1[1] * b2[2] - b1[2] * b2[1], b1[2] * b2[0] - b1[0] * b2[2], b1[0] * b2[1] - b1[1] * b2[0]
    )
    na2 = math.sqrt(a2[0] ** 2 + a2[1] ** 2 + a2[2] ** 2)
    nb2 = math.sqrt(b2[0] ** 2 + b2[1] ** 2 + b2[2] ** 2)
    cond = 0.0
    if w2 != 0.0 and na1 * na2 > 0.0 and nb1 * nb2 > 0.0:
        cond = min(sa / (na1 * na2), sb / (nb1 * nb2))
    if cond < RANK1_TOL:
        # Rank 1 (or one edge): R â = ĉ with ĉ ∝ Hᵀ â fixes R up to the twist about â.
        if na2 > na1 and w2 != 0.0:
            ex, ey, ez, _ = _unit(a2[0], a2[1], a2[2])
        c = np.empty(3)
        u = np.empty(3)
        k1 = w1 * (a1[0] * ex + a1[1] * ey + a1[2] * ez)
        k2 = w2 * (a2[0] * ex + a2[1] * ey + a2[2] * ez)
        for r in range(3):
            c[r] = k1 * b1[r] + k2 * b2[r]
        cx, cy, cz, nc = _unit(c[0], c[1], c[2])
        if nc == 0.0 or (ex == 0.0 and ey == 0.0 and ez == 0.0):
            for r in range(3):
                for q in range(3):
                    R_out[r, q] = 1.0 if r == q else 0.0
            return 0.0
        u[0], u[1], u[2] = ex, ey, ez
        c[0], c[1], c[2] = cx, cy, cz
        minimal_rotation(u, c, R_out)
        return 0.0
    # Frames (e, f, g) of the source plane and (p, h, q) of the target plane.
    fx, fy, fz = gy * ez - gz * ey, gz * ex - gx * ez, gx * ey - gy * ex
    hx, hy, hz = qy * pz - qz * py, qz * px - qx * pz, qx * py - qy * px
    A = 0.0
    B = 0.0
    A2 = 0.0
    B2 = 0.0
    for a, b, w in ((a1, b1, w1), (a2, b2, w2)):
        x = a[0] * ex + a[1] * ey + a[2] * ez
        y = a[0] * fx + a[1] * fy + a[2] * fz
        u_ = b[0] * px + b[1] * py + b[2] * pz
        v_ = b[0] * hx + b[1] * hy + b[2] * hz
        A += w * (x * u_ + y * v_)
        B += w * (x * v_ - y * u_)
        A2 += w * (x * u_ - y * v_)
        B2 -= w * (x * v_ + y * u_)
    if A2 * A2 + B2 * B2 > A * A + B * B:
        # Normals matched the other way round: target frame (p, −h, −q).
        A, B = A2, B2
        hx, hy, hz, qx, qy, qz = -hx, -hy, -hz, -qx, -qy, -qz
    T = math.sqrt(A * A + B * B)
    c_ = A / T
    s_ = B / T
    # R = [p h q] · Rot_z(θ) · [e f g]ᵀ
    c1x, c1y, c1z = c_ * px + s_ * hx, c_ * py + s_ * hy, c_ * pz + s_ * hz
    c2x, c2y, c2z = -s_ * px + c_ * hx, -s_ * py + c_ * hy, -s_ * pz + c_ * hz
    R_out[0, 0] = c1x * ex + c2x * fx + qx * gx
    R_out[0, 1] = c1x * ey + c2x * fy + qx * gy
    R_out[0, 2] = c1x * ez + c2x * fz + qx * gz
    R_out[1, 0] = c1y * ex + c2y * fx + qy * gx
    R_out[1, 1] = c1y * ey + c2y * fy + qy * gy
    R_out[1, 2] = c1y * ez + c2y * fz + qy * gz
    R_out[2, 0] = c1z * ex + c2z * fx + qz * gx
    R_out[2, 1] = c1z * ey + c2z * fy + qz * gy
    R_out[2, 2] = c1z * ez + c2z * fz + qz * gz
    return cond


@njit(cache=True)
def ring_rotations(A, B, w, R_out, cond_out):
    """Rotations ``R_i`` minimising ``Σ_{j∈N_i} w_ij ‖R_i (a_j − a_i) − (b_j − b_i)‖²``.

    Parameters
    ----------
    A, B : array, shape (n, d)
        Source and target paths.
    w : array, shape (n − 1,)
        Edge weights ``w_{i,i+1}``.
    R_out : array, shape (n, d, d)
        Output rotations.
    cond_out : array, shape (n,)
        Output conditioning of each fit: below ``RANK1_TOL`` the twist is undetermined.
    """
    n, d = A.shape
    a1 = np.empty(d)
    a2 = np.empty(d)
    b1 = np.empty(d)
    b2 = np.empty(d)
    H = np.empty((d, d))
    for i in range(n):
        # Ring edges: to the previous sample (if any) first, then to the next.
        j1 = i - 1 if i > 0 else i + 1
        j2 = i + 1 if (i > 0 and i < n - 1) else -1
        w1 = w[min(i, j1)]
        w2 = w[i] if j2 >= 0 else 0.0
        for c in range(d):
            a1[c] = A[j1, c] - A[i, c]
            b1[c] = B[j1, c] - B[i, c]
            a2[c] = A[j2, c] - A[i, c] if j2 >= 0 else 0.0
            b2[c] = B[j2, c] - B[i, c] if j2 >= 0 else 0.0
        if d == 3:
            cond_out[i] = _ring_fit3(a1, a2, b1, b2, w1, w2, R_out[i])
        else:
            for r in range(d):
                for c in range(d):
                    H[r, c] = w1 * a1[r] * b1[c] + w2 * a2[r] * b2[c]
            cond_out[i] = arun2(H, R_out[i])  # 2-D: not arun, so 3-D runs skip its compile


@njit(cache=True)
def ring_energy(P, Q, w, with_scale):
    """``E2`` (``with_scale=False``) or ``E3`` (``True``) between paths ``P`` and ``Q``.

    ``E2 = Σ_i Σ_{j∈N_i} w_ij ‖(p_j − p_i) − R_i (q_j − q_i)‖²`` with ``R_i`` the best proper
    rotation (Eq. (8)); ``E3`` adds the best per-vertex scale ``c_i ≥ 0`` in front of ``R_i``.
    """
    n, d = P.shape
    R = np.empty((n, d, d))
    cond = np.empty(n)
    ring_rotations(Q, P, w, R, cond)
    total = 0.0
    rq = np.empty(d)
    for i in range(n):
        num = 0.0
        den = 0.0
        ee = 0.0
        for j in (i - 1, i + 1):
            if j < 0 or j >= n:
                continue
            wij = w[min(i, j)]
            for r in range(d):
                acc = 0.0
                for c in range(d):
                    acc += R[i, r, c] * (Q[j, c] - Q[i, c])
                rq[r] = acc
            for r in range(d):
                e = P[j, r] - P[i, r]
                num += wij * e * rq[r]
                den += wij * rq[r] * rq[r]
                ee += wij * e * e
        if with_scale:
            scale = max(num, 0.0) / den if den > 0.0 else 0.0
            total += ee - 2.0 * scale * num + scale * scale * den
        else:
            total += ee - 2.0 * num + den
    return max(total, 0.0)
