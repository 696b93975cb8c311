"""Compiled GJK distances between convex bodies: link geometries against obstacles, for all
(sample, geometry, obstacle) pairs of a batch in one call.

The Gilbert–Johnson–Keerthi algorithm (Gilbert, Johnson & Keerthi, IEEE J. Robotics and
Automation 4(2), 1988; the termination test and sub-simplex search as in van den Bergen,
"Collision Detection in Interactive 3D Environments", 2003, §4.3) iterates on the Minkowski
difference ``A − B``: ``v`` is the point of the current simplex closest to the origin,
``w = s_A(−v) − s_B(v)`` the support point against it, and ``v·w/‖v‖ <= d <= ‖v‖`` bounds
the distance ``d`` of the bodies' cores. The iteration stops when the two bounds agree to
``GJK_TOLERANCE``; it is exact up to rounding for polytopes (it ends on a face of ``A − B``)
and converges for curved bodies. Balls and capsules enter by their cores (a point, a segment)
and a margin, their radius, so that their distances are exact too.

Only separated bodies are answered: pairs whose cores come closer than the margins plus
``MIN_SEPARATION`` (contact, penetration) or whose iteration did not converge come back
flagged, for a penetration-depth method (coal's EPA) to take.

Shape kinds: :data:`~wamopt.robot.collision.closed_form.SPHERE`, ``CYLINDER``, ``CAPSULE``,
``BOX`` (parameters: radius, half length or half sizes, as the closed forms) and
:data:`CONVEX` (the vertices of a convex hull, rows ``vs[g]:vs[g + 1]`` of a vertex array).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from wamopt.robot.collision.closed_form import BOX, CAPSULE, CYLINDER, SPHERE

#: Shape kind of a convex hull given by its vertices.
CONVEX = 4
#: [m]: GJK stops when its upper and lower distance bounds agree to this.
GJK_TOLERANCE = 1e-12
#: Iterations before a pair is handed back as not converged.
GJK_MAX_ITERATIONS = 100
#: [m]: when rounding stops the progress first, the bounds must agree to this.
GJK_STALL_TOLERANCE = 1e-10
#: [m]: separations below this are handed back (contact: EPA's).
MIN_SEPARATION = 1e-6


@njit(cache=True, inline="always")
def margin(kind, par):
    """The part of a shape GJK leaves out [m]: a ball's or a capsule's radius."""
    return par[0] if kind in (SPHERE, CAPSULE) else 0.0


@njit(cache=True, inline="always")
def support(kind, par, V, v0, v1, R, p, d0, d1, d2, out):
    """``out (3,)``: a point of the shape's core at pose ``(R, p)`` farthest along the world
    direction ``(d0, d1, d2)`` (vertices ``V[v0:v1]`` for :data:`CONVEX`)."""
    l0 = R[0, 0] * d0 + R[1, 0] * d1 + R[2, 0] * d2  # the direction in the shape's frame
    l1 = R[0, 1] * d0 + R[1, 1] * d1 + R[2, 1] * d2
    l2 = R[0, 2] * d0 + R[1, 2] * d1 + R[2, 2] * d2
    s0 = s1 = s2 = 0.0
    if kind == CAPSULE:
        s2 = par[1] if l2 >= 0.0 else -par[1]
    elif kind == CYLINDER:
        rho = math.sqrt(l0 * l0 + l1 * l1)
        if rho > 0.0:
            s0 = par[0] * l0 / rho
            s1 = par[0] * l1 / rho
        s2 = par[1] if l2 >= 0.0 else -par[1]
    elif kind == BOX:
        s0 = par[0] if l0 >= 0.0 else -par[0]
        s1 = par[1] if l1 >= 0.0 else -par[1]
        s2 = par[2] if l2 >= 0.0 else -par[2]
    elif kind == CONVEX:
        best = -np.inf
        for t in range(v0, v1):
            h = V[t, 0] * l0 + V[t, 1] * l1 + V[t, 2] * l2
            if h > best:
                best = h
                s0, s1, s2 = V[t, 0], V[t, 1], V[t, 2]
    for a in range(3):
        out[a] = p[a] + R[a, 0] * s0 + R[a, 1] * s1 + R[a, 2] * s2


@njit(cache=True, inline="always")
def _dot(W, i, j):
    return W[i, 0] * W[j, 0] + W[i, 1] * W[j, 1] + W[i, 2] * W[j, 2]


@njit(cache=True, inline="always")
def _segment(W, i, j, X, F, r):
    """Closest point of segment ``W[i] W[j]`` to the origin: its support, 1 or 2 points
    ``X[r, :c]`` with weights ``F[r, :c]``; returns ``c`` and the squared distance."""
    e0, e1, e2 = W[j, 0] - W[i, 0], W[j, 1] - W[i, 1], W[j, 2] - W[i, 2]
    ee = e0 * e0 + e1 * e1 + e2 * e2
    t = -(W[i, 0] * e0 + W[i, 1] * e1 + W[i, 2] * e2) / ee if ee > 0.0 else 0.0
    if t <= 0.0:
        X[r, 0], F[r, 0] = i, 1.0
        return 1, _dot(W, i, i)
    if t >= 1.0:
        X[r, 0], F[r, 0] = j, 1.0
        return 1, _dot(W, j, j)
    x0, x1, x2 = W[i, 0] + t * e0, W[i, 1] + t * e1, W[i, 2] + t * e2
    X[r, 0], F[r, 0], X[r, 1], F[r, 1] = i, 1.0 - t, j, t
    return 2, x0 * x0 + x1 * x1 + x2 * x2


@njit(cache=True)
def _copy_support(X, F, src, dst, c):
    for t in range(c):
        X[dst, t], F[dst, t] = X[src, t], F[src, t]


@njit(cache=True, inline="always")
def _edge_dots(W, v, ab0, ab1, ab2, ac0, ac1, ac2):
    """``(−ab · W[v], −ac · W[v])``: Ericson's ``d`` pair of the triangle's vertex ``v``
    (the offsets of the origin along the edges ab and ac, seen from ``W[v]``)."""
    d_ab = -(ab0 * W[v, 0] + ab1 * W[v, 1] + ab2 * W[v, 2])
    d_ac = -(ac0 * W[v, 0] + ac1 * W[v, 1] + ac2 * W[v, 2])
    return d_ab, d_ac


@njit(cache=True)
def _triangle(W, i, j, k, X, F, r):
    """Closest point of triangle ``W[i] W[j] W[k]`` to the origin (Ericson, "Real-Time
    Collision Detection", 2005, §5.1.5: the Voronoi regions of vertices, edges, face): its
    support ``X[r, :c]``, weights ``F[r, :c]`` (row ``r + 1``: scratch); returns ``c`` and
    the squared distance. A degenerate triangle: the best of its edges."""
    ab0, ab1, ab2 = W[j, 0] - W[i, 0], W[j, 1] - W[i, 1], W[j, 2] - W[i, 2]
    ac0, ac1, ac2 = W[k, 0] - W[i, 0], W[k, 1] - W[i, 1], W[k, 2] - W[i, 2]
    d1, d2 = _edge_dots(W, i, ab0, ab1, ab2, ac0, ac1, ac2)
    if d1 <= 0.0 and d2 <= 0.0:
        X[r, 0], F[r, 0] = i, 1.0
        return 1, _dot(W, i, i)
    d3, d4 = _edge_dots(W, j, ab0, ab1, ab2, ac0, ac1, ac2)
    if d3 >= 0.0 and d4 <= d3:
        X[r, 0], F[r, 0] = j, 1.0
        return 1, _dot(W, j, j)
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        return _segment(W, i, j, X, F, r)
    d5, d6 = _edge_dots(W, k, ab0, ab1, ab2, ac0, ac1, ac2)
    if d6 >= 0.0 and d5 <= d6:
        X[r, 0], F[r, 0] = k, 1.0
        return 1, _dot(W, k, k)
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        return _segment(W, i, k, X, F, r)
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        return _segment(W, j, k, X, F, r)
    den = va + vb + vc
    n0 = ab1 * ac2 - ab2 * ac1
    n1 = ab2 * ac0 - ab0 * ac2
    n2 = ab0 * ac1 - ab1 * ac0
    nn = n0 * n0 + n1 * n1 + n2 * n2
    ll = (ab0 * ab0 + ab1 * ab1 + ab2 * ab2) * (ac0 * ac0 + ac1 * ac1 + ac2 * ac2)
    if den <= 0.0 or nn <= 1e-24 * ll:  # (nearly) collinear: the best edge
        c, best = _segment(W, i, j, X, F, r)
        c2, d = _segment(W, i, k, X, F, r + 1)
        if d < best:
            c, best = c2, d
            _copy_support(X, F, r + 1, r, c)
        c2, d = _segment(W, j, k, X, F, r + 1)
        if d < best:
            c, best = c2, d
            _copy_support(X, F, r + 1, r, c)
        return c, best
    v = vb / den
    w = vc / den
    x0 = W[i, 0] + ab0 * v + ac0 * w
    x1 = W[i, 1] + ab1 * v + ac1 * w
    x2 = W[i, 2] + ab2 * v + ac2 * w
    X[r, 0], F[r, 0] = i, 1.0 - v - w
    X[r, 1], F[r, 1] = j, v
    X[r, 2], F[r, 2] = k, w
    return 3, x0 * x0 + x1 * x1 + x2 * x2


@njit(cache=True)
def _outside(W, i, j, k, opp):
    """True if the origin lies strictly on the other side of plane ``W[i] W[j] W[k]`` than
    ``W[opp]``."""
    ab0, ab1, ab2 = W[j, 0] - W[i, 0], W[j, 1] - W[i, 1], W[j, 2] - W[i, 2]
    ac0, ac1, ac2 = W[k, 0] - W[i, 0], W[k, 1] - W[i, 1], W[k, 2] - W[i, 2]
    n0 = ab1 * ac2 - ab2 * ac1
    n1 = ab2 * ac0 - ab0 * ac2
    n2 = ab0 * ac1 - ab1 * ac0
    s_origin = -(n0 * W[i, 0] + n1 * W[i, 1] + n2 * W[i, 2])
    s_opp = n0 * (W[opp, 0] - W[i, 0]) + n1 * (W[opp, 1] - W[i, 1]) + n2 * (W[opp, 2] - W[i, 2])
    return s_origin * s_opp < 0.0


@njit(cache=True)
def _closest(S, n, X, F):
    """Reduce the simplex ``W[:n]`` (``W, A, B = S[0], S[1], S[2]``: the points of ``A − B``
    and the bodies' support points) to the smallest sub-simplex holding its point closest
    to the origin, with barycentric weights ``F[0]``; returns the new size and the squared
    distance (size 4: the origin is inside). ``X (4, 4)`` int, ``F[1:]``: scratch."""
    W = S[0]
    if n == 1:
        F[0, 0] = 1.0
        return 1, _dot(W, 0, 0)
    if n == 2:
        k, dd = _segment(W, 0, 1, X, F, 1)
    elif n == 3:
        k, dd = _triangle(W, 0, 1, 2, X, F, 1)
    else:
        dd, k, inside = np.inf, 0, True
        for f in range(4):  # the faces, each with the vertex opposite it
            a, b, c, o = (0, 1, 2, 3) if f == 0 else (0, 1, 3, 2) if f == 1 else (
                (0, 2, 3, 1) if f == 2 else (1, 2, 3, 0))  # fmt: skip
            if _outside(W, a, b, c, o):
                inside = False
                kk, d = _triangle(W, a, b, c, X, F, 2)
                if d < dd:
                    dd, k = d, kk
                    _copy_support(X, F, 2, 1, kk)
        if inside:
            return 4, 0.0
    # the support comes ascending (every case above lists its points in order), so moving
    # the rows down never overwrites a row still needed
    for t in range(k):
        src = X[1, t]
        for a in range(3):
            S[0, t, a] = S[0, src, a]
            S[1, t, a] = S[1, src, a]
            S[2, t, a] = S[2, src, a]
        F[0, t] = F[1, t]
    return k, dd


@njit(cache=True)
def gjk(  # noqa: C901 - a compiled kernel (pyproject.toml, [tool.ruff.lint.mccabe])
    ka, pa, Va, a0, a1, Ra, ta, kb, pb, Vb, b0, b1, Rb, tb, c0, c1, c2, cutoff, a_out, b_out,
    S_work, F_work, X_work,
):  # fmt: skip
    """Distance [m] between shape ``a`` (kind ``ka``, parameters ``pa``, vertices
    ``Va[a0:a1]``, pose ``(Ra, ta)``) and shape ``b``, and their nearest points ``a_out``,
    ``b_out (3,)`` (world, on the surfaces), starting from the direction ``(c0, c1, c2)``
    (from ``b`` towards ``a``; a guess: the result does not depend on it beyond the
    tolerance). Returns ``nan`` when the bodies are closer than ``MIN_SEPARATION``
    (contact) or the iteration did not converge (module docstring), ``inf`` as soon as the
    lower bound exceeds ``cutoff`` [m] (provably farther; ``inf``: never).
    Scratch (allocated once per batch): ``S_work (7, 4, 3)``, ``F_work (5, 4)``,
    ``X_work (4, 4)`` int."""
    W, A, B, W0, A0, B0 = S_work[0], S_work[1], S_work[2], S_work[3], S_work[4], S_work[5]
    lam, lam0 = F_work[0], F_work[4]
    sa, sb, v = S_work[6, 0], S_work[6, 1], S_work[6, 2]
    # the first simplex point: the support points along the guess
    if c0 * c0 + c1 * c1 + c2 * c2 == 0.0:
        c0 = 1.0
    support(ka, pa, Va, a0, a1, Ra, ta, -c0, -c1, -c2, sa)
    support(kb, pb, Vb, b0, b1, Rb, tb, c0, c1, c2, sb)
    for a in range(3):
        A[0, a], B[0, a] = sa[a], sb[a]
        W[0, a] = sa[a] - sb[a]
        v[a] = W[0, a]
    n = 1
    lam[0] = 1.0
    vv = v[0] * v[0] + v[1] * v[1] + v[2] * v[2]
    converged = False
    ra, rb = margin(ka, pa), margin(kb, pb)
    core_cutoff = cutoff + ra + rb  # the cores' distance beyond which the bodies are farther
    for _ in range(GJK_MAX_ITERATIONS):
        if vv <= 0.0:
            break
        support(ka, pa, Va, a0, a1, Ra, ta, -v[0], -v[1], -v[2], sa)
        support(kb, pb, Vb, b0, b1, Rb, tb, v[0], v[1], v[2], sb)
        w0, w1, w2 = sa[0] - sb[0], sa[1] - sb[1], sa[2] - sb[2]
        vw = v[0] * w0 + v[1] * w1 + v[2] * w2
        if vw > 0.0 and vw * vw > core_cutoff * core_cutoff * vv:  # v·w/‖v‖ > cutoff
            return np.inf
        # ‖v‖ − v·w/‖v‖: the gap between the upper and lower distance bounds
        if vv - vw <= GJK_TOLERANCE * math.sqrt(vv):
            converged = True
            break
        for t in range(n):  # the simplex, should rounding stop the progress
            lam0[t] = lam[t]
            for a in range(3):
                W0[t, a], A0[t, a], B0[t, a] = W[t, a], A[t, a], B[t, a]
        W[n, 0], W[n, 1], W[n, 2] = w0, w1, w2
        for a in range(3):
            A[n, a], B[n, a] = sa[a], sb[a]
        m, dd = _closest(S_work, n + 1, X_work, F_work)
        if m == 4:  # the origin inside: contact
            break
        if dd >= vv:  # no progress (rounding): the last simplex, if its bounds agree
            converged = vv - vw <= GJK_STALL_TOLERANCE * math.sqrt(vv)
            for t in range(n):
                lam[t] = lam0[t]
                for a in range(3):
                    W[t, a], A[t, a], B[t, a] = W0[t, a], A0[t, a], B0[t, a]
            break
        n, vv = m, dd
        for a in range(3):
            s = 0.0
            for t in range(n):
                s += lam[t] * W[t, a]
            v[a] = s
    dist = math.sqrt(vv)
    if not converged or dist - ra - rb < MIN_SEPARATION:
        return np.nan
    for a in range(3):
        xa = 0.0
        xb = 0.0
        for t in range(n):
            xa += lam[t] * A[t, a]
            xb += lam[t] * B[t, a]
        u = v[a] / dist  # from b to a
        a_out[a] = xa - ra * u
        b_out[a] = xb + rb * u
    return dist - ra - rb


@njit(cache=True)
def box_face_distance(ka, pa, Va, a0, a1, Ra, ta, half, Rb, tb, cutoff, out_a, out_b, sa):
    """Distance [m] between shape ``a`` and a box (half sizes ``half``, pose ``(Rb, tb)``)
    where a face certifies it, and the nearest points ``out_a``, ``out_b (3,)``; ``nan``
    where none does.

    The box lies in the half-space behind each face plane, so the distance of ``a`` to that
    half-space — from ``a``'s support point ``s`` against the outer normal ``n`` — is a
    lower bound of the distance; when the foot of ``s`` on the plane lies on the face, that
    foot is a point of the box as far from ``s``, so the bound is the distance. Tried: the
    three faces towards ``a``'s origin, the one of the largest bound (the only candidate:
    every certified face gives the distance, hence the largest bound). ``inf`` when the
    bound exceeds ``cutoff`` [m] (provably farther). ``sa (3,)``: scratch.
    """
    best, fa, fs = -np.inf, -1, 1.0
    for ax in range(3):
        sg = 0.0
        for r in range(3):
            sg += Rb[r, ax] * (ta[r] - tb[r])
        sg = 1.0 if sg >= 0.0 else -1.0
        n0, n1, n2 = sg * Rb[0, ax], sg * Rb[1, ax], sg * Rb[2, ax]
        support(ka, pa, Va, a0, a1, Ra, ta, -n0, -n1, -n2, sa)
        h = n0 * (sa[0] - tb[0]) + n1 * (sa[1] - tb[1]) + n2 * (sa[2] - tb[2]) - half[ax]
        if h > best:
            best, fa, fs = h, ax, sg
            for r in range(3):
                out_a[r] = sa[r]
    ra = margin(ka, pa)
    if best - ra > cutoff:
        return np.inf
    if best - ra < MIN_SEPARATION:
        return np.nan
    for ax in range(3):  # the foot of the support point on the face's plane, on the face?
        if ax != fa:
            x = 0.0
            for r in range(3):
                x += Rb[r, ax] * (out_a[r] - tb[r])
            if abs(x) > half[ax]:
                return np.nan
    for r in range(3):
        n = fs * Rb[r, fa]
        out_b[r] = out_a[r] - best * n
        out_a[r] -= ra * n
    return best - ra


@njit(cache=True)
def nearest_kernel(  # noqa: C901 - a compiled kernel (pyproject.toml, [tool.ruff.lint.mccabe])
    Rw, pw, need, low, link_of, n_links, obstacles, g_kind, g_par, g_vs, g_V, o_kind, o_par,
    o_vs, o_V, o_R, o_c, slack, out, back_out, closest_out, pa_out, pb_out,
):  # fmt: skip
    """The closest geometry to each obstacle, by branch and bound over the candidate pairs.

    For every sample ``i`` and obstacle ``j`` in ``obstacles``, the candidate geometries
    (``need (n, G, m)``) are taken in increasing order of their distance's lower bound
    ``low (n, G, m)`` [m], the previous sample's closest geometry first (the order changes
    the work, not the result); a geometry whose bound exceeds the smallest distance found so far
    (plus ``slack`` [m]) is provably farther than the closest one and skipped, else its
    distance is computed: a box face's (:func:`box_face_distance`) where it certifies one,
    else :func:`gjk`'s, started from the direction the same geometry–obstacle pair ended with
    at the previous sample (the samples of a trajectory are close: a few iterations then);
    both stop early, skipping the geometry, once their lower bound exceeds that smallest
    distance (plus ``slack``).

    Outputs: ``out (n, G, m)`` [m] the computed distances (``inf``: not computed; also every
    geometry of a link with a skipped geometry whose distance exceeds the smallest, so that
    each finite link minimum is exact); ``back_out (n, G, m)`` the pairs handed back (contact:
    EPA's, left ``inf``); ``closest_out (n, m)`` the closest geometry among the computed ones
    (``-1``: none) with its nearest points ``pa_out``, ``pb_out (n, m, 3)`` on it and the obstacle.
    """
    n, G = pw.shape[0], pw.shape[1]
    guess = np.zeros((G, o_kind.shape[0], 3))
    S = np.empty((7, 4, 3))
    F = np.empty((5, 4))
    X = np.empty((4, 4), dtype=np.int64)
    order = np.empty(G, dtype=np.int64)
    skipped = np.empty(n_links, dtype=np.bool_)
    qa = np.empty(3)
    qb = np.empty(3)
    for j in obstacles:
        for i in range(n):
            # the candidates: the previous sample's closest first (the samples of a
            # trajectory are close), then by their lower bounds
            first = closest_out[i - 1, j] if i > 0 else -1
            c = 0
            for g in range(G):
                if need[i, g, j]:
                    t = c
                    while (
                        t > 0
                        and order[t - 1] != first
                        and (g == first or low[i, order[t - 1], j] > low[i, g, j])
                    ):
                        order[t] = order[t - 1]
                        t -= 1
                    order[t] = g
                    c += 1
            best = np.inf
            closest_out[i, j] = -1
            skipped[:] = False
            for t in range(c):
                k = order[t]
                if low[i, k, j] > best + slack:
                    skipped[link_of[k]] = True
                    continue
                u = guess[k, j]
                if u[0] == 0.0 and u[1] == 0.0 and u[2] == 0.0:
                    for a in range(3):
                        u[a] = pw[i, k, a] - o_c[j, a]
                d = np.nan
                cutoff = best + slack  # farther than this: skipped as well
                if o_kind[j] == BOX:
                    d = box_face_distance(
                        g_kind[k], g_par[k], g_V, g_vs[k], g_vs[k + 1], Rw[i, k], pw[i, k],
                        o_par[j], o_R[j], o_c[j], cutoff, qa, qb, S[6, 3],
                    )  # fmt: skip
                if d != d:
                    d = gjk(
                        g_kind[k], g_par[k], g_V, g_vs[k], g_vs[k + 1], Rw[i, k], pw[i, k],
                        o_kind[j], o_par[j], o_V, o_vs[j], o_vs[j + 1], o_R[j], o_c[j], u[0],
                        u[1], u[2], cutoff, qa, qb, S, F, X,
                    )  # fmt: skip
                if d == np.inf:
                    skipped[link_of[k]] = True
                    continue
                if d != d:
                    back_out[i, k, j] = True
                    continue
                out[i, k, j] = d
                for a in range(3):
                    u[a] = qa[a] - qb[a]  # the next sample starts from here
                if d < best or (d == best and k < closest_out[i, j]):  # ties: the first geometry
                    best = d
                    closest_out[i, j] = k
                    for a in range(3):
                        pa_out[i, j, a] = qa[a]
                        pb_out[i, j, a] = qb[a]
            for g in range(G):  # a link with a skipped geometry: exact only if the closest
                if skipped[link_of[g]] and out[i, g, j] > best:
                    out[i, g, j] = np.inf
