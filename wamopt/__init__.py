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
    InputError,
    NonFiniteError,
    ShapeError,
    SolverError,
    UnknownNameError,
    WamoptError,
)

__all__ = [
    "ArapOptions",
    "ConstraintConflictError",
    "Deformer",
    "InputError",
    "LteOptions",
    "MultiresOptions",
    "NonFiniteError",
    "ShapeError",
    "SolverError",
    "UnknownNameError",
    "WamoptError",
    "arap",
    "downsample",
    "laplacian",
    "laplacian_coordinates",
    "lte",
    "multires",
    "similarity",
]
__version__ = "0.1.0"
