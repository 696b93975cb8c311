"""Compiled (numba) kernels for serial kinematic chains.

Pinocchio is the reference for kinematics; these kernels re-implement forward kinematics,
the frame Jacobian and the position Hessian for the one serial chain from the world to the
end-effector frame, so that the per-sample inner loops of path tracking and distance checks
run without Python call overhead (at these sizes call overhead, not
arithmetic, is the cost). Tests check every kernel against Pinocchio.

Chain description (built by :mod:`wamopt.robot.model` from a Pinocchio model):

- ``Rj, pj`` : ``(k, 3, 3), (k, 3)`` placement of chain joint ``j`` in its parent joint
- ``axis``   : ``(k, 3)`` unit joint axis in the joint frame
- ``kind``   : ``(k,)`` 0 = revolute, 1 = prismatic
- ``qi``     : ``(k,)`` index of the joint's coordinate in ``q``
- ``Re, pe`` : ``(3, 3), (3,)`` placement of the end-effector frame in the last chain joint
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from wamopt.so3 import log_into, rodrigues_into

REVOLUTE = 0
PRISMATIC = 1


@njit(cache=True, fastmath=False)
def _axis_rotation(axis, angle, out):
    """Rodrigues: rotation by ``angle`` about the unit ``axis``, written into ``out`` (3, 3)."""
    rodrigues_into(axis[0], axis[1], axis[2], math.cos(angle), math.sin(angle), out)


@njit(cache=True, inline="always")
def _before(R_out, j, a, b):
    """Entry ``(a, b)`` of the rotation before chain joint ``j``: the identity for ``j = 0``,
    else ``R_out[j − 1]``."""
    if j == 0:
        return 1.0 if a == b else 0.0
    return R_out[j - 1, a, b]


@njit(cache=True)
def chain_frames(q, Rj, pj, axis, kind, qi, Re, pe, R_out, p_out):  # noqa: C901 - a compiled kernel (pyproject.toml, [tool.ruff.lint.mccabe])
    """World poses of every chain joint (after its motion) and of the end-effector.

    ``R_out (k+1, 3, 3)``, ``p_out (k+1, 3)``: entry ``j < k`` is chain joint ``j``, entry
    ``k`` the end-effector frame. A revolute joint's rotation does not move its origin or
    axis, so ``p_out[j]`` and ``R_out[j] @ axis[j]`` are the joint's origin and world axis.

    No allocation (this runs several times per IK iteration): the running pose is entry
    ``j − 1`` of the outputs, the end-effector slot ``R_out[k]`` holds ``pose · placement_j``
    until it is written last, and the joint's rotation is built in ``R_out[j]`` and
    multiplied in place column by column (each column of the product needs only the same
    column of the rotation).
    """
    k = Rj.shape[0]
    Rn = R_out[k]  # scratch until the end-effector's pose is written
    for j in range(k):
        # pose = pose * placement_j (the pose before joint j: the identity, or entry j - 1)
        for a in range(3):
            s = 0.0 if j == 0 else p_out[j - 1, a]
            for b in range(3):
                s += _before(R_out, j, a, b) * pj[j, b]
            p_out[j, a] = s
        for a in range(3):
            for b in range(3):
                s = 0.0
                for c in range(3):
                    s += _before(R_out, j, a, c) * Rj[j, c, b]
                Rn[a, b] = s
        # pose = pose * motion_j(q)
        Rm = R_out[j]
        if kind[j] == REVOLUTE:
            _axis_rotation(axis[j], q[qi[j]], Rm)
            for b in range(3):
                s0 = 0.0
                s1 = 0.0
                s2 = 0.0
                for c in range(3):
                    s0 += Rn[0, c] * Rm[c, b]
                    s1 += Rn[1, c] * Rm[c, b]
                    s2 += Rn[2, c] * Rm[c, b]
                Rm[0, b] = s0
                Rm[1, b] = s1
                Rm[2, b] = s2
        else:
            d = q[qi[j]]
            for a in range(3):
                s = 0.0
                for c in range(3):
                    s += Rn[a, c] * axis[j, c]
                p_out[j, a] += s * d
            for a in range(3):
                for b in range(3):
                    Rm[a, b] = Rn[a, b]
    for a in range(3):
        s = 0.0 if k == 0 else p_out[k - 1, a]
        for b in range(3):
            s += _before(R_out, k, a, b) * pe[b]
        p_out[k, a] = s
    for a in range(3):  # the end-effector's rotation, into the scratch slot at last
        for b in range(3):
            s = 0.0
            for c in range(3):
                s += _before(R_out, k, a, c) * Re[c, b]
            Rn[a, b] = s


@njit(cache=True)
def chain_jacobian(R_f, p_f, axis, kind, qi, J_out):
    """Frame Jacobian ``J_out (6, dof)`` (LOCAL_WORLD_ALIGNED: linear rows 0..2, angular 3..5).

    ``R_f, p_f`` come from :func:`chain_frames`. Columns of joints off the chain stay 0.
    """
    k = axis.shape[0]
    J_out[:, :] = 0.0
    pe0, pe1, pe2 = p_f[k, 0], p_f[k, 1], p_f[k, 2]
    for j in range(k):
        z0 = R_f[j, 0, 0] * axis[j, 0] + R_f[j, 0, 1] * axis[j, 1] + R_f[j, 0, 2] * axis[j, 2]
        z1 = R_f[j, 1, 0] * axis[j, 0] + R_f[j, 1, 1] * axis[j, 1] + R_f[j, 1, 2] * axis[j, 2]
        z2 = R_f[j, 2, 0] * axis[j, 0] + R_f[j, 2, 1] * axis[j, 1] + R_f[j, 2, 2] * axis[j, 2]
        c = qi[j]
        if kind[j] == REVOLUTE:
            r0 = pe0 - p_f[j, 0]
            r1 = pe1 - p_f[j, 1]
            r2 = pe2 - p_f[j, 2]
            J_out[0, c] += z1 * r2 - z2 * r1
            J_out[1, c] += z2 * r0 - z0 * r2
            J_out[2, c] += z0 * r1 - z1 * r0
            J_out[3, c] += z0
            J_out[4, c] += z1
            J_out[5, c] += z2
        else:
            J_out[0, c] += z0
            J_out[1, c] += z1
            J_out[2, c] += z2


@njit(cache=True)
def chain_position_hessian(R_f, p_f, axis, kind, qi, J, H_out):
    """Second derivatives of the end-effector position, ``H_out (3, dof, dof)``.

    For chain joints ``a <= b``: ``∂J_b/∂q_a = z_a × J_b`` if ``a`` is revolute (it rotates
    everything after it, and ``J_b`` rotates with it), 0 if ``a`` is prismatic (a translation
    changes neither ``z_b`` nor ``p − p_b``). ``H_out`` is symmetric. ``J`` from
    :func:`chain_jacobian`.
    """
    k = axis.shape[0]
    H_out[:, :, :] = 0.0
    for a in range(k):
        if kind[a] != REVOLUTE:
            continue
        z0 = R_f[a, 0, 0] * axis[a, 0] + R_f[a, 0, 1] * axis[a, 1] + R_f[a, 0, 2] * axis[a, 2]
        z1 = R_f[a, 1, 0] * axis[a, 0] + R_f[a, 1, 1] * axis[a, 1] + R_f[a, 1, 2] * axis[a, 2]
        z2 = R_f[a, 2, 0] * axis[a, 0] + R_f[a, 2, 1] * axis[a, 1] + R_f[a, 2, 2] * axis[a, 2]
        ca = qi[a]
        for b in range(a, k):
            cb = qi[b]
            j0, j1, j2 = J[0, cb], J[1, cb], J[2, cb]
            h0 = z1 * j2 - z2 * j1
            h1 = z2 * j0 - z0 * j2
            h2 = z0 * j1 - z1 * j0
            H_out[0, ca, cb] += h0
            H_out[1, ca, cb] += h1
            H_out[2, ca, cb] += h2
            if cb != ca:
                H_out[0, cb, ca] += h0
                H_out[1, cb, ca] += h1
                H_out[2, cb, ca] += h2


@njit(cache=True)
def batch_positions(Q, Rj, pj, axis, kind, qi, Re, pe, out):
    """End-effector positions ``out (n, 3)`` for joint trajectory ``Q (n, dof)``."""
    k = Rj.shape[0]
    R_f = np.empty((k + 1, 3, 3))
    p_f = np.empty((k + 1, 3))
    for i in range(Q.shape[0]):
        chain_frames(Q[i], Rj, pj, axis, kind, qi, Re, pe, R_f, p_f)
        out[i, 0] = p_f[k, 0]
        out[i, 1] = p_f[k, 1]
        out[i, 2] = p_f[k, 2]


@njit(cache=True)
def _orientation_error(R_target, R_now, Rerr_work, w_out):
    """World-frame orientation error ``w_out = log(R_target R_nowᵀ)`` (axis-angle, (3,))."""
    for a in range(3):
        for b in range(3):
            s = 0.0
            for c in range(3):
                s += R_target[a, c] * R_now[b, c]
            Rerr_work[a, b] = s
    log_into(Rerr_work, w_out)


@njit(cache=True)
def _cholesky_solve(A, r, m, y_out, L_work):
    """Solve the SPD system ``A[:m, :m] y_out = r[:m]`` by a small dense Cholesky, with ``L_work``
    (at least ``m × m``) as scratch (no allocation: it runs twice per IK iteration)."""
    for i in range(m):
        for j in range(i + 1):
            s = A[i, j]
            for t in range(j):
                s -= L_work[i, t] * L_work[j, t]
            if i == j:
                if s <= 0.0:
                    return False
                L_work[i, i] = math.sqrt(s)
            else:
                L_work[i, j] = s / L_work[j, j]
    for i in range(m):
        s = r[i]
        for t in range(i):
            s -= L_work[i, t] * y_out[t]
        y_out[i] = s / L_work[i, i]
    for i in range(m - 1, -1, -1):
        s = y_out[i]
        for t in range(i + 1, m):
            s -= L_work[t, i] * y_out[t]
        y_out[i] = s / L_work[i, i]
    return True


#: What the anchored iteration of :func:`track_kernel` does next (:func:`_next_action`).
_STEP = 0  # take the step
_STOP = 1  # the sample is done: converged, stalled, or phase 1 only and the target reached
_PHASE2 = 2  # the first sample reached its target: re-solve anchored at q0 (phase 2)


@njit(cache=True, inline="always")
def _start_sample(i, q_init, qa, q_out, free_out):
    """Start sample ``i`` at ``q_init`` (``i = 0``) or at the anchor ``qa``, written into
    ``q_out``, every joint free; returns whether ``q_out`` changed (its fk is stale)."""
    changed = False
    for c in range(q_out.shape[0]):
        v = q_init[c] if i == 0 else qa[c]
        if v != q_out[c]:
            changed = True
        q_out[c] = v
        free_out[c] = True
    return changed


@njit(cache=True, inline="always")
def _next_action(phase1, first_mode, en, rn, stepmax, tol, rot_tol, step_tol):
    """:data:`_STEP`, :data:`_STOP` or :data:`_PHASE2`, from the errors ``en`` [m] and
    ``rn`` [rad] before the step and its largest joint component ``stepmax``. Phase 1 ends
    once the target is met to 1e-6 (or the step stalls): ``first_mode`` 1 stops there (any
    solution reachable from ``q_init``), else phase 2 starts. Phase 2 stops at the KKT point
    to tolerance. Both stop when the step stalls (the residual cannot be reduced further)."""
    if phase1:
        if (en <= 1e-6 and rn <= 1e-6) or stepmax <= step_tol:
            if first_mode == 1 and ((en <= tol and rn <= rot_tol) or stepmax <= step_tol):
                return _STOP
            if first_mode != 1:
                return _PHASE2
    elif en <= tol and rn <= rot_tol and stepmax <= step_tol:
        return _STOP
    if stepmax <= step_tol:
        return _STOP
    return _STEP


@njit(cache=True, inline="always")
def _record_sample(i, q, free, lower, upper, met, qa_out, Q_out, active_out):
    """Write sample ``i``'s solution ``q`` and its joints held at a limit; a solution that
    met its target (and the first, whatever it met) becomes the anchor ``qa_out`` of the
    next sample, so one unreachable sample does not drag the rest along."""
    for c in range(q.shape[0]):
        Q_out[i, c] = q[c]
        if met or i == 0:
            qa_out[c] = q[c]
        active_out[i, c] = (not free[c]) and (q[c] <= lower[c] or q[c] >= upper[c])


@njit(cache=True)
def track_kernel(  # noqa: C901 - a compiled kernel (pyproject.toml, [tool.ruff.lint.mccabe])
    X,
    Rt,
    use_rot,
    w_rot,
    q0,
    q_init,
    first_mode,
    lower,
    upper,
    Rj,
    pj,
    axis,
    kind,
    qi,
    Re,
    pe,
    tol,
    rot_tol,
    step_tol,
    max_iter,
    max_iter_first,
    damping,
    max_step,
    Q_out,
    perr_out,
    rerr_out,
    iters_out,
    active_out,
):
    """Solve ``q_i = argmin ‖q − q_{i−1}‖²  s.t.  fk(q) = x_i,  lower ≤ q ≤ upper`` for every i.

    Each sample starts at the anchor ``q_{i−1}`` (at ``q_init`` for ``i = 0``, whose anchor is
    ``q0``) and iterates the anchored, damped Gauss–Newton step of the constrained
    least-norm problem::

        q⁺ = q_a + J_Fᵀ [(J_F J_Fᵀ + μ I)⁻¹ e + (J_F J_Fᵀ + μ₀ I)⁻¹ J_F (q − q_a)],
        μ = λ² min(1, ‖e‖/λ),  μ₀ = 1e-12 m²

    where ``e = x − fk(q)``, ``J_F`` is the Jacobian with the columns of joints held at a
    limit zeroed (those joints are the active set, fixed at their bound; it is rebuilt every
    iteration from the step direction, so joints can leave a limit) and ``λ = damping``.
    Only the target term is damped, and ``μ → 0`` with the residual, so the fixed point is
    the exact KKT point ``fk(q) = x``, ``(q − q_a)_F ∈ range(J_Fᵀ)`` (up to ``μ₀``, i.e.
    ~1e-12 m), not a damping-biased one. Iteration stops
    when the residual is below tolerance and the step below ``step_tol`` (stationarity), or
    when the step stalls, or after ``max_iter`` iterations. A sample that misses its target
    is not used as the next anchor: the next sample starts from the last one that met its
    target (or from the first sample's result), so one unreachable sample does not drag the
    rest of the trajectory along.

    ``first_mode``: 0 = phases 1 and 2 for the first sample; 1 = phase 1 only (any
    solution reachable from ``q_init``); 2 = take ``q_init`` as the first sample as is.

    Outputs per sample: ``Q_out (n, dof)``, position error ``perr_out (n,)`` [m], rotation
    error ``rerr_out (n,)`` [rad], ``iters_out (n,)``, ``active_out (n, dof)`` (bool).
    """
    n = X.shape[0]
    dof = q0.shape[0]
    k = Rj.shape[0]
    m = 6 if use_rot else 3
    R_f = np.empty((k + 1, 3, 3))
    p_f = np.empty((k + 1, 3))
    J = np.empty((6, dof))
    e = np.empty(6)
    r = np.empty(6)
    y = np.empty(6)
    r0 = np.empty(6)
    y0 = np.empty(6)
    A = np.empty((6, 6))
    A0 = np.empty((6, 6))
    L = np.empty((6, 6))
    w = np.empty(3)
    Rerr = np.empty((3, 3))
    qa = q0.copy()
    q = q0.copy()
    qn = np.empty(dof)
    dq = np.empty(dof)
    free = np.empty(dof, dtype=np.bool_)
    lam2 = damping * damping
    anc = np.empty(dof)
    fk_valid = False  # R_f, p_f hold fk(q): the accepted line-search trial is the next q
    for i in range(n):
        if _start_sample(i, q_init, qa, q, free):
            fk_valid = False
        limit = max_iter_first if i == 0 else max_iter
        if i == 0 and first_mode == 2:
            # the first sample was solved outside (q_init): only evaluate it
            limit = 0
            for c in range(dof):
                free[c] = lower[c] < q[c] < upper[c]
        # First sample: reach the target with plain damped least squares first (phase 1,
        # anchored at the current iterate), then move along the solution set to the point
        # closest to q0 (phase 2, anchored at q0). The start may be far from the target.
        phase1 = i == 0
        it = 0
        while True:
            if not fk_valid:
                chain_frames(q, Rj, pj, axis, kind, qi, Re, pe, R_f, p_f)
                fk_valid = True
            for a in range(3):
                e[a] = X[i, a] - p_f[k, a]
            en = math.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
            rn = 0.0
            if use_rot:
                _orientation_error(Rt[i], R_f[k], Rerr, w)
                rn = math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
                for a in range(3):
                    e[3 + a] = w_rot * w[a]
            if it >= limit:
                break
            it += 1
            chain_jacobian(R_f, p_f, axis, kind, qi, J)
            if use_rot:
                for a in range(3, 6):
                    for c in range(dof):
                        J[a, c] *= w_rot
            etot = 0.0
            for a in range(m):
                etot += e[a] * e[a]
            etot = math.sqrt(etot)
            mu = lam2 * min(1.0, etot / damping)
            if mu < 1e-14:
                mu = 1e-14
            # Active set, rebuilt every iteration (so a joint can leave its limit again): a
            # joint whose step would cross a limit is moved onto it and held there, the
            # linearised residual is updated for that move, and the step is recomputed.
            for c in range(dof):
                qn[c] = q[c]
                free[c] = True
                anc[c] = q[c] if phase1 else qa[c]
            ok = True
            for _ in range(dof + 1):
                # y1 = (J_F J_Fᵀ + μ I)⁻¹ e          (damped: pull towards the target)
                # y0 = (J_F J_Fᵀ + μ₀ I)⁻¹ J_F (q − q_a)  (near-exact: remove the row-space
                #      part of the offset from the anchor, keep the null-space pull)
                # Damping only the target term keeps the fixed point unbiased even when the
                # anchor is far (a damped anchor term would settle at ‖e‖ ~ μ‖q − q_a‖).
                for a in range(m):
                    r[a] = e[a]
                    s = 0.0
                    for c in range(dof):
                        if free[c]:
                            s += J[a, c] * (qn[c] - anc[c])
                    r0[a] = s
                    for b in range(a + 1):
                        s = 0.0
                        for c in range(dof):
                            if free[c]:
                                s += J[a, c] * J[b, c]
                        A[a, b] = s
                        A[b, a] = s
                        A0[a, b] = s
                        A0[b, a] = s
                    A[a, a] += mu
                    A0[a, a] += 1e-12
                if not _cholesky_solve(A, r, m, y, L):
                    ok = False
                    break
                if not _cholesky_solve(A0, r0, m, y0, L):
                    ok = False
                    break
                step2 = 0.0
                for c in range(dof):
                    if free[c]:
                        s = anc[c]
                        for a in range(m):
                            s += J[a, c] * (y[a] + y0[a])
                        dq[c] = s - qn[c]
                    else:
                        dq[c] = 0.0
                    step2 += dq[c] * dq[c]
                step = math.sqrt(step2)
                scale = 1.0
                if step > max_step:
                    scale = max_step / step
                crossed = False
                for c in range(dof):
                    if free[c]:
                        t = qn[c] + scale * dq[c]
                        b = 0.0
                        if t < lower[c]:
                            b = lower[c]
                        elif t > upper[c]:
                            b = upper[c]
                        else:
                            continue
                        for a in range(m):
                            e[a] -= J[a, c] * (b - qn[c])
                        qn[c] = b
                        free[c] = False
                        crossed = True
                if not crossed:
                    break
            if not ok:
                break
            stepmax = 0.0
            for c in range(dof):
                d = qn[c] + scale * dq[c] - q[c]
                stepmax = max(stepmax, abs(d))
                dq[c] = d
            action = _next_action(phase1, first_mode, en, rn, stepmax, tol, rot_tol, step_tol)
            if action == _STOP:
                break
            if action == _PHASE2:
                phase1 = False
                continue
            if not phase1:
                # Globalisation of the anchored step: a long pull towards a far anchor can
                # leave the solution set (and run into limits); halve the step until the
                # residual stays within max(2‖e‖, 1e-4). Near the solution the full step is
                # always accepted, so the fixed point is unchanged.
                bound = max(2.0 * etot, 1e-4)
                accepted = False
                for _ in range(30):
                    for c in range(dof):
                        qn[c] = min(upper[c], max(lower[c], q[c] + dq[c]))
                    chain_frames(qn, Rj, pj, axis, kind, qi, Re, pe, R_f, p_f)
                    et = 0.0
                    for a in range(3):
                        d = X[i, a] - p_f[k, a]
                        et += d * d
                    if use_rot:
                        _orientation_error(Rt[i], R_f[k], Rerr, w)
                        for a in range(3):
                            et += (w_rot * w[a]) ** 2
                    if math.sqrt(et) <= bound:
                        accepted = True
                        break
                    for c in range(dof):
                        dq[c] *= 0.5
                if accepted:  # q⁺ = qn, whose fk is in R_f, p_f
                    for c in range(dof):
                        q[c] = qn[c]
                    continue
            fk_valid = False
            for c in range(dof):
                q[c] = min(upper[c], max(lower[c], q[c] + dq[c]))
        _record_sample(i, q, free, lower, upper, en <= tol and rn <= rot_tol, qa, Q_out, active_out)
        perr_out[i] = en
        rerr_out[i] = rn
        iters_out[i] = it


@njit(cache=True)
def batch_kinematics(Q, Rj, pj, axis, kind, qi, Re, pe, P_out, J_out, H_out):
    """Positions ``P_out (n, 3)``, Jacobians ``J_out (n, 6, dof)`` and position Hessians
    ``H_out (n, 3, dof, dof)`` along a joint trajectory ``Q (n, dof)``."""
    k = Rj.shape[0]
    R_f = np.empty((k + 1, 3, 3))
    p_f = np.empty((k + 1, 3))
    for i in range(Q.shape[0]):
        chain_frames(Q[i], Rj, pj, axis, kind, qi, Re, pe, R_f, p_f)
        chain_jacobian(R_f, p_f, axis, kind, qi, J_out[i])
        chain_position_hessian(R_f, p_f, axis, kind, qi, J_out[i], H_out[i])
        for a in range(3):
            P_out[i, a] = p_f[k, a]
