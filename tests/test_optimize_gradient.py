"""The upper level's analytic gradient against finite differences.

Exact (1e-5 relative): the tool clearance penalty φ, and the whole chain support points →
path (including how the adaption's rotations move) → IK → Eq. (19) cost, at every iterate
of a descent. The arm penalty ψ takes its direction from python-fcl's nearest points,
which FCL's GJK computes to ~1e-5 m: its gradient is checked to 1e-3.
"""

from __future__ import annotations

import numpy as np
import pytest

from wamopt.optimize import (
    DescentOptions,
    Problem,
    central_differences,
    collision_free_start,
    finite_difference_gradient,
    gradient_descent,
)
from wamopt.robot import (
    RobotModel,
    Sphere,
    joint_velocity_cost,
    joint_velocity_cost_and_gradient,
    path_sensitivity,
    track_path,
)
from wamopt.scenario.config import PathConfig
from wamopt.scenario.path import sinusoid


@pytest.fixture(scope="module")
def problem():
    robot = RobotModel.wam4()
    t, P = sinusoid(PathConfig(samples=60))
    n = t.size
    # arm_clearance = 0: ψ acts only below the margin, i.e. never at feasible points, so
    # this problem checks the exact chain c_τ + φ (ψ has its own tests below)
    return Problem(
        robot, t, P, [0, n - 1], P[[0, n - 1]], [Sphere((0.65, 0.0, 0.45), 0.06)],
        n_support=8, arm_clearance=0.0,
    )  # fmt: skip


@pytest.fixture(scope="module")
def start(problem):
    ev, rounds = collision_free_start(problem, clearance=0.06)
    assert rounds >= 1  # the demonstration collides; the start had to be deformed
    return ev


def _rel(a, b):
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def test_penalty_gradient_is_exact(problem, rng):
    X = problem.P + rng.normal(scale=0.02, size=problem.P.shape)
    X[20:40] = problem.centers[0] + rng.normal(scale=0.05, size=(20, 3))  # inside the zone
    val, g = problem.penalty(X, gradient=True)
    assert val > 0
    fd = central_differences(lambda Z: problem.penalty(Z)[0], X, 1e-6)
    assert _rel(g, fd) < 1e-5


def test_gradient_is_exact_for_frozen_rotations(problem, start):
    """With R̂, ŝ, T̂ frozen the path is ``W Y`` (support_weights): the rotation-free part of
    the chain, checked on its own so that a failure points at the right layer."""
    plan = problem.plan
    _, R, s, T = plan.adapt(start.Y)
    tr = start.tracking
    gX = (
        path_sensitivity(problem.robot, tr).vjp(
            joint_velocity_cost_and_gradient(tr.q, problem.times)[1]
        )
        + problem.penalty(start.X, gradient=True)[1]
    )
    g_frozen = problem.W.T @ gX

    def f_frozen(Y):
        X = plan.reconstruct(Y, R, s, T)
        q = track_path(problem.robot, X, problem.times, q0=problem.q0,
                       options=problem.ik_options).q  # fmt: skip
        return joint_velocity_cost(q, problem.times) + problem.penalty(X)[0]

    assert np.allclose(plan.reconstruct(start.Y, R, s, T), start.X)
    fd = central_differences(f_frozen, start.Y, 1e-5, np.flatnonzero(problem.free))
    free = problem.free
    assert _rel(g_frozen[free], fd[free]) < 1e-5
    # the rotations' share is what the full gradient adds: not negligible here
    assert _rel(start.grad, g_frozen) > 1e-3


@pytest.fixture(scope="module")
def arm_problem(problem):
    t, P = problem.times, problem.P
    n = t.size
    return Problem(problem.robot, t, P, [0, n - 1], P[[0, n - 1]], list(problem.obstacles),
                   n_support=8, arm_clearance=0.03)  # fmt: skip


def test_arm_penalty_gradient_in_joint_space(arm_problem):
    Q = arm_problem.track(arm_problem.P).q  # the demonstration: the forearm hits the ball
    D = arm_problem.arm_distances(Q)
    active = np.unique(np.argwhere(arm_problem.arm_activation > D)[:, 0])
    assert active.size >= 5
    g = arm_problem.arm_penalty_gradient(Q, D)
    fd = np.zeros_like(Q)
    h = 1e-6
    for i in active:
        for a in range(Q.shape[1]):
            Qp, Qm = Q.copy(), Q.copy()
            Qp[i, a] += h
            Qm[i, a] -= h
            fp = arm_problem.arm_penalty(arm_problem.arm_distances(Qp))
            fm = arm_problem.arm_penalty(arm_problem.arm_distances(Qm))
            fd[i, a] = (fp - fm) / (2 * h)
    assert _rel(g, fd) < 1e-3
    assert np.all(g[np.setdiff1d(np.arange(Q.shape[0]), active)] == 0.0)


def test_full_gradient_with_the_arm_penalty(arm_problem):
    ev, _ = collision_free_start(arm_problem, clearance=0.06)
    assert arm_problem.arm_penalty(arm_problem.arm_distances(ev.tracking.q)) > 0  # ψ active
    fd = finite_difference_gradient(arm_problem, ev.Y, 1e-6)
    assert _cosine_of(ev.grad, fd) >= 0.99


def _cosine_of(a, b):
    return float(np.sum(a * b) / np.linalg.norm(a) / np.linalg.norm(b))


def test_full_gradient_is_exact_along_the_optimisation(problem, start):
    """The whole analytic gradient against central differences at iterates 0 … 40 of one
    descent — while the gradient shrinks by two orders of magnitude (measured relative
    error 3e-10 … 1e-7 with h = 1e-6)."""
    g0 = np.linalg.norm(start.grad)
    norms = []
    for iters in (0, 5, 10, 20, 30, 40):
        ev = gradient_descent(
            problem, start, DescentOptions(e_prime_limit=1.0, max_iterations=iters)
        ).evaluation
        fd = finite_difference_gradient(problem, ev.Y, 1e-6)
        assert _rel(ev.grad, fd) < 1e-5, iters
        assert np.all(ev.grad[problem.fixed] == 0.0)
        norms.append(np.linalg.norm(ev.grad) / g0)
    assert min(norms) < 0.05  # the check reached the small-gradient end of the descent
