"""The two-level problem of the paper's §4.2: support points → path → joints → cost.

Notation (as in :mod:`wamopt.deformation`): ``P (n, 3)`` the demonstrated path [m],
``S (m,)`` the support indices, ``P' = P[S]`` the support points, ``Y (m, 3)`` their
positions — the optimisation variables (rows of fixed waypoints never move).

Lower level, for given ``Y``:

1. ``X = deform(Y)``: the multiresolution deformation (§3.3–3.5) with every support point
   a hard constraint, so ``P̂ = Y`` and ``X`` is the reconstruction (§3.5);
2. ``Q = track(X)``: damped IK (:func:`wamopt.robot.track_path`);
3. ``f(Y) = c_τ(Q) + φ(X) + ψ(Q)``: the joint-velocity cost of Eq. (19) plus two
   collision penalties that keep the gradient from driving the arm into an obstacle: the
   tool's ``φ(X) = κ Σ_i Σ_j max(0, ρ_j − e_j(x_i))²`` with ``e_j`` the distance to obstacle
   ``j``'s core (a ball's centre ``‖x_i − c_j‖``, a capsule's axis, else the body's signed
   distance: :meth:`wamopt.robot.Obstacle.core_distance`) and ``ρ_j = offset_j + margin +
   clearance`` (``offset_j`` the ball's or capsule's radius, else 0), and the whole arm's
   ``ψ(Q) = κ Σ_i Σ_j max(0, margin + arm_clearance − d_ij(q_i))²`` with ``d_ij`` the
   arm–obstacle signed distance. Safety itself (distance > margin at every sample)
   is enforced by the line search, see :mod:`wamopt.optimize.descent`.

Deviation: ``E′(Y) = E2(P', Y)`` — Eq. (8) on the downsampled trajectory.

Gradient (analytic, no finite differences): ``∂f/∂X = Sᵀ (∂c_τ/∂Q + ∂ψ/∂Q) + ∂φ/∂X``
where the tracking sensitivity ``S = ∂Q/∂X`` (implicit function theorem on the IK's KKT
system, :func:`wamopt.robot.path_sensitivity`, exact) is applied by an adjoint recursion;
``∂d_ij/∂q = uᵀ J_p(q)`` with ``p`` the closest link point (nearest points of python-fcl
for balls, of coal otherwise), ``u`` the unit normal at it (from a ball's centre to ``p``)
and ``J_p`` the link's point Jacobian (exact where the closest points are unique: a rigid
motion changes the distance of two convex bodies by the normal velocity of the closest
point; :meth:`wamopt.robot.CollisionChecker.witness_gradients`). Then ``∂f/∂Y = Jᵀ ∂f/∂X`` with
``J = ∂X/∂Y`` the exact Jacobian of the deformation (:mod:`wamopt.deformation.jacobian`,
applied without forming it by ``multires_vjp``): the linear map ``W`` of the
reconstruction for frozen rotations (:meth:`MultiresPlan.support_weights`) plus how the
adaption's rotations ``R̂``, stretch ``ŝ`` and tangents ``T̂`` move with ``Y``. Nothing is
neglected;
the tests check the gradient against finite differences along the optimisation.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from wamopt.deformation import Deformer, MultiresOptions, downsample, multires_vjp, similarity
from wamopt.deformation.laplacian import edge_weights
from wamopt.deformation.rings import ring_rotations
from wamopt.errors import InputError, RobotError, SolverError
from wamopt.robot import (
    CollisionChecker,
    IKOptions,
    Obstacle,
    RobotModel,
    Sphere,
    TrackingResult,
    joint_velocity_cost,
    joint_velocity_cost_and_gradient,
    path_sensitivity,
    track_path,
)
from wamopt.robot.collision import tool_clearance

__all__ = ["Evaluation", "Problem", "central_differences", "finite_difference_gradient"]


@dataclass(frozen=True, eq=False)
class Evaluation:
    """The lower level evaluated at support positions ``Y``.

    Attributes
    ----------
    Y : array, shape (m, 3)
        Support positions [m].
    X : array, shape (n, 3)
        The deformed path [m].
    tracking : TrackingResult or None
        IK of ``X`` (``None`` only for the constrained method's internal trials beyond the
        arm's reach, which skip the IK and are never returned).
    ok : bool
        Every sample tracked to tolerance and to stationarity (the sensitivity exists).
    c_tau : float
        Eq. (19) [rad²/s²] (``inf`` if not ``ok``).
    penalty : float
        The collision penalties φ(X) + ψ(Q).
    value : float
        ``c_tau + penalty``.
    min_distance : float
        Arm–obstacle signed distance, minimum over samples and obstacles [m] (in-loop
        checker; ``inf`` without obstacles).
    e_prime : float
        E′ = Eq. (8) between ``P'`` and ``Y`` [m²].
    grad : array, shape (m, 3) or None
        ``∂value/∂Y`` (rows of fixed support points zero), if requested and ``ok``.
    """

    Y: np.ndarray
    X: np.ndarray
    tracking: TrackingResult | None
    ok: bool
    c_tau: float
    penalty: float
    value: float
    min_distance: float
    e_prime: float
    grad: np.ndarray | None = None


class Problem:
    """Support points → path → joint trajectory → cost, with its gradient.

    Parameters
    ----------
    robot : RobotModel
    times : array_like, shape (n,)
        Sample times [s].
    P : array_like, shape (n, 3)
        Demonstrated path [m], in the robot's base frame.
    waypoint_indices : sequence of int
        Fixed samples (start, via points, end).
    waypoint_positions : array_like, shape (k, 3)
        Where they must be [m] (may differ from ``P``: retargeting).
    obstacles : sequence of Obstacle
        Spheres, boxes, capsules, cylinders, convex meshes in the robot's base frame.
    margin : float
        Safety margin [m]: every arm–obstacle distance must exceed it.
    n_support : int, optional
        Number of support points ``m`` (waypoints always are support points); default
        ``deformation.n_support``, or 20 if that is unset.
    deformation : MultiresOptions, optional
        The lower level's deformation (default ``MultiresOptions()``); its support points
        are chosen here, by its ``downsample`` method with the waypoints kept.
    ik_options : IKOptions, optional
    q0 : array_like, shape (dof,), optional
        Start configuration (default ``robot.q_home``).
    penalty_weight : float
        κ of the clearance penalty.
    clearance : float
        End-effector clearance beyond ``margin`` below which φ acts [m].
    arm_clearance : float
        Arm clearance beyond ``margin`` below which ψ acts [m]; 0 switches ψ off at every
        feasible point (it then acts only below the margin, where the line search never
        goes).
    backend : str
        Collision backend used in the loop ("auto": the fast closed form where possible).
    """

    def __init__(
        self,
        robot: RobotModel,
        times: Any,
        P: Any,
        waypoint_indices: Sequence[int],
        waypoint_positions: Any,
        obstacles: Sequence[Obstacle] = (),
        *,
        margin: float = 0.02,
        n_support: int | None = None,
        deformation: MultiresOptions | None = None,
        ik_options: IKOptions | None = None,
        q0: Any = None,
        penalty_weight: float = 1e3,
        clearance: float = 0.08,
        arm_clearance: float = 0.0,
        backend: str = "auto",
    ) -> None:
        self.robot = robot
        self.P = np.ascontiguousarray(P, dtype=np.float64)
        self.times = np.ascontiguousarray(times, dtype=np.float64)
        n = self.P.shape[0]
        wp = np.asarray(waypoint_indices, dtype=np.int64)
        wpos = np.asarray(waypoint_positions, dtype=np.float64).reshape(-1, 3)
        order = np.argsort(wp)
        self.waypoint_indices = wp[order]
        self.waypoint_positions = wpos[order]
        if np.unique(self.waypoint_indices).size != self.waypoint_indices.size:
            raise InputError("waypoints", "distinct samples", self.waypoint_indices.tolist())
        d = MultiresOptions() if deformation is None else deformation
        if not isinstance(d, MultiresOptions):
            raise InputError("deformation", "a MultiresOptions", type(d).__name__)
        if n_support is None:
            n_support = 20 if d.n_support is None else d.n_support
        self.weights = d.weights
        if not 2 + self.waypoint_indices.size <= n_support <= n:
            raise InputError(
                "deformation.n_support",
                f"an integer in [{2 + self.waypoint_indices.size}, {n}] "
                "(at least the waypoints plus 2 free points)",
                n_support,
            )
        self.S = downsample(self.P, n_support, method=d.downsample, keep=self.waypoint_indices)
        options = {f.name: getattr(d, f.name) for f in dataclasses.fields(d)}
        options["n_support"] = self.S.size
        self.deformer = Deformer(self.P, self.S, method="multires", **options)
        self.plan = self.deformer.plan
        self.W = self.plan.support_weights()
        self.Pc = self.P[self.S].copy()
        self.fixed = np.isin(self.S, self.waypoint_indices)
        self.free = ~self.fixed
        self.Y0 = self.Pc.copy()
        self.Y0[np.searchsorted(self.S, self.waypoint_indices)] = self.waypoint_positions
        self.margin = float(margin)
        # the in-loop checker must keep a hair more than the margin, so that the final
        # python-fcl verdict (same geometry, other arithmetic) cannot flip at the boundary
        self.required_distance = self.margin + 1e-5
        self.penalty_weight = float(penalty_weight)
        self.clearance = float(clearance)
        self.arm_activation = self.margin + float(arm_clearance)
        self.ik_options = ik_options or IKOptions()
        self.q0 = robot.q_home if q0 is None else robot.check_configuration(q0, "robot.q0")
        self._backend = backend
        self._edge_w = edge_weights(self.Pc, self.weights)
        # the tool path must stay clear itself: where the arm's geometry leaves the tool
        # point farther uncovered than the margin, check the point too
        self.tool_point = bool(tool_clearance(robot) >= self.margin)
        self._set_obstacles(obstacles)

    def _set_obstacles(self, obstacles: Sequence[Obstacle]) -> None:
        """Obstacles (robot base frame) and what depends on them: the in-loop checker, the
        centres and core offsets (a ball's or a capsule's radius, else 0:
        :meth:`Obstacle.core_distance`), and ρ_j = offset_j + margin + clearance."""
        self.obstacles = tuple(obstacles)
        self.balls_only = all(isinstance(o, Sphere) for o in self.obstacles)
        self.centers = np.array([o.center for o in self.obstacles], dtype=float).reshape(-1, 3)
        self.offsets = np.array([o.offset for o in self.obstacles], dtype=float)
        self.rho = self.offsets + self.margin + self.clearance
        self.checker = (
            CollisionChecker(
                self.robot, self.obstacles, backend=self._backend, tool_point=self.tool_point
            )
            if self.obstacles
            else None
        )
        self._fcl = None  # the python-fcl/coal checker for nearest points, built on first use

    def core_distances(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Core distances of the path samples ``X (n, 3)`` to every obstacle
        (:meth:`Obstacle.core_distance`): ``e (n, k)`` [m] and ``∂e/∂x = V / N`` with
        ``V (n, k, 3)``, ``N (n, k)``; the signed distance is ``e − offsets``."""
        n, k = X.shape[0], len(self.obstacles)
        e, V, N = np.empty((n, k)), np.empty((n, k, 3)), np.empty((n, k))
        for j, ob in enumerate(self.obstacles):
            e[:, j], V[:, j], N[:, j] = ob.core_distance(X)
        return e, V, N

    # --- the lower level ----------------------------------------------------------------------

    def path(self, Y: np.ndarray) -> np.ndarray:
        """The deformed path ``X (n, 3)`` [m] for support positions ``Y (m, 3)``."""
        return self.deformer.deform(Y)

    def e_prime(self, Y: np.ndarray) -> float:
        """E′: Eq. (8) between the original support points ``P'`` and ``Y`` [m²]."""
        return similarity(self.Pc, Y, "E2", self.weights)

    def e_prime_and_gradient(self, Y: np.ndarray) -> tuple[float, np.ndarray]:
        """E′ and ``∂E′/∂Y (m, 3)`` [m]. With ``r_ij = R_i (y_j − y_i) − (p'_j − p'_i)`` and the
        best-fit ring rotations ``R_i`` held fixed — exact, since they minimise E′ (envelope
        theorem) — ``∂E′/∂y_j = 2 Σ_i w_ij R_iᵀ r_ij − 2 Σ_k w_jk R_jᵀ r_jk``."""
        values, grads = self._e_prime_batch(np.asarray(Y, dtype=np.float64)[None])
        return float(values[0]), grads[0]

    def e_prime_gradients(self, Ys: np.ndarray) -> np.ndarray:
        """``∂E′/∂Y`` at each of ``Ys (b, m, 3)`` [m], ``(b, m, 3)`` [m], as
        :meth:`e_prime_and_gradient` (for difference quotients of the gradient,
        :func:`~wamopt.optimize.constrained._start_hessian`)."""
        return self._e_prime_batch(np.asarray(Ys, dtype=np.float64))[1]

    def _e_prime_batch(self, Ys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """E′ ``(b,)`` [m²] and its gradient ``(b, m, 3)`` [m] at each of ``Ys (b, m, 3)``
        (:meth:`e_prime_and_gradient`'s formula, the array operations batched over paths)."""
        Ys = np.ascontiguousarray(Ys)
        b, m = Ys.shape[:2]
        R = np.empty((b, m, 3, 3))
        cond = np.empty(m)
        for k in range(b):
            ring_rotations(Ys[k], self.Pc, self._edge_w, R[k], cond)
        dy, dp = np.diff(Ys, axis=1), np.diff(self.Pc, axis=0)
        w = self._edge_w[:, None]
        fwd = np.einsum("kiab,kib->kia", R[:, :-1], dy) - dp  # ring of i, edge to i + 1
        bwd = np.einsum("kiab,kib->kia", R[:, 1:], -dy) + dp  # ring of i + 1, edge to i
        gf = 2.0 * w * np.einsum("kiba,kib->kia", R[:, :-1], fwd)
        gb = 2.0 * w * np.einsum("kiba,kib->kia", R[:, 1:], bwd)
        g = np.zeros_like(Ys)
        g[:, 1:] += gf
        g[:, :-1] -= gf
        g[:, :-1] += gb
        g[:, 1:] -= gb
        values = np.array(
            [np.sum(w * f * f) + np.sum(w * r * r) for f, r in zip(fwd, bwd, strict=True)]
        )
        return values, g

    def e_prime_hessian(self) -> np.ndarray:
        """``∂²E′/∂Y²`` for fixed ring rotations, ``array, shape (3m, 3m)``: ``2 ⊗ I₃`` times
        the weighted path Laplacian of each ring's two edges (independent of ``Y``, since
        ``R_iᵀ R_i = I``). Not the full Hessian (the rotations move with ``Y``): a
        preconditioner."""
        m = self.Pc.shape[0]
        Lg = np.zeros((m, m))
        for i, wi in enumerate(self._edge_w):  # each edge lies in two rings
            Lg[[i, i + 1], [i, i + 1]] += 2.0 * wi
            Lg[i, i + 1] -= 2.0 * wi
            Lg[i + 1, i] -= 2.0 * wi
        return np.kron(2.0 * Lg, np.eye(3))

    def with_obstacles(self, obstacles: Sequence[Obstacle]) -> Problem:
        """The same problem (path, support points, deformation plan, IK) with other obstacles:
        for re-solving warm after the obstacles moved."""
        new = copy.copy(self)
        new._set_obstacles(obstacles)
        return new

    def track(self, X: np.ndarray) -> TrackingResult:
        """IK of the path ``X`` from ``q0``."""
        return track_path(self.robot, X, self.times, q0=self.q0, options=self.ik_options)

    @functools.cached_property
    def joint_acceleration_operator(self) -> np.ndarray:
        """``A``, ``array, shape (n, n)`` [1/s²], with ``q̈ = A Q``: ``numpy.gradient`` over
        ``times`` applied twice, as :func:`~wamopt.optimize.quality.peak_joint_acceleration`
        measures (pentadiagonal). Cached; :meth:`with_obstacles` keeps it."""
        G = np.gradient(np.eye(self.times.size), self.times, axis=0)
        return G @ G

    @functools.cached_property
    def joint_acceleration_band(self) -> tuple[np.ndarray, np.ndarray]:
        """:attr:`joint_acceleration_operator`'s rows as their non-zeros (it is
        pentadiagonal): columns and weights, ``(n, b)`` each (zero-padded), so that
        ``A_i · v = Σ_b w[i, b] v[cols[i, b]]`` — for the rows of ``∂q̈/∂Y``. Cached."""
        A = self.joint_acceleration_operator
        nz = A != 0.0
        b = int(nz.sum(axis=1).max())
        cols = np.zeros((A.shape[0], b), dtype=np.int64)
        w = np.zeros((A.shape[0], b))
        for r in range(A.shape[0]):
            c = np.flatnonzero(nz[r])
            cols[r, : c.size], w[r, : c.size] = c, A[r, c]
        return cols, w

    @functools.cached_property
    def demonstration_peak_acceleration(self) -> float:
        """The largest ``|q̈|`` [rad/s²] of the IK of the demonstrated path (0 if it is not
        trackable). Cached; :meth:`with_obstacles` keeps it."""
        demo = self.track(self.P)
        return (
            float(np.abs(self.joint_acceleration_operator @ demo.q).max()) if demo.success else 0.0
        )

    def arm_distances(self, Q: np.ndarray) -> np.ndarray:
        """Arm–obstacle signed distances ``(n, k)`` [m] (minimum over links) of a trajectory."""
        if self.checker is None:
            return np.full((Q.shape[0], 0), np.inf)
        return self.checker.obstacle_distances(Q)

    def arm_penalty(self, D: np.ndarray) -> float:
        """ψ for the arm–obstacle distances ``D (n, k)``."""
        gap = np.maximum(self.arm_activation - D, 0.0)
        return self.penalty_weight * float(np.sum(gap * gap))

    def distance_gradients(
        self, Q: np.ndarray, pairs: np.ndarray, *, exact: bool = False, _fcl: bool = False
    ) -> list[tuple[float, np.ndarray]]:
        """``(d_ij, ∂d_ij/∂q_i (dof,))`` for sample–obstacle pairs ``(i, j)`` (module
        docstring; nearest points and Pinocchio joint Jacobians).

        Balls: ``exact=False``: nearest points from FCL's signed-distance query (GJK,
        ~1e-5 m; the paper method's repulsion and penalty use it, unchanged); ``True``:
        exact wherever the pair is separated — the in-loop checker's own gradients
        (:meth:`CollisionChecker.distance_gradients`: the closed form on primitive chains,
        the compiled backend's GJK nearest points on mesh links), else FCL's closed-form
        sphere–primitive query; GJK/EPA's only in contact. Other shapes: the in-loop
        checker's, else coal's GJK (EPA in contact) (:meth:`CollisionChecker.witness_gradients`)."""
        pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
        # the in-loop checker's own gradients: the closed form (ball pairs on primitive
        # chains) or the compiled backend's GJK (the checker marks the pairs it cannot do)
        in_loop = self.checker is not None and (
            self.checker.backend != "fcl" or not self.balls_only
        )
        if exact and in_loop and not _fcl:
            d, g, ok = self.checker.distance_gradients(Q, pairs)
            out = list(zip(d.tolist(), g, strict=True))
            rest = np.flatnonzero(~ok)  # penetration or no closed form: FCL below
            if rest.size:  # (an empty FCL call still costs 0.1 ms)
                fcl_pairs = self.distance_gradients(Q, pairs[rest], exact=True, _fcl=True)
                for t, pair in zip(rest.tolist(), fcl_pairs, strict=True):
                    out[t] = pair
            return out
        if self._fcl is None:
            self._fcl = CollisionChecker(
                self.robot, self.obstacles, backend="fcl", tool_point=self.tool_point
            )
        return self._fcl.witness_gradients(Q, pairs, exact=exact)

    def arm_penalty_gradient(self, Q: np.ndarray, D: np.ndarray) -> np.ndarray:
        """``∂ψ/∂Q (n, dof)``."""
        g = np.zeros_like(Q)
        pairs = np.argwhere(self.arm_activation > D)
        for (i, _), (d, gd) in zip(pairs, self.distance_gradients(Q, pairs), strict=True):
            g[i] -= 2.0 * self.penalty_weight * max(self.arm_activation - d, 0.0) * gd
        return g

    def penalty(self, X: np.ndarray, gradient: bool = False) -> tuple[float, np.ndarray | None]:
        """The clearance penalty φ(X) and, optionally, ``∂φ/∂X (n, 3)``."""
        if self.centers.shape[0] == 0 or self.penalty_weight == 0.0:
            return 0.0, (np.zeros_like(X) if gradient else None)
        if self.balls_only:  # the ball formula, as before other shapes existed
            D = X[:, None, :] - self.centers[None, :, :]  # (n, k, 3)
            d = np.sqrt(np.einsum("nkc,nkc->nk", D, D))
            N = d
        else:
            d, D, N = self.core_distances(X)
        gap = np.maximum(self.rho[None, :] - d, 0.0)
        value = self.penalty_weight * float(np.sum(gap * gap))
        if not gradient:
            return value, None
        coef = -2.0 * self.penalty_weight * gap / np.maximum(N, 1e-12)
        return value, np.einsum("nk,nkc->nc", coef, D)

    def evaluate(self, Y: np.ndarray, *, gradient: bool = False) -> Evaluation:
        """Run the lower level at ``Y`` and, optionally, the analytic gradient."""
        Y = np.ascontiguousarray(Y, dtype=np.float64)
        X = self.path(Y)
        tr = self.track(X)
        ok = tr.success and (tr.converged is None or bool(tr.converged.all()))
        c_tau = joint_velocity_cost(tr.q, self.times) if ok else float("inf")
        D = self.arm_distances(tr.q)
        pen = self.penalty(X)[0] + self.arm_penalty(D) if ok else float("inf")
        ev = Evaluation(
            Y=Y,
            X=X,
            tracking=tr,
            ok=ok,
            c_tau=float(c_tau),
            penalty=pen,
            value=float(c_tau) + pen,
            min_distance=float(D.min()) if D.size else float("inf"),
            e_prime=self.e_prime(Y),
        )
        return self.with_gradient(ev) if gradient else ev

    def with_gradient(self, ev: Evaluation) -> Evaluation:
        """``ev`` with its analytic gradient ``∂f/∂Y = Jᵀ (Sᵀ ∂c_τ/∂Q + ∂φ/∂X)`` (module
        docstring), computed from the stored lower-level result (no new IK run); ``ok``
        becomes False if the tracking sensitivity does not exist (singular KKT system)."""
        if not ev.ok:
            return ev
        tr = ev.tracking
        try:
            sens = path_sensitivity(self.robot, tr)
        except (RobotError, SolverError):
            return dataclasses.replace(ev, ok=False, value=float("inf"))
        _, gQ = joint_velocity_cost_and_gradient(tr.q, self.times)
        if self.obstacles and self.penalty_weight:
            gQ = gQ + self.arm_penalty_gradient(tr.q, self.arm_distances(tr.q))
        gX = sens.vjp(gQ) + self.penalty(ev.X, gradient=True)[1]
        # The plan works in normalised units; ∂X/∂Y is scale-free, so only Y is converted.
        Yn = np.ldexp(ev.Y, -self.deformer.scale_exponent)
        grad = multires_vjp(self.plan, Yn, gX)
        grad[self.fixed] = 0.0
        return dataclasses.replace(ev, grad=grad)

    def value(self, Y: np.ndarray) -> float:
        """``f(Y) = c_τ + φ + ψ`` (no gradient): for finite differences."""
        X = self.path(Y)
        tr = self.track(X)
        pen = self.penalty(X)[0] + self.arm_penalty(self.arm_distances(tr.q))
        return joint_velocity_cost(tr.q, self.times) + pen


def central_differences(
    f: Callable[[np.ndarray], Any], X: np.ndarray, h: float = 1e-6, rows: Any = None
) -> np.ndarray:
    """Central finite differences ``(f(X + h e_ic) − f(X − h e_ic)) / 2h`` of any function of
    a point array ``X (r, c)``, ``array, shape (r, c) + shape(f(X))`` (rows outside ``rows``
    zero; default all): the reference the exact gradients are tested against. Costs
    ``2 · len(rows) · c`` calls of ``f``."""
    X = np.asarray(X, dtype=np.float64)
    f0 = np.asarray(f(X), dtype=np.float64)
    out = np.zeros(X.shape + f0.shape)
    for i in range(X.shape[0]) if rows is None else np.asarray(rows).tolist():
        for c in range(X.shape[1]):
            Xp, Xm = X.copy(), X.copy()
            Xp[i, c] += h
            Xm[i, c] -= h
            out[i, c] = (np.asarray(f(Xp)) - np.asarray(f(Xm))) / (2 * h)
    return out


def finite_difference_gradient(problem: Problem, Y: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """Central finite differences of :meth:`Problem.value` w.r.t. the free rows of ``Y``,
    ``array, shape (m, 3)`` (fixed rows zero). For tests and the benchmark only: it costs
    ``6 · m_free`` lower-level evaluations."""
    return central_differences(problem.value, Y, h, np.flatnonzero(problem.free))
