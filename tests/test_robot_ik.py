"""Path tracking by damped IK: accuracy, joint limits, continuity, minimal motion, failures."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize

from wamopt.errors import (
    InputError,
    JointLimitError,
    NonFiniteError,
    ShapeError,
    UnreachableError,
)
from wamopt.robot.ik import IKOptions, TrackingResult, track_path
from wamopt.robot.model import WAM4_URDF, RobotModel

N = 500


@pytest.fixture(scope="module")
def robots() -> dict[str, RobotModel]:
    return {
        "wam4": RobotModel.wam4(),
        "panda": RobotModel.from_example_robot_data("panda"),
        "ur5": RobotModel.from_example_robot_data("ur5"),
    }


def sinusoid(robot: RobotModel, n: int = N) -> tuple[np.ndarray, np.ndarray]:
    """A reachable sinusoidal path in front of the arm, starting at its home pose."""
    t = np.linspace(0.0, 5.0, n)
    s = 2 * np.pi * t / 5.0
    c = robot.fk(robot.q_home)
    P = c + np.stack([0.05 * np.sin(2 * s), 0.15 * np.sin(s), 0.1 * (1 - np.cos(s))], axis=1)
    return P, t


@pytest.mark.parametrize("name", ["wam4", "panda", "ur5"])
def test_tracks_sinusoid(robots, name):
    robot = robots[name]
    P, t = sinusoid(robot)
    res = track_path(robot, P, t)
    assert isinstance(res, TrackingResult)
    assert res.success and res.failures == ()
    assert res.converged is not None and res.converged.all()
    assert res.q.shape == (N, robot.dof)
    assert res.position_error.shape == (N,)
    # every sample met to 1e-6 m, checked independently with Pinocchio's FK
    fk = np.array([robot.fk(q) for q in res.q])
    assert np.abs(fk - P).max() < 1e-6
    assert np.linalg.norm(fk - P, axis=1).max() < 1e-6
    np.testing.assert_allclose(res.position_error, np.linalg.norm(fk - P, axis=1), atol=1e-12)
    # joint limits at every sample
    assert np.all(res.q >= robot.lower) and np.all(res.q <= robot.upper)
    # continuity: path steps are ~1.3 mm; no joint may jump
    assert np.abs(np.diff(res.q, axis=0)).max() < 0.02
    assert np.abs(res.q[0] - robot.q_home).max() < 1e-6  # the path starts at the home pose


@pytest.mark.parametrize("name", ["wam4", "panda", "ur5"])
def test_unreachable_sample_reported_with_index(robots, name):
    robot = robots[name]
    P, t = sinusoid(robot)
    P[250] = [3.0, 0.0, 0.0]  # far outside every arm's reach
    res = track_path(robot, P, t)
    assert not res.success
    assert [f.index for f in res.failures] == [250]
    assert res.failures[0].residual > 1.0
    assert res.position_error[250] == pytest.approx(res.failures[0].residual)
    assert "sample 250" in str(res.failures[0])
    # the other samples are still met, and the limits still hold
    ok = np.delete(res.position_error, 250)
    assert ok.max() < 1e-6
    assert np.all(res.q >= robot.lower) and np.all(res.q <= robot.upper)
    with pytest.raises(UnreachableError) as info:
        track_path(robot, P, t, options=IKOptions(raise_on_failure=True))
    assert info.value.index == 250 and info.value.residual > 1.0
    assert "250" in str(info.value)
    with pytest.raises(UnreachableError):
        res.raise_for_failures()


def test_minimal_joint_motion_matches_constrained_optimum(robots):
    """Each sample is argmin ‖q − q_{i−1}‖² s.t. fk(q) = x_i (checked with SLSQP)."""
    robot = robots["wam4"]
    P, t = sinusoid(robot, 100)
    res = track_path(robot, P, t)
    for i in (1, 17, 50, 99):
        qp = res.q[i - 1]
        sol = minimize(
            lambda q, qp=qp: 0.5 * np.sum((q - qp) ** 2),
            qp,
            jac=lambda q, qp=qp: q - qp,
            constraints=[
                {
                    "type": "eq",
                    "fun": lambda q, i=i: robot.fk(q) - P[i],
                    "jac": lambda q: robot.position_jacobian(q),
                }
            ],
            method="SLSQP",
            options={"ftol": 1e-14, "maxiter": 200},
        )
        assert sol.success
        np.testing.assert_allclose(res.q[i], sol.x, atol=1e-6)
        # KKT: the joint step lies in the row space of J (no null-space motion)
        J = robot.position_jacobian(res.q[i])
        d = res.q[i] - qp
        N_proj = np.eye(robot.dof) - np.linalg.pinv(J) @ J
        assert np.linalg.norm(N_proj @ d) <= 1e-8 * max(np.linalg.norm(d), 1e-12) + 1e-12


def test_redundant_dof_moves_less_than_alternatives(robots):
    """Between two samples, the tracked step is shorter than other exact IK solutions."""
    robot = robots["wam4"]
    P, t = sinusoid(robot, 50)
    res = track_path(robot, P, t)
    rng = np.random.default_rng(5)
    i = 20
    base = np.linalg.norm(res.q[i] - res.q[i - 1])
    # other solutions: same target, different redundancy (start from perturbed anchors)
    for _ in range(5):
        q_alt_start = res.q[i - 1] + rng.normal(0, 0.05, robot.dof)
        alt = track_path(robot, P[i : i + 1], [0.0], q0=np.clip(q_alt_start, -2, 2))
        assert alt.success
        assert np.linalg.norm(alt.q[0] - res.q[i - 1]) >= base - 1e-9


def test_joint_limits_are_never_violated_and_used(tmp_path, robots):
    """With J3 limited to ±0.05 rad the tracker holds J3 at the limit and still meets the path."""
    wam = robots["wam4"]
    text = WAM4_URDF.read_text().replace('lower="-2.8" upper="2.8"', 'lower="-0.05" upper="0.05"')
    path = tmp_path / "tight.urdf"
    path.write_text(text)
    tight = RobotModel(path, "tool", q_home=wam.q_home)
    P, t = sinusoid(wam)
    free = track_path(wam, P, t)
    assert np.abs(free.q[:, 2]).max() > 0.08  # the unconstrained solution needs J3 > 0.05
    res = track_path(tight, P, t)
    assert res.success and res.max_error < 1e-6
    assert np.all(res.q >= tight.lower) and np.all(res.q <= tight.upper)
    assert res.at_limit[:, 2].any() and not res.at_limit[:, [0, 1, 3]].any()
    assert np.all(np.abs(res.q[res.at_limit[:, 2], 2]) == 0.05)
    assert np.abs(np.diff(res.q, axis=0)).max() < 0.02


def test_six_d_pose_tracking(robots):
    for name in ("wam4", "panda", "ur5"):
        robot = robots[name]
        P, t = sinusoid(robot, 200)
        ref = track_path(robot, P, t)
        R = np.stack([robot.fk_pose(q)[:3, :3] for q in ref.q])
        res = track_path(robot, P, t, orientations=R, q0=robot.q_home)
        assert res.success
        assert res.orientation_error is not None and res.orientation_error.max() < 1e-8
        for q, Ri, x in zip(res.q[::20], R[::20], P[::20], strict=True):
            T = robot.fk_pose(q)
            assert np.abs(T[:3, 3] - x).max() < 1e-6
            assert np.abs(T[:3, :3] - Ri).max() < 1e-6


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_tracks_random_smooth_reachable_paths(robots, seed):
    """Paths produced by a smooth random joint motion are reachable; tracking meets them."""
    robot = robots["wam4"]
    rng = np.random.default_rng(seed)
    n = 80
    s = np.linspace(0, 1, n)[:, None]
    amp = rng.uniform(-0.4, 0.4, robot.dof)
    phase = rng.uniform(0, 2 * np.pi, robot.dof)
    Q = robot.q_home + amp * (np.sin(2 * np.pi * s + phase) - np.sin(phase))
    Q = np.clip(Q, robot.lower, robot.upper)
    P = robot.fk_positions(Q)
    res = track_path(robot, P, np.linspace(0, 2, n))
    assert res.success
    assert res.max_error < 1e-6
    assert np.all(res.q >= robot.lower) and np.all(res.q <= robot.upper)


# --- bad input -----------------------------------------------------------------------------


def test_bad_path_and_times(robots):
    robot = robots["wam4"]
    P, t = sinusoid(robot, 20)
    bad = P.copy()
    bad[7, 1] = np.nan
    with pytest.raises(NonFiniteError, match=r"path\[7\]"):
        track_path(robot, bad, t)
    with pytest.raises(ShapeError, match="path"):
        track_path(robot, P[:, :2], t)
    with pytest.raises(ShapeError, match="path"):
        track_path(robot, P.ravel(), t)
    with pytest.raises(ShapeError, match="times"):
        track_path(robot, P, t[:-1])
    t_bad = t.copy()
    t_bad[5] = t_bad[4]
    with pytest.raises(InputError, match=r"times\[5\].*strictly increasing"):
        track_path(robot, P, t_bad)
    with pytest.raises(NonFiniteError, match="times"):
        track_path(robot, P, np.where(np.arange(20) == 3, np.inf, t))


def test_bad_q0_orientations_and_options(robots):
    robot = robots["wam4"]
    P, t = sinusoid(robot, 20)
    with pytest.raises(JointLimitError, match="q0"):
        track_path(robot, P, t, q0=[0.0, 0.0, 0.0, 3.5])
    with pytest.raises(ShapeError, match="q0"):
        track_path(robot, P, t, q0=[0.0, 0.0])
    with pytest.raises(ShapeError, match="orientations"):
        track_path(robot, P, t, orientations=np.zeros((20, 3)))
    with pytest.raises(InputError, match="orientations"):
        track_path(robot, P, t, orientations=np.zeros((20, 3, 3)))
    with pytest.raises(InputError, match="tolerance"):
        IKOptions(tolerance=-1.0)
    with pytest.raises(InputError, match="max_iterations"):
        IKOptions(max_iterations=0)
    with pytest.raises(InputError, match="damping"):
        IKOptions(damping=float("nan"))
    with pytest.raises(InputError, match="restarts"):
        IKOptions(restarts=-1)
    with pytest.raises(InputError, match="raise_on_failure"):
        IKOptions(raise_on_failure="yes")
    with pytest.raises(InputError, match="options"):
        track_path(robot, P, t, options={"tolerance": 1e-9})


def test_first_sample_reached_from_far_or_singular_start(robots):
    """From the stretched (singular) zero pose or random starts the first sample is met."""
    rng = np.random.default_rng(6)
    for name in ("wam4", "panda", "ur5"):
        robot = robots[name]
        P, t = sinusoid(robot, 5)
        lo, hi = np.maximum(robot.lower, -np.pi), np.minimum(robot.upper, np.pi)
        starts = [np.clip(np.zeros(robot.dof), robot.lower, robot.upper)]
        starts += list(rng.uniform(lo, hi, size=(8, robot.dof)))
        for q0 in starts:
            res = track_path(robot, P[:1], t[:1], q0=q0)
            assert res.success, (name, q0, res.failures)
            assert np.linalg.norm(robot.fk(res.q[0]) - P[0]) < 1e-6
            assert np.all(res.q >= robot.lower) and np.all(res.q <= robot.upper)
    # deterministic: the same call gives the same answer
    wam = robots["wam4"]
    P, t = sinusoid(wam, 5)
    a = track_path(wam, P, t, q0=[1.9, 0.17, -1.12, 0.79])
    b = track_path(wam, P, t, q0=[1.9, 0.17, -1.12, 0.79])
    np.testing.assert_array_equal(a.q, b.q)


def test_six_d_first_sample_from_far_starts(robots):
    rng = np.random.default_rng(7)
    for name in ("panda", "ur5"):
        robot = robots[name]
        x = robot.fk(robot.q_home)[None]
        R = robot.fk_pose(robot.q_home)[:3, :3][None]
        lo, hi = np.maximum(robot.lower, -np.pi), np.minimum(robot.upper, np.pi)
        for q0 in rng.uniform(lo, hi, size=(4, robot.dof)):
            res = track_path(robot, x, [0.0], q0=q0, orientations=R)
            assert res.success and res.converged.all()
            T = robot.fk_pose(res.q[0])
            assert np.abs(T[:3, 3] - x[0]).max() < 1e-6
            assert np.abs(T[:3, :3] - R[0]).max() < 1e-6
