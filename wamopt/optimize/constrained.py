"""The upper level as a constrained problem (``optimizer.method = "constrained"``).

Variables: the free support points ``Y_F`` (waypoints and via points are not variables).
The lower level is the paper's (§3.3–3.5 deformation, then IK tracking, §4.2). Solved:

    min c_τ(Y)  (Eq. 19)   s.t.   E′(Y) ≤ ε                      (Eq. 8 on the support points)
                                  d_ij(q_i(Y)) ≥ margin + 10 µm     (every sample i, ball j)
                                  ‖x_i(Y) − p_i‖ ≤ max_deviation    (optional tube)
                                  |q̈_ij(Y)| ≤ a_max                 (optional, every sample i,
                                                                     joint j)

Joint limits are kept by the IK itself (it stops a joint at its limit). Method: scipy's
SLSQP with exact gradients — ``∂c_τ/∂Y`` and ``∂d_ij/∂Y`` through ``dQ/dY = S · ∂X/∂Y``
(the IK sensitivity ``S`` applied to the dense deformation Jacobian, one batched
recursion), ``∂E′/∂Y`` with the best-fit ring rotations held fixed (envelope theorem).

Conditioning: SLSQP starts from the identity as its Hessian. The variables are changed to
``z = Lᵀ (Y_F − Y_s)`` with ``L Lᵀ`` the Gauss–Newton Hessian ``2 (D dQ/dY)ᵀ (D dQ/dY)`` of
c_τ at the start (``D`` the velocity operator of Eq. 19), so that the identity *is* that
Hessian in the new variables.

Joint accelerations: ``q̈ = A Q`` with ``A`` the operator of ``numpy.gradient`` applied twice
(the figure :func:`~wamopt.optimize.quality.peak_joint_acceleration` reports), so
``∂q̈_ij/∂Y = A_i · dQ_j/dY``. ``a_max`` is ``max_joint_acceleration`` or
``acceleration_factor`` × the demonstration's peak. Why: min c_τ alone prefers a corner
wherever the path is pinned away from the demonstration (a via point), since a corner is
short; the corner is a joint-acceleration spike that the arm cannot follow.

Active set: distance constraints only for the (sample, ball) pairs within
``constraint_activation`` of the margin at the start of a round, acceleration constraints
only for the entries with ``|q̈_ij| ≥ 0.8 a_max``; a round ends at SLSQP's
optimum, and if any other pair comes near the margin (or entry near ``a_max``) there, it
joins the set and the next round starts from there — where the E′ limit binds, in the
metric of the Lagrangian's Hessian estimate ``H_GN + μ |∂²E′/∂Y²|`` at that point (μ SLSQP's
multiplier of the E′ row; :meth:`_Solve.recentre`), not the start's ``H_GN``: measured on
``wam4_ball`` at ε = 1e-4, the same optimum (c_τ to 3e-9 relative) in 192 instead of 258
lower-level evaluations (205 with E′'s Hessian for fixed rotations), with the C¹ join in
203 instead of 350; at the other limits and on the other shipped scenarios no later round
has a binding E′ row, and nothing changes.
Every evaluated point that satisfies every constraint is remembered; the result is the
best of them, so it is feasible and never costs more than a feasible start. A start above
``a_max`` (a via point's corner) is repaired by SLSQP: if no screened candidate reached a
feasible point, the first one is run on to convergence.

Start (:func:`minimal_deviation_start`): the same machinery minimises
``E′ + μ Σ_k ‖y_k − p'_k‖² / m`` subject to the distance constraints from the
demonstration's support points: a collision-free path of near-minimal E′ (E′ alone cannot
see a rotation about the chord, the small displacement term picks the nearest one).
Then a result exists for every ε at or above its E′. SLSQP's metric there is E′'s Hessian for
fixed ring rotations, which overstates E′'s curvature wherever the best-fit rotations absorb a
bending (measured on ``wam4_table``, central differences of the exact gradient: the true
Hessian at the demonstration is about 10³ times smaller in its softest directions); BFGS then
learns the true curvature one direction per iteration and creeps along the margin (84
iterations there, 14 on ``wam4_ball``). So the first round stops after 16 iterations, and if
it did not converge by then, :func:`_linearised_start` finishes it: the distance constraints
linearised at the current point, E′ itself (cheap: no IK) minimised under them within a trust
region, repeated. That subproblem is solved in the metric of E′'s exact Hessian (rotations
re-fitted, by banded central differences), so it does not creep in turn; the finish takes 2–6
lower-level evaluations on the shipped scenarios. Measured on the eight: where an obstacle
binds, the rounds reach the margin within 1–6 iterations, and two converge unaided, within 11
(``panda_ball``) and 14 (``wam4_ball``); 16 instead of one per variable (36–66) cuts the
start from 42–63 to 19–24 evaluations where the round creeps, and every final c_τ is
unchanged to 1e-9 relative. The start problem has two local minima on ``panda_shelf``
(start objective 2.27e-6 and 4.16e-6 m²) and the round's end decides between them: caps
14–18 and ≥ 28 lead to the lower (so did the old cap, 36), 8–13 and 19–27 to the higher;
elsewhere every cap from 12 to 30 gives the same start. A first round that converged runs on
as before.

Local optima: the problem has several (measured on ``wam4_ball``: c_τ 20.0 and 13.9 at
ε = 1e-3, the detour above or in front of the ball). From the minimal-deviation start,
where ∇E′ ≈ 0, SLSQP's first step cannot see the limit (it is about c_τ's full Gauss–Newton
step). So ``start_candidates − 1`` SLSQP runs start from the start plus that Newton step
shortened until E′ = min(ε, E′ of the full step)/2ᵏ (``k = 0, 1, …``); each is screened for
``screen_iterations`` iterations and the most promising one is run to convergence — ranked
by its best feasible c_τ or, if smaller, c_τ at its last iterate inflated by that iterate's
constraint violation (SLSQP's iterates become feasible only in the limit, so a short screen
in the better basin often ends a hair outside it); if no screen got below the start's c_τ,
the start itself is screened, then the target is halved on and screened again, up to
``_EXTRA_CANDIDATES`` times. (Measured on the eight shipped scenarios: a screen from the
start itself never ranked first but on ``wam4_table``, where it tied the half step's; it
cost 12–20 iterations each.) That is the solve at a loose ε (twice
the E′ of c_τ's full Gauss–Newton step from the start, :func:`_loose_limit`), whose result
is the free optimum. At a binding ε, a descent from the start finds the basin in front of the
ball only for ε ≳ 3e-4 (c_τ 22.4 above it at 1e-4); so the cold solve continues from the
free optimum: the limits ``ε rᵏ, …, ε r, ε`` (``r = continuation_ratio``) are solved in
turn, each from the previous solution pulled back onto its limit along the segment towards
the start (:func:`_homotopy`), and the basin is kept down to small ε (c_τ 14.5 at 1e-4).
:func:`frontier` shares that descent across many limits. The result depends on the start
only through which basin it lies in, not on the descent's path (SLSQP converges to its KKT
point).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.optimize as so

from wamopt._blas import with_single_blas_thread
from wamopt._validate import as_int
from wamopt.deformation import multires_jacobian_dense
from wamopt.errors import InfeasibleError, InputError, RobotError, SolverError
from wamopt.optimize.problem import Evaluation, Problem
from wamopt.robot import path_sensitivity, velocity_operator

#: Acceleration entries with ``|q̈_ij|`` above this fraction of the limit get a constraint.
_ACC_ACTIVATION = 0.8

#: [m²] E′ below this is rounding (the demonstration itself measures ~1e-32): a limit of 0
#: accepts it.
_E_ROUNDOFF = 1e-20

#: The continuation's limits at most (from ε r⁵: with r = 4, three decades below the free
#: optimum's E′).
_MAX_RUNGS = 6
#: Further halvings of the Newton-step target when no screened start beat the start's c_τ.
_EXTRA_CANDIDATES = 3
#: The start's first SLSQP round at most (:func:`minimal_deviation_start`; module docstring).
_FIRST_ROUND_ITERATIONS = 16
#: The start's linearised subproblem (:func:`_start_subproblem`): SLSQP runs at most, each
#: from the exact Hessian at the previous one's end, and iterations of each but the last.
_SUB_RUNS = 3
_SUB_ITERATIONS = 20

__all__ = [
    "ConstrainedOptions",
    "ConstrainedResult",
    "constrained_solve",
    "frontier",
    "minimal_deviation_start",
    "warm_resolve",
]


@dataclass(frozen=True)
class ConstrainedOptions:
    """Options of :func:`constrained_solve` and :func:`minimal_deviation_start`.

    ``e_prime_limit`` ε [m²]; ``max_iterations`` SLSQP iterations per round;
    ``slsqp_tolerance`` SLSQP's ``ftol`` on the objective scaled to 1 at the start;
    ``constraint_activation`` [m]: pairs within this of the margin get a distance constraint;
    ``active_set_rounds``: rounds of the active set; ``max_deviation`` [m] or ``None``: the
    tube; ``start_weight`` μ of the start's displacement term (relative to E′);
    ``start_tolerance`` SLSQP's ``ftol`` for the start (its objective in units of 1e-4 m²:
    the start needs a small E′, not its last digits); ``start_candidates``: with one, a
    single SLSQP run from ``start``; with more, ``start_candidates − 1`` runs, for ``k = 0,
    1, …`` from ``start`` plus c_τ's Newton step shortened until E′ = min(ε, E′ of the full
    step)/2ᵏ (:func:`_limit_step`; the problem has several local optima), each
    ``screen_iterations`` SLSQP iterations, and the most promising
    (:func:`_screen_value`) continues to convergence (from ``start`` itself too if none
    got below its c_τ);
    ``max_joint_acceleration`` [rad/s²] or ``None``: ``a_max``; ``acceleration_factor`` or
    ``None``: if no ``max_joint_acceleration``, ``a_max`` is this times the demonstration's
    peak ``|q̈|``
    (``None`` or 0 and no ``max_joint_acceleration``: no acceleration limit).
    """

    e_prime_limit: float = 0.01
    max_iterations: int = 200
    slsqp_tolerance: float = 1e-8
    constraint_activation: float = 0.02
    active_set_rounds: int = 4
    max_deviation: float | None = None
    start_weight: float = 1e-3
    start_tolerance: float = 1e-5
    start_candidates: int = 3
    screen_iterations: int = 20
    max_joint_acceleration: float | None = None
    acceleration_factor: float | None = 1.5
    continuation_ratio: float = 4.0

    def __post_init__(self) -> None:
        r = self.continuation_ratio
        if isinstance(r, bool) or not isinstance(r, int | float) or not 1.0 < r < math.inf:
            raise InputError("continuation_ratio", "a number > 1", r)
        as_int(self.max_iterations, "max_iterations", lo=1)
        as_int(self.active_set_rounds, "active_set_rounds", lo=1)
        as_int(self.start_candidates, "start_candidates", lo=1)
        as_int(self.screen_iterations, "screen_iterations", lo=1)


@dataclass
class ConstrainedResult:
    """Final evaluation, SLSQP iterations, lower-level evaluations, why it stopped, and one
    history row per iteration (``iteration, cost, c_tau, e_prime, min_distance, step``)."""

    evaluation: Evaluation
    iterations: int
    stop_reason: str
    history: list[dict] = field(default_factory=list)
    evaluations: int = 0


@dataclass(eq=False)
class _Point:
    ev: Evaluation
    D: np.ndarray  # (n, k) arm–ball distances [m]
    dX: np.ndarray | None = None  # (n, 3, K) ∂X/∂Y_F
    dQ: np.ndarray | None = None  # (n, dof, K) ∂Q/∂Y_F
    A: np.ndarray | None = None  # (n, dof) joint accelerations q̈ [rad/s²]
    gE: np.ndarray | None = None  # (m, 3) ∂E′/∂Y [m], fixed ring rotations


class _Model:
    """Lower-level evaluations at free-variable vectors ``y (3·m_free,)``, cached."""

    def __init__(self, problem: Problem, Y_base: np.ndarray) -> None:
        self.pb = problem
        self.rows = np.flatnonzero(problem.free)
        self.cols = (3 * self.rows[:, None] + np.arange(3)).ravel()
        self.base = np.array(Y_base, dtype=np.float64)
        self.D = velocity_operator(problem.times)
        self.A = problem.joint_acceleration_operator  # q̈ = A Q
        self.n_eval = 0
        self._cache: dict[bytes, _Point] = {}
        # ‖fk(q)‖ ≤ Σ‖p_j‖ + ‖p_e‖ (+ prismatic travel): beyond it the IK must fail, so a
        # trial there (SLSQP's first line-search steps reach kilometres) skips the IK
        ch = problem.robot.chain
        travel = np.maximum(np.abs(problem.robot.lower), np.abs(problem.robot.upper))
        prismatic = np.asarray(ch.kind) != 0
        self.reach = float(
            np.linalg.norm(ch.pj, axis=1).sum() + np.linalg.norm(ch.pe)
            + travel[np.asarray(ch.qi)[prismatic]].sum()
        )  # fmt: skip

    def Y(self, y: np.ndarray) -> np.ndarray:
        Y = self.base.copy()
        Y[self.rows] = y.reshape(-1, 3)
        return Y

    def y(self, Y: np.ndarray) -> np.ndarray:
        return np.array(Y[self.rows], dtype=np.float64).ravel()

    def point(self, y: np.ndarray) -> _Point:
        key = y.tobytes()
        pt = self._cache.get(key)
        if pt is None:
            if len(self._cache) > 64:
                self._cache.clear()
            pb = self.pb
            Y = self.Y(y)
            X = pb.path(Y)
            if float(np.einsum("ij,ij->i", X, X).max()) > self.reach**2:
                e, gE = pb.e_prime_and_gradient(Y)
                return _Point(_out_of_reach(Y, X, e), np.zeros((0, 0)), gE=gE)
            tr = pb.track(X)
            ok = tr.success and (tr.converged is None or bool(tr.converged.all()))
            self.n_eval += 1
            c_tau = float(np.sum((self.D @ tr.q) ** 2)) if ok else math.inf
            D = pb.arm_distances(tr.q)
            # the residual form: no cancellation near E′ = 0, where the start lives
            e, gE = pb.e_prime_and_gradient(Y)
            ev = Evaluation(
                Y=Y, X=X, tracking=tr, ok=ok, c_tau=c_tau, penalty=0.0, value=c_tau,
                min_distance=float(D.min()) if D.size else math.inf, e_prime=e,
            )  # fmt: skip
            A = self.A @ tr.q if ok else None
            pt = self._cache[key] = _Point(ev, D, A=A, gE=gE)
        return pt

    def linearise(self, pt: _Point) -> bool:
        """Fill ``pt.dX``, ``pt.dQ``; False if the IK sensitivity does not exist."""
        if pt.dQ is not None:
            return True
        if not pt.ev.ok:
            return False
        try:
            sens = path_sensitivity(self.pb.robot, pt.ev.tracking)
        except (RobotError, SolverError):
            return False
        J = multires_jacobian_dense(self.pb.plan, pt.ev.Y)  # (n, 3, 3m)
        pt.dX = np.ascontiguousarray(J[:, :, self.cols])
        pt.dQ = sens.jvp(pt.dX)
        return True

    def c_tau_gradient(self, pt: _Point) -> np.ndarray:
        V = self.D @ pt.ev.tracking.q  # (n, dof)
        DdQ = self.D @ pt.dQ.reshape(V.shape[0], -1)
        return 2.0 * (V.reshape(-1) @ DdQ.reshape(-1, self.cols.size))

    def acceleration_limit(self, options: ConstrainedOptions) -> float | None:
        """``a_max`` [rad/s²] of ``options`` (class docstring), or ``None``."""
        if options.max_joint_acceleration is not None:
            return float(options.max_joint_acceleration)
        if not options.acceleration_factor:  # None or 0: off
            return None
        peak = self.pb.demonstration_peak_acceleration
        # a demonstration at rest or untrackable gives no scale: no limit
        return options.acceleration_factor * peak if peak > 0.0 else None

    def gauss_newton(self, pt: _Point) -> np.ndarray:
        G = (self.D @ pt.dQ.reshape(pt.dQ.shape[0], -1)).reshape(-1, self.cols.size)
        return 2.0 * G.T @ G


def _out_of_reach(Y: np.ndarray, X: np.ndarray, e_prime: float) -> Evaluation:
    """A failed evaluation without IK (``tracking`` is ``None``)."""
    inf = math.inf
    return Evaluation(Y=Y, X=X, tracking=None, ok=False, c_tau=inf, penalty=0.0, value=inf,
                      min_distance=-inf, e_prime=e_prime)  # fmt: skip


def _hair(ftol: float) -> float:
    """How far inside a limit SLSQP aims, relative to it, for SLSQP's ``ftol``."""
    return max(1e-7, 10.0 * ftol)


