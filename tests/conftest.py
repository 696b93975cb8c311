"""Shared fixtures: the paper's spatial-comparison problem, the small WAM4 problem of the
constrained optimiser's tests, and random helpers."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation


def helix(n: int, turns: float = 3.0, pitch: float = 0.3) -> np.ndarray:
    """A helix-shaped sinusoidal path, ``array, shape (n, 3)`` [m]."""
    t = np.linspace(0.0, turns * 2 * np.pi, n)
    return np.c_[np.cos(t), np.sin(t), pitch * t]


def rotate_far_half(P: np.ndarray, angle: float = np.pi / 3):
    """Four constraints (both end pairs) that rotate the far half of ``P`` about x."""
    n = P.shape[0]
    Q = Rotation.from_rotvec([angle, 0.0, 0.0]).as_matrix()
    mid = P[n // 2]
    idx = np.array([0, 1, n - 2, n - 1])
    pos = P[idx].copy()
    pos[2:] = (P[[n - 2, n - 1]] - mid) @ Q.T + mid
    return idx, pos


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261214)


@pytest.fixture(scope="module")
def problem():
    """The small WAM4 ball problem (``_scenarios.small_problem``); a module may define its own."""
    from _scenarios import small_problem

    return small_problem()


@pytest.fixture(scope="module")
def start(problem):
    """The minimal-deviation start of ``problem`` (the constrained method's)."""
    from wamopt.optimize import minimal_deviation_start

    return minimal_deviation_start(problem)
