"""Benchmark deformation problems shared by the demo, the sweeps, the notebooks and the
benchmarks."""

from __future__ import annotations

import numpy as np

__all__ = ["spatial_comparison_problem"]


def spatial_comparison_problem(
    n: int = 500, angle_deg: float = 60.0, noise: float = 0.0, seed: int = 0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The helix problem of the paper's spatial comparison (Fig. 5).

    A 3-turn helix of ``n`` samples (radius 1 m, pitch 0.3 m per radian); both end pairs
    are constrained, the near pair in place, the far pair turned by ``angle_deg`` [deg]
    about the x axis through the middle sample. ``noise`` > 0 adds seeded Gaussian noise of
    that standard deviation [m] to every sample, like a hand-demonstrated path; the
    constraints then rotate the noisy end pair.

    Returns
    -------
    P : array, shape (n, 3)
        The path [m].
    indices : array of int, shape (4,)
        The constrained samples ``0, 1, n − 2, n − 1``.
    positions : array, shape (4, 3)
        Their target positions [m].
    """
    t = np.linspace(0.0, 6 * np.pi, n)
    P = np.c_[np.cos(t), np.sin(t), 0.3 * t]
    if noise > 0.0:
        P = P + np.random.default_rng(seed).normal(scale=noise, size=P.shape)
    a = np.deg2rad(angle_deg)
    Q = np.array([[1.0, 0.0, 0.0], [0.0, np.cos(a), -np.sin(a)], [0.0, np.sin(a), np.cos(a)]])
    idx = np.array([0, 1, n - 2, n - 1])
    pos = P[idx].copy()
    pos[2:] = (P[[n - 2, n - 1]] - P[n // 2]) @ Q.T + P[n // 2]
    return P, idx, pos
