"""Robot models: a URDF loaded through Pinocchio plus one end-effector frame.

:class:`RobotModel` is the single object the rest of the robot layer works with. It holds
the Pinocchio kinematic and collision models and a compact description of the serial chain
from the world to the end-effector frame, which the compiled kernels in
:mod:`wamopt.robot._kernels` use for fast per-sample kinematics.

Units: joint positions [rad] (revolute) or [m] (prismatic); Cartesian positions [m].
"""

from __future__ import annotations

import os
import sys
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from wamopt._validate import as_vector
from wamopt.errors import (
    FrameNotFoundError,
    JointLimitError,
    ShapeError,
    UnknownNameError,
    UrdfError,
)
from wamopt.robot import _kernels as K

__all__ = ["EXAMPLE_ROBOTS", "WAM4_URDF", "RobotModel", "example_robot_data_dir"]


def _shipped_urdf(name: str) -> Path:
    """A URDF of ``robots/``: in the source tree (editable install) or, for a regular install,
    where ``pyproject.toml``'s data-files put it (``<prefix>/share/wamopt/robots``)."""
    candidates = [
        Path(__file__).resolve().parents[2] / "robots" / name,
        Path(sys.prefix) / "share" / "wamopt" / "robots" / name,
    ]
    return next((c for c in candidates if c.is_file()), candidates[0])


#: The WAM-like 4-DOF arm shipped with wamopt (``robots/wam4.urdf`` in the repository).
WAM4_URDF = _shipped_urdf("wam4.urdf")

#: Arms of example-robot-data that :meth:`RobotModel.from_example_robot_data` knows:
#: name -> (URDF path below ``robots/``, end-effector frame, joints locked, home pose).
EXAMPLE_ROBOTS: dict[str, tuple[str, str, tuple[str, ...], tuple[float, ...]]] = {
    "panda": (
        "panda_description/urdf/panda.urdf",
        "panda_hand_tcp",
        ("panda_finger_joint1", "panda_finger_joint2"),  # the gripper does not move the TCP
        (0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785),
    ),
    "ur3": ("ur_description/urdf/ur3_robot.urdf", "tool0", (), (0.0, -1.2, 1.5, -1.9, -1.57, 0.0)),
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "tool0", (), (0.0, -1.2, 1.5, -1.9, -1.57, 0.0)),
    "ur10": (
        "ur_description/urdf/ur10_robot.urdf",
        "tool0",
        (),
        (0.0, -1.2, 1.5, -1.9, -1.57, 0.0),
    ),
}

_JOINT_KINDS = {
    "JointModelRX": (K.REVOLUTE, (1.0, 0.0, 0.0)),
    "JointModelRY": (K.REVOLUTE, (0.0, 1.0, 0.0)),
    "JointModelRZ": (K.REVOLUTE, (0.0, 0.0, 1.0)),
    "JointModelPX": (K.PRISMATIC, (1.0, 0.0, 0.0)),
    "JointModelPY": (K.PRISMATIC, (0.0, 1.0, 0.0)),
    "JointModelPZ": (K.PRISMATIC, (0.0, 0.0, 1.0)),
    "JointModelRevoluteUnaligned": (K.REVOLUTE, None),
    "JointModelPrismaticUnaligned": (K.PRISMATIC, None),
}


def example_robot_data_dir() -> Path:
    """The ``share`` directory holding ``example-robot-data/robots`` (cmeel wheel layout).

    The example-robot-data wheel ships URDFs only (no Python loader); they lie under
    ``site-packages/cmeel.prefix/share/example-robot-data/robots/``.
    """
    candidates = [Path(pin.__file__).resolve().parents[4] / "share"]
    for entry in sys.path:
        if entry:
            candidates.append(Path(entry) / "cmeel.prefix" / "share")
    candidates.append(Path(sys.prefix) / "share")
    for c in candidates:
        if (c / "example-robot-data" / "robots").is_dir():
            return c
    raise UrdfError(
        "example-robot-data",
        "the example-robot-data package (pip install example-robot-data)",
        detail="looked in " + ", ".join(str(c) for c in candidates[:3]),
    )