def _pairs(pt: _Point, below: float) -> np.ndarray:
    return np.argwhere(below > pt.D)


class _Solve:
    """One constrained problem in the changed variables ``z`` (module docstring)."""

    def __init__(
        self,
        model: _Model,
        objective: str,
        y_s: np.ndarray,
        H: np.ndarray,
        options: ConstrainedOptions,
        limit: float,
        a_max: float | None = None,
    ) -> None:
        self.m, self.objective, self.o, self.limit = model, objective, options, limit
        # SLSQP ends within about its ftol of the constraints: aim that far inside them
        self.hair = _hair(options.slsqp_tolerance)  # relative (ε, a_max, the tube)
        self.hair_m = max(1e-8, 0.01 * self.hair)  # [m] (the distance rows are in cm)
        # the limit row, in units of ε (ε = 0 allowed); none for ε = ∞ (the free optimum)
        self.e_row = objective == "c_tau" and math.isfinite(limit)
        self.e_scale = max(limit, 1e-12) if self.e_row else 1.0  # [m²]
        self.req = model.pb.required_distance
        self.y_s = y_s
        # scale: the objective is 1 at the start (c_τ), or in units of 1e-4 m² (E′)
        self.f0 = max(abs(self.f(y_s)), 1e-12) if objective == "c_tau" else 1e-4
        self.origin = y_s  # y = origin + T z (moved by recentre)
        self.T = self._frame(H)
        self.best: tuple[float, np.ndarray] | None = None
        self.last = y_s  # where SLSQP ended
        self.pairs = np.zeros((0, 2), dtype=np.int64)
        # acceleration rows (sample, joint, sign): sign · q̈_ij ≤ a_max (c_τ objective only)
        self.a_max = a_max if objective == "c_tau" else None
        self.acc = np.zeros((0, 3), dtype=np.int64)
        # the tube holds at every moving sample from the first iteration on (a cheap row
        # each); the waypoints' deviation is the user's, not the optimiser's
        pb = model.pb
        moving = np.setdiff1d(np.arange(pb.P.shape[0]), pb.waypoint_indices)
        self.tube = moving if options.max_deviation is not None else np.zeros(0, np.int64)

    def _frame(self, H: np.ndarray) -> np.ndarray:
        """``T`` with ``Tᵀ (H / f₀) T = I`` (a ridge of 1e-8 of the mean eigenvalue): SLSQP's
        start Hessian, the identity in ``z``, is then ``H`` [objective units / m²]."""
        K = H.shape[0]
        H = 0.5 * (H + H.T) / self.f0
        H += 1e-8 * np.trace(H) / K * np.eye(K)
        return np.linalg.inv(np.linalg.cholesky(H)).T

    def recentre(self, y: np.ndarray, multipliers: np.ndarray) -> bool:
        """Before a further active-set round from ``y``: if the E′ row binds there (SLSQP's
        multiplier ``λ > 0`` of its first row), ``z = 0`` moves to ``y`` and the metric to
        the Lagrangian's Hessian estimate ``H_GN(y) + μ |∂²E′/∂Y²|`` (``μ = λ f₀ / ε`` in
        units of c_τ per m²; E′'s exact Hessian, rotations re-fitted, with its eigenvalues'
        absolute values: :func:`_start_hessian`). Else, or if ``y`` cannot be linearised,
        nothing changes (returns False). Why: the new round's SLSQP starts from the
        identity in ``z``, so it would learn E′'s curvature again, one direction per
        iteration — measured on ``wam4_ball`` at ε = 1e-4, the second round took 38
        iterations (75 evaluations) to move c_τ by 1e-3 onto the new rows."""
        if not (self.e_row and multipliers.size and multipliers[0] > 0.0):
            return False
        pt = self.point(y)
        if not self.m.linearise(pt):
            return False
        m = self.m
        lam, V = np.linalg.eigh(_start_hessian(m.pb, m.Y(y), 0.0)[np.ix_(m.cols, m.cols)])
        HE = (V * np.abs(lam)) @ V.T
        mu = float(multipliers[0]) * self.f0 / self.e_scale
        self.T = self._frame(m.gauss_newton(pt) + mu * HE)
        self.origin = y
        return True

    # --- values --------------------------------------------------------------------------

    def point(self, y: np.ndarray) -> _Point:
        return self.m.point(y)

    def _start(self, pt: _Point) -> tuple[float, np.ndarray]:
        """The start's objective and its gradient ``(m, 3)`` at ``pt`` (its E′ at hand)."""
        return _start_objective(self.m.pb, pt.ev.Y, self.o.start_weight, pt.ev.e_prime, pt.gE)

    def f(self, y: np.ndarray) -> float:
        pt = self.point(y)
        if self.objective == "c_tau":
            return pt.ev.c_tau
        return self._start(pt)[0]

    def feasible(self, pt: _Point) -> bool:
        if not pt.ev.ok or (pt.D.size and pt.D.min() <= self.req):
            return False
        if self.objective == "c_tau" and pt.ev.e_prime > self.o.e_prime_limit + _E_ROUNDOFF:
            return False
        if self.a_max is not None and float(np.abs(pt.A).max()) > self.a_max:
            return False
        if self.tube.size == 0:
            return True
        dev = np.linalg.norm(pt.ev.X[self.tube] - self.m.pb.P[self.tube], axis=1)
        return float(dev.max()) <= self.o.max_deviation

    def remember(self, y: np.ndarray) -> None:
        pt = self.point(y)
        if self.feasible(pt):
            v = self.f(y)
            if self.best is None or v < self.best[0]:
                self.best = (v, y.copy())

    # --- SLSQP callbacks in z ------------------------------------------------------------

    def yz(self, z: np.ndarray) -> np.ndarray:
        return self.origin + self.T @ z

    def fun(self, z: np.ndarray) -> float:
        y = self.yz(z)
        pt = self.point(y)
        if not pt.ev.ok:
            return 1e3  # the line search backs off
        self.remember(y)
        return self.f(y) / self.f0

    def jac(self, z: np.ndarray) -> np.ndarray:
        y = self.yz(z)
        pt = self.point(y)
        if self.objective == "c_tau":
            if not self.m.linearise(pt):
                return np.zeros_like(z)
            g = self.m.c_tau_gradient(pt)
        else:
            g = self._start(pt)[1][self.m.rows].ravel()
        return self.T.T @ g / self.f0

    def cons(self, z: np.ndarray) -> np.ndarray:
        y = self.yz(z)
        pt = self.point(y)
        out = []
        if self.e_row:
            out.append([(self.limit - pt.ev.e_prime) / self.e_scale])
        if self.pairs.size:
            i, j = self.pairs.T
            d = pt.D[i, j] if pt.ev.ok else np.full(i.size, -1.0)
            out.append((d - self.req - self.hair_m) / 0.01)  # a hair inside: see feasible()
        if self.acc.size:
            i, j, sg = self.acc.T
            a = sg * pt.A[i, j] if pt.ev.ok else np.full(i.size, 2.0 * self.a_max)
            out.append((self.a_max * (1 - self.hair) - a) / self.a_max)
        if self.tube.size:
            dmax = self.o.max_deviation
            r = pt.ev.X[self.tube] - self.m.pb.P[self.tube]
            inner = dmax * (1 - self.hair)  # a hair inside, as the E′ limit
            out.append((inner * inner - np.einsum("ij,ij->i", r, r)) / dmax**2)
        return np.concatenate(out) if out else np.zeros(0)

    def cons_jac(self, z: np.ndarray) -> np.ndarray:
        y = self.yz(z)
        pt = self.point(y)
        pb = self.m.pb
        rows = []
        if self.e_row:
            rows.append(-pt.gE[self.m.rows].ravel()[None, :] / self.e_scale)
        need = self.pairs.shape[0] + self.acc.shape[0] + self.tube.size
        if need and not self.m.linearise(pt):
            rows.append(np.zeros((need, self.y_s.size)))
            return np.vstack(rows) @ self.T
        if self.pairs.size:
            grads = pb.distance_gradients(pt.ev.tracking.q, self.pairs, exact=True)
            gq = np.array([g for _, g in grads]).reshape(-1, pt.dQ.shape[1])  # (P, dof)
            # ∂d/∂y = ∂d/∂q_i · ∂q_i/∂y for each pair's sample i
            rows.append(np.einsum("pd,pdk->pk", gq, pt.dQ[self.pairs[:, 0]]) / 0.01)
        if self.acc.size:
            i, j, sg = self.acc.T
            # ∂q̈_ij/∂y = A_i · ∂Q_j/∂y, A banded: its few non-zeros of row i times dQ
            cols, w = self.m.pb.joint_acceleration_band
            G = np.einsum("rb,rbk->rk", w[i], pt.dQ[cols[i], j[:, None]])
            rows.append(-sg[:, None] * G / self.a_max)
        if self.tube.size:
            r = pt.ev.X[self.tube] - pb.P[self.tube]
            G = -2.0 * np.einsum("ic,ick->ik", r, pt.dX[self.tube])
            rows.append(G / self.o.max_deviation**2)
        if not rows:
            return np.zeros((0, self.y_s.size))
        return np.vstack(rows) @ self.T

    def n_cons(self) -> int:
        n = self.pairs.shape[0] + self.acc.shape[0] + self.tube.size
        return int(self.e_row) + n

    def activate(self, pt: _Point) -> bool:
        """Add the distance pairs and acceleration entries that are near-active at ``pt``;
        True if any new."""
        new = False
        if pt.ev.ok and pt.D.size:
            near = _pairs(pt, self.req + self.o.constraint_activation)
            known = {tuple(p) for p in self.pairs.tolist()}
            add = [p for p in near.tolist() if tuple(p) not in known]
            if add:
                self.pairs = np.vstack([self.pairs, np.array(add, dtype=np.int64)])
                new = True
        if self.a_max is not None and pt.ev.ok:
            near = np.argwhere(np.abs(pt.A) >= _ACC_ACTIVATION * self.a_max)
            rows = np.column_stack([near, np.sign(pt.A[near[:, 0], near[:, 1]])]).astype(np.int64)
            known = {tuple(r) for r in self.acc.tolist()}
            add = [r for r in rows.tolist() if tuple(r) not in known]
            if add:
                self.acc = np.vstack([self.acc, np.array(add, dtype=np.int64)])
                new = True
        return new


