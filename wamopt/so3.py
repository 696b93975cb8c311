"""Rotation formulas shared by every layer (compiled; no dependencies inside wamopt)."""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["rodrigues_into", "rpy_matrix"]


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
    """Rotation about the unit axis ``(x, y, z)`` with ``cos θ = c``, ``sin θ = s`` (Rodrigues),
    written into ``out``, ``array, shape (3, 3)``."""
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
