"""Motion-quality figures of a tracked motion: what a roboticist checks before sending it to
an arm, beyond the paper's cost c_τ (Eq. 19).

All take ``n`` samples at uniform times ``t_i`` (step ``h``): ``Q (n, dof)`` joint angles
[rad], ``X (n, 3)`` the tool path [m], ``P (n, 3)`` the demonstrated path [m].

* :func:`jerk_integral` — ``Σ_i ‖Δ³q_i / h³‖² h`` with ``Δ³`` the third forward difference
  [rad²/s⁵];
* :func:`peak_joint_acceleration` — ``max |q̈|`` over samples and joints, ``q̈`` by
  ``numpy.gradient`` applied twice [rad/s²];
* :func:`ripple_index` — with ``s_i = Σ_j |q̇_ij|`` (q̇ as in Eq. 19), the total variation
  ``Σ |s_{i+1} − s_i|`` over ``mean(s)``: about ``2 (max − ends)/mean`` for a single-hump
  speed profile, plus about twice the amplitude of every oscillation on top of it;
* :func:`max_turning_deg` — the largest angle between consecutive edges ``x_{i+1} − x_i``
  [deg] (a needle or corner in the tool path);
* :func:`max_deviation` — ``max_i ‖x_i − p_i‖`` [m]; E′ (Eq. 8) cannot see a path rotated
  about its chord, this does.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from wamopt._validate import as_points
from wamopt.errors import InputError, ShapeError
from wamopt.robot import summed_abs_joint_velocity
from wamopt.robot.ik import as_times

__all__ = [
    "QUALITY_FIELDS",
    "jerk_integral",
    "max_deviation",
    "max_turning_deg",
    "motion_quality",
    "peak_joint_acceleration",
    "ripple_index",
]

#: The figures :func:`motion_quality` reports, in order (also the ``result.json`` keys).
QUALITY_FIELDS = (
    "jerk_integral",
    "peak_joint_acceleration",
    "ripple_index",
    "max_turning_deg",
    "max_deviation",
)


def _uniform_step(times: Any, n: int) -> float:
    t = as_times(times, n)
    h = np.diff(t)
    if not np.allclose(h, h[0], rtol=1e-6, atol=0.0):
        raise InputError(
            "times", "uniformly spaced sample times", f"steps {h.min():g}..{h.max():g}"
        )
    return float(h[0])


def jerk_integral(Q: Any, times: Any) -> float:
    """``Σ_i ‖Δ³q_i / h³‖² h`` [rad²/s⁵] of ``Q (n, dof)`` at uniform ``times (n,)`` [s]
    (0 for ``n < 4``)."""
    Q = as_points(Q, "Q", min_points=2)
    h = _uniform_step(times, Q.shape[0])
    d3 = np.diff(Q, n=3, axis=0) / h**3
    return float(np.sum(d3 * d3) * h)


def peak_joint_acceleration(Q: Any, times: Any) -> float:
    """``max_{i,j} |q̈_ij|`` [rad/s²], ``q̈`` = ``numpy.gradient`` twice over ``times``."""
    Q = as_points(Q, "Q", min_points=3)
    t = as_times(times, Q.shape[0])
    acc = np.gradient(np.gradient(Q, t, axis=0), t, axis=0)
    return float(np.abs(acc).max())


def ripple_index(Q: Any, times: Any) -> float:
    """Total variation of the summed joint speed over its mean (module docstring); 0 for a
    motion at rest."""
    s = summed_abs_joint_velocity(Q, times)
    mean = float(s.mean())
    return float(np.abs(np.diff(s)).sum() / mean) if mean > 0.0 else 0.0


def max_turning_deg(X: Any) -> float:
    """Largest angle between consecutive edges of the path ``X (n, 3)`` [deg]; zero-length
    edges (a tool at rest) are skipped."""
    X = as_points(X, "X", min_points=2)
    E = np.diff(X, axis=0)
    norm = np.linalg.norm(E, axis=1)
    E = E[norm > 1e-12]
    if E.shape[0] < 2:
        return 0.0
    # atan2 of |a × b| and a·b: accurate near 0° too, where arccos loses half the digits
    sin = np.linalg.norm(np.cross(E[:-1], E[1:]), axis=1)
    cos = np.einsum("ij,ij->i", E[:-1], E[1:])
    return float(np.degrees(np.arctan2(sin, cos)).max())


def max_deviation(X: Any, P: Any) -> float:
    """``max_i ‖x_i − p_i‖`` [m] between the path ``X (n, 3)`` and the demonstration ``P``."""
    X = as_points(X, "X")
    P = as_points(P, "P")
    if X.shape != P.shape:
        raise ShapeError("P", f"the shape of X {X.shape}", f"shape {P.shape}")
    return float(np.linalg.norm(X - P, axis=1).max())


def motion_quality(Q: Any, X: Any, P: Any, times: Any) -> dict[str, float]:
    """All five figures (:data:`QUALITY_FIELDS`) of the motion ``Q (n, dof)`` whose tool
    path is ``X (n, 3)``, against the demonstration ``P (n, 3)`` at ``times (n,)``."""
    return {
        "jerk_integral": jerk_integral(Q, times),
        "peak_joint_acceleration": peak_joint_acceleration(Q, times),
        "ripple_index": ripple_index(Q, times),
        "max_turning_deg": max_turning_deg(X),
        "max_deviation": max_deviation(X, P),
    }
