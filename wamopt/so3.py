"""Rotation formulas shared by every layer (compiled; no dependencies inside wamopt).

The one SO(3) exponential (:func:`rodrigues_into`), logarithm (:func:`log_axis_angle`,
:func:`log_into`) and hat map (:func:`skew_into`) of the package; the IK orientation error
(Eq. 19's tracking of ``R_i``) and the deformation's SLERP (§3.5) both use them.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["log_axis_angle", "log_into", "rodrigues_into", "rpy_matrix", "skew_into"]


def rpy_matrix(rpy) -> np.ndarray:
    """``R = Rz(yaw) Ry(pitch) Rx(roll)`` for ``rpy = (roll, pitch, yaw)`` [rad] — the URDF
    convention; ``array, shape (3, 3)``."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


@njit(cache=True)
def rodrigues_into(x, y, z, c, s, out):
    """The exponential of SO(3): rotation about the unit axis ``(x, y, z)`` with
    ``cos θ = c``, ``sin θ = s`` (Rodrigues), written into ``out``, ``array, shape (3, 3)``."""
    t = 1.0 - c
    out[0, 0] = c + t * x * x
    out[0, 1] = t * x * y - s * z
    out[0, 2] = t * x * z + s * y
    out[1, 0] = t * x * y + s * z
    out[1, 1] = c + t * y * y
    out[1, 2] = t * y * z - s * x
    out[2, 0] = t * x * z - s * y
    out[2, 1] = t * y * z + s * x
    out[2, 2] = c + t * z * z


@njit(cache=True)
def skew_into(a, out):
    """The hat map: ``out = [a]×`` (``out @ b = a × b``) for ``a, shape (3,)``, written into
    ``out``, ``array, shape (3, 3)``."""
    out[0, 0] = 0.0
    out[0, 1] = -a[2]
    out[0, 2] = a[1]
    out[1, 0] = a[2]
    out[1, 1] = 0.0
    out[1, 2] = -a[0]
    out[2, 0] = -a[1]
    out[2, 1] = a[0]
    out[2, 2] = 0.0


@njit(cache=True)
def _half_turn_axis(R, c, v0, v1, v2, axis_out):
    """Unit axis of a rotation near a half turn from its symmetric part: for a rotation
    ``sym(R) − c I = (1 − c) a aᵀ`` holds exactly, so the column of largest diagonal,
    normalised, is ``±a`` to rounding (its norm is at least ``(1 − c)/√3``); the sign is that
    of ``v = (v0, v1, v2) = 2 sin θ a``. Writes ``axis_out (3,)``."""
    k = 0
    for i in range(1, 3):
        if R[i, i] > R[k, k]:
            k = i
    nrm = 0.0
    for i in range(3):
        axis_out[i] = 0.5 * (R[i, k] + R[k, i]) - (c if i == k else 0.0)
        nrm += axis_out[i] * axis_out[i]
    nrm = math.sqrt(nrm)
    if v0 * axis_out[0] + v1 * axis_out[1] + v2 * axis_out[2] < 0.0:
        nrm = -nrm
    for i in range(3):
        axis_out[i] /= nrm


@njit(cache=True)
def log_axis_angle(R, axis_out):
    """The logarithm of SO(3) as a unit axis ``a`` (written into ``axis_out (3,)``) and an angle
    ``θ ∈ [0, π]`` [rad] (returned), ``log R = θ [a]×``, for ``R, shape (3, 3)``.

    ``θ = atan2(‖v‖/2, (tr R − 1)/2)`` with ``v = vee(R − Rᵀ) = 2 sin θ a`` is accurate to
    rounding at every angle (``acos`` of the trace loses half the digits near 0 and π).
    The axis is ``v/‖v‖`` while ``‖v‖ ≥ 1 − cos θ`` (θ up to 2 atan 2 ≈ 127°), else
    :func:`_half_turn_axis`: each divides by the larger of the two, so the axis_out keeps full
    precision up to and at the half turn. For ``R = I`` the axis is ``(1, 0, 0)``.
    """
    c = min(1.0, max(-1.0, 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)))
    v0 = R[2, 1] - R[1, 2]  # scalars, not an array: this runs in the IK's inner loop
    v1 = R[0, 2] - R[2, 0]
    v2 = R[1, 0] - R[0, 1]
    s2 = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)  # = 2 sin θ
    th = math.atan2(0.5 * s2, c)
    if s2 >= 1.0 - c:
        if s2 == 0.0:
            axis_out[0] = 1.0
            axis_out[1] = 0.0
            axis_out[2] = 0.0
            return 0.0
        axis_out[0] = v0 / s2
        axis_out[1] = v1 / s2
        axis_out[2] = v2 / s2
        return th
    _half_turn_axis(R, c, v0, v1, v2, axis_out)
    return th


@njit(cache=True)
def log_into(R, out):
    """The logarithm of SO(3) as a rotation vector ``θ a`` [rad] (:func:`log_axis_angle`),
    written into ``out (3,)``."""
    th = log_axis_angle(R, out)
    for i in range(3):
        out[i] *= th
