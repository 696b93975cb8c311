"""wamopt — multiresolution Laplacian trajectory replanning for robot arms.

The pipeline, one sub-package per stage:

1. :mod:`wamopt.deformation` — the paper's lower level: Laplacian trajectory editing,
   ARAP, the multiresolution method (§3) and its exact Jacobian;
2. :mod:`wamopt.robot` — URDF arms, damped IK tracking, collision checks, the
   joint-velocity cost (Eq. 19) and its path sensitivities;
3. :mod:`wamopt.optimize` — the upper level (§4.2): the support points moved to minimise
   c_τ under the E′ limit and the safety margin;
4. :mod:`wamopt.scenario` — scenario files and the ``wamopt run`` runner;
5. :mod:`wamopt.sweep` — parameter sweeps and the paper's figures;
6. :mod:`wamopt.viz` — the meshcat viewer, static pages and screenshots.

The ``wamopt`` command is :mod:`wamopt.cli`. Every error derives from
:class:`WamoptError` (:mod:`wamopt.errors`).
"""

import ast as _ast
import importlib.util as _util

from wamopt import errors as _errors
from wamopt.errors import *  # noqa: F403 - the error hierarchy is part of the top-level API


def _public_names(package: str) -> list[str]:
    """``package.__all__``, read from its ``__init__.py`` without importing it (importing
    the deformation package loads numba; its ``__all__`` is a literal list)."""
    spec = _util.find_spec(package)
    assert spec is not None and spec.origin is not None
    with open(spec.origin, encoding="utf-8") as fh:
        tree = _ast.parse(fh.read(), spec.origin)
    for node in tree.body:
        if isinstance(node, _ast.Assign) and any(
            isinstance(t, _ast.Name) and t.id == "__all__" for t in node.targets
        ):
            return list(_ast.literal_eval(node.value))
    raise ImportError(f"{package} has no literal __all__")  # pragma: no cover


# The stages load on first use (PEP 562): `import wamopt` and the `wamopt` command's start
# stay light (no numba, Pinocchio or python-fcl until a function needs them), and the
# deformation core never pulls in robot or collision libraries.
_LAZY = {
    **dict.fromkeys(_public_names("wamopt.deformation"), "wamopt.deformation"),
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


__all__ = sorted([*_errors.__all__, *_LAZY])
__version__ = "0.1.0"
