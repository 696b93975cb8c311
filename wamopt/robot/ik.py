"""Path tracking by damped inverse kinematics with minimal joint motion.

The IK solution tracked here is defined exactly, so that its derivatives
(:mod:`wamopt.robot.sensitivity`) are exact to first order:

.. math::

    q_i = \\arg\\min_q \\tfrac12 \\|q - q_{i-1}\\|^2 \\quad \\text{s.t.}\\quad
          fk(q) = x_i, \\quad l \\le q \\le u,

with :math:`q_{-1} = q_0` (the start configuration). For the redundant WAM4 (4 joints,
3-D position) the free joint motion is therefore as small as possible from one sample to the
next. Position-only tracking is the default, as in the paper; with ``orientations`` the
constraint becomes the full 6-D pose (position and a world-frame rotation error
``log(R_i R(q)ᵀ)`` weighted by ``IKOptions.orientation_weight``).

Each sample is solved by an anchored Gauss–Newton iteration warm-started at
:math:`q_{i-1}` (compiled, :func:`wamopt.robot._kernels.track_kernel`): a damped
least-squares step towards the target plus an undamped projection of the offset from the
anchor, so the fixed point is the exact KKT point (the damping vanishes with the residual
and never biases the solution). Joints that would cross a limit are clamped there and held
(the active set, rebuilt every iteration), so joint limits are never violated.

The first sample may start far from ``q0``: it is first reached by plain damped least
squares and then moved to the point closest to ``q0``; if that fails (a joint-limit trap, or
too much curvature for Gauss–Newton), solutions are searched from several starts and
polished with SLSQP. All of this is local: ``q0`` selects the IK branch, and a branch that
cannot follow the path within the joint limits yields reported failures, never a jump.
A sample that misses its target is reported (index, residual) and is not used as the next
warm start.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from wamopt._validate import as_int, as_points, as_positive, as_vector
from wamopt.errors import InputError, NonFiniteError, ShapeError, UnreachableError
from wamopt.robot import _kernels as K
from wamopt.robot.model import RobotModel

__all__ = ["IKOptions", "TrackingFailure", "TrackingResult", "as_times", "track_path"]


@dataclass(frozen=True)
class IKOptions:
    """Settings of :func:`track_path` (validated on construction).

    Attributes
    ----------
    tolerance : float
        Position tolerance per sample [m]; a sample whose error stays above it is a failure.
    rotation_tolerance : float
        Orientation tolerance [rad] (6-D tracking only).
    step_tolerance : float
        Stationarity tolerance: iteration stops once a full step changes no joint by more
        than this [rad], i.e. the solution is the constrained minimiser to this accuracy.
    max_iterations : int
        Iteration limit per sample.
    max_iterations_first : int
        Iteration limit for the first sample (it may start far from ``q0``'s target).
    damping : float
        Damping length λ [m]: the damping ``μ = λ² min(1, ‖e‖/λ)`` vanishes with the residual
        ``e``, so it regularises far-away and near-singular steps without biasing the solution.
    max_step : float
        Largest joint step per iteration (Euclidean norm) [rad].
    orientation_weight : float
        Weight [m/rad] of rotation errors against position errors in 6-D tracking.
    restarts : int
        If the first sample cannot be solved from ``q0`` (a local IK method can stall at a
        joint limit, or fail to converge when ``q0`` is far from the target), solutions are
        searched from ``q_home``, the middle of the limits and this many random
        configurations (seeded by ``seed``), and the nearest ones polished with SLSQP to the
        minimiser of ``‖q − q0‖``; the closest result is taken. Later samples are
        warm-started and never restarted.
    seed : int
        Seed of the restart configurations (results are deterministic).
    raise_on_failure : bool
        Raise :class:`~wamopt.errors.UnreachableError` instead of reporting failures in the
        result.
    """

    tolerance: float = 1e-9
    rotation_tolerance: float = 1e-9
    step_tolerance: float = 1e-10
    max_iterations: int = 100
    max_iterations_first: int = 2000
    damping: float = 1e-2
    max_step: float = 0.5
    orientation_weight: float = 1.0
    restarts: int = 32
    seed: int = 0
    raise_on_failure: bool = False

    def __post_init__(self) -> None:
        for name in (
            "tolerance",
            "rotation_tolerance",
            "step_tolerance",
            "damping",
            "max_step",
            "orientation_weight",
        ):
            object.__setattr__(self, name, as_positive(getattr(self, name), name))
        object.__setattr__(
            self, "max_iterations", as_int(self.max_iterations, "max_iterations", lo=1)
        )
        object.__setattr__(
            self,
            "max_iterations_first",
            as_int(self.max_iterations_first, "max_iterations_first", lo=1),
        )
        object.__setattr__(self, "restarts", as_int(self.restarts, "restarts", lo=0))
        object.__setattr__(self, "seed", as_int(self.seed, "seed", lo=0))
        if not isinstance(self.raise_on_failure, bool):
            raise InputError("raise_on_failure", "a bool", self.raise_on_failure)


@dataclass(frozen=True)
class TrackingFailure:
    """A path sample the IK could not meet: its index, residual [m] (and [rad]), and the
    joints that were held at a limit when the solver stopped."""

    index: int
    residual: float
    rotation_residual: float = 0.0
    joints_at_limit: tuple[str, ...] = ()

    def __str__(self) -> str:
        s = f"sample {self.index}: residual {self.residual:.3e} m"
        if self.rotation_residual:
            s += f", {self.rotation_residual:.3e} rad"
        if self.joints_at_limit:
            s += " (at limit: " + ", ".join(self.joints_at_limit) + ")"
        return s


@dataclass(frozen=True, eq=False)
class TrackingResult:
    """Output of :func:`track_path`.

    Attributes
    ----------
    q : array, shape (n, dof)
        Joint trajectory [rad] (always within the joint limits).
    path : array, shape (n, 3)
        The tracked end-effector path [m].
    times : array, shape (n,)
        Sample times [s].
    position_error : array, shape (n,)
        ``‖fk(q_i) − x_i‖`` [m].
    orientation_error : array, shape (n,) or None
        Rotation error [rad] for 6-D tracking, ``None`` for position-only tracking.
    iterations : array, shape (n,)
        Solver iterations per sample.
    at_limit : array, shape (n, dof), bool
        Joints held at a limit in the solution (the active set).
    converged : array, shape (n,), bool
        The sample's solution is the constrained minimiser (KKT point) to ``step_tolerance``, not
        only within ``tolerance`` of the target; the sensitivities require it.
    q_start : array, shape (dof,)
        The start configuration ``q_{-1}``.
    failures : tuple of TrackingFailure
        Samples not met to tolerance (empty on success).
    orientations : array, shape (n, 3, 3) or None
        Target rotations for 6-D tracking.
    options : IKOptions
    """

    q: np.ndarray
    path: np.ndarray
    times: np.ndarray
    position_error: np.ndarray
    orientation_error: np.ndarray | None
    iterations: np.ndarray
    at_limit: np.ndarray
    q_start: np.ndarray
    failures: tuple[TrackingFailure, ...]
    converged: np.ndarray | None = None
    orientations: np.ndarray | None = None
    options: IKOptions = field(default_factory=IKOptions)

    @property
    def success(self) -> bool:
        """True if every sample was met to tolerance."""
        return not self.failures

    @property
    def max_error(self) -> float:
        """Largest position error [m]."""
        return float(self.position_error.max())

    def raise_for_failures(self) -> None:
        """Raise :class:`~wamopt.errors.UnreachableError` for the first failure, if any."""
        if self.failures:
            f = self.failures[0]
            raise UnreachableError(
                f.index, f.residual, [(g.index, g.residual) for g in self.failures]
            )

    def __repr__(self) -> str:
        status = "ok" if self.success else f"{len(self.failures)} failures"
        return f"TrackingResult(n={self.q.shape[0]}, dof={self.q.shape[1]}, {status})"


def as_times(times: Any, n: int, argument: str = "times") -> np.ndarray:
    """Sample times, ``array, shape (n,)`` [s], finite and strictly increasing."""
    t = as_vector(times, argument, n)
    steps = np.diff(t)
    bad = np.flatnonzero(steps <= 0)
    if bad.size:
        i = int(bad[0]) + 1
        raise InputError(
            argument,
            "strictly increasing times",
            float(t[i]),
            index=i,
            detail=f"{argument}[{i - 1}] = {t[i - 1]!r}",
        )
    return t


def _as_rotations(value: Any, n: int) -> np.ndarray:
    try:
        R = np.array(value, dtype=np.float64, copy=True, order="C")
    except (TypeError, ValueError):
        raise ShapeError(
            "orientations", "an array of shape (n, 3, 3)", type(value).__name__
        ) from None
    if R.shape != (n, 3, 3):
        raise ShapeError("orientations", f"an array of shape ({n}, 3, 3)", f"shape {R.shape}")
    finite = np.isfinite(R).all(axis=(1, 2))
    if not finite.all():
        i = int(np.flatnonzero(~finite)[0])
        raise NonFiniteError("orientations", "finite values", index=i)
    err = np.abs(np.einsum("nij,nkj->nik", R, R) - np.eye(3)).max(axis=(1, 2))
    det = np.linalg.det(R)
    bad = np.flatnonzero((err > 1e-6) | (det < 0))
    if bad.size:
        i = int(bad[0])
        raise InputError("orientations", "rotation matrices (RᵀR = I, det R = +1)", index=i)
    return R


def _first_sample_fallback(robot, x0, R0, q_start, options, solve_phase1, met):
    """A KKT point of ``min ½‖q − q0‖²  s.t.  fk(q) = x0, l ≤ q ≤ u`` from multi-start DLS
    plus SLSQP polishing, or ``None``. Used only when the warm-start iteration fails."""
    from scipy.optimize import minimize

    seeds = [q_start, *_restart_configurations(robot, options)]
    feasible = []
    for cand in seeds:
        Qc, pc, rc, _, _ = solve_phase1(cand)
        if met(pc, rc)[0]:
            feasible.append(Qc[0].copy())
    feasible.sort(key=lambda q: float(np.linalg.norm(q - q_start)))

    def cons(q: np.ndarray) -> np.ndarray:
        T = robot.fk_pose(q)
        c = T[:3, 3] - x0
        if R0 is not None:
            import pinocchio as pin

            c = np.concatenate([c, options.orientation_weight * pin.log3(R0 @ T[:3, :3].T)])
        return c

    def cons_jac(q: np.ndarray) -> np.ndarray:
        J = robot.jacobian(q)
        if R0 is None:
            return J[:3]
        return np.vstack([J[:3], -options.orientation_weight * J[3:]])

    best = None
    bounds = list(zip(robot.lower, robot.upper, strict=True))
    for q_seed in feasible[:5]:
        sol = minimize(
            lambda q: 0.5 * float(np.sum((q - q_start) ** 2)),
            q_seed,
            jac=lambda q: q - q_start,
            bounds=bounds,
            constraints=[{"type": "eq", "fun": cons, "jac": cons_jac}],
            method="SLSQP",
            options={"ftol": 1e-15, "maxiter": 500},
        )
        q = np.clip(sol.x, robot.lower, robot.upper)
        res = cons(q)
        ok = np.linalg.norm(res[:3]) <= options.tolerance
        if R0 is not None:
            ok = (
                ok
                and np.linalg.norm(res[3:]) / options.orientation_weight
                <= options.rotation_tolerance
            )
        if ok:
            d = float(np.linalg.norm(q - q_start))
            if best is None or d < best[0]:
                best = (d, q)
    return None if best is None else np.ascontiguousarray(best[1])


def _restart_configurations(robot: RobotModel, options: IKOptions) -> list[np.ndarray]:
    lo = np.maximum(robot.lower, -np.pi)
    hi = np.minimum(robot.upper, np.pi)
    rng = np.random.default_rng(options.seed)
    cands = [np.array(robot.q_home), 0.5 * (lo + hi)]
    cands += list(rng.uniform(lo, hi, size=(options.restarts, robot.dof)))
    return [np.ascontiguousarray(c) for c in cands]


def track_path(
    robot: RobotModel,
    path: Any,
    times: Any,
    *,
    q0: Any = None,
    orientations: Any = None,
    options: IKOptions | None = None,
) -> TrackingResult:
    """Track an end-effector path with damped IK, sample by sample.

    Parameters
    ----------
    robot : RobotModel
    path : array_like, shape (n, 3)
        End-effector positions [m] in the world (base) frame.
    times : array_like, shape (n,)
        Sample times [s], strictly increasing (used by the cost and kept in the result).
    q0 : array_like, shape (dof,), optional
        Start configuration ``q_{-1}``, within the joint limits; the first sample is the
        configuration closest to it (locally; see ``IKOptions.restarts``) that meets
        ``path[0]``. Default ``robot.q_home``.
    orientations : array_like, shape (n, 3, 3), optional
        Target end-effector rotations (world frame); switches to 6-D pose tracking.
    options : IKOptions, optional

    Returns
    -------
    TrackingResult
        Joint trajectory ``q (n, dof)``, per-sample errors, and ``failures`` listing every
        sample (index, residual) not met to ``options.tolerance`` — check ``result.success``, or
        set ``options.raise_on_failure``.

    Raises
    ------
    InputError
        Bad ``path`` / ``times`` / ``q0`` / ``orientations`` (the message names the argument).
    UnreachableError
        Only with ``options.raise_on_failure``.
    """
    options = IKOptions() if options is None else options
    if not isinstance(options, IKOptions):
        raise InputError("options", "an IKOptions instance", type(options).__name__)
    X = as_points(path, "path", min_points=1, dims=(3,))
    n = X.shape[0]
    t = as_times(times, n)
    q_start = robot.check_configuration(robot.q_home if q0 is None else q0, "q0")
    use_rot = orientations is not None
    Rt = _as_rotations(orientations, n) if use_rot else np.zeros((1, 3, 3))

    def run(
        X_run: np.ndarray, R_run: np.ndarray, q_init: np.ndarray, mode: int
    ) -> tuple[np.ndarray, ...]:
        m = X_run.shape[0]
        Q = np.empty((m, robot.dof))
        perr = np.empty(m)
        rerr = np.empty(m)
        iters = np.empty(m, dtype=np.int64)
        active = np.empty((m, robot.dof), dtype=np.bool_)
        K.track_kernel(
            X_run,
            R_run,
            use_rot,
            options.orientation_weight,
            q_start,
            np.ascontiguousarray(q_init, dtype=np.float64),
            mode,
            np.ascontiguousarray(robot.lower),
            np.ascontiguousarray(robot.upper),
            *robot.chain.args,
            options.tolerance,
            options.rotation_tolerance,
            options.step_tolerance,
            options.max_iterations,
            options.max_iterations_first,
            options.damping,
            options.max_step,
            Q,
            perr,
            rerr,
            iters,
            active,
        )
        return Q, perr, rerr, iters, active

    def met(perr: np.ndarray, rerr: np.ndarray) -> np.ndarray:
        ok = perr <= options.tolerance
        return ok & (rerr <= options.rotation_tolerance) if use_rot else ok

    q_init, mode = q_start, 0
    first = run(X[:1], Rt[:1], q_start, 0)
    first_ok = bool(met(first[1], first[2])[0]) and first[3][0] < options.max_iterations_first
    if not first_ok:
        # The warm-start iteration does not reach a KKT point from q0 (far start, a limit
        # trap, or strong curvature). Find solutions of fk(q) = x_0 from several starts by
        # damped least squares, then polish the nearest ones to argmin ‖q − q0‖ with SLSQP.
        R0 = Rt[0] if use_rot else None
        found = _first_sample_fallback(
            robot, X[0], R0, q_start, options, lambda c: run(X[:1], Rt[:1], c, 1), met
        )
        if found is not None:
            q_init, mode = found, 2
    else:
        q_init, mode = first[0][0], 2  # solved above: not again
    Q, perr, rerr, iters, active = run(X, Rt, q_init, mode)
    if first_ok:
        iters[0], active[0] = first[3][0], first[4][0]
    limits = np.full(n, options.max_iterations)
    limits[0] = options.max_iterations_first
    converged = iters < limits
    if mode == 2:
        converged[0] = True
    failed = ~met(perr, rerr)
    names = robot.joint_names
    failures = tuple(
        TrackingFailure(
            index=int(i),
            residual=float(perr[i]),
            rotation_residual=float(rerr[i]) if use_rot else 0.0,
            joints_at_limit=tuple(names[j] for j in np.flatnonzero(active[i])),
        )
        for i in np.flatnonzero(failed)
    )
    result = TrackingResult(
        q=Q,
        path=X,
        times=t,
        position_error=perr,
        orientation_error=rerr if use_rot else None,
        iterations=iters,
        at_limit=active,
        q_start=q_start,
        failures=failures,
        converged=converged,
        orientations=Rt if use_rot else None,
        options=options,
    )
    if options.raise_on_failure:
        result.raise_for_failures()
    return result
