"""Per-vertex (1-ring) rotation fits on a path graph.

The 1-ring of vertex ``i`` is its edges ``e_ij = p_j − p_i``, ``j ∈ N_i = {i−1, i+1}``.
These kernels fit, for every vertex, the rotation that best maps the ring of one path
onto the ring of another (Arun's method, Eq. (8)/(10)); ARAP's local step, the similarity
measures E2/E3 and the journal's adaption variant all use them.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from wamopt.deformation.rotations import arun, arun_work

__all__ = ["ring_energy", "ring_rotations"]


@njit(cache=True)
def ring_rotations(A, B, w, R, cond):
    """Rotations ``R_i`` minimising ``Σ_{j∈N_i} w_ij ‖R_i (a_j − a_i) − (b_j − b_i)‖²``.

    Parameters
    ----------
    A, B : array, shape (n, d)
        Source and target paths.
    w : array, shape (n − 1,)
        Edge weights ``w_{i,i+1}``.
    R : array, shape (n, d, d)
        Output rotations.
    cond : array, shape (n,)
        Output conditioning of each fit (see :func:`~wamopt.deformation.rotations.arun`).
    """
    n, d = A.shape
    H = np.empty((d, d))
    work, lam = arun_work()
    for i in range(n):
        H[:, :] = 0.0
        for j in (i - 1, i + 1):
            if j < 0 or j >= n:
                continue
            wij = w[min(i, j)]
            for r in range(d):
                ar = A[j, r] - A[i, r]
                for c in range(d):
                    H[r, c] += wij * ar * (B[j, c] - B[i, c])
        cond[i] = arun(H, R[i], work, lam)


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
