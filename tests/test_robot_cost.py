"""Joint-velocity cost (Eq. 19), its gradient, and the summed absolute joint velocity."""

from __future__ import annotations

import numpy as np
import pytest

from wamopt.errors import InputError, NonFiniteError, ShapeError
from wamopt.robot.cost import (
    joint_velocities,
    joint_velocity_cost,
    joint_velocity_cost_and_gradient,
    summed_abs_joint_velocity,
    velocity_operator,
)


def random_traj(rng, n=40, dof=4):
    t = np.cumsum(rng.uniform(0.01, 0.05, n))
    return rng.normal(size=(n, dof)), t


def test_velocities_match_numpy_gradient():
    rng = np.random.default_rng(10)
    Q, t = random_traj(rng)
    np.testing.assert_allclose(joint_velocities(Q, t), np.gradient(Q, t, axis=0), atol=1e-10)


def test_velocities_exact_for_linear_and_quadratic_motion():
    rng = np.random.default_rng(11)
    t = np.cumsum(rng.uniform(0.01, 0.05, 30))
    a, b = rng.normal(size=3), rng.normal(size=3)
    v = joint_velocities(a + np.outer(t, b), t)
    np.testing.assert_allclose(v, np.tile(b, (30, 1)), atol=1e-9)
    c = rng.normal(size=3)
    vq = joint_velocities(np.outer(t**2, c), t)
    np.testing.assert_allclose(vq[1:-1], np.outer(2 * t[1:-1], c), atol=1e-9)


def test_cost_is_eq19_sum_of_squares():
    rng = np.random.default_rng(12)
    Q, t = random_traj(rng)
    v = np.gradient(Q, t, axis=0)
    expected = sum(v[i, j] ** 2 for i in range(Q.shape[0]) for j in range(Q.shape[1]))
    assert joint_velocity_cost(Q, t) == pytest.approx(expected, rel=1e-12)
    np.testing.assert_allclose(summed_abs_joint_velocity(Q, t), np.abs(v).sum(axis=1), rtol=1e-12)


def test_cost_gradient_matches_finite_differences():
    rng = np.random.default_rng(13)
    Q, t = random_traj(rng, n=15, dof=3)
    c, g = joint_velocity_cost_and_gradient(Q, t)
    assert c == pytest.approx(joint_velocity_cost(Q, t))
    h = 1e-6
    fd = np.zeros_like(Q)
    for i in range(Q.shape[0]):
        for j in range(Q.shape[1]):
            dQ = np.zeros_like(Q)
            dQ[i, j] = h
            fd[i, j] = (joint_velocity_cost(Q + dQ, t) - joint_velocity_cost(Q - dQ, t)) / (2 * h)
    np.testing.assert_allclose(g, fd, rtol=1e-6, atol=1e-6 * np.abs(fd).max())


def test_two_samples_and_operator_shape():
    D = velocity_operator([0.0, 0.5])
    np.testing.assert_allclose(D.toarray(), [[-2, 2], [-2, 2]])
    assert velocity_operator(np.linspace(0, 1, 7)).shape == (7, 7)


def test_bad_input():
    Q = np.zeros((5, 4))
    t = np.linspace(0, 1, 5)
    with pytest.raises(ShapeError, match="times"):
        joint_velocities(Q, t[:-1])
    with pytest.raises(InputError, match=r"times\[2\]"):
        joint_velocities(Q, [0, 1, 1, 2, 3])
    with pytest.raises(NonFiniteError, match="q"):
        joint_velocities(np.where(np.eye(5, 4) > 0, np.nan, 0.0), t)
    with pytest.raises(ShapeError, match="q"):
        joint_velocity_cost(np.zeros(5), t)
    with pytest.raises(ShapeError, match="times"):
        velocity_operator([0.0])


def test_operator_matches_matrix_free_application():
    rng = np.random.default_rng(14)
    Q, t = random_traj(rng, n=25, dof=3)
    D = velocity_operator(t).toarray()
    np.testing.assert_allclose(D @ Q, joint_velocities(Q, t), atol=1e-10)
    _, g = joint_velocity_cost_and_gradient(Q, t)
    np.testing.assert_allclose(g, 2 * D.T @ (D @ Q), rtol=1e-10, atol=1e-8)
