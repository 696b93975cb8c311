"""The upper level of the paper's §4.2 experiment: gradient descent on the support points.

:class:`Problem` composes the lower level (multiresolution deformation → damped IK → Eq. (19)
cost) with its analytic gradient; :func:`collision_free_start` deforms the demonstrated path
away from the obstacles; :func:`gradient_descent` minimises the cost under the E′ limit.
This package may import :mod:`wamopt.deformation` and :mod:`wamopt.robot`, not vice versa.
"""

from wamopt.optimize.descent import DescentOptions, DescentResult, gradient_descent
from wamopt.optimize.init import collision_free_start, repulsion_field
from wamopt.optimize.problem import Evaluation, Problem, finite_difference_gradient
from wamopt.optimize.quality import (
    QUALITY_FIELDS,
    jerk_integral,
    max_deviation,
    max_turning_deg,
    motion_quality,
    peak_joint_acceleration,
    ripple_index,
)

__all__ = [
    "QUALITY_FIELDS",
    "DescentOptions",
    "DescentResult",
    "Evaluation",
    "Problem",
    "collision_free_start",
    "finite_difference_gradient",
    "gradient_descent",
    "jerk_integral",
    "max_deviation",
    "max_turning_deg",
    "motion_quality",
    "peak_joint_acceleration",
    "repulsion_field",
    "ripple_index",
]