def _run(
    s: _Solve, history: list[dict], progress: Callable[[dict], None] | None
) -> tuple[_Solve, int, str]:
    """SLSQP on ``s`` from its start, in active-set rounds; ``s`` keeps the best feasible
    point. Returns ``s``, the iterations and why it stopped."""
    objective, y_s, options = s.objective, s.y_s, s.o
    ftol = options.slsqp_tolerance if objective == "c_tau" else options.start_tolerance
    s.remember(y_s)
    z = np.zeros(y_s.size)
    iterations = 0
    reason = "converged"
    s.activate(s.point(y_s))
    for _ in range(options.active_set_rounds):

        def callback(zk: np.ndarray) -> None:
            pt = s.point(s.yz(zk))
            row = {
                "iteration": len(history),
                "cost": s.f(s.yz(zk)),
                "c_tau": pt.ev.c_tau,
                "e_prime": pt.ev.e_prime,
                "min_distance": pt.ev.min_distance,
                "step": float(np.abs(s.yz(zk) - y_s).max()),
            }
            history.append(row)
            if progress:
                progress(row)

        cons = []
        if s.n_cons():
            cons = [{"type": "ineq", "fun": s.cons, "jac": s.cons_jac}]
        res = so.minimize(
            s.fun, z, jac=s.jac, method="SLSQP", constraints=cons, callback=callback,
            options={"maxiter": options.max_iterations, "ftol": ftol},
        )  # fmt: skip
        iterations += int(res.nit)
        reason = "converged" if res.success else f"SLSQP: {res.message}"
        z = res.x
        y = s.yz(z)
        s.remember(y)
        if not s.activate(s.point(y)):
            break
        if s.recentre(y, res.multipliers):
            z = np.zeros_like(z)
    s.last = s.yz(z)
    return s, iterations, reason


