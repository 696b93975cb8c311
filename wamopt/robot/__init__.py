"""Robot layer: URDF models, path tracking by damped IK, joint-velocity cost, collisions."""

from wamopt.robot.model import RobotModel

__all__ = ["RobotModel"]
