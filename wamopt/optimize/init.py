"""Collision-free initialisation: deform the demonstrated path away from the obstacles.

The journal follow-up's repulsive constraints (Auton. Robots 2016, §3.3) push every path
sample ``x_i`` within the influence distance ``ρ_j = offset_j + margin + clearance`` of an
obstacle's core ``j`` outwards, ``v_i = Σ_j max(0, ρ_j − e_ij) ∇e_ij`` with ``e_ij`` the
distance of ``x_i`` to the core (a ball's centre, ``∇e_ij = d_ij/‖d_ij‖`` with ``d_ij =
x_i − c_j``; a capsule's axis; a box's, cylinder's or convex mesh's own signed distance,
whose gradient is the outward normal at the nearest surface point:
:meth:`wamopt.optimize.Problem.core_distances`).
Here the support points are the only handles, so the displacement field is projected onto
them: ``δY = argmin ‖W_F δY_F − v‖² + ε‖δY_F‖²`` (``W`` the linear support-point map of the
reconstruction, ``F`` the free support points), and the path is re-deformed. This repeats
until no sample is inside any influence ball. Where another link (not the tool) still comes
too close to an obstacle, :func:`arm_repulsion_field` moves the tool so that, through the IK
sensitivity, the closest link point leaves the ball. If the arm
still comes within the margin, the clearance grows by half its initial value and the rounds
go on (the first round uses the initial clearance). Waypoints never move.
"""

from __future__ import annotations

import numpy as np

from wamopt.errors import InfeasibleError, RobotError, SolverError
from wamopt.optimize.problem import Evaluation, Problem
from wamopt.robot import TrackingResult, path_sensitivity

__all__ = ["arm_repulsion_field", "collision_free_start", "repulsion_field"]


def repulsion_field(problem: Problem, X: np.ndarray, rho: np.ndarray) -> np.ndarray:
    """The repulsive displacement ``v (n, 3)`` [m] of the path samples (module docstring).

    A sample on a ball's centre or a capsule's axis is pushed perpendicular to the path
    (world z × tangent, or x × tangent), so the field is defined everywhere.
    """
    if problem.balls_only:  # the ball formula, as before other shapes existed
        D = X[:, None, :] - problem.centers[None, :, :]
        d = np.linalg.norm(D, axis=2)
        N = d
    else:
        d, D, N = problem.core_distances(X)
    tangent = np.gradient(X, axis=0)
    side = np.cross([0.0, 0.0, 1.0], tangent)
    bad = np.linalg.norm(side, axis=1) < 1e-9
    side[bad] = np.cross([1.0, 0.0, 0.0], tangent[bad])
    side /= np.maximum(np.linalg.norm(side, axis=1, keepdims=True), 1e-300)
    tiny = (d < 1e-9) & (problem.offsets > 0.0)[None, :]  # on a point or segment core
    U = np.where(tiny[:, :, None], side[:, None, :], D / np.maximum(N, 1e-300)[:, :, None])
    push = np.maximum(rho[None, :] - d, 0.0)
    return np.einsum("nk,nkc->nc", push, U)


def arm_repulsion_field(
    problem: Problem, tracking: TrackingResult, target: float
) -> np.ndarray | None:
    """Tool displacements ``v (n, 3)`` [m] that move the arm out of the obstacles.

    For each sample ``i`` and obstacle ``j`` with arm distance ``d_ij < target``: with the
    distance gradient ``∂d_ij/∂q`` (:meth:`Problem.distance_gradients`) and the IK sensitivity
    ``A_i = ∂q_i/∂x_i`` (:func:`wamopt.robot.path_sensitivity`), the distance changes by
    ``γᵀ dx`` with ``γ = A_iᵀ ∂d_ij/∂q``, so ``dx = (target − d_ij) γ/‖γ‖²`` (the smallest
    tool move that lifts the distance to the target to first order, capped at 5 cm).
    Returns ``None`` if the sensitivity does not exist (tracking failed).
    """
    if not tracking.success or (tracking.converged is not None and not tracking.converged.all()):
        return None
    Q = tracking.q
    pairs = np.argwhere(target > problem.arm_distances(Q))
    v = np.zeros((Q.shape[0], 3))
    if pairs.size == 0:
        return v
    try:
        A = path_sensitivity(problem.robot, tracking).A  # (n, dof, 3)
    except (RobotError, SolverError):
        return None
    for (i, _), (d, gq) in zip(pairs, problem.distance_gradients(Q, pairs), strict=True):
        gamma = A[i].T @ gq
        g2 = float(gamma @ gamma)
        if g2 < 1e-12:
            continue
        dx = (target - d) * gamma / g2
        v[i] += dx * min(1.0, 0.05 / max(float(np.linalg.norm(dx)), 1e-12))
    return v


def collision_free_start(
    problem: Problem, *, clearance: float = 0.05, rounds: int = 12, inner: int = 30
) -> tuple[Evaluation, int]:
    """A collision-free starting point near the demonstrated path.

    Returns the evaluation (with gradient) at the collision-free support positions and the
    number of rounds used (0: the demonstrated path already was collision-free).
    ``clearance`` [m] is the initial tool clearance beyond the margin (about the radius of
    the arm's last link); it grows by half its value per round.

    Raises
    ------
    InfeasibleError
        ``"untrackable_path"`` if the IK cannot follow the demonstrated path, or
        ``"no_collision_free_path"`` if the repulsion makes the path unreachable or the arm
        still collides after ``rounds`` rounds.
    """
    Y = problem.Y0.copy()
    Wf = problem.W[:, problem.free].toarray()
    # ridge ε relative to the normal matrix's scale: the projection is well posed even when
    # a support point barely influences the samples in the ball
    N = Wf.T @ Wf
    N += 1e-6 * np.trace(N) / N.shape[0] * np.eye(N.shape[0])
    chol = np.linalg.cholesky(N)
    step = 0.5 * clearance
    for r in range(rounds + 1):
        ev = problem.evaluate(Y, gradient=True)
        if not ev.ok:
            f = ev.tracking.failures
            where = f"{f[0]}" if f else "a sample did not converge"
            if r == 0:
                raise InfeasibleError(
                    "untrackable_path", f"the IK cannot follow the demonstrated path ({where})"
                )
            raise InfeasibleError(
                "no_collision_free_path",
                "no collision-free path found: moving the path away from the obstacles made it "
                f"unreachable for the arm (repulsion round {r}; {where})",
            )
        if ev.min_distance > problem.required_distance:
            return ev, r
        if r == rounds:
            break
        rho = problem.offsets + problem.margin + clearance
        X = ev.X
        for _ in range(inner):
            v = repulsion_field(problem, X, rho)
            if np.abs(v).max() < 1e-5:
                break
            Y[problem.free] += np.linalg.solve(chol.T, np.linalg.solve(chol, Wf.T @ v))
            X = problem.path(Y)
        # the tool is clear; push the samples where another link still hits an obstacle
        target = problem.required_distance + 0.1 * clearance
        for _ in range(inner):
            tr = problem.track(X)
            v = arm_repulsion_field(problem, tr, target)
            if v is None or np.abs(v).max() < 1e-5:
                break
            Y[problem.free] += np.linalg.solve(chol.T, np.linalg.solve(chol, Wf.T @ v))
            X = problem.path(Y)
        if r > 0:
            clearance += step
    raise InfeasibleError(
        "no_collision_free_path",
        f"no collision-free path found: after {rounds} rounds of repulsion the arm is still "
        f"{ev.min_distance:.4f} m from an obstacle (safety margin {problem.margin} m)",
    )