def _limit_step(
    problem: Problem,
    model: _Model,
    y_s: np.ndarray,
    g: np.ndarray,
    H: np.ndarray,
    HE: np.ndarray,
    target: float,
) -> np.ndarray:
    """The step ``d(λ) = −(H + λ HE)⁻¹ g`` (c_τ's Newton step, shortened by the curvature
    of E′) with the smallest ``λ ≥ 0`` at which E′ ends at most at ``target`` [m²]
    (bisection in log λ on the true E′, to 1 %). A start of a further SLSQP run: from the
    minimal-deviation start, where ∇E′ ≈ 0, SLSQP's first step cannot see the limit."""
    K = g.size
    ridge = 1e-8 * np.trace(H) / K * np.eye(K)

    def step(lam: float) -> np.ndarray:
        return -np.linalg.solve(H + lam * HE + ridge, g)

    def excess(lam: float) -> float:
        return problem.e_prime(model.Y(y_s + step(lam))) - target

    if excess(0.0) <= 0.0:
        return step(0.0)
    lo, hi = 0.0, 1.0
    while excess(hi) > 0.0 and hi < 1e12:
        lo, hi = hi, 10.0 * hi
    while lo == 0.0 or hi / lo > 1.01:
        mid = math.sqrt(lo * hi) if lo > 0.0 else 0.1 * hi
        if excess(mid) > 0.0:
            lo = mid
        else:
            hi = mid
        if hi < 1e-12:
            break
    return step(hi)


