"""Sensitivity of the tracked joint trajectory to the end-effector path, and the gradient of
the joint-velocity cost (Eq. 19) with respect to the path.

Definition (position-only tracking, :mod:`wamopt.robot.ik`): with ``q_{-1} = q_start``,

    q_i = argmin_q ½‖q − q_{i−1}‖²  s.t.  fk(q) = x_i,  l ≤ q ≤ u.

Let ``F`` be the joints not held at a limit at sample ``i`` (the active set ``A`` is fixed
at its bounds, so ``dq_A = 0``). The KKT conditions of the equality-constrained problem on
``F`` are

    (q − q_{i−1})_F = J_Fᵀ ν,     fk(q) = x_i,

with ``J_F = ∂fk/∂q_F`` (3 × |F|) and multiplier ``ν`` (3,). Differentiating both (implicit
function theorem) gives, exactly to first order,

    [ I − H_ν   −J_Fᵀ ] [ dq_F ]   [ dq_{i−1,F} ]
    [ J_F        0    ] [ dν   ] = [ dx_i        ],     H_ν = Σ_k ν_k ∂²fk_k/∂q_F².

Solving this for unit right-hand sides gives ``A_i = ∂q_i/∂x_i`` (dof × 3) and
``B_i = ∂q_i/∂q_{i−1}`` (dof × dof); the whole trajectory then obeys the recursion

    dq_i = A_i dx_i + B_i dq_{i−1},

i.e. ``∂q_i/∂x_k = B_i B_{i−1} ⋯ B_{k+1} A_k`` for ``k ≤ i`` and 0 for ``k > i`` (the chain
through ``q_{i−1}`` is included). Nothing is neglected; the result is exact to first order
provided (a) each sample was solved to tolerance (``TrackingResult.success``), (b) the active
set is locally constant (no joint exactly *at* the switching point of a limit) and (c)
``J_F`` has full row rank (no kinematic singularity). The curvature term ``H_ν`` is often
small (``ν`` scales with the joint step) but not negligible for accurate gradients; pass
``curvature=False`` to drop it (the Gauss–Newton approximation) — the tests quantify how
far that is from the exact value.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from wamopt.errors import RobotError, ShapeError, SolverError
from wamopt.robot import _kernels as K
from wamopt.robot.cost import joint_velocity_cost_and_gradient
from wamopt.robot.ik import TrackingResult
from wamopt.robot.model import RobotModel

__all__ = ["PathSensitivity", "joint_velocity_cost_path_gradient", "path_sensitivity"]


@dataclass(frozen=True, eq=False)
class PathSensitivity:
    """Linearisation of path tracking: ``dq_i = A_i dx_i + B_i dq_{i−1}``.

    Attributes
    ----------
    A : array, shape (n, dof, 3)
        ``∂q_i/∂x_i`` [rad/m].
    B : array, shape (n, dof, dof)
        ``∂q_i/∂q_{i−1}`` (``B[0]`` is ``∂q_0/∂q_start``).
    """

    A: np.ndarray
    B: np.ndarray

    @property
    def n(self) -> int:
        return self.A.shape[0]

    @property
    def dof(self) -> int:
        return self.A.shape[1]

    def jvp(self, dX: np.ndarray) -> np.ndarray:
        """Joint-trajectory change ``dQ (n, dof)`` [rad] for a path change ``dX (n, 3)`` [m];
        several changes at once: ``dX (n, 3, K)`` gives ``dQ (n, dof, K)`` (one recursion)."""
        dX = np.asarray(dX, dtype=np.float64)
        if dX.shape[:2] != (self.n, 3) or dX.ndim not in (2, 3):
            raise ShapeError("dX", f"an array of shape ({self.n}, 3[, K])", f"shape {dX.shape}")
        cols = dX if dX.ndim == 3 else dX[:, :, None]
        dQ = np.empty((self.n, self.dof, cols.shape[2]))
        _jvp_kernel(self.A, self.B, np.ascontiguousarray(cols), dQ)
        return dQ if dX.ndim == 3 else dQ[:, :, 0]

    def vjp(self, gQ: np.ndarray) -> np.ndarray:
        """Pull a gradient ``gQ = ∂c/∂Q (n, dof)`` back to the path: ``∂c/∂X (n, 3)``.

        Adjoint recursion ``λ_i = gQ_i + B_{i+1}ᵀ λ_{i+1}``, ``∂c/∂x_i = A_iᵀ λ_i``; O(n).
        """
        gQ = np.asarray(gQ, dtype=np.float64)
        if gQ.shape != (self.n, self.dof):
            raise ShapeError("gQ", f"an array of shape ({self.n}, {self.dof})", f"shape {gQ.shape}")
        gX = np.empty((self.n, 3))
        _vjp_kernel(self.A, self.B, np.ascontiguousarray(gQ), gX)
        return gX

    def jacobian(self) -> np.ndarray:
        """The full sensitivity ``∂q_i/∂x_k``, ``array, shape (n, dof, n, 3)`` (block lower
        triangular in ``i, k``). Dense, O(n²) memory: meant for tests and small ``n``."""
        n, dof = self.n, self.dof
        out = np.zeros((n, dof, n, 3))
        row = np.zeros((dof, n, 3))
        for i in range(n):
            row = np.einsum("ab,bkc->akc", self.B[i], row)
            row[:, i, :] = self.A[i]
            out[i] = row
        return out


@njit(cache=True)
def _jvp_kernel(A, B, dX, dQ_out):
    """``dQ_out (n, dof, K)`` from ``dX (n, 3, K)``: the recursion, column by column."""
    n, dof, K = A.shape[0], A.shape[1], dX.shape[2]
    prev = np.zeros((dof, K))
    for i in range(n):
        # the columns k innermost (contiguous, vectorised), each sum in the same order
        for a in range(dof):
            for k in range(K):
                dQ_out[i, a, k] = 0.0
            for c in range(3):
                f = A[i, a, c]
                for k in range(K):
                    dQ_out[i, a, k] += f * dX[i, c, k]
            for b in range(dof):
                f = B[i, a, b]
                for k in range(K):
                    dQ_out[i, a, k] += f * prev[b, k]
        for a in range(dof):
            for k in range(K):
                prev[a, k] = dQ_out[i, a, k]


@njit(cache=True)
def _vjp_kernel(A, B, gQ, gX_out):
    n, dof = A.shape[0], A.shape[1]
    lam = np.zeros(dof)
    nxt = np.empty(dof)
    for i in range(n - 1, -1, -1):
        for a in range(dof):
            s = gQ[i, a]
            if i + 1 < n:
                for b in range(dof):
                    s += B[i + 1, b, a] * lam[b]
            nxt[a] = s
        for a in range(dof):
            lam[a] = nxt[a]
        for c in range(3):
            s = 0.0
            for a in range(dof):
                s += A[i, a, c] * lam[a]
            gX_out[i, c] = s


_SINGULAR_JACOBIAN = 1
_SINGULAR_KKT = 2


@njit(cache=True)
def _lu_solve(M_work, R_out, m, nc):
    """Solve ``M_work[:m, :m] X = R_out[:m, :nc]`` in place (``R_out`` becomes ``X``) by Gaussian
    elimination with partial pivoting; False at an exactly zero pivot (as LAPACK's gesv)."""
    for j in range(m):
        p = j
        for r in range(j + 1, m):
            if abs(M_work[r, j]) > abs(M_work[p, j]):
                p = r
        if M_work[p, j] == 0.0:
            return False
        if p != j:
            for c in range(m):
                M_work[j, c], M_work[p, c] = M_work[p, c], M_work[j, c]
            for c in range(nc):
                R_out[j, c], R_out[p, c] = R_out[p, c], R_out[j, c]
        for r in range(j + 1, m):
            f = M_work[r, j] / M_work[j, j]
            if f == 0.0:
                continue
            for c in range(j + 1, m):
                M_work[r, c] -= f * M_work[j, c]
            for c in range(nc):
                R_out[r, c] -= f * R_out[j, c]
    for j in range(m - 1, -1, -1):
        for c in range(nc):
            s = R_out[j, c]
            for t in range(j + 1, m):
                s -= M_work[j, t] * R_out[t, c]
            R_out[j, c] = s / M_work[j, j]
    return True


@njit(cache=True)
def _sensitivity_kernel(  # noqa: C901 - a compiled kernel (pyproject.toml, [tool.ruff.lint.mccabe])
    Q, q_start, at_limit, curvature, Rj, pj, axis, kind, qi, Re, pe, A_out, B_out
):
    """``A_out (n, dof, 3)``, ``B_out (n, dof, dof)`` of the module docstring, sample by sample: the
    kinematics at ``q_i``, the multiplier ``ν = (J_F J_Fᵀ)⁻¹ J_F (q_i − q_{i−1})_F`` (exact
    at a KKT point), then one solve of the KKT matrix for the ``3 + dof`` unit right-hand
    sides. Returns 0, ``_SINGULAR_JACOBIAN`` or ``_SINGULAR_KKT``."""
    n, dof = Q.shape
    k = Rj.shape[0]
    m = dof + 3
    R_f = np.empty((k + 1, 3, 3))
    p_f = np.empty((k + 1, 3))
    J6 = np.empty((6, dof))
    H = np.zeros((3, dof, dof))
    J = np.empty((3, dof))
    d = np.empty(dof)
    G = np.empty((3, 3))
    nu = np.empty((3, 1))
    M = np.empty((m, m))
    rhs = np.empty((m, 3 + dof))
    for i in range(n):
        K.chain_frames(Q[i], Rj, pj, axis, kind, qi, Re, pe, R_f, p_f)
        K.chain_jacobian(R_f, p_f, axis, kind, qi, J6)
        if curvature:
            K.chain_position_hessian(R_f, p_f, axis, kind, qi, J6, H)
        for c in range(dof):
            free = not at_limit[i, c]
            prev = q_start[c] if i == 0 else Q[i - 1, c]
            d[c] = Q[i, c] - prev if free else 0.0
            for a in range(3):
                J[a, c] = J6[a, c] if free else 0.0
        for a in range(3):
            s = 0.0
            for c in range(dof):
                s += J[a, c] * d[c]
            nu[a, 0] = s
            for b in range(3):
                s = 0.0
                for c in range(dof):
                    s += J[a, c] * J[b, c]
                G[a, b] = s
        if not _lu_solve(G, nu, np.int64(3), np.int64(1)):  # int64: one specialisation
            return _SINGULAR_JACOBIAN
        M[:, :] = 0.0
        rhs[:, :] = 0.0
        for a in range(dof):
            fa = not at_limit[i, a]
            for b in range(dof):
                if fa and not at_limit[i, b]:
                    M[a, b] = (1.0 if a == b else 0.0) - (
                        nu[0, 0] * H[0, a, b] + nu[1, 0] * H[1, a, b] + nu[2, 0] * H[2, a, b]
                    )
                elif a == b:
                    M[a, b] = 1.0  # a held joint: dq_a = 0
            for r in range(3):
                M[a, dof + r] = -J[r, a]
                M[dof + r, a] = J[r, a]
            if fa:
                rhs[a, 3 + a] = 1.0
        for r in range(3):
            rhs[dof + r, r] = 1.0
        if not _lu_solve(M, rhs, m, 3 + dof):
            return _SINGULAR_KKT
        for a in range(dof):
            for c in range(3):
                A_out[i, a, c] = rhs[a, c]
            for b in range(dof):
                B_out[i, a, b] = rhs[a, 3 + b]
    return 0


def path_sensitivity(
    robot: RobotModel, result: TrackingResult, *, curvature: bool = True
) -> PathSensitivity:
    """The exact first-order sensitivity of ``track_path``'s joint trajectory to its path.

    Parameters
    ----------
    robot : RobotModel
        The robot the path was tracked with.
    result : TrackingResult
        A successful position-only tracking result.
    curvature : bool
        Include the constraint-curvature term ``H_ν`` (exact). ``False`` drops it
        (Gauss–Newton approximation; see the module docstring).

    Raises
    ------
    RobotError
        The result has failures, is a 6-D tracking result, or does not fit ``robot``.
    SolverError
        A KKT system is singular (kinematic singularity at some sample).
    """
    if not isinstance(result, TrackingResult):
        raise RobotError(f"result: expected a TrackingResult, got {type(result).__name__}")
    if result.q.shape[1] != robot.dof:
        raise RobotError(f"result has {result.q.shape[1]} joints, robot {robot.name} {robot.dof}")
    if not result.success:
        raise RobotError(
            "sensitivity is undefined where tracking failed: "
            + "; ".join(str(f) for f in result.failures[:3])
        )
    if result.converged is not None and not result.converged.all():
        bad = np.flatnonzero(~result.converged)
        raise RobotError(
            f"sensitivity needs every sample solved to stationarity (KKT); samples "
            f"{bad[:5].tolist()} stopped at the iteration limit (raise IKOptions.max_iterations)"
        )
    if result.orientations is not None:
        raise RobotError("path sensitivity is implemented for position-only tracking only")
    Q = result.q
    n, dof = Q.shape
    A = np.empty((n, dof, 3))
    B = np.empty((n, dof, dof))
    rc = _sensitivity_kernel(
        np.ascontiguousarray(Q), np.ascontiguousarray(result.q_start),
        np.ascontiguousarray(result.at_limit), curvature, *robot.chain.args, A, B,
    )  # fmt: skip
    if rc == _SINGULAR_JACOBIAN:
        raise SolverError("singular Jacobian along the path (kinematic singularity)")
    if rc == _SINGULAR_KKT:
        raise SolverError("singular KKT system along the path (kinematic singularity)")
    return PathSensitivity(A=A, B=B)


def joint_velocity_cost_path_gradient(
    robot: RobotModel, result: TrackingResult, *, curvature: bool = True
) -> tuple[float, np.ndarray]:
    """The paper's cost ``c_τ`` (Eq. 19) of a tracked path and its gradient w.r.t. the path.

    Returns
    -------
    cost : float
        ``Σ_i Σ_j θ̇_ij²`` [rad²/s²] of ``result.q`` over ``result.times``.
    grad : array, shape (n, 3)
        ``∂c_τ/∂x_i`` [rad²/(s² m)], through the tracking sensitivity (adjoint, O(n)).
    """
    cost, gQ = joint_velocity_cost_and_gradient(result.q, result.times)
    sens = path_sensitivity(robot, result, curvature=curvature)
    return cost, sens.vjp(gQ)
