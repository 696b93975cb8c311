"""The upper level: gradient descent on the free support points (§4.2).

Search direction (``direction=``, chosen by name):

* ``"gradient"`` (default) — steepest descent, ``p = −g / max_k ‖g_k‖`` (the support point with the
  largest gradient moves by the step length ``s`` [m]). The first trial of an iteration uses
  the Barzilai–Borwein length ``α_BB = ΔYᵀΔY / ΔYᵀΔg`` of the last accepted step (if
  ``ΔYᵀΔg > 0``; else the previous ``s`` times ``growth``), capped at ``max_move``.
* ``"lbfgs"`` — the same gradient, preconditioned by the limited-memory BFGS inverse
  Hessian of the last ``memory`` accepted steps (two-loop recursion): ``p = −H g``, first
  trial ``t = 1`` with the largest move capped at ``max_move``. The collision penalty makes
  the cost a narrow valley along the obstacle, where steepest descent zig-zags; the
  curvature pairs straighten it, but the longer steps also reach the E′ limit sooner, so
  neither direction gives the lower final cost on every shipped scenario. Pairs with
  ``ΔYᵀΔg ≤ 0`` are skipped; a non-descent direction restarts from the gradient rule.

A trial ``Y + t p`` is accepted if

* the IK tracks the path (every sample, to stationarity),
* the arm keeps more than the safety margin from every ball (in-loop checker), and
* the Armijo condition ``f(Y + t p) ≤ f(Y) + c t gᵀp`` holds;

otherwise ``t`` shrinks by ``shrink`` and the trial repeats.

Stopping: the paper's breaking criterion — if the accepted point has ``E′ > e_prime_limit``
(Eq. 8 on the support points), the step is shortened by bisection to the boundary
``E′ = limit`` (and further, if needed, until feasible with a lower cost) and the descent
ends there; also the iteration cap, a relative decrease over the last ``window``
iterations below ``tolerance`` (over a window: a zig-zagging descent has single tiny
steps long before it converges), or a largest move below ``min_step``. Every iterate is
feasible. The line search never looks at the limit, so for a larger E′ limit the sequence
of iterates is the same up to the iteration where the smaller limit stopped it; from there
the larger limit takes the full step (or a longer part of it) and continues to descend.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from wamopt._validate import as_float, as_int
from wamopt.optimize.problem import Evaluation, Problem
from wamopt.registry import Registry

__all__ = ["DIRECTIONS", "DescentOptions", "DescentResult", "gradient_descent"]

#: Search directions by name (module docstring).
DIRECTIONS: Registry[str] = Registry("direction")
DIRECTIONS.register("gradient")("gradient")
DIRECTIONS.register("lbfgs")("lbfgs")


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
    direction: str = "gradient"
    memory: int = 8
    window: int = 10

    def __post_init__(self) -> None:
        def number(name: str, **bounds: Any) -> None:
            object.__setattr__(self, name, as_float(getattr(self, name), name, **bounds))

        number("e_prime_limit", lo=0.0, unit="m^2")
        as_int(self.max_iterations, "max_iterations", lo=0)
        number("step", lo=0.0, lo_open=True, finite=True, unit="m")
        number("max_move", lo=0.0, lo_open=True, finite=True, unit="m")
        number("growth", lo=1.0, finite=True)
        number("shrink", lo=0.0, hi=1.0, lo_open=True, hi_open=True)  # the line search ends
        number("armijo", lo=0.0, hi=1.0, hi_open=True)
        number("tolerance", lo=0.0, finite=True)
        number("min_step", lo=0.0, finite=True, unit="m")
        DIRECTIONS.check(self.direction, "direction")
        as_int(self.memory, "memory", lo=1)
        as_int(self.window, "window", lo=1)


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


def _to_limit(problem: Problem, Y: np.ndarray, p: np.ndarray, t: float, limit: float) -> float:
    """Largest ``τ ∈ [0, t]`` (to 0.1 % of ``t``) with ``E′(Y + τ p) ≤ limit``, given
    ``E′(Y) ≤ limit < E′(Y + t p)``."""
    lo, hi = 0.0, t
    while hi - lo > 1e-3 * t:
        mid = 0.5 * (lo + hi)
        if problem.e_prime(Y + mid * p) <= limit:
            lo = mid
        else:
            hi = mid
    return lo


def _lbfgs_direction(g: np.ndarray, pairs: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """``−H g`` by the two-loop recursion over curvature pairs ``(ΔY, Δg)``, oldest first,
    with ``H₀ = γ I``, ``γ = ΔYᵀΔg / ΔgᵀΔg`` of the newest pair."""
    q = g.copy()
    alphas = []
    for sk, yk in reversed(pairs):
        a = float(np.sum(sk * q)) / float(np.sum(sk * yk))
        alphas.append(a)
        q -= a * yk
    sk, yk = pairs[-1]
    q *= float(np.sum(sk * yk)) / float(np.sum(yk * yk))
    for (sk, yk), a in zip(pairs, reversed(alphas), strict=True):
        b = float(np.sum(yk * q)) / float(np.sum(sk * yk))
        q += (a - b) * sk
    return -q


def _max_move(p: np.ndarray) -> float:
    return float(np.linalg.norm(p, axis=1).max())


def _direction(
    g: np.ndarray,
    free: np.ndarray,
    pairs: list[tuple[np.ndarray, np.ndarray]],
    s: float,
    options: DescentOptions,
) -> tuple[np.ndarray, float]:
    """Search direction ``p`` (shape of ``g``) and first trial step ``t`` (module
    docstring): L-BFGS if chosen and it has pairs (``pairs`` is cleared when its direction
    does not descend), else the gradient rule with step length ``s`` [m]."""
    if options.direction == "lbfgs" and pairs:
        p = np.zeros_like(g)
        p[free] = _lbfgs_direction(g[free], pairs)
        if float(np.sum(p * g)) >= 0.0:  # not a descent direction: restart
            pairs.clear()
        else:
            return p, min(1.0, options.max_move / _max_move(p))
    return -g / _max_move(g), s


def _backtrack(
    problem: Problem,
    Y: np.ndarray,
    p: np.ndarray,
    t: float,
    options: DescentOptions,
    f0: float,
    slope: float | None,
) -> tuple[Evaluation | None, float, int]:
    """Shrink ``t`` by ``options.shrink`` until ``Y + t p`` is feasible with a cost below
    ``f0`` — by the Armijo condition ``f ≤ f0 + c t slope`` given the ``slope`` ``gᵀp``, or
    strictly if ``slope`` is None — while the largest move ``t · max_k ‖p_k‖`` is at least
    ``min_step``. Returns the accepted evaluation (``None`` if none), its ``t`` and the
    evaluations made."""
    pmax = _max_move(p)
    n_eval = 0
    while t * pmax >= options.min_step:
        trial = problem.evaluate(Y + t * p, gradient=False)
        n_eval += 1
        if slope is None:
            decrease = trial.value < f0
        else:
            decrease = trial.value <= f0 + options.armijo * t * slope
        if _feasible(problem, trial) and decrease:
            return trial, t, n_eval
        t *= options.shrink
    return None, t, n_eval


def _next_step_length(
    ev: Evaluation,
    prev: Evaluation,
    free: np.ndarray,
    pairs: list[tuple[np.ndarray, np.ndarray]],
    move: float,
    options: DescentOptions,
) -> float:
    """After an accepted step of largest move ``move`` [m]: keep its curvature pair (if
    ``ΔYᵀΔg > 0`` to rounding) and return the gradient rule's next step length — the
    Barzilai–Borwein one, else ``move · growth`` — capped at ``max_move``."""
    dY = (ev.Y - prev.Y)[free]
    dg = (ev.grad - prev.grad)[free]
    curv = float(np.sum(dY * dg))
    if curv > 1e-12 * float(np.linalg.norm(dY) * np.linalg.norm(dg)):
        pairs.append((dY, dg))
        del pairs[: -options.memory]
        s = float(np.sum(dY * dY)) / curv * _max_move(ev.grad)
    else:
        s = move * options.growth
    return min(s, options.max_move)


def gradient_descent(
    problem: Problem,
    start: Evaluation,
    options: DescentOptions,
    progress: Callable[[dict], None] | None = None,
) -> DescentResult:
    """Minimise ``c_τ + φ`` over the free support points from a feasible ``start``
    (an :class:`Evaluation` with gradient)."""
    ev = start
    s = options.step  # step length of the gradient rule [m]
    history = [_row(0, ev, s)]
    if progress:
        progress(history[-1])
    n_eval = 0
    reason = "iteration cap"
    it = 0
    free = problem.free
    pairs: list[tuple[np.ndarray, np.ndarray]] = []
    while it < options.max_iterations:
        g = ev.grad
        if g is None or not np.any(g):
            reason = "zero gradient"
            break
        p, t = _direction(g, free, pairs, s, options)
        slope = float(np.sum(p * g))  # < 0
        accepted, t, n = _backtrack(problem, ev.Y, p, t, options, ev.value, slope)
        n_eval += n
        if accepted is None:
            reason = "step below min_step"
            break
        crossed = accepted.e_prime > options.e_prime_limit
        if crossed:
            # the breaking criterion: go along the accepted step only up to E' = limit
            t = _to_limit(problem, ev.Y, p, t, options.e_prime_limit)
            accepted, t, n = _backtrack(problem, ev.Y, p, t, options, ev.value, None)
            n_eval += n
            if accepted is None:
                reason = "E' limit reached"
                break
        it += 1
        prev = ev
        ev = problem.with_gradient(accepted)
        if ev.grad is None:  # pragma: no cover - needs a kinematic singularity on the path
            ev = accepted
            reason = "tracking sensitivity unavailable (singular KKT system)"
            break
        move = t * _max_move(p)
        history.append(_row(it, ev, move))
        if progress:
            progress(history[-1])
        if crossed:
            reason = "E' limit reached"
            break
        if it >= options.window and (
            history[-1 - options.window]["cost"] - ev.value <= options.tolerance * abs(ev.value)
        ):
            reason = "converged (relative decrease below tolerance)"
            break
        s = _next_step_length(ev, prev, free, pairs, move, options)
    return DescentResult(ev, it, reason, history, n_eval)