def _start_objective(
    problem: Problem,
    Y: np.ndarray,
    weight: float,
    e: float | None = None,
    gE: np.ndarray | None = None,
) -> tuple[float, np.ndarray]:
    """The start's objective ``E′ + μ Σ_k ‖y_k − p'_k‖² / m`` [m²] at the support points
    ``Y (m, 3)`` and its gradient ``(m, 3)`` [m] (E′'s with the best-fit ring rotations
    held fixed, exact by the envelope theorem); no IK. E′ and its gradient ``e``, ``gE``
    are computed unless given."""
    if e is None or gE is None:
        e, gE = problem.e_prime_and_gradient(Y)
    dY = Y - problem.Y0
    m = dY.shape[0]
    return e + weight * float(np.sum(dY * dY)) / m, gE + 2.0 * weight * dY / m


#: The start objective's gradient at support point ``j`` depends on the points ``j − 2 … j + 2``
#: only (its two edges lie in the rings of ``j − 1``, ``j``, ``j + 1``, each ring's rotation
#: fitted to that point and its two neighbours): the Hessian's block half-bandwidth.
_RING_BAND = 2


def _start_hessian(problem: Problem, Y: np.ndarray, weight: float, h: float = 1e-6) -> np.ndarray:
    """The start objective's Hessian ``(3m, 3m)`` [1] at ``Y (m, 3)`` [m] with the best-fit ring
    rotations re-fitted (:func:`_start_objective`'s exact gradient, central differences of step
    ``h`` [m]), unlike :meth:`Problem.e_prime_hessian`, which holds them fixed. The Hessian is
    block-banded (:data:`_RING_BAND`), so the points ``j ≡ c (mod 2·band + 1)`` are displaced
    together, one coordinate at a time: ``2 · 3 · 5 = 30`` gradients for any ``m`` (the
    Curtis–Powell–Reid grouping; Nocedal & Wright, Numerical Optimization, §8.1). Symmetrised.
    """
    m = Y.shape[0]
    width = 2 * _RING_BAND + 1
    groups = list(itertools.product(range(width), range(3)))  # (c, a)
    E = np.zeros((len(groups), m, 3))
    for k, (c, a) in enumerate(groups):
        E[k, c::width, a] = h
    Ys = np.concatenate([Y + E, Y - E])
    # the start objective's gradient at each, from E′'s gradients taken in one batch
    G = np.array([_start_objective(problem, Yb, weight, 0.0, gE)[1]
                  for Yb, gE in zip(Ys, problem.e_prime_gradients(Ys), strict=True)])  # fmt: skip
    dG = (G[: len(groups)] - G[len(groups) :]) / (2.0 * h)  # (15, m, 3)
    H = np.zeros((m, 3, m, 3))
    for k, (c, a) in enumerate(groups):
        for j in range(c, m, width):  # column (j, a) of H, in rows j ± band
            lo, hi = max(j - _RING_BAND, 0), min(j + _RING_BAND + 1, m)
            H[lo:hi, :, j, a] = dG[k, lo:hi]
    H = H.reshape(3 * m, 3 * m)
    return 0.5 * (H + H.T)


def _start_subproblem(
    model: _Model,
    y_k: np.ndarray,
    c: np.ndarray,
    J: np.ndarray,
    delta: float,
    f0: float,
    weight: float,
    floor: float,
    maxiter: int,
    ftol: float,
) -> tuple[np.ndarray, float, np.ndarray]:
    """The linearised subproblem of :func:`_linearised_start`: the step ``d (K,)`` [m] that
    minimises the start objective (:func:`_start_objective`) ``/ f0`` at the free coordinates
    ``y_k + d`` of ``model`` (no IK) subject to ``c + J d ≥ 0`` (``c (r,)``,
    ``J (r, K)`` per metre) and ``|d_k| ≤ delta`` [m].

    SLSQP starts from the identity as its Hessian, so each run is in the variables ``w`` of
    ``d = d_0 + U w`` with ``U = V |Λ|^(−1/2)`` from the eigenpairs of the exact Hessian at
    ``y_k + d_0`` (:func:`_start_hessian`; the absolute values, at least ``floor``, make it
    positive definite: the modified Newton method, Nocedal & Wright, Numerical Optimization,
    §3.4). The rotations' re-fitting makes that Hessian change along a long step: after
    ``_SUB_ITERATIONS`` iterations the run restarts from a Hessian at its end, up to
    ``_SUB_RUNS`` runs, the last for at most ``maxiter``. Returns ``d``, the objective there
    and the rows' KKT multipliers ``(r,)`` (:func:`_row_multipliers`)."""
    pb, K = model.pb, y_k.size
    d = np.zeros(K)
    for run in range(_SUB_RUNS):
        H = _start_hessian(pb, model.Y(y_k + d), weight)[np.ix_(model.cols, model.cols)]
        lam, V = np.linalg.eigh(H / f0)
        U = V / np.sqrt(np.maximum(np.abs(lam), floor))

        def value(w: np.ndarray, d: np.ndarray = d, U: np.ndarray = U) -> tuple[float, np.ndarray]:
            f, gY = _start_objective(pb, model.Y(y_k + d + U @ w), weight)
            return f / f0, U.T @ gY[model.rows].ravel() / f0

        A = np.vstack([J @ U, -U, U])  # the linearised rows, then the trust region's
        b = np.concatenate([c + J @ d, delta - d, delta + d])
        w0 = np.zeros(K)
        last = run == _SUB_RUNS - 1
        res = so.minimize(
            value, w0, jac=True, method="SLSQP", constraints=[_linear_rows(A, b, w0)],
            options={"maxiter": maxiter if last else _SUB_ITERATIONS, "ftol": ftol},
        )  # fmt: skip
        d = d + U @ res.x
        if res.status != 9:  # 9: the iteration limit; else converged (or SLSQP gave up)
            break
    return d, float(res.fun), _row_multipliers(res, value, A, b, w0)[: c.size]


def _linear_rows(A: np.ndarray, b: np.ndarray, z0: np.ndarray) -> dict:
    """SLSQP's inequality ``b + A (z − z0) ≥ 0`` (``A (r, K)``, ``b (r,)``)."""
    return {"type": "ineq", "fun": lambda z: b + A @ (z - z0), "jac": lambda z: A}


def _row_multipliers(
    res: so.OptimizeResult, value: Callable, A: np.ndarray, b: np.ndarray, z0: np.ndarray
) -> np.ndarray:
    """The KKT multipliers ``(r,)`` of the rows ``b + A (z − z0) ≥ 0`` at SLSQP's result:
    SciPy's (``res.multipliers``, SciPy ≥ 1.15), else the least-squares fit of
    ``∇f = Aᵀ λ`` on the rows active there."""
    lam = getattr(res, "multipliers", None)
    if lam is not None:
        return np.asarray(lam, dtype=np.float64)
    r = b + A @ (res.x - z0)
    act = np.flatnonzero(r <= 1e-8 * max(1.0, float(np.abs(b).max(initial=0.0))))
    out = np.zeros(b.size)
    if act.size:
        out[act] = np.linalg.lstsq(A[act].T, value(res.x)[1], rcond=None)[0]
    return out


