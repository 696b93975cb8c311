"""RobotModel: URDF loading, WAM4 kinematics against the DH table, compiled kernels."""

from __future__ import annotations

import numpy as np
import pytest

from wamopt.errors import (
    FrameNotFoundError,
    InputError,
    JointLimitError,
    ShapeError,
    UnknownNameError,
    UrdfError,
    WamoptError,
)
from wamopt.robot.model import WAM4_URDF, RobotModel

# Barrett WAM 4-DOF, standard DH (Barrett WAM Arm User's Manual, 4-DOF frames):
# (a, alpha, d) per row; tool d = 0.35.
DH = [
    (0.0, -np.pi / 2, 0.0),
    (0.0, np.pi / 2, 0.0),
    (0.045, -np.pi / 2, 0.55),
    (-0.045, np.pi / 2, 0.0),
]
TOOL_D = 0.35
SHOULDER_HEIGHT = 0.35
LOWER = np.array([-2.6, -2.0, -2.8, -0.9])
UPPER = np.array([2.6, 2.0, 2.8, 3.1])


def dh_transform(a: float, alpha: float, d: float, theta: float) -> np.ndarray:
    """Standard (Spong) DH: Rz(theta) Tz(d) Tx(a) Rx(alpha)."""
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def dh_fk(q: np.ndarray) -> np.ndarray:
    """Tool pose in DH frame 0 (the shoulder)."""
    T = np.eye(4)
    for (a, alpha, d), th in zip(DH, q, strict=True):
        T = T @ dh_transform(a, alpha, d, th)
    return T @ dh_transform(0.0, 0.0, TOOL_D, 0.0)


@pytest.fixture(scope="module")
def wam() -> RobotModel:
    return RobotModel.wam4()


@pytest.fixture(scope="module")
def arms(wam) -> list[RobotModel]:
    return [
        wam,
        RobotModel.from_example_robot_data("panda"),
        RobotModel.from_example_robot_data("ur5"),
    ]


def test_wam4_basic_properties(wam):
    assert wam.dof == 4
    assert wam.ee_frame == "tool"
    np.testing.assert_array_equal(wam.lower, LOWER)
    np.testing.assert_array_equal(wam.upper, UPPER)
    assert {"base_link", "wam_link0", "tool"} <= set(wam.frame_names)
    names = [g.name for g in wam.collision_model.geometryObjects]
    assert len(names) == 2  # upper arm and forearm
    shoulder = wam.frame_pose("wam_link0", np.zeros(4))
    np.testing.assert_allclose(shoulder[:3, 3], [0, 0, SHOULDER_HEIGHT], atol=1e-15)


def test_wam4_fk_matches_dh_table(wam):
    rng = np.random.default_rng(1)
    base_to_shoulder = np.eye(4)
    base_to_shoulder[2, 3] = SHOULDER_HEIGHT
    for _ in range(200):
        q = rng.uniform(LOWER, UPPER)
        T_urdf = wam.fk_pose(q)
        T_dh = base_to_shoulder @ dh_fk(q)
        assert np.abs(T_urdf[:3, 3] - T_dh[:3, 3]).max() < 1e-9
        assert np.abs(T_urdf[:3, :3] - T_dh[:3, :3]).max() < 1e-9
        # the shoulder frame is DH frame 0
        T0 = wam.frame_pose("wam_link0", q)
        rel = np.linalg.solve(T0, T_urdf)
        assert np.abs(rel - dh_fk(q)).max() < 1e-9


def test_wam4_zero_configuration_points_up(wam):
    np.testing.assert_allclose(wam.fk(np.zeros(4)), [0, 0, 1.25], atol=1e-12)


def test_kernels_match_pinocchio(arms):
    rng = np.random.default_rng(2)
    for robot in arms:
        lo = np.maximum(robot.lower, -np.pi)
        hi = np.minimum(robot.upper, np.pi)
        Q = rng.uniform(lo, hi, size=(20, robot.dof))
        P = robot.fk_positions(Q)
        for q, p in zip(Q, P, strict=True):
            np.testing.assert_allclose(p, robot.fk(q), atol=1e-12)
            p2, J, _ = robot.kinematics(q)
            np.testing.assert_allclose(p2, robot.fk(q), atol=1e-12)
            np.testing.assert_allclose(J, robot.jacobian(q), atol=1e-12)


