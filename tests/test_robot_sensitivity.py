"""Path → joint-trajectory sensitivity and ∂c_τ/∂path, checked against finite differences."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from wamopt.errors import RobotError, ShapeError, SolverError
from wamopt.optimize import central_differences
from wamopt.robot.cost import joint_velocity_cost
from wamopt.robot.ik import IKOptions, track_path
from wamopt.robot.model import WAM4_URDF, RobotModel
from wamopt.robot.sensitivity import (
    PathSensitivity,
    joint_velocity_cost_path_gradient,
    path_sensitivity,
)

# tight tolerances so that finite differences of the tracker are accurate to ~1e-7
TIGHT = IKOptions(tolerance=1e-12, step_tolerance=1e-13)
H = 1e-6


def path_for(robot: RobotModel, n: int, amp: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    t = np.linspace(0.0, 1.0, n)
    s = 2 * np.pi * t
    c = robot.fk(robot.q_home)
    P = c + amp * np.stack([0.05 * np.sin(2 * s), 0.15 * np.sin(s), 0.1 * (1 - np.cos(s))], 1)
    return P, t


def fd_jacobian(robot, P, t, q0=None):
    """``∂q_i/∂p_k`` by central differences, ``(n, dof, n, 3)``."""
    fd = central_differences(lambda X: track_path(robot, X, t, q0=q0, options=TIGHT).q, P, H)
    return fd.transpose(2, 3, 0, 1)


def fd_cost_gradient(robot, P, t):
    def cost(X):
        return joint_velocity_cost(track_path(robot, X, t, options=TIGHT).q, t)

    return central_differences(cost, P, H)


def rel_err(a, b):
    return np.abs(a - b).max() / np.abs(b).max()


@pytest.fixture(scope="module")
def robots():
    return {
        "wam4": RobotModel.wam4(),
        "panda": RobotModel.from_example_robot_data("panda"),
        "ur5": RobotModel.from_example_robot_data("ur5"),
    }


@pytest.mark.parametrize("name", ["wam4", "panda", "ur5"])
def test_sensitivity_matches_finite_differences(robots, name):
    robot = robots[name]
    P, t = path_for(robot, 12)
    res = track_path(robot, P, t, options=TIGHT)
    assert res.success
    sens = path_sensitivity(robot, res)
    assert isinstance(sens, PathSensitivity)
    assert sens.A.shape == (12, robot.dof, 3) and sens.B.shape == (12, robot.dof, robot.dof)
    Jac = sens.jacobian()
    fd = fd_jacobian(robot, P, t)
    assert rel_err(Jac, fd) < 1e-6
    # causality: q_i does not depend on later samples
    for i in range(12):
        assert np.all(Jac[i, :, i + 1 :, :] == 0.0)
    # the chain through q_{i−1} matters: dropping it would be far off
    only_local = np.zeros_like(Jac)
    for i in range(12):
        only_local[i, :, i, :] = sens.A[i]
    assert rel_err(only_local, fd) > 1e-3  # measured ~1e-2, vs 1e-6 accuracy above


def test_jvp_and_vjp_agree_with_dense_jacobian(robots):
    robot = robots["wam4"]
    P, t = path_for(robot, 25)
    sens = path_sensitivity(robot, track_path(robot, P, t))
    Jac = sens.jacobian()
    rng = np.random.default_rng(20)
    dX = rng.normal(size=(25, 3))
    gQ = rng.normal(size=(25, robot.dof))
    np.testing.assert_allclose(sens.jvp(dX), np.einsum("iakc,kc->ia", Jac, dX), atol=1e-12)
    np.testing.assert_allclose(sens.vjp(gQ), np.einsum("iakc,ia->kc", Jac, gQ), atol=1e-12)
    with pytest.raises(ShapeError, match="dX"):
        sens.jvp(dX[:, :2])
    with pytest.raises(ShapeError, match="gQ"):
        sens.vjp(gQ[:-1])


def test_cost_gradient_matches_finite_differences(robots):
    robot = robots["wam4"]
    P, t = path_for(robot, 30)
    res = track_path(robot, P, t, options=TIGHT)
    cost, grad = joint_velocity_cost_path_gradient(robot, res)
    assert cost == pytest.approx(joint_velocity_cost(res.q, t), rel=1e-12)
    assert grad.shape == (30, 3)
    fd = fd_cost_gradient(robot, P, t)
    assert rel_err(grad, fd) < 1e-6


def test_gauss_newton_approximation_is_measurably_worse(robots):
    """Dropping the curvature term H_ν: how far off it is (documented in the module)."""
    robot = robots["wam4"]
    P, t = path_for(robot, 30)
    res = track_path(robot, P, t, options=TIGHT)
    fd = fd_cost_gradient(robot, P, t)
    _, exact = joint_velocity_cost_path_gradient(robot, res)
    _, approx = joint_velocity_cost_path_gradient(robot, res, curvature=False)
    cos = np.sum(approx * fd) / (np.linalg.norm(approx) * np.linalg.norm(fd))
    assert rel_err(exact, fd) < 1e-6
    assert 1e-6 < rel_err(approx, fd) < 1e-2  # measured ~2e-4 on this path
    assert cos > 0.9999


def test_sensitivity_with_a_joint_held_at_its_limit(tmp_path, robots):
    wam = robots["wam4"]
    text = WAM4_URDF.read_text().replace('lower="-2.8" upper="2.8"', 'lower="-0.05" upper="0.05"')
    urdf = tmp_path / "tight.urdf"
    urdf.write_text(text)
    tight = RobotModel(urdf, "tool", q_home=wam.q_home)
    P, t = path_for(tight, 40)
    res = track_path(tight, P, t, options=TIGHT)
    assert res.success and res.at_limit[:, 2].any() and not res.at_limit[:, 2].all()
    # stay away from the samples where J3 switches between free and held (non-smooth there)
    switch = np.flatnonzero(np.diff(res.at_limit[:, 2].astype(int)))
    sens = path_sensitivity(tight, res)
    Jac = sens.jacobian()
    held = np.flatnonzero(res.at_limit[:, 2])
    assert np.all(Jac[held, 2] == 0.0)  # a held joint does not move
    # the middle of the longest run of samples with J3 held
    runs = np.split(held, np.flatnonzero(np.diff(held) > 1) + 1)
    run = max(runs, key=len)
    assert len(run) >= 5
    k = int(run[len(run) // 2])
    for c in range(3):
        dP = np.zeros_like(P)
        dP[k, c] = H
        qp = track_path(tight, P + dP, t, options=TIGHT).q
        qm = track_path(tight, P - dP, t, options=TIGHT).q
        fd = (qp - qm) / (2 * H)
        # up to the next switch the active set is unchanged, so the sensitivity is exact
        end = int(switch[switch > k][0]) if np.any(switch > k) else len(t) - 1
        assert rel_err(Jac[k:end, :, k, c], fd[k:end]) < 1e-6


def test_sensitivity_refuses_failed_or_6d_results(robots):
    robot = robots["wam4"]
    P, t = path_for(robot, 10)
    bad = P.copy()
    bad[4] = [3.0, 0.0, 0.0]
    with pytest.raises(RobotError, match="sample 4"):
        path_sensitivity(robot, track_path(robot, bad, t))
    res = track_path(robot, P, t)
    R = np.stack([robot.fk_pose(q)[:3, :3] for q in res.q])
    with pytest.raises(RobotError, match="position-only"):
        path_sensitivity(robot, track_path(robot, P, t, orientations=R))
    with pytest.raises(RobotError, match="joints"):
        path_sensitivity(robots["panda"], res)
    # a sample stopped at the iteration limit is within tol of its target but not a KKT
    # point, so the sensitivity formula does not apply
    P2, t2 = path_for(robot, 200)
    short = track_path(robot, P2, t2, options=IKOptions(max_iterations=1, tolerance=1e-4))
    assert short.success and not short.converged.all()
    with pytest.raises(RobotError, match="stationarity"):
        path_sensitivity(robot, short)


def test_sensitivity_reports_a_singular_kkt_system(robots):
    """Every joint held at a limit: J_F = 0, the multiplier is undetermined."""
    robot = robots["wam4"]
    P, t = path_for(robot, 10)
    res = track_path(robot, P, t)
    held = dataclasses.replace(res, at_limit=np.ones_like(res.at_limit))
    with pytest.raises(SolverError, match="singular Jacobian"):
        path_sensitivity(robot, held)