def _linearised_start(s: _Solve, pairs: np.ndarray) -> _Solve:
    """Finish the start's problem (module docstring) from ``s.y_s``, with the distance
    ``pairs (P, 2)`` known so far: a sequential linearisation of the distance constraints.

    Each outer iteration linearises the constraint rows of :meth:`_Solve.cons` at the current
    ``z``, ``c(z) + J (z' − z) ≥ 0``, and minimises the exact start objective
    (:func:`_start_objective`, no IK) under them to ``slsqp_tolerance``, within the trust
    region ``|y'_k − y_k| ≤ Δ`` [m] per coordinate (:func:`_start_subproblem`: SLSQP in the
    metric of the exact Hessian, whose rotations are re-fitted, not ``s.T``'s); one
    lower-level evaluation then decides. Acceptance and ``Δ``: the exact L1 merit
    ``f/f0 + ρ Σ max(0, −c_i)``, ``ρ`` at least twice the largest multiplier of the
    subproblems, and the classical trust-region update on its actual against its predicted
    decrease (Nocedal & Wright, Numerical Optimization, Alg. 4.1 and §18.5). ``Δ`` starts at
    the deepest penetration below the required distance plus ``constraint_activation`` (how
    far the arm may have to move). Stops when the merit changes by less than
    ``start_tolerance`` and no pair came near the margin; ``s`` keeps the best feasible point
    (:meth:`_Solve.remember`). Returns ``s``."""
    m, o, pb, T = s.m, s.o, s.m.pb, s.T
    s.pairs = np.array(pairs, dtype=np.int64).reshape(-1, 2)
    pt = s.point(s.y_s)
    if not pt.ev.ok:
        return s
    s.remember(s.y_s)
    s.activate(pt)

    def value(z: np.ndarray) -> tuple[float, np.ndarray]:
        f, gY = _start_objective(pb, m.Y(s.yz(z)), o.start_weight)
        return f / s.f0, T.T @ gY[m.rows].ravel() / s.f0

    def violation(c: np.ndarray) -> float:
        return float(np.maximum(-c, 0.0).sum())

    D = pt.D[s.pairs[:, 0], s.pairs[:, 1]] if s.pairs.size else np.zeros(1)
    delta = max(s.req - float(D.min()), 0.0) + o.constraint_activation
    rho = 0.0
    z = np.zeros(s.y_s.size)
    floor = 2.0 * o.start_weight / pb.Pc.shape[0] / s.f0  # the displacement term's curvature
    Tinv = np.linalg.inv(T)
    for _ in range(o.max_iterations):
        c0, J0 = s.cons(z), s.cons_jac(z)
        f_z = value(z)[0]
        Jy = J0 @ Tinv  # the rows per metre of y
        while True:
            d, f_t, lam = _start_subproblem(
                m, s.yz(z), c0, Jy, delta, s.f0, o.start_weight, floor,
                o.max_iterations, o.slsqp_tolerance,
            )  # fmt: skip
            rho = max(rho, 2.0 * float(np.abs(lam).max(initial=0.0)))
            phi = f_z + rho * violation(c0)
            zt = z + Tinv @ d
            pt = s.point(s.yz(zt))
            phi_t = value(zt)[0] + rho * violation(s.cons(zt)) if pt.ev.ok else math.inf
            pred = phi - (f_t + rho * violation(c0 + Jy @ d))
            step = float(np.abs(d).max())
            if phi_t <= phi or step <= s.hair_m:
                break
            delta = 0.5 * step  # rejected: a smaller region around z
        if phi_t > phi:  # the region has shrunk to nothing
            break
        if phi - phi_t >= 0.75 * pred and step >= 0.99 * delta:
            delta *= 2.0  # the model held up to the region's edge
        elif phi - phi_t < 0.25 * pred:
            delta = 0.5 * step
        z = zt
        s.remember(s.yz(z))
        if not s.activate(pt) and phi - phi_t < o.start_tolerance:
            break
    s.last = s.yz(z)
    return s


@with_single_blas_thread  # small matrices: a second BLAS thread only waits
def minimal_deviation_start(
    problem: Problem,
    options: ConstrainedOptions | None = None,
    Y0: np.ndarray | None = None,
) -> Evaluation:
    """A collision-free start of near-minimal E′ (module docstring), from ``Y0 (m, 3)``
    (default: the demonstration's support points ``problem.Y0``): SLSQP's first round for at
    most ``_FIRST_ROUND_ITERATIONS`` iterations, then :func:`_linearised_start` if it did not
    converge, else the remaining active-set rounds as in :func:`constrained_solve`.

    Raises
    ------
    InfeasibleError
        ``"untrackable_path"`` if the IK cannot follow the demonstrated path,
        ``"no_collision_free_path"`` if no collision-free path was found.
    """
    o = options or ConstrainedOptions()
    model = _Model(problem, problem.Y0)
    Ys = problem.Y0 if Y0 is None else np.asarray(Y0, dtype=np.float64)
    y_s = model.y(Ys)
    pt = model.point(y_s)
    if not pt.ev.ok and Y0 is None:
        f = pt.ev.tracking.failures
        where = f"{f[0]}" if f else "a sample did not converge"
        raise InfeasibleError(
            "untrackable_path", f"the IK cannot follow the demonstrated path ({where})"
        )
    H = problem.e_prime_hessian()[np.ix_(model.cols, model.cols)]
    probe = _Solve(model, "start", y_s, H + np.eye(H.shape[0]), o, math.inf)
    if Y0 is None and probe.feasible(pt):  # the demonstration itself: E′ = 0 exactly
        return pt.ev
    H += 2.0 * o.start_weight / problem.Pc.shape[0] * np.eye(H.shape[0])
    # the first round, at most _FIRST_ROUND_ITERATIONS; a round not converged by then creeps
    # (module docstring) and the linearised iteration finishes it
    first = dataclasses.replace(
        o, max_iterations=min(o.max_iterations, _FIRST_ROUND_ITERATIONS), active_set_rounds=1
    )
    near = problem.required_distance + o.constraint_activation
    n_first = _pairs(pt, near).shape[0] if pt.ev.ok and pt.D.size else 0  # as _Solve.activate
    s, _, reason = _run(_Solve(model, "start", y_s, H, first, math.inf), [], None)
    if s.best is not None and reason != "converged":
        fin = _linearised_start(_Solve(model, "start", s.best[1], H, o, math.inf), s.pairs)
        if fin.best is not None and fin.best[0] < s.best[0]:
            s = fin
    elif s.best is None or (s.pairs.shape[0] > n_first and o.active_set_rounds > 1):
        # not yet feasible (so not creeping along the margin), or converged with pairs that
        # need a further round: the full run, whose first round is the one above
        s, _, _ = _run(_Solve(model, "start", y_s, H, o, math.inf), [], None)
    if s.best is None:
        tube = (
            f" within optimizer.max_deviation = {o.max_deviation:g} m"
            if o.max_deviation is not None
            else ""
        )
        raise InfeasibleError(
            "no_collision_free_path",
            f"no collision-free path found{tube}: minimising E' subject to the arm-obstacle "
            f"distances ended {s.point(s.last).ev.min_distance:.4f} m from an obstacle "
            f"(safety margin {problem.margin} m)",
        )
    ev = model.point(s.best[1]).ev
    return ev