@dataclass(frozen=True)
class Chain:
    """The serial chain from the world to the end-effector frame, as kernel arrays.

    ``Rj (k, 3, 3)``, ``pj (k, 3)`` [m]: placement of each chain joint in its parent;
    ``axis (k, 3)``: unit axis; ``kind (k,)``: 0 revolute / 1 prismatic; ``qi (k,)``: index in
    ``q``; ``Re (3, 3)``, ``pe (3,)`` [m]: end-effector frame in the last chain joint;
    ``joint_ids (k,)``: Pinocchio joint ids of the chain.
    """

    Rj: np.ndarray
    pj: np.ndarray
    axis: np.ndarray
    kind: np.ndarray
    qi: np.ndarray
    Re: np.ndarray
    pe: np.ndarray
    joint_ids: tuple[int, ...]

    @property
    def args(self) -> tuple[np.ndarray, ...]:
        """Arguments ``(Rj, pj, axis, kind, qi, Re, pe)`` for the kernels."""
        return (self.Rj, self.pj, self.axis, self.kind, self.qi, self.Re, self.pe)


class RobotModel:
    """A robot arm: Pinocchio model, collision geometry and an end-effector frame.

    Parameters
    ----------
    urdf_path : str or Path
        URDF file. Meshes referenced as ``package://`` are looked up in ``package_dirs``.
    ee_frame : str
        Name of the end-effector frame (a link or fixed-joint frame of the URDF).
    package_dirs : sequence of str, optional
        Directories for ``package://`` mesh URIs (default: the URDF's directory).
    locked_joints : sequence of str, optional
        Joints removed from the model (fixed at ``0``, e.g. a gripper's fingers).
    q_home : array_like, shape (dof,), optional
        A default start configuration; defaults to the middle of the joint limits (0 for
        joints whose range is 2π or more or unlimited).
    name : str, optional
        Display name (default: the URDF's robot name).

    Raises
    ------
    UrdfError
        Missing or unparsable file, unparsable collision geometry, unsupported joint type.
    FrameNotFoundError
        ``ee_frame`` is not a frame of the model; the message lists the frames that exist.

    Notes
    -----
    Only models whose joints on the end-effector chain are 1-DOF revolute or prismatic
    (``nq == nv``) are supported; that covers serial arms such as the WAM, Panda and UR.
    """

    def __init__(
        self,
        urdf_path: str | os.PathLike[str],
        ee_frame: str,
        *,
        package_dirs: Sequence[str | os.PathLike[str]] | None = None,
        locked_joints: Sequence[str] = (),
        q_home: Any = None,
        name: str | None = None,
    ) -> None:
        path = Path(urdf_path)
        if not path.is_file():
            raise UrdfError("urdf_path", "an existing URDF file", str(path), detail="not found")
        dirs = [str(d) for d in (package_dirs or [path.parent])]
        n_collision = _count_collision_elements(path)  # also: not XML fails here, quietly
        with _CapturedStderr() as log:
            try:
                model = pin.buildModelFromUrdf(str(path))
                geom = pin.buildGeomFromUrdf(
                    model, str(path), pin.GeometryType.COLLISION, package_dirs=dirs
                )
            except (RuntimeError, ValueError, OSError) as exc:
                failure = str(exc)
            else:
                failure = None
        if failure is not None:
            urdfdom = [ln.strip() for ln in log.text.splitlines() if ln.startswith("Error:")]
            detail = urdfdom[0].removeprefix("Error:").strip() if urdfdom else failure
            raise UrdfError("urdf_path", "a parsable URDF file", str(path), detail=detail)
        if len(geom.geometryObjects) != n_collision:
            # Pinocchio/urdfdom skip unparsable <collision> elements with only a log message.
            raise UrdfError(
                "urdf_path",
                "collision elements Pinocchio can parse (box, cylinder, sphere, mesh)",
                str(path),
                detail=f"{n_collision} <collision> elements, {len(geom.geometryObjects)} loaded",
            )
        if locked_joints:
            ids = []
            for jn in locked_joints:
                if not model.existJointName(jn):
                    raise UnknownNameError("locked_joints", jn, list(model.names)[1:])
                ids.append(model.getJointId(jn))
            model, geom = pin.buildReducedModel(model, geom, ids, pin.neutral(model))
        if model.nq != model.nv:
            raise UrdfError(
                "urdf_path",
                "a model with only 1-DOF revolute/prismatic joints (nq == nv)",
                str(path),
                detail=f"nq = {model.nq}, nv = {model.nv}",
            )
        frame_names = [f.name for f in model.frames]
        if not isinstance(ee_frame, str) or not model.existFrame(ee_frame):
            raise FrameNotFoundError("ee_frame", ee_frame, frame_names)
        self._model = model
        self._data = model.createData()
        self._collision_model = geom
        self._urdf_path = path
        self._ee_frame = ee_frame
        self._frame_id = model.getFrameId(ee_frame)
        self._name = name or model.name
        self._lower = np.array(model.lowerPositionLimit, dtype=np.float64)
        self._upper = np.array(model.upperPositionLimit, dtype=np.float64)
        self._chain = _extract_chain(model, self._frame_id, path)
        self._lower.setflags(write=False)
        self._upper.setflags(write=False)
        if q_home is None:
            home = np.where(
                np.isfinite(self._lower + self._upper) & (self._upper - self._lower < 2 * np.pi),
                0.5 * (self._lower + self._upper),
                0.0,
            )
        else:
            home = self.check_configuration(q_home, "q_home")
        home.setflags(write=False)
        self._q_home = home

    # --- constructors -----------------------------------------------------------------------

    @classmethod
    def wam4(cls) -> RobotModel:
        """The WAM-like 4-DOF arm of ``robots/wam4.urdf`` with end-effector frame ``tool``.

        Home pose ``(0, 0.6, 0, 1.8)``: elbow bent, tool in front of and above the shoulder.
        """
        return cls(WAM4_URDF, "tool", q_home=(0.0, 0.6, 0.0, 1.8), name="wam4")

    @classmethod
    def from_example_robot_data(cls, name: str, *, ee_frame: str | None = None) -> RobotModel:
        """An arm shipped by example-robot-data: one of :data:`EXAMPLE_ROBOTS` (``"panda"``,
        ``"ur3"``, ``"ur5"``, ``"ur10"``). The Panda's finger joints are locked (7 DOF)."""
        if name not in EXAMPLE_ROBOTS:
            raise UnknownNameError("name", name, EXAMPLE_ROBOTS)
        rel, frame, locked, home = EXAMPLE_ROBOTS[name]
        share = example_robot_data_dir()
        path = share / "example-robot-data" / "robots" / rel
        return cls(
            path,
            ee_frame or frame,
            package_dirs=[share],
            locked_joints=locked,
            q_home=home,
            name=name,
        )

    # --- properties ---------------------------------------------------------------------------

    @property
    def name(self) -> str:
        return self._name

    @property
    def urdf_path(self) -> Path:
        return self._urdf_path

    @property
    def ee_frame(self) -> str:
        """Name of the end-effector frame."""
        return self._ee_frame

    @property
    def dof(self) -> int:
        """Number of joints (length of a configuration ``q``)."""
        return int(self._model.nv)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(self._model.names[j] for j in range(1, self._model.njoints))

    @property
    def frame_names(self) -> tuple[str, ...]:
        return tuple(f.name for f in self._model.frames)

    @property
    def lower(self) -> np.ndarray:
        """Lower joint limits, ``array, shape (dof,)``, [rad] or [m] (read-only)."""
        return self._lower

    @property
    def upper(self) -> np.ndarray:
        """Upper joint limits, ``array, shape (dof,)``, [rad] or [m] (read-only)."""
        return self._upper

    @property
    def q_home(self) -> np.ndarray:
        """Default start configuration, ``array, shape (dof,)`` (read-only)."""
        return self._q_home

    @property
    def model(self) -> pin.Model:
        """The Pinocchio kinematic model."""
        return self._model

    @property
    def collision_model(self) -> pin.GeometryModel:
        """The Pinocchio collision geometry model (from the URDF's collision elements)."""
        return self._collision_model

    @property
    def chain(self) -> Chain:
        """The world-to-end-effector serial chain used by the compiled kernels."""
        return self._chain

    def __repr__(self) -> str:
        return f"RobotModel({self._name!r}, dof={self.dof}, ee_frame={self._ee_frame!r})"

    # --- checks -------------------------------------------------------------------------------

    def check_configuration(self, q: Any, argument: str = "q") -> np.ndarray:
        """Validate ``q``: ``array, shape (dof,)``, finite, within the joint limits."""
        q = as_vector(q, argument, self.dof)
        bad = np.flatnonzero((q < self._lower) | (q > self._upper))
        if bad.size:
            j = int(bad[0])
            raise JointLimitError(
                argument,
                f"{self.joint_names[j]} within [{self._lower[j]:g}, {self._upper[j]:g}]",
                float(q[j]),
                index=j,
            )
        return q

    def check_trajectory(self, Q: Any, argument: str = "Q") -> np.ndarray:
        """Validate a joint trajectory, ``array, shape (n, dof)``, finite (limits not checked)."""
        from wamopt._validate import as_points

        Q = as_points(Q, argument, min_points=1)
        if Q.shape[1] != self.dof:
            raise ShapeError(argument, f"an array of shape (n, {self.dof})", f"shape {Q.shape}")
        return Q

    # --- kinematics (Pinocchio: the reference implementation) ----------------------------------

    def fk_pose(self, q: Any) -> np.ndarray:
        """End-effector pose in the world, ``array, shape (4, 4)`` (homogeneous, [m])."""
        q = as_vector(q, "q", self.dof)
        pin.framesForwardKinematics(self._model, self._data, q)
        return np.array(self._data.oMf[self._frame_id].homogeneous)

    def fk(self, q: Any) -> np.ndarray:
        """End-effector position in the world, ``array, shape (3,)``, [m]."""
        return self.fk_pose(q)[:3, 3].copy()

    def frame_pose(self, frame: str, q: Any) -> np.ndarray:
        """Pose of any named frame in the world, ``array, shape (4, 4)``."""
        if not self._model.existFrame(frame):
            raise FrameNotFoundError("frame", frame, self.frame_names)
        q = as_vector(q, "q", self.dof)
        pin.framesForwardKinematics(self._model, self._data, q)
        return np.array(self._data.oMf[self._model.getFrameId(frame)].homogeneous)

    def jacobian(self, q: Any) -> np.ndarray:
        """End-effector frame Jacobian, ``array, shape (6, dof)``, LOCAL_WORLD_ALIGNED.

        Rows 0..2: linear velocity [m/rad]; rows 3..5: angular velocity [rad/rad].
        """
        q = as_vector(q, "q", self.dof)
        return np.array(
            pin.computeFrameJacobian(
                self._model, self._data, q, self._frame_id, pin.LOCAL_WORLD_ALIGNED
            )
        )

    def position_jacobian(self, q: Any) -> np.ndarray:
        """``∂fk/∂q``, ``array, shape (3, dof)``, [m/rad]."""
        return self.jacobian(q)[:3].copy()

    # --- kinematics (compiled chain kernels: fast, batched) -------------------------------------

    def fk_positions(self, Q: Any) -> np.ndarray:
        """End-effector positions for a joint trajectory, ``(n, dof) -> (n, 3)`` [m]."""
        Q = self.check_trajectory(Q)
        out = np.empty((Q.shape[0], 3))
        K.batch_positions(Q, *self._chain.args, out)
        return out

    def kinematics(self, q: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position ``(3,)``, frame Jacobian ``(6, dof)`` and position Hessian ``(3, dof, dof)``
        at ``q`` from the compiled chain kernels (``H[k, a, b] = ∂²fk_k/∂q_a∂q_b``)."""
        q = as_vector(q, "q", self.dof)
        return self._kinematics(q)

    def _kinematics(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        c = self._chain
        k = c.Rj.shape[0]
        R_f = np.empty((k + 1, 3, 3))
        p_f = np.empty((k + 1, 3))
        K.chain_frames(q, *c.args, R_f, p_f)
        J = np.empty((6, self.dof))
        K.chain_jacobian(R_f, p_f, c.axis, c.kind, c.qi, J)
        H = np.empty((3, self.dof, self.dof))
        K.chain_position_hessian(R_f, p_f, c.axis, c.kind, c.qi, J, H)
        return p_f[k].copy(), J, H


class _CapturedStderr:
    """Redirect file descriptor 2 into a temporary file while the block runs: urdfdom (C++,
    inside Pinocchio) reports parse errors there directly, past Python's ``sys.stderr``.
    Afterwards :attr:`text` holds what was written. (Process-wide: another thread's stderr
    output in the meantime is captured too.)"""

    text = ""

    def __enter__(self) -> _CapturedStderr:
        sys.stderr.flush()
        self._file = tempfile.TemporaryFile()
        self._saved = os.dup(2)
        os.dup2(self._file.fileno(), 2)
        return self

    def __exit__(self, *exc: object) -> None:
        os.dup2(self._saved, 2)
        os.close(self._saved)
        with self._file:
            self._file.seek(0)
            self.text = self._file.read().decode("utf-8", "replace")


def _count_collision_elements(path: Path) -> int:
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise UrdfError("urdf_path", "a well-formed XML file", str(path), detail=str(exc)) from None
    return sum(len(link.findall("collision")) for link in root.iter("link"))


def _extract_chain(model: pin.Model, frame_id: int, path: Path) -> Chain:
    """The chain of joints supporting ``frame_id``, in the kernels' array format."""
    frame = model.frames[frame_id]
    support = [int(j) for j in model.supports[frame.parentJoint]][1:]  # drop the universe
    Rj, pj, axis, kind, qi = [], [], [], [], []
    for jid in support:
        joint = model.joints[jid]
        short = joint.shortname()
        if short not in _JOINT_KINDS:
            raise UrdfError(
                "urdf_path",
                "revolute or prismatic joints on the end-effector chain",
                str(path),
                detail=f"joint {model.names[jid]!r} is {short}",
            )
        kd, ax = _JOINT_KINDS[short]
        if ax is None:
            ax = np.asarray(joint.extract().axis, dtype=np.float64)
        M = model.jointPlacements[jid]
        Rj.append(np.array(M.rotation))
        pj.append(np.array(M.translation))
        axis.append(np.asarray(ax, dtype=np.float64) / np.linalg.norm(ax))
        kind.append(kd)
        qi.append(joint.idx_q)
    k = len(support)
    return Chain(
        Rj=np.ascontiguousarray(np.array(Rj).reshape(k, 3, 3)),
        pj=np.ascontiguousarray(np.array(pj).reshape(k, 3)),
        axis=np.ascontiguousarray(np.array(axis).reshape(k, 3)),
        kind=np.array(kind, dtype=np.int64),
        qi=np.array(qi, dtype=np.int64),
        Re=np.ascontiguousarray(np.array(frame.placement.rotation)),
        pe=np.ascontiguousarray(np.array(frame.placement.translation)),
        joint_ids=tuple(support),
    )
