"""Upper-level methods by name (``optimizer.method``).

Each takes the problem, an options object with the ``[optimizer]`` fields as attributes,
and an optional progress callback, and returns a :class:`Solution`:

* ``"paper"`` — the paper's §4.2 procedure: repulsion start
  (:func:`~wamopt.optimize.collision_free_start`) and steepest descent stopped by the E′
  breaking criterion (:func:`~wamopt.optimize.gradient_descent`);
* ``"constrained"`` — min c_τ subject to E′ ≤ ε, the safety margin at every sample, the
  joint-acceleration limit (``acceleration_factor`` × the demonstration's peak, or
  ``max_joint_acceleration``) and the optional tube, by SLSQP from the collision-free start
  of near-minimal E′ (:mod:`wamopt.optimize.constrained`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from wamopt.errors import InfeasibleError, InputError
from wamopt.optimize.constrained import (
    _E_ROUNDOFF,
    ConstrainedOptions,
    constrained_solve,
    minimal_deviation_start,
)
from wamopt.optimize.descent import DescentOptions, gradient_descent
from wamopt.optimize.init import collision_free_start
from wamopt.optimize.problem import Evaluation, Problem
from wamopt.registry import Registry

__all__ = ["METHODS", "Solution"]


@dataclass
class Solution:
    """The start, the number of initialisation rounds, and the solver's result
    (:class:`~wamopt.optimize.DescentResult` or
    :class:`~wamopt.optimize.ConstrainedResult`: ``evaluation``, ``iterations``,
    ``stop_reason``, ``history``, ``evaluations``), with the time of each phase [s]."""

    start: Evaluation
    rounds: int
    result: Any
    initialisation_s: float
    optimisation_s: float


#: Upper-level methods by name (module docstring).
METHODS: Registry[Callable[..., Solution]] = Registry("optimizer.method")


def _options(cls: type, o: Any) -> Any:
    # the [optimizer] table names every solver option after its options field
    try:
        return cls(**{f.name: getattr(o, f.name) for f in dataclasses.fields(cls)})
    except InputError as exc:  # name the scenario key
        raise InputError("optimizer." + exc.argument, exc.expected, exc.value) from None


@METHODS.register("paper")
def solve_paper(
    problem: Problem, o: Any, progress: Callable[[dict], None] | None = None
) -> Solution:
    """Repulsion start, then the breaking-criterion descent (module docstring)."""
    import time

    t0 = time.perf_counter()
    start, rounds = collision_free_start(problem, clearance=o.init_clearance, rounds=o.init_rounds)
    t1 = time.perf_counter()
    if start.e_prime > o.e_prime_limit:
        raise InfeasibleError(
            "e_prime_limit",
            f"the collision-free start already deviates E' = {start.e_prime:.4g} m^2 from the "
            f"demonstrated path, above optimizer.e_prime_limit = {o.e_prime_limit:g}; raise "
            "the limit",
        )
    result = gradient_descent(problem, start, _options(DescentOptions, o), progress)
    return Solution(start, rounds, result, t1 - t0, time.perf_counter() - t1)


@METHODS.register("constrained")
def solve_constrained(
    problem: Problem, o: Any, progress: Callable[[dict], None] | None = None
) -> Solution:
    """Minimal-deviation start, then SLSQP on the constrained problem (module docstring)."""
    import time

    options = _options(ConstrainedOptions, o)
    t0 = time.perf_counter()
    start = minimal_deviation_start(problem, options)
    t1 = time.perf_counter()
    if start.e_prime > o.e_prime_limit + _E_ROUNDOFF:
        raise InfeasibleError(
            "e_prime_limit",
            f"optimizer.e_prime_limit = {o.e_prime_limit:g} is below the smallest E' found "
            f"for a collision-free path, {start.e_prime:.4g} m^2",
        )
    result = constrained_solve(problem, start, options, progress)
    return Solution(start, 0, result, t1 - t0, time.perf_counter() - t1)