def test_chain_frames_end_effector_pose_matches_pinocchio(arms):
    """The IK's 6-D tracking reads the end-effector rotation of ``chain_frames`` (its scratch
    slot, written last); positions and the joint axes are checked above through fk and J."""
    from wamopt.robot import _kernels as K

    rng = np.random.default_rng(5)
    for robot in arms:
        c = robot.chain
        k = c.Rj.shape[0]
        for q in rng.uniform(np.maximum(robot.lower, -np.pi), np.minimum(robot.upper, np.pi),
                             size=(20, robot.dof)):  # fmt: skip
            R_f = np.full((k + 1, 3, 3), np.nan)  # no entry may be left unwritten
            p_f = np.full((k + 1, 3), np.nan)
            K.chain_frames(q, *c.args, R_f, p_f)
            T = robot.fk_pose(q)
            np.testing.assert_allclose(R_f[k], T[:3, :3], atol=1e-12)
            np.testing.assert_allclose(p_f[k], T[:3, 3], atol=1e-12)
            assert np.isfinite(R_f).all() and np.isfinite(p_f).all()


def test_position_hessian_matches_finite_differences(arms):
    rng = np.random.default_rng(3)
    h = 1e-6
    for robot in arms:
        q = rng.uniform(np.maximum(robot.lower, -np.pi), np.minimum(robot.upper, np.pi))
        _, _, H = robot.kinematics(q)
        for a in range(robot.dof):
            dq = np.zeros(robot.dof)
            dq[a] = h
            fd = (robot.kinematics(q + dq)[1][:3] - robot.kinematics(q - dq)[1][:3]) / (2 * h)
            np.testing.assert_allclose(H[:, :, a], fd, atol=1e-8)
        np.testing.assert_allclose(H, np.swapaxes(H, 1, 2), atol=1e-14)


def test_example_robots_load(arms):
    _, panda, ur5 = arms
    assert panda.dof == 7  # fingers locked
    assert panda.ee_frame == "panda_hand_tcp"
    assert ur5.dof == 6
    assert ur5.ee_frame == "tool0"
    assert len(panda.collision_model.geometryObjects) > 0
    assert len(ur5.collision_model.geometryObjects) > 0


def test_unknown_frame_lists_frames():
    with pytest.raises(FrameNotFoundError) as info:
        RobotModel(WAM4_URDF, "flange")
    msg = str(info.value)
    assert "ee_frame" in msg and "flange" in msg and "'tool'" in msg and "'wam_link3'" in msg
    assert "tool" in info.value.choices
    assert isinstance(info.value, InputError) and isinstance(info.value, WamoptError)


def test_missing_urdf_names_file(tmp_path):
    missing = tmp_path / "nope.urdf"
    with pytest.raises(UrdfError, match=r"nope\.urdf"):
        RobotModel(missing, "tool")


def test_broken_urdf_is_reported(tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'>")
    with pytest.raises(UrdfError, match=r"bad\.urdf"):
        RobotModel(bad, "a")


def test_unparsable_collision_is_reported(tmp_path):
    # urdfdom has no <capsule>; Pinocchio would silently drop the element
    text = WAM4_URDF.read_text().replace(
        '<cylinder radius="0.05" length="0.40"/>', '<capsule radius="0.05" length="0.40"/>'
    )
    path = tmp_path / "capsule.urdf"
    path.write_text(text)
    with pytest.raises(UrdfError, match="collision"):
        RobotModel(path, "tool")


def test_unknown_example_robot():
    with pytest.raises(UnknownNameError, match="panda"):
        RobotModel.from_example_robot_data("hal9000")


def test_bad_configurations(wam):
    with pytest.raises(ShapeError, match="q"):
        wam.fk(np.zeros(3))
    with pytest.raises(InputError, match="q"):
        wam.fk([0.0, np.nan, 0.0, 0.0])
    with pytest.raises(JointLimitError, match="wam_j4"):
        wam.check_configuration([0.0, 0.0, 0.0, -1.0])
    with pytest.raises(ShapeError, match="Q"):
        wam.fk_positions(np.zeros((5, 3)))


def test_pinocchio_jacobian_matches_finite_differences(arms):
    rng = np.random.default_rng(4)
    h = 1e-7
    for robot in arms:
        q = rng.uniform(np.maximum(robot.lower, -np.pi), np.minimum(robot.upper, np.pi))
        fd = np.column_stack(
            [(robot.fk(q + h * e) - robot.fk(q - h * e)) / (2 * h) for e in np.eye(robot.dof)]
        )
        np.testing.assert_allclose(robot.position_jacobian(q), fd, atol=1e-8)


def test_wam4_urdf_is_self_contained_and_documented():
    text = WAM4_URDF.read_text()
    assert "<mesh" not in text  # cylinders and spheres only
    assert text.count("<visual>") >= 6
    assert text.count("<collision>") == 2
    assert "Tool length: 0.35 m" in text and "Frame conventions" in text
