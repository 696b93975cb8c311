"""Joint-velocity cost of a joint trajectory (the paper's Eq. 19).

Joint velocities are finite differences of the joint trajectory over the sample times:
second-order central differences inside (exact for quadratics, also for non-uniform
spacing) and first-order one-sided differences at both ends — the same scheme as
``numpy.gradient(q, times, axis=0)``. This is a linear map ``θ̇ = D q`` (``D`` sparse, ``(n, n)``,
:func:`velocity_operator`); the cost's gradient ``2 Dᵀ θ̇`` is exact. ``D`` and ``Dᵀ`` are
applied with vectorised slices rather than a sparse product (fewer calls at small n).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp

from wamopt._validate import as_points
from wamopt.errors import ShapeError
from wamopt.robot.ik import as_times

__all__ = [
    "joint_velocities",
    "joint_velocity_cost",
    "joint_velocity_cost_and_gradient",
    "summed_abs_joint_velocity",
    "velocity_operator",
]


def _coefficients(times: Any, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Finite-difference weights: interior rows ``θ̇_i = a_i q_{i−1} + b_i q_i + c_i q_{i+1}``
    (``i = 1..n−2``) and the step lengths ``h`` for the one-sided end rows."""
    if n < 2:
        raise ShapeError("times", "an array of shape (n,) with n >= 2", f"{n} samples")
    t = as_times(times, n)
    h = np.diff(t)
    h1, h2 = h[:-1], h[1:]
    a = -h2 / (h1 * (h1 + h2))
    b = (h2 - h1) / (h1 * h2)
    c = h1 / (h2 * (h1 + h2))
    return a, b, c, h


def velocity_operator(times: Any) -> sp.csr_matrix:
    """The finite-difference matrix ``D``, ``sparse, shape (n, n)`` [1/s], with ``θ̇ = D q``.

    ``times``: ``array_like, shape (n,)``, strictly increasing, ``n >= 2``.
    """
    t = np.asarray(times, dtype=np.float64)
    n = t.shape[0] if t.ndim == 1 else -1
    a, b, c, h = _coefficients(t, n if n >= 0 else 0)
    i = np.arange(1, n - 1)
    rows = np.concatenate([[0, 0], i, i, i, [n - 1, n - 1]])
    cols = np.concatenate([[0, 1], i - 1, i, i + 1, [n - 2, n - 1]])
    vals = np.concatenate([[-1 / h[0], 1 / h[0]], a, b, c, [-1 / h[-1], 1 / h[-1]]])
    return sp.csr_matrix((vals, (rows, cols)), shape=(n, n))


def _apply(Q: np.ndarray, coef) -> np.ndarray:
    """``D @ Q`` without forming ``D``."""
    a, b, c, h = coef
    v = np.empty_like(Q)
    v[0] = (Q[1] - Q[0]) / h[0]
    v[-1] = (Q[-1] - Q[-2]) / h[-1]
    v[1:-1] = a[:, None] * Q[:-2] + b[:, None] * Q[1:-1] + c[:, None] * Q[2:]
    return v


def _apply_transpose(W: np.ndarray, coef) -> np.ndarray:
    """``Dᵀ @ W`` without forming ``D``."""
    a, b, c, h = coef
    g = np.zeros_like(W)
    g[:-2] += a[:, None] * W[1:-1]
    g[1:-1] += b[:, None] * W[1:-1]
    g[2:] += c[:, None] * W[1:-1]
    g[0] -= W[0] / h[0]
    g[1] += W[0] / h[0]
    g[-2] -= W[-1] / h[-1]
    g[-1] += W[-1] / h[-1]
    return g


def _check(q: Any, times: Any) -> tuple[np.ndarray, tuple]:
    Q = as_points(q, "q", min_points=2)
    t = np.asarray(times, dtype=np.float64)
    if t.shape != (Q.shape[0],):
        raise ShapeError("times", f"an array of shape ({Q.shape[0]},)", f"shape {t.shape}")
    return Q, _coefficients(t, Q.shape[0])


def joint_velocities(q: Any, times: Any) -> np.ndarray:
    """Joint velocities ``θ̇``, ``array, shape (n, dof)`` [rad/s].

    Parameters
    ----------
    q : array_like, shape (n, dof)
        Joint trajectory [rad].
    times : array_like, shape (n,)
        Sample times [s], strictly increasing.
    """
    Q, coef = _check(q, times)
    return _apply(Q, coef)


def joint_velocity_cost(q: Any, times: Any) -> float:
    """The paper's Eq. (19): ``c_τ = Σ_i Σ_j θ̇_ij²`` [rad²/s²] over samples i and joints j."""
    v = joint_velocities(q, times)
    return float(np.sum(v * v))


def joint_velocity_cost_and_gradient(q: Any, times: Any) -> tuple[float, np.ndarray]:
    """``c_τ`` (Eq. 19) and its gradient with respect to the joint trajectory.

    Returns
    -------
    cost : float
    grad : array, shape (n, dof)
        ``∂c_τ/∂q = 2 Dᵀ D q`` [rad/s²].
    """
    Q, coef = _check(q, times)
    v = _apply(Q, coef)
    return float(np.sum(v * v)), 2.0 * _apply_transpose(v, coef)


def summed_abs_joint_velocity(q: Any, times: Any) -> np.ndarray:
    """Summed absolute joint velocity per time step, ``Σ_j |θ̇_ij|``, ``array, shape (n,)``
    [rad/s] (the quantity of the paper's Fig. 6, right)."""
    return np.abs(joint_velocities(q, times)).sum(axis=1)