@with_single_blas_thread  # small matrices: a second BLAS thread only waits
def constrained_solve(
    problem: Problem,
    start: Evaluation,
    options: ConstrainedOptions,
    progress: Callable[[dict], None] | None = None,
    *,
    _restart: bool = True,
    _direct: bool = False,
    _lin: _Linearised | None = None,
) -> ConstrainedResult:
    """A local optimum of min c_τ subject to the constraints of the module docstring, from
    ``start`` with E′ ≤ ε: :func:`minimal_deviation_start`, or a previous solution (a warm
    re-solve, e.g. after :meth:`Problem.with_obstacles`). A start that breaks the margin is
    allowed — SLSQP restores it; if it finds no feasible point, the minimal-deviation start
    is computed from ``start`` and the solve repeats from there.

    Raises
    ------
    InfeasibleError
        ``"e_prime_limit"`` if the start's E′ exceeds ε; ``"no_collision_free_path"`` (from
        :func:`minimal_deviation_start`) if no feasible point was found;
        ``"joint_acceleration"`` if none was found within the acceleration limit.
    """
    if start.e_prime > options.e_prime_limit + _E_ROUNDOFF:
        raise InfeasibleError(
            "e_prime_limit",
            f"optimizer.e_prime_limit = {options.e_prime_limit:g} is below the start's "
            f"E' = {start.e_prime:.4g} m^2",
        )
    if options.start_candidates > 1 and 0.0 < options.e_prime_limit < math.inf and not _direct:
        return _continuation(problem, start, options, progress, _restart)
    lin = _lin or _Linearised.at(problem, start)
    if lin is None:
        return ConstrainedResult(start, 0, "tracking sensitivity unavailable", [], 1)
    model, y_s, H = lin.model, lin.y_s, lin.H
    screened = options.start_candidates > 1
    starts = [y_s]
    if screened:
        # E′ of the full Newton step: shorter targets than it, never the same step twice
        g, HE, newton = lin.newton()
        top = min(options.e_prime_limit, newton)

        def candidate(k: int) -> np.ndarray:
            target = max(top * 0.5**k, start.e_prime)
            return y_s + _limit_step(problem, model, y_s, g, H, HE, target)

        # the start itself only if needed (below): where ∇E′ ≈ 0, SLSQP's first step from
        # it is about c_τ's full Gauss–Newton step, the first candidate
        n = options.start_candidates - 1
        starts = [candidate(k) for k in range(n)]
        more = itertools.chain([y_s], map(candidate, range(n, n + _EXTRA_CANDIDATES)))
    # several starts: screen each with a short budget, then finish the best
    screen = (
        dataclasses.replace(
            options,
            max_iterations=min(options.screen_iterations, options.max_iterations),
            active_set_rounds=1,
        )
        if screened
        else options
    )
    # SLSQP aims a hair inside ε, so that its tolerated violation stays within the limit
    limit = options.e_prime_limit * (1 - _hair(options.slsqp_tolerance))
    a_max = model.acceleration_limit(options)
    s, its, reason, history = None, 0, "", []
    screens = []

    def run_screen(y0: np.ndarray) -> None:
        nonlocal its
        rows: list[dict] = []
        cand, n_it, why = _run(
            _Solve(model, "c_tau", y0, H, screen, limit, a_max), rows,
            None if screened else progress,
        )  # fmt: skip
        its += n_it
        screens.append((_screen_value(cand), cand, why, rows))

    for y0 in starts:
        run_screen(y0)
    if not screened:
        _, s, reason, history = screens[0]
    else:
        # no screen got below the start's c_τ (each went astray, or stayed outside a
        # limit): the steps were too long for this problem; screen the start itself, then
        # shorten on, a few more times (measured: the C¹ join with the ball 1 cm off, c_τ
        # 20.3 in 3.3 s without, 13.86 in 0.4 s with one more)
        for y0 in more:
            if min(v[0][0] for v in screens) < start.c_tau:
                break
            run_screen(y0)
        # finish the most promising screen from where it is most promising: its best
        # feasible point or its last iterate (SLSQP's iterates are feasible only in the
        # limit, so a short screen in the better basin often ends a hair outside)
        value, s, _, history = min(screens, key=lambda t: t[0][0])
        cand, n_it, reason = _run(
            _Solve(model, "c_tau", value[1], H, options, limit, a_max), history, progress
        )
        its += n_it
        # the finish, or a screen's feasible point if the finish ended above it
        s = min([cand, *(c for _, c, _, _ in screens)], key=_best_value)
    if s.best is None and not _restart:
        _raise_acceleration(options, a_max)
    if s.best is None:  # an infeasible warm start SLSQP could not repair
        fresh = minimal_deviation_start(problem, options, Y0=start.Y)
        res = constrained_solve(problem, fresh, options, progress, _restart=False, _direct=_direct)
        res.iterations += its
        res.evaluations += model.n_eval
        return res
    ev = model.point(s.best[1]).ev
    return ConstrainedResult(ev, its, reason, history, model.n_eval)


@dataclass(eq=False)
class _Linearised:
    """A start's lower level linearised, shared by :func:`_loose_limit` and the solve from
    it: the model, the free coordinates ``y_s``, their point (``dX``, ``dQ`` filled) and
    c_τ's Gauss–Newton Hessian ``H`` there."""

    model: _Model
    y_s: np.ndarray
    pt: _Point
    H: np.ndarray
    _newton: tuple[np.ndarray, np.ndarray, float] | None = None

    @classmethod
    def at(cls, problem: Problem, start: Evaluation) -> _Linearised | None:
        """``None`` if the start cannot be linearised (no IK sensitivity)."""
        model = _Model(problem, start.Y)
        y_s = model.y(start.Y)
        pt = model.point(y_s)
        if not model.linearise(pt):
            return None
        return cls(model, y_s, pt, model.gauss_newton(pt))

    def newton(self) -> tuple[np.ndarray, np.ndarray, float]:
        """c_τ's gradient at ``y_s``, E′'s fixed-rotation Hessian on the free coordinates,
        and the E′ [m²] of c_τ's full Gauss–Newton step from ``y_s`` (computed once)."""
        if self._newton is None:
            model = self.model
            pb = model.pb
            HE = pb.e_prime_hessian()[np.ix_(model.cols, model.cols)]
            g = model.c_tau_gradient(self.pt)
            full = _limit_step(pb, model, self.y_s, g, self.H, HE, math.inf)
            self._newton = (g, HE, pb.e_prime(model.Y(self.y_s + full)))
        return self._newton


def _loose_limit(lin: _Linearised | None) -> float:
    """A limit [m²] that does not bind where c_τ leads from the start linearised in ``lin``:
    twice the E′ of c_τ's full Gauss–Newton step (``inf`` if it could not be linearised)."""
    return math.inf if lin is None else 2.0 * lin.newton()[2]


def _free_optimum(
    problem: Problem,
    start: Evaluation,
    options: ConstrainedOptions,
    lin: _Linearised | None = None,
    _restart: bool = True,
) -> ConstrainedResult:
    """The free optimum: the screened solve at :func:`_loose_limit` (``lin``: ``start``
    linearised, if at hand). Not without any limit: SLSQP's path, and so the basin it ends
    in, depends on the E′ row — measured on ``wam4_ball`` with the C¹ join, c_τ 20.1 at E′
    2.2e-3 without the row against 13.8 at 1.5e-3 with it."""
    lin = lin or _Linearised.at(problem, start)
    at = dataclasses.replace(options, e_prime_limit=_loose_limit(lin))
    return constrained_solve(problem, start, at, None, _restart=_restart, _direct=True, _lin=lin)


