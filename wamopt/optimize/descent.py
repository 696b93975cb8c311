"""The upper level: gradient descent on the free support points (§4.2).

Step rule (deterministic): a trial moves the free support points to ``Y − α g`` with
``α = s / max_k ‖g_k‖`` — the support point with the largest gradient moves by ``s``
metres. The first trial of an iteration uses the Barzilai–Borwein length
``α_BB = ΔYᵀΔY / ΔYᵀΔg`` of the last accepted step (if ``ΔYᵀΔg > 0``; else the previous
``s`` times ``growth``), capped at ``max_move`` metres for the largest move. A trial is
accepted if

* the IK tracks the path (every sample, to stationarity),
* the arm keeps more than the safety margin from every ball (in-loop checker), and
* the Armijo condition ``f(Y − α g) ≤ f(Y) − c α ‖g‖²`` holds;

otherwise ``s`` shrinks by ``shrink`` and the trial repeats.

Stopping: the paper's breaking criterion — if the accepted point has ``E′ > e_prime_limit``
(Eq. 8 on the support points), the step is shortened by bisection to the boundary
``E′ = limit`` (and further, if needed, until feasible with a lower cost) and the descent
ends there; also the iteration cap, a relative decrease below ``tolerance``, or ``s`` below
``min_step``. Every iterate is feasible. The line search never looks at the limit, so for a
larger E′ limit the sequence of iterates is the same up to the iteration where the smaller
limit stopped it; from there the larger limit takes the full step (or a longer part of it)
and continues to descend.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from wamopt.optimize.problem import Evaluation, Problem

__all__ = ["DescentOptions", "DescentResult", "gradient_descent"]


@dataclass(frozen=True)
class DescentOptions:
    """See the module docstring; lengths [m], ``e_prime_limit`` [m²]."""

    e_prime_limit: float = 0.01
    max_iterations: int = 200
    step: float = 0.01
    growth: float = 1.5
    shrink: float = 0.5
    armijo: float = 1e-4
    tolerance: float = 1e-6
    min_step: float = 1e-7
    max_move: float = 0.05


@dataclass
class DescentResult:
    """Final evaluation, iterations, why it stopped, and one history row per iteration
    (``iteration, cost, c_tau, e_prime, min_distance, step``)."""

    evaluation: Evaluation
    iterations: int
    stop_reason: str
    history: list[dict] = field(default_factory=list)
    evaluations: int = 0


def _row(it: int, ev: Evaluation, step: float) -> dict:
    return {
        "iteration": it,
        "cost": ev.value,
        "c_tau": ev.c_tau,
        "e_prime": ev.e_prime,
        "min_distance": ev.min_distance,
        "step": step,
    }


def _feasible(problem: Problem, ev: Evaluation) -> bool:
    return ev.ok and ev.min_distance > problem.required_distance


def _to_limit(problem: Problem, Y: np.ndarray, d: np.ndarray, s: float, limit: float) -> float:
    """Largest ``t ∈ [0, s]`` (to 0.1 % of ``s``) with ``E′(Y − t d) ≤ limit``, given
    ``E′(Y) ≤ limit < E′(Y − s d)``."""
    lo, hi = 0.0, s
    while hi - lo > 1e-3 * s:
        mid = 0.5 * (lo + hi)
        if problem.e_prime(Y - mid * d) <= limit:
            lo = mid
        else:
            hi = mid
    return lo


def gradient_descent(
    problem: Problem,
    start: Evaluation,
    options: DescentOptions,
    progress: Callable[[dict], None] | None = None,
) -> DescentResult:
    """Minimise ``c_τ + φ`` over the free support points from a feasible ``start``
    (an :class:`Evaluation` with gradient)."""
    ev = start
    s = options.step
    history = [_row(0, ev, s)]
    if progress:
        progress(history[-1])
    n_eval = 0
    reason = "iteration cap"
    it = 0
    free = problem.free
    while it < options.max_iterations:
        g = ev.grad
        if g is None or not np.any(g):
            reason = "zero gradient"
            break
        slope = float(np.sum(g * g))
        gmax = float(np.linalg.norm(g, axis=1).max())
        accepted = None
        while s >= options.min_step:
            alpha = s / gmax
            trial = problem.evaluate(ev.Y - alpha * g, gradient=False)
            n_eval += 1
            if (
                _feasible(problem, trial)
                and trial.value <= ev.value - options.armijo * alpha * slope
            ):
                accepted = trial
                break
            s *= options.shrink
        if accepted is None:
            reason = "step below min_step"
            break
        crossed = accepted.e_prime > options.e_prime_limit
        if crossed:
            # the breaking criterion: go along the accepted step only up to E' = limit
            t = _to_limit(problem, ev.Y, g / gmax, s, options.e_prime_limit)
            accepted = None
            while t >= options.min_step:
                trial = problem.evaluate(ev.Y - t / gmax * g, gradient=False)
                n_eval += 1
                if _feasible(problem, trial) and trial.value < ev.value:
                    accepted = trial
                    break
                t *= options.shrink
            if accepted is None:
                reason = "E' limit reached"
                break
            s = t
        it += 1
        decrease = ev.value - accepted.value
        prev = ev
        ev = problem.with_gradient(accepted)
        if ev.grad is None:  # pragma: no cover - needs a kinematic singularity on the path
            ev = accepted
            reason = "tracking sensitivity unavailable (singular KKT system)"
            break
        history.append(_row(it, ev, s))
        if progress:
            progress(history[-1])
        if crossed:
            reason = "E' limit reached"
            break
        if decrease <= options.tolerance * abs(ev.value):
            reason = "converged (relative decrease below tolerance)"
            break
        dY = (ev.Y - prev.Y)[free]
        dg = (ev.grad - prev.grad)[free]
        curv = float(np.sum(dY * dg))
        gmax = float(np.linalg.norm(ev.grad, axis=1).max())
        if curv > 0.0:
            s = float(np.sum(dY * dY)) / curv * gmax
        else:
            s *= options.growth
        s = min(s, options.max_move)
    return DescentResult(ev, it, reason, history, n_eval)
