"""Arm–obstacle signed distances and collision checks (module docstring of
:mod:`wamopt.robot.collision.checker`): :class:`CollisionChecker` and its
:class:`DistanceReport` and the backend dispatch (``checker``), the python-fcl/coal backend
(``fcl_backend``), the compiled backend (``compiled_backend``) with its GJK kernels
(``gjk``), the arm's collision geometry, its placement and bounding capsules
(``geometry``), and the compiled closed-form kernels (``closed_form``)."""

from wamopt.robot.collision.checker import CollisionChecker, DistanceReport
from wamopt.robot.collision.geometry import tool_clearance
from wamopt.robot.obstacles import Sphere

__all__ = ["CollisionChecker", "DistanceReport", "Sphere", "tool_clearance"]
