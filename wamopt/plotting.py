"""Small matplotlib helpers shared by the result plots (runner, sweep reports).

Every 3-D panel wamopt draws has true proportions (a ball is round), a few readable ticks
per axis and labelled axes with units: :func:`equal_aspect_3d`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["equal_aspect_3d", "plot_sphere", "sphere_box"]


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


def sphere_box(center: Any, radius: float) -> np.ndarray:
    """The two opposite corners of a sphere's bounding box, ``array, shape (2, 3)`` [m]."""
    return np.asarray(center, dtype=float) + radius * np.array([[1.0, 1.0, 1.0], [-1, -1, -1]])


def equal_aspect_3d(ax: Any, points: np.ndarray, *, ticks: int = 4) -> None:
    """Give a 3-D axis true proportions around ``points`` (``array, shape (k, 3)`` [m]):
    equal data ranges per unit of box length, at most ``ticks`` ticks per axis (so that
    narrow spans do not print colliding labels) and the axes labelled in metres."""
    from matplotlib.ticker import MaxNLocator

    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    span = np.maximum(hi - lo, 0.05 * max(float((hi - lo).max()), 1e-3))  # no flat axis
    mid = (lo + hi) / 2
    ax.set_xlim(mid[0] - span[0] / 2, mid[0] + span[0] / 2)
    ax.set_ylim(mid[1] - span[1] / 2, mid[1] + span[1] / 2)
    ax.set_zlim(mid[2] - span[2] / 2, mid[2] + span[2] / 2)
    ax.set_box_aspect(tuple(span), zoom=0.85)
    for axis, name in ((ax.xaxis, "x"), (ax.yaxis, "y"), (ax.zaxis, "z")):
        axis.set_major_locator(MaxNLocator(ticks))
        axis.set_label_text(f"{name} [m]")
        axis.labelpad = 8
    ax.tick_params(labelsize=7, pad=1)
