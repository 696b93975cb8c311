"""The robot a result was computed with, rebuilt for display (kinematics + visual meshes)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pinocchio as pin

from wamopt.errors import WamoptError
from wamopt.robot import EXAMPLE_ROBOTS, WAM4_URDF, RobotModel, example_robot_data_dir
from wamopt.viz.loader import ResultData, ResultFormatError

__all__ = ["DisplayRobot", "display_robot"]


@dataclass(frozen=True)
class DisplayRobot:
    """A :class:`~wamopt.robot.RobotModel` plus the URDF's visual geometry for meshcat."""

    robot: RobotModel
    visual_model: pin.GeometryModel


def _resolve_urdf(data: ResultData) -> Path:
    """The URDF path of the result: absolute, or relative to the working directory (as
    ``wamopt run`` writes it), else relative to the result file's folder or one above it."""
    p = data.urdf
    if p.is_absolute() or p.is_file():
        return p
    for base in list(Path(data.source).resolve().parents)[:4]:
        if (base / p).is_file():
            return base / p
    return p


def display_robot(data: ResultData) -> DisplayRobot:
    """Rebuild the result's robot: ``robot`` name (``wam4`` or an example-robot-data arm, with
    the same locked joints as in the run) or else the URDF file plus ``ee_frame``.

    Raises
    ------
    ResultFormatError
        The URDF cannot be loaded, or its joint count differs from the trajectories'.
    """
    name = data.robot
    try:
        if name in EXAMPLE_ROBOTS:
            robot = RobotModel.from_example_robot_data(name, ee_frame=data.ee_frame)
            dirs = [str(example_robot_data_dir())]
        elif name == "wam4" or (data.urdf.name == WAM4_URDF.name and not data.urdf.is_file()):
            # The shipped arm: use this installation's copy (result dirs can move machines).
            robot = RobotModel(WAM4_URDF, data.ee_frame, name="wam4")
            dirs = [str(WAM4_URDF.parent)]
        else:
            urdf = _resolve_urdf(data)
            robot = RobotModel(urdf, data.ee_frame)
            dirs = [str(urdf.parent)]
    except WamoptError as exc:
        raise ResultFormatError(
            f"{data.source}: urdf", "a loadable robot", str(data.urdf), detail=str(exc)
        ) from None
    if robot.dof != data.dof:
        raise ResultFormatError(
            f"{data.source}: q_optimized",
            f"{robot.dof} joint columns for robot {robot.name}",
            f"{data.dof}",
        )
    urdf = Path(robot.urdf_path)
    try:
        visual = pin.buildGeomFromUrdf(
            robot.model, str(urdf), pin.GeometryType.VISUAL, package_dirs=dirs
        )
    except (RuntimeError, ValueError, OSError) as exc:
        raise ResultFormatError(
            f"{data.source}: urdf",
            "a URDF with loadable visual geometry",
            str(urdf),
            detail=str(exc),
        ) from None
    return DisplayRobot(robot, visual)
