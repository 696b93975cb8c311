"""wamopt — multiresolution Laplacian trajectory replanning for robot arms.

The pipeline, one sub-package per stage: :mod:`wamopt.deformation` (the paper's lower
level: Laplacian trajectory editing, ARAP, the multiresolution method) →
:mod:`wamopt.robot` (URDF arms, damped IK tracking, collision checks, joint-velocity cost).
"""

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

# The stages load on first use (PEP 562): `import wamopt` and the `wamopt` command's start
# stay light (no numba, Pinocchio or python-fcl until a function needs them), and the
# deformation core never pulls in robot or collision libraries.
_LAZY = {
    **dict.fromkeys(
        (
            "ArapOptions",
            "Deformer",
            "LteOptions",
            "MultiresOptions",
            "arap",
            "downsample",
            "laplacian",
            "laplacian_coordinates",
            "lte",
            "multires",
            "similarity",
        ),
        "wamopt.deformation",
    ),
    **dict.fromkeys(
        (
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
        ),
        "wamopt.robot",
    ),
}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value  # later look-ups skip this function
        return value
    raise AttributeError(f"module 'wamopt' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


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
