"""Joint-velocity cost of a joint trajectory (the paper's Eq. 19).

Joint velocities are finite differences of the joint trajectory over the sample times:
second-order central differences inside (exact for quadratics, also for non-uniform
spacing) and first-order one-sided differences at both ends — the same scheme as
``numpy.gradient(q, times, axis=0)``. Written as a sparse ``(n, n)`` matrix ``D`` so that
``θ̇ = D q`` and the cost's gradient ``2 Dᵀ θ̇`` are exact.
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


def velocity_operator(times: Any) -> sp.csr_matrix:
    """The finite-difference matrix ``D``, ``sparse, shape (n, n)`` [1/s], with ``θ̇ = D q``.

    ``times``: ``array_like, shape (n,)``, strictly increasing, ``n >= 2``.
    """
    t = np.asarray(times, dtype=np.float64)
    n = t.shape[0] if t.ndim == 1 else -1
    if n < 2:
        raise ShapeError("times", "an array of shape (n,) with n >= 2", f"shape {t.shape}")
    t = as_times(t, n)
    h = np.diff(t)
    rows, cols, vals = [0, 0], [0, 1], [-1.0 / h[0], 1.0 / h[0]]
    if n > 2:
        h1, h2 = h[:-1], h[1:]
        i = np.arange(1, n - 1)
        rows += [*i, *i, *i]
        cols += [*(i - 1), *i, *(i + 1)]
        vals += [
            *(-h2 / (h1 * (h1 + h2))),
            *((h2 - h1) / (h1 * h2)),
            *(h1 / (h2 * (h1 + h2))),
        ]
    rows += [n - 1, n - 1]
    cols += [n - 2, n - 1]
    vals += [-1.0 / h[-1], 1.0 / h[-1]]
    return sp.csr_matrix((vals, (rows, cols)), shape=(n, n))


def _check(q: Any, times: Any) -> tuple[np.ndarray, sp.csr_matrix]:
    Q = as_points(q, "q", min_points=2)
    t = np.asarray(times, dtype=np.float64)
    if t.shape != (Q.shape[0],):
        raise ShapeError("times", f"an array of shape ({Q.shape[0]},)", f"shape {t.shape}")
    return Q, velocity_operator(t)


def joint_velocities(q: Any, times: Any) -> np.ndarray:
    """Joint velocities ``θ̇``, ``array, shape (n, dof)`` [rad/s].

    Parameters
    ----------
    q : array_like, shape (n, dof)
        Joint trajectory [rad].
    times : array_like, shape (n,)
        Sample times [s], strictly increasing.
    """
    Q, D = _check(q, times)
    return D @ Q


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
    Q, D = _check(q, times)
    v = D @ Q
    return float(np.sum(v * v)), 2.0 * (D.T @ v)


def summed_abs_joint_velocity(q: Any, times: Any) -> np.ndarray:
    """Summed absolute joint velocity per time step, ``Σ_j |θ̇_ij|``, ``array, shape (n,)``
    [rad/s] (the quantity of the paper's Fig. 6, right)."""
    return np.abs(joint_velocities(q, times)).sum(axis=1)
