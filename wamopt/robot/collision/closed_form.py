"""The compiled kernels of the arm–obstacle distances: link placement by forward
kinematics, exact closed-form sphere–{sphere, capsule, cylinder, box} signed distances and
nearest points, their joint gradients (normal velocity of the nearest point), and the
bounding-capsule pruning of (link, obstacle) pairs."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from wamopt.robot import _kernels as K

#: Geometry kinds of the closed-form kernels (a mesh or other shape: -1).
SPHERE, CYLINDER, CAPSULE, BOX = 0, 1, 2, 3


@njit(cache=True)
def sphere_signed_distance(kind, par, R, p, c, r):
    """Signed distance between a sphere (center ``c``, radius ``r``) and a primitive with pose
    ``(R, p)``: the centre's signed distance to the primitive minus ``r`` (exact for convex
    primitives, also in penetration)."""
    x0 = c[0] - p[0]
    x1 = c[1] - p[1]
    x2 = c[2] - p[2]
    # local coordinates: Rᵀ (c − p)
    lx = R[0, 0] * x0 + R[1, 0] * x1 + R[2, 0] * x2
    ly = R[0, 1] * x0 + R[1, 1] * x1 + R[2, 1] * x2
    lz = R[0, 2] * x0 + R[1, 2] * x1 + R[2, 2] * x2
    if kind == SPHERE:
        return math.sqrt(lx * lx + ly * ly + lz * lz) - par[0] - r
    if kind == CAPSULE:
        z = min(par[1], max(-par[1], lz))
        dz = lz - z
        return math.sqrt(lx * lx + ly * ly + dz * dz) - par[0] - r
    if kind == CYLINDER:
        dr = math.sqrt(lx * lx + ly * ly) - par[0]
        dz = abs(lz) - par[1]
        if dr <= 0.0 and dz <= 0.0:
            return max(dr, dz) - r
        a = max(dr, 0.0)
        b = max(dz, 0.0)
        return math.sqrt(a * a + b * b) - r
    # box
    qx = abs(lx) - par[0]
    qy = abs(ly) - par[1]
    qz = abs(lz) - par[2]
    ax = max(qx, 0.0)
    ay = max(qy, 0.0)
    az = max(qz, 0.0)
    return math.sqrt(ax * ax + ay * ay + az * az) + min(max(qx, max(qy, qz)), 0.0) - r


@njit(cache=True)
def place_geometry(R_f, p_f, c, gR, gp, R_out, p_out):
    """World pose of a geometry fixed in chain frame ``c`` (``c < 0``: the world) at local
    pose ``(gR, gp)``: ``R_out = R_f[c] gR``, ``p_out = p_f[c] + R_f[c] gp``."""
    for a in range(3):
        if c < 0:
            p_out[a] = gp[a]
            for b in range(3):
                R_out[a, b] = gR[a, b]
        else:
            s = p_f[c, a]
            for t in range(3):
                s += R_f[c, a, t] * gp[t]
            p_out[a] = s
            for b in range(3):
                s = 0.0
                for t in range(3):
                    s += R_f[c, a, t] * gR[t, b]
                R_out[a, b] = s


@njit(cache=True)
def geometry_poses_kernel(Q, Rj, pj, axis, kind, qi, Re, pe, g_chain, g_R, g_p, R_out, p_out):
    """World poses ``R_out (n, G, 3, 3)``, ``p_out (n, G, 3)`` of the collision geometries."""
    k = Rj.shape[0]
    G = g_chain.shape[0]
    R_f = np.empty((k + 1, 3, 3))
    p_f = np.empty((k + 1, 3))
    for i in range(Q.shape[0]):
        K.chain_frames(Q[i], Rj, pj, axis, kind, qi, Re, pe, R_f, p_f)
        for g in range(G):
            place_geometry(R_f, p_f, g_chain[g], g_R[g], g_p[g], R_out[i, g], p_out[i, g])


@njit(cache=True)
def closed_form_kernel(
    Q, Rj, pj, axis, kind, qi, Re, pe, g_chain, g_R, g_p, g_kind, g_par, centers, radii, out
):
    """``out (n, G, m)``: signed distance of geometry ``g`` to sphere ``j`` at sample ``i``."""
    k = Rj.shape[0]
    G = g_chain.shape[0]
    m = centers.shape[0]
    R_f = np.empty((k + 1, 3, 3))
    p_f = np.empty((k + 1, 3))
    Rw = np.empty((3, 3))
    pw = np.empty(3)
    for i in range(Q.shape[0]):
        K.chain_frames(Q[i], Rj, pj, axis, kind, qi, Re, pe, R_f, p_f)
        for g in range(G):
            place_geometry(R_f, p_f, g_chain[g], g_R[g], g_p[g], Rw, pw)
            for j in range(m):
                out[i, g, j] = sphere_signed_distance(
                    g_kind[g], g_par[g], Rw, pw, centers[j], radii[j]
                )


@njit(cache=True)
def closest_point(kind, par, R, p, c, out):
    """Closest point ``out (3,)`` (world) of a sphere/capsule/cylinder at pose ``(R, p)`` to
    an outside point ``c``; False if ``c`` is inside or the geometry is another kind."""
    x = np.empty(3)
    for a in range(3):
        x[a] = R[0, a] * (c[0] - p[0]) + R[1, a] * (c[1] - p[1]) + R[2, a] * (c[2] - p[2])
    loc = np.zeros(3)
    if kind in (SPHERE, CAPSULE):
        if kind == CAPSULE:
            loc[2] = min(par[1], max(-par[1], x[2]))
        dx, dy, dz = x[0] - loc[0], x[1] - loc[1], x[2] - loc[2]
        nd = math.sqrt(dx * dx + dy * dy + dz * dz)
        if nd <= par[0]:
            return False
        loc[0] += par[0] * dx / nd
        loc[1] += par[0] * dy / nd
        loc[2] += par[0] * dz / nd
    elif kind == CYLINDER:
        rho = math.sqrt(x[0] * x[0] + x[1] * x[1])
        inside_r = rho <= par[0]
        inside_z = abs(x[2]) <= par[1]
        if inside_r and inside_z:
            return False
        if inside_r:
            loc[0], loc[1] = x[0], x[1]
        else:
            loc[0], loc[1] = par[0] * x[0] / rho, par[0] * x[1] / rho
        loc[2] = min(par[1], max(-par[1], x[2]))
    else:
        return False
    for a in range(3):
        out[a] = p[a] + R[a, 0] * loc[0] + R[a, 1] * loc[1] + R[a, 2] * loc[2]
    return True


@njit(cache=True)
def distance_gradient_kernel(
    Q, Rj, pj, axis, kind, qi, Re, pe, g_chain, g_R, g_p, g_kind, g_par, centers, radii,
    pairs, dist_out, grad_out, exact_out,
):  # fmt: skip
    """:meth:`CollisionChecker.distance_gradients` for the closed-form backend."""
    k = Rj.shape[0]
    G = g_chain.shape[0]
    R_f = np.empty((k + 1, 3, 3))
    p_f = np.empty((k + 1, 3))
    Rw = np.empty((3, 3))
    pw = np.empty(3)
    best_R = np.empty((3, 3))
    best_p = np.empty(3)
    cp = np.empty(3)
    for t in range(pairs.shape[0]):
        i, j = pairs[t, 0], pairs[t, 1]
        K.chain_frames(Q[i], Rj, pj, axis, kind, qi, Re, pe, R_f, p_f)
        best = np.inf
        bg = -1
        for g in range(G):
            place_geometry(R_f, p_f, g_chain[g], g_R[g], g_p[g], Rw, pw)
            d = sphere_signed_distance(g_kind[g], g_par[g], Rw, pw, centers[j], radii[j])
            if d < best:
                best = d
                bg = g
                for r in range(3):  # loops: a slice assignment compiles numba's shape checks
                    best_p[r] = pw[r]
                    for c in range(3):
                        best_R[r, c] = Rw[r, c]
        dist_out[t] = best
        if bg < 0 or best <= 0.0:
            continue
        if not closest_point(g_kind[bg], g_par[bg], best_R, best_p, centers[j], cp):
            continue
        u0, u1, u2 = cp[0] - centers[j, 0], cp[1] - centers[j, 1], cp[2] - centers[j, 2]
        nu = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
        u0, u1, u2 = u0 / nu, u1 / nu, u2 / nu
        add_normal_velocity(R_f, p_f, axis, kind, qi, g_chain[bg], cp, u0, u1, u2, grad_out[t])
        exact_out[t] = True


@njit(cache=True, inline="always")
def add_normal_velocity(R_f, p_f, axis, kind, qi, c, cp, u0, u1, u2, row_out):
    """``row_out (dof,) += ∂(uᵀ p)/∂q``: the velocity of the point ``cp`` fixed in chain frame
    ``c`` along the unit normal ``u`` — revolute joint ``a``: ``uᵀ (z_a × (p − o_a))``,
    prismatic: ``uᵀ z_a`` (frames ``R_f``, ``p_f`` of :func:`K.chain_frames`)."""
    for a in range(c + 1):  # the joints before the geometry move it
        z0 = R_f[a, 0, 0] * axis[a, 0] + R_f[a, 0, 1] * axis[a, 1] + R_f[a, 0, 2] * axis[a, 2]
        z1 = R_f[a, 1, 0] * axis[a, 0] + R_f[a, 1, 1] * axis[a, 1] + R_f[a, 1, 2] * axis[a, 2]
        z2 = R_f[a, 2, 0] * axis[a, 0] + R_f[a, 2, 1] * axis[a, 1] + R_f[a, 2, 2] * axis[a, 2]
        if kind[a] == K.REVOLUTE:
            r0, r1, r2 = cp[0] - p_f[a, 0], cp[1] - p_f[a, 1], cp[2] - p_f[a, 2]
            v0, v1, v2 = z1 * r2 - z2 * r1, z2 * r0 - z0 * r2, z0 * r1 - z1 * r0
        else:
            v0, v1, v2 = z0, z1, z2
        row_out[qi[a]] += u0 * v0 + u1 * v1 + u2 * v2


@njit(cache=True)
def witness_gradient_kernel(Q, Rj, pj, axis, kind, qi, Re, pe, g_chain, samples, geoms,
                             points, normals, grad_out):  # fmt: skip
    """``grad_out (P, dof)``: the normal velocity gradient (:func:`add_normal_velocity`) of
    witness point ``points[t]`` on geometry ``geoms[t]`` at sample ``samples[t]`` along
    ``normals[t]`` (pairs sorted by sample)."""
    k = Rj.shape[0]
    R_f = np.empty((k + 1, 3, 3))
    p_f = np.empty((k + 1, 3))
    last = -1
    for t in range(samples.shape[0]):
        if samples[t] != last:
            last = samples[t]
            K.chain_frames(Q[last], Rj, pj, axis, kind, qi, Re, pe, R_f, p_f)
        u = normals[t]
        c = g_chain[geoms[t]]
        add_normal_velocity(R_f, p_f, axis, kind, qi, c, points[t], u[0], u[1], u[2], grad_out[t])


@njit(cache=True)
def quaternion_kernel(R, out):
    """Unit quaternions ``out (N, 4)`` as ``(w, x, y, z)`` (python-fcl's order) of rotations
    ``R (N, 3, 3)``. Shepperd's method: pick the largest of ``w², x², y², z²``."""
    q = np.empty(4)
    for n in range(R.shape[0]):
        tr = R[n, 0, 0] + R[n, 1, 1] + R[n, 2, 2]
        c = 0
        best = tr
        for a in range(3):
            if R[n, a, a] > best:
                best = R[n, a, a]
                c = a + 1
        if c == 0:
            s = 2.0 * math.sqrt(1.0 + tr)
            q[0] = 0.25 * s
            q[1] = (R[n, 2, 1] - R[n, 1, 2]) / s
            q[2] = (R[n, 0, 2] - R[n, 2, 0]) / s
            q[3] = (R[n, 1, 0] - R[n, 0, 1]) / s
        else:
            i = c - 1
            j = (i + 1) % 3
            k = (i + 2) % 3
            s = 2.0 * math.sqrt(max(1.0 + R[n, i, i] - R[n, j, j] - R[n, k, k], 1e-300))
            q[0] = (R[n, k, j] - R[n, j, k]) / s
            q[1 + i] = 0.25 * s
            q[1 + j] = (R[n, j, i] + R[n, i, j]) / s
            q[1 + k] = (R[n, k, i] + R[n, i, k]) / s
        norm = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
        for a in range(4):
            out[n, a] = q[a] / norm


@njit(cache=True)
def candidate_pairs_kernel(  # noqa: C901 - a compiled kernel (pyproject.toml, [tool.ruff.lint.mccabe])
    Rw, pw, seg_a, seg_b, radius, link_of, n_links, centers, radii, outer_radii, ob_kind, ob_par,
    ob_R, slack, need_out, low_out,
):  # fmt: skip
    """``need_out (n, G, m)``: pairs not proven farther than the closest link (or than another
    geometry of the same link) by bounding capsules, and ``low_out (n, G, m)`` the lower bounds
    [m] of their distances; see ``ArmGeometry.candidate_pairs``.
    """
    x = np.empty(3)
    n, G = pw.shape[0], pw.shape[1]
    m = centers.shape[0]
    lower = np.empty(G)
    upper = np.empty(G)
    a = np.empty((G, 3))
    ab = np.empty((G, 3))
    link_lo = np.empty(n_links)
    link_up = np.empty(n_links)
    for i in range(n):
        for g in range(G):
            for r in range(3):
                sa = pw[i, g, r]
                sab = 0.0
                for t in range(3):
                    sa += Rw[i, g, r, t] * seg_a[g, t]
                    sab += Rw[i, g, r, t] * (seg_b[g, t] - seg_a[g, t])
                a[g, r] = sa
                ab[g, r] = sab
        for j in range(m):
            best = np.inf
            for link in range(n_links):
                link_lo[link] = np.inf
                link_up[link] = np.inf
            for g in range(G):
                ac0 = centers[j, 0] - a[g, 0]
                ac1 = centers[j, 1] - a[g, 1]
                ac2 = centers[j, 2] - a[g, 2]
                ab2 = ab[g, 0] * ab[g, 0] + ab[g, 1] * ab[g, 1] + ab[g, 2] * ab[g, 2]
                t = 0.0
                if ab2 > 0.0:
                    t = (ac0 * ab[g, 0] + ac1 * ab[g, 1] + ac2 * ab[g, 2]) / ab2
                    t = min(1.0, max(0.0, t))
                d0 = ac0 - t * ab[g, 0]
                d1 = ac1 - t * ab[g, 1]
                d2 = ac2 - t * ab[g, 2]
                upper[g] = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2) - radii[j]
                lower[g] = upper[g] - radius[g] - (outer_radii[j] - radii[j])
                if ob_kind[j] >= 0:  # a box, capsule, cylinder: its closed-form distance
                    for r in range(3):
                        x[r] = a[g, r] + t * ab[g, r]
                    sx = sphere_signed_distance(ob_kind[j], ob_par[j], ob_R[j], centers[j], x, 0.0)
                    upper[g] = min(upper[g], sx)  # x lies inside the link
                    # every segment point is within `reach` of x (distance is 1-Lipschitz);
                    # a positive bound proves the segment clear, then the capsule's bound holds
                    reach = max(t, 1.0 - t) * math.sqrt(ab2)
                    if sx - reach > 0.0:
                        lower[g] = max(lower[g], sx - reach - radius[g])
                    if ob_kind[j] == BOX:  # the box lies behind each face's plane
                        for r in range(3):
                            ea = eb = 0.0  # the segment's end points along the face normal
                            for c in range(3):
                                ea += ob_R[j, c, r] * (a[g, c] - centers[j, c])
                                eb += ob_R[j, c, r] * (a[g, c] + ab[g, c] - centers[j, c])
                            sep = max(min(ea, eb), -max(ea, eb)) - ob_par[j, r]
                            lower[g] = max(lower[g], sep - radius[g])
                best = min(best, upper[g])
                link = link_of[g]
                link_lo[link] = min(link_lo[link], lower[g])
                link_up[link] = min(link_up[link], upper[g])
            for g in range(G):
                link = link_of[g]
                need_out[i, g, j] = (link_lo[link] <= best + slack) and (
                    lower[g] <= link_up[link] + slack
                )
                low_out[i, g, j] = lower[g]


@njit(cache=True)
def ball_pairs_kernel(Rw, pw, I, K, J, g_kind, g_par, centers, radii, out):
    """``out (P,)``: closed-form signed distances [m] (:func:`sphere_signed_distance`) of
    the (sample ``I``, primitive geometry ``K``, ball ``J``) pairs at geometry poses
    ``Rw (n, G, 3, 3)``, ``pw (n, G, 3)``."""
    for t in range(I.shape[0]):
        i, k, j = I[t], K[t], J[t]
        out[t] = sphere_signed_distance(
            g_kind[k], g_par[k], Rw[i, k], pw[i, k], centers[j], radii[j]
        )
