"""wamopt — multiresolution Laplacian trajectory replanning for robot arms.

The pipeline, one sub-package per stage: :mod:`wamopt.deformation` (the paper's lower
level: Laplacian trajectory editing, ARAP, the multiresolution method) →
:mod:`wamopt.robot` (URDF arms, damped IK tracking, collision checks, joint-velocity cost).
"""

from wamopt.deformation import (
    ArapOptions,
    Deformer,
    LteOptions,
    MultiresOptions,
    arap,
    downsample,
    laplacian,
    laplacian_coordinates,
    lte,
    multires,
    similarity,
)
from wamopt.errors import (
    ConstraintConflictError,
    FrameNotFoundError,
    InputError,
    JointLimitError,
    NonFiniteError,
    RobotError,
    ShapeError,
    SolverError,
    UnknownNameError,
    UnreachableError,
    UrdfError,
    WamoptError,
)

# The robot layer (Pinocchio, python-fcl) loads on first use, so that the deformation
# core — and `import wamopt` — never pulls in robot or collision libraries.
_ROBOT_EXPORTS = frozenset(
    {
        "CollisionChecker",
        "DistanceReport",
        "IKOptions",
        "RobotModel",
        "Sphere",
        "TrackingResult",
        "joint_velocity_cost",
        "joint_velocity_cost_path_gradient",
        "path_sensitivity",
        "summed_abs_joint_velocity",
        "track_path",
    }
)


def __getattr__(name: str):
    if name in _ROBOT_EXPORTS:
        import wamopt.robot

        return getattr(wamopt.robot, name)
    raise AttributeError(f"module 'wamopt' has no attribute {name!r}")


__all__ = [
    "ArapOptions",
    "CollisionChecker",
    "ConstraintConflictError",
    "Deformer",
    "DistanceReport",
    "FrameNotFoundError",
    "IKOptions",
    "InputError",
    "JointLimitError",
    "LteOptions",
    "MultiresOptions",
    "NonFiniteError",
    "RobotError",
    "RobotModel",
    "ShapeError",
    "SolverError",
    "Sphere",
    "TrackingResult",
    "UnknownNameError",
    "UnreachableError",
    "UrdfError",
    "WamoptError",
    "arap",
    "downsample",
    "joint_velocity_cost",
    "joint_velocity_cost_path_gradient",
    "laplacian",
    "laplacian_coordinates",
    "lte",
    "multires",
    "path_sensitivity",
    "similarity",
    "summed_abs_joint_velocity",
    "track_path",
]
__version__ = "0.1.0"
