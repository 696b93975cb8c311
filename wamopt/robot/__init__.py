"""Robot layer: URDF arm models, path tracking by damped IK, joint-velocity cost (Eq. 19),
arm–obstacle signed distances (spheres, boxes, capsules, cylinders,
convex meshes), and path sensitivities for the optimiser.

Typical use::

    from wamopt.robot import RobotModel, track_path, joint_velocity_cost_path_gradient

    robot = RobotModel.wam4()                      # or RobotModel.from_example_robot_data("panda")
    result = track_path(robot, path, times)        # path (n, 3) [m], times (n,) [s]
    result.raise_for_failures()
    cost, grad = joint_velocity_cost_path_gradient(robot, result)   # grad (n, 3)
    checker = CollisionChecker(robot, [Sphere((0.5, 0.1, 0.6), 0.08)])
    checker.is_collision_free(result.q, margin=0.02)

This package does not import :mod:`wamopt.deformation` or meshcat.
"""

from wamopt.robot.collision import CollisionChecker, DistanceReport
from wamopt.robot.cost import (
    joint_velocities,
    joint_velocity_cost,
    joint_velocity_cost_and_gradient,
    summed_abs_joint_velocity,
    velocity_operator,
)
from wamopt.robot.ik import IKOptions, TrackingFailure, TrackingResult, track_path
from wamopt.robot.model import EXAMPLE_ROBOTS, WAM4_URDF, RobotModel, example_robot_data_dir
from wamopt.robot.obstacles import SHAPES, Box, Capsule, Cylinder, Mesh, Obstacle, Sphere
from wamopt.robot.sensitivity import (
    PathSensitivity,
    joint_velocity_cost_path_gradient,
    path_sensitivity,
)

__all__ = [
    "EXAMPLE_ROBOTS",
    "SHAPES",
    "WAM4_URDF",
    "Box",
    "Capsule",
    "CollisionChecker",
    "Cylinder",
    "DistanceReport",
    "IKOptions",
    "Mesh",
    "Obstacle",
    "PathSensitivity",
    "RobotModel",
    "Sphere",
    "TrackingFailure",
    "TrackingResult",
    "example_robot_data_dir",
    "joint_velocities",
    "joint_velocity_cost",
    "joint_velocity_cost_and_gradient",
    "joint_velocity_cost_path_gradient",
    "path_sensitivity",
    "summed_abs_joint_velocity",
    "track_path",
    "velocity_operator",
]
