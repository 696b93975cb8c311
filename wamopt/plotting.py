"""Small matplotlib helpers shared by the result plots (runner, sweep reports)."""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["plot_sphere"]


def plot_sphere(ax: Any, center: Any, radius: float, *, alpha: float, resolution: int = 24) -> None:
    """Draw a translucent green obstacle sphere (centre [m], radius [m]) on a 3-D axis."""
    u, v = np.mgrid[0 : 2 * np.pi : resolution * 1j, 0 : np.pi : (resolution // 2) * 1j]
    c = np.asarray(center, dtype=float)
    ax.plot_surface(
        c[0] + radius * np.cos(u) * np.sin(v),
        c[1] + radius * np.sin(u) * np.sin(v),
        c[2] + radius * np.cos(v),
        color="green",
        alpha=alpha,
        linewidth=0,
    )
