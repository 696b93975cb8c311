"""Rotation formulas shared by every layer (compiled; no dependencies inside wamopt)."""

from __future__ import annotations

from numba import njit

__all__ = ["rodrigues_into"]


@njit(cache=True, inline="always")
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