def _descend(
    problem: Problem,
    start: Evaluation,
    previous: ConstrainedResult,
    limits: Sequence[float],
    options: ConstrainedOptions,
    progress: Callable[[dict], None] | None = None,
    _restart: bool = True,
) -> list[ConstrainedResult]:
    """Solve ``limits`` (decreasing) in turn, each from the previous solution pulled back to
    it by :func:`_homotopy` (one start candidate); a limit the previous solution meets keeps
    it. ``progress`` follows the last solve."""
    out = []
    one = dataclasses.replace(options, start_candidates=1)
    for j, limit in enumerate(limits):
        if previous.evaluation.e_prime <= limit:
            out.append(dataclasses.replace(previous, iterations=0, evaluations=0))
            continue
        Y = _homotopy(problem, start.Y, previous.evaluation.Y, limit)
        previous = constrained_solve(
            problem, problem.evaluate(Y), dataclasses.replace(one, e_prime_limit=limit),
            progress if j == len(limits) - 1 else None, _restart=_restart,
        )  # fmt: skip
        out.append(previous)
    return out


def _continuation(
    problem: Problem,
    start: Evaluation,
    options: ConstrainedOptions,
    progress: Callable[[dict], None] | None,
    _restart: bool,
) -> ConstrainedResult:
    """The cold solve at a finite ε (module docstring, "Local optima"): at or above
    :func:`_loose_limit` the screened solve at ε itself; below it the free optimum
    (:func:`_free_optimum`), then the limits ``ε rᵏ, …, ε r, ε`` (``r =
    continuation_ratio``; from the largest below the free optimum's E′, at most
    ``_MAX_RUNGS``) by :func:`_descend`."""
    eps, ratio = options.e_prime_limit, options.continuation_ratio
    lin = _Linearised.at(problem, start)
    if eps >= _loose_limit(lin):  # the limit is loose itself: solve at it directly
        return constrained_solve(
            problem, start, options, progress, _restart=_restart, _direct=True, _lin=lin
        )
    free = _free_optimum(problem, start, options, lin, _restart)
    e_free = free.evaluation.e_prime
    if e_free <= eps:  # the limit does not bind: the free optimum is the answer
        return free
    k = min(max(math.ceil(math.log(e_free / eps) / math.log(ratio)) - 1, 0), _MAX_RUNGS - 1)
    rungs = [eps * ratio**j for j in range(k, -1, -1)]
    runs = _descend(problem, start, free, rungs, options, progress, _restart)
    last = runs[-1]
    its = free.iterations + sum(r.iterations for r in runs)
    evals = free.evaluations + sum(r.evaluations for r in runs)
    return ConstrainedResult(last.evaluation, its, last.stop_reason, last.history, evals)


@with_single_blas_thread  # small matrices: a second BLAS thread only waits
def frontier(
    problem: Problem,
    start: Evaluation,
    limits: Sequence[float],
    options: ConstrainedOptions,
) -> list[ConstrainedResult]:
    """The trade-off of c_τ against E′ (the paper's Fig. 6) by continuation: the free
    optimum once, then every limit of ``limits`` [m²] in decreasing order, each from the
    previous solution (:func:`_descend`). Results in the order of ``limits``; the free
    optimum's iterations and evaluations are counted in the largest limit's. ``options`` as for
    :func:`constrained_solve` (its ``e_prime_limit`` is not used)."""
    order = sorted(range(len(limits)), key=lambda i: -float(limits[i]))
    free = _free_optimum(problem, start, options)
    runs = _descend(problem, start, free, [float(limits[i]) for i in order], options)
    runs[0].iterations += free.iterations  # the largest limit's solve includes it
    runs[0].evaluations += free.evaluations
    out: list[ConstrainedResult | None] = [None] * len(limits)
    for i, r in zip(order, runs, strict=True):
        out[i] = r
    return out  # type: ignore[return-value]


def _homotopy(problem: Problem, Y_start: np.ndarray, Y_free: np.ndarray, eps: float) -> np.ndarray:
    """The support points ``Y_s + t (Y_free − Y_s)`` ``(m, 3)`` [m] with the largest
    ``t ∈ [0, 1]`` at which E′ ≤ ε (bisection on the true E′): the free optimum pulled
    back towards the minimal-deviation start until the limit holds — a start candidate in
    the free optimum's basin, which a descent from ``Y_s`` may not reach when ε is small."""
    if problem.e_prime(Y_free) <= eps:
        return np.array(Y_free, dtype=np.float64)
    dY = Y_free - Y_start
    lo, hi = 0.0, 1.0
    for _ in range(40):  # to 1e-12 of the segment
        mid = 0.5 * (lo + hi)
        if problem.e_prime(Y_start + mid * dY) <= eps:
            lo = mid
        else:
            hi = mid
    return Y_start + lo * dY


def _best_value(s: _Solve) -> float:
    return s.best[0] if s.best is not None else math.inf


def _screen_value(s: _Solve) -> tuple[float, np.ndarray]:
    """How promising a screened SLSQP run is, and where to go on from: the smaller of its
    best feasible c_τ and c_τ at its last iterate times ``1 + v``, ``v`` the iterate's
    relative constraint violation (of ε, the margin in cm, ``a_max``, the tube)."""
    pt = s.point(s.last)
    best = (_best_value(s), s.best[1] if s.best is not None else s.last)
    if not pt.ev.ok:
        return best
    v = max(pt.ev.e_prime / s.e_scale - 1.0, 0.0) if s.e_row else 0.0
    if pt.D.size:
        v += max((s.req - float(pt.D.min())) / 0.01, 0.0)
    if s.a_max is not None:
        v += max(float(np.abs(pt.A).max()) / s.a_max - 1.0, 0.0)
    if s.tube.size:
        dev = np.linalg.norm(pt.ev.X[s.tube] - s.m.pb.P[s.tube], axis=1)
        v += max(float(dev.max()) / s.o.max_deviation - 1.0, 0.0)
    last = pt.ev.c_tau * (1.0 + v)
    return best if best[0] <= last else (last, s.last)


def _raise_acceleration(options: ConstrainedOptions, a_max: float | None) -> None:
    """After the restart from a fresh minimal-deviation start found no feasible point either:
    with an acceleration limit, that limit is the likely culprit; name its key."""
    if a_max is None:
        raise InfeasibleError(
            "no_collision_free_path",
            "no feasible point found from the minimal-deviation start",
        )
    key = (
        "optimizer.max_joint_acceleration"
        if options.max_joint_acceleration is not None
        else "optimizer.acceleration_factor"
    )
    raise InfeasibleError(
        "joint_acceleration",
        f"no collision-free motion found with |joint acceleration| <= {a_max:.4g} rad/s^2 "
        f"({key}); raise it",
    )


@with_single_blas_thread  # small matrices: a second BLAS thread only waits
def warm_resolve(
    problem: Problem,
    previous: Evaluation,
    options: ConstrainedOptions,
    progress: Callable[[dict], None] | None = None,
    *,
    tolerance: float | None = 1e-6,
) -> ConstrainedResult:
    """Re-optimise from a previous solution after the problem changed — typically
    ``problem = old.with_obstacles(moved_balls)`` — with one start (the previous solution
    lies in the basin to follow; :func:`constrained_solve` restores the margin if the
    obstacles moved into the arm).

    ``tolerance`` replaces ``options.slsqp_tolerance`` (``None``: keep it): online
    replanning needs c_τ to about 1e-6, not its last digits — measured on ``wam4_ball``
    after the ball moved 1 cm, 6 SLSQP iterations instead of 28, c_τ 3e-6 above the
    1e-8-tolerance result.
    """
    opts = dataclasses.replace(options, start_candidates=1)
    if tolerance is not None:
        opts = dataclasses.replace(opts, slsqp_tolerance=float(tolerance))
    return constrained_solve(problem, problem.evaluate(previous.Y), opts, progress)
