"""Arun's rotation fit (2-D in closed form, 3-D by the eigen-decomposition) against an
independent reference: the Kabsch solution from numpy's SVD, with the determinant
correction that excludes reflections."""

from __future__ import annotations

import numpy as np
import pytest

from wamopt.deformation.rings import ring_rotations
from wamopt.deformation.rotations import arun, arun2, arun_work


def kabsch(H: np.ndarray) -> np.ndarray:
    """The proper rotation maximising tr(R H), H = Σ w a bᵀ (SVD reference)."""
    U, _, Vt = np.linalg.svd(H)
    D = np.eye(H.shape[0])
    D[-1, -1] = np.sign(np.linalg.det(Vt.T @ U.T))
    return Vt.T @ D @ U.T


@pytest.mark.parametrize("d", [2, 3])
def test_arun_matches_the_svd_reference(d):
    rng = np.random.default_rng(7)
    work, lam = arun_work()
    for _ in range(50):
        a = rng.normal(size=(5, d))
        b = rng.normal(size=(5, d))
        w = rng.uniform(0.1, 2.0, size=5)
        H = np.einsum("j,ja,jb->ab", w, a, b)
        R = np.empty((d, d))
        cond = arun(H, R, work, lam)
        assert cond > 0.0
        np.testing.assert_allclose(R, kabsch(H), atol=1e-9)
        np.testing.assert_allclose(R.T @ R, np.eye(d), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)


def test_arun2_is_arun_in_2d_and_the_identity_for_zero_covariance():
    rng = np.random.default_rng(3)
    work, lam = arun_work()
    H = rng.normal(size=(2, 2))
    R1, R2 = np.empty((2, 2)), np.empty((2, 2))
    assert arun2(H, R1) == arun(H, R2, work, lam) == 1.0
    np.testing.assert_array_equal(R1, R2)
    assert arun2(np.zeros((2, 2)), R1) == 0.0
    np.testing.assert_array_equal(R1, np.eye(2))


def test_2d_ring_rotations_recover_a_rotated_polyline():
    """Each 1-ring of a planar polyline turned by θ is fitted by the rotation by θ."""
    rng = np.random.default_rng(11)
    A = np.cumsum(rng.normal(size=(8, 2)), axis=0)
    th = 0.7
    Rt = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    B = A @ Rt.T + np.array([0.3, -1.2])
    R = np.empty((8, 2, 2))
    cond = np.empty(8)
    ring_rotations(A, B, np.ones(7), R, cond)
    # R_i maps the edges of A onto those of B: R_i (a_j − a_i) = b_j − b_i
    np.testing.assert_allclose(R, np.broadcast_to(Rt, R.shape), atol=1e-12)
    assert np.all(cond == 1.0)
