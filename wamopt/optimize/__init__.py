"""The upper level of the paper's §4.2 experiment: optimisation of the support points.

:class:`Problem` composes the lower level (multiresolution deformation → damped IK → Eq. (19)
cost) with its analytic gradient. Methods by name (:data:`METHODS`): ``"paper"`` —
:func:`collision_free_start` deforms the demonstrated path away from the obstacles and
:func:`gradient_descent` minimises the cost until the E′ breaking criterion;
``"constrained"`` — :func:`minimal_deviation_start` and :func:`constrained_solve`
(min c_τ s.t. E′ ≤ ε and the safety margin; :func:`frontier` for many ε by continuation,
:func:`warm_resolve` after the obstacles moved). :mod:`wamopt.optimize.quality`: motion-quality
figures.
This package may import :mod:`wamopt.deformation` and :mod:`wamopt.robot`, not vice versa.
"""

from wamopt.optimize.constrained import (
    ConstrainedOptions,
    ConstrainedResult,
    constrained_solve,
    frontier,
    minimal_deviation_start,
    warm_resolve,
)
from wamopt.optimize.descent import DescentOptions, DescentResult, gradient_descent
from wamopt.optimize.init import collision_free_start, repulsion_field
from wamopt.optimize.methods import METHODS, Solution
from wamopt.optimize.problem import (
    Evaluation,
    Problem,
    central_differences,
    finite_difference_gradient,
)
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
    "METHODS",
    "QUALITY_FIELDS",
    "ConstrainedOptions",
    "ConstrainedResult",
    "DescentOptions",
    "DescentResult",
    "Evaluation",
    "Problem",
    "Solution",
    "central_differences",
    "collision_free_start",
    "constrained_solve",
    "finite_difference_gradient",
    "frontier",
    "gradient_descent",
    "jerk_integral",
    "max_deviation",
    "max_turning_deg",
    "minimal_deviation_start",
    "motion_quality",
    "peak_joint_acceleration",
    "repulsion_field",
    "ripple_index",
    "warm_resolve",
]
