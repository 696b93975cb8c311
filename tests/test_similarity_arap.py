"""Similarity measures (E1–E4) and the ARAP baseline against independent references."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from conftest import helix, rotate_far_half
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from wamopt import arap, laplacian, similarity


def kabsch(A, B, w):
    """Reference proper rotation R minimising Σ w ‖R a − b‖² (numpy SVD)."""
    H = (A * w[:, None]).T @ B
    U, _, Vt = np.linalg.svd(H)
    D = np.diag([1.0] * (H.shape[0] - 1) + [np.sign(np.linalg.det(Vt.T @ U.T))])
    return Vt.T @ D @ U.T


def e2_reference(P, Ps, weights="uniform", with_scale=False):
    n = P.shape[0]
    lengths = np.linalg.norm(np.diff(P, axis=0), axis=1)
    w_edge = np.ones(n - 1) if weights == "uniform" else 1.0 / lengths
    total = 0.0
    for i in range(n):
        nb = [j for j in (i - 1, i + 1) if 0 <= j < n]
        e = np.array([P[j] - P[i] for j in nb])
        es = np.array([Ps[j] - Ps[i] for j in nb])
        w = np.array([w_edge[min(i, j)] for j in nb])
        R = kabsch(es, e, w)
        rot = es @ R.T
        c = 1.0
        if with_scale:
            den = (w * (rot**2).sum(1)).sum()
            c = max((w * (e * rot).sum(1)).sum(), 0.0) / den if den > 0 else 0.0
        total += (w * ((e - c * rot) ** 2).sum(1)).sum()
    return total


@pytest.mark.parametrize("weights", ["uniform", "scale"])
def test_measures_match_references(rng, weights):
    P = helix(60) + 0.02 * rng.normal(size=(60, 3))
    Ps = P + 0.1 * rng.normal(size=P.shape)
    L = laplacian(P, weights)
    assert similarity(P, Ps, "E1", weights) == pytest.approx(((L @ Ps - L @ P) ** 2).sum())
    assert similarity(P, Ps, "E2", weights) == pytest.approx(e2_reference(P, Ps, weights), rel=1e-9)
    assert similarity(P, Ps, "E3", weights) == pytest.approx(
        e2_reference(P, Ps, weights, with_scale=True), rel=1e-9
    )
    assert similarity(P, Ps, "E4") == pytest.approx(((Ps - P) ** 2).sum())


def test_e2_is_reflection_safe():
    # In 2-D a mirrored 1-ring (two edges turning the other way) is not a rotation of the
    # original, so E2 must see it; an unconstrained orthogonal fit would report 0.
    t = np.linspace(0, 2 * np.pi, 50)
    P = np.c_[t, np.sin(t)]
    mirrored = P * [1.0, -1.0]
    assert similarity(P, mirrored, "E2") > 1e-3
    # In 3-D two edges with the same lengths and angle are always related by a proper
    # rotation, so a mirrored path has E2 = 0 there (1-rings cannot see handedness).
    H = helix(50)
    assert similarity(H, H * [1.0, 1.0, -1.0], "E2") == pytest.approx(0.0, abs=1e-12)


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(3, 80),
    d=st.sampled_from([2, 3]),
)
def test_e2_rigid_zero_and_nonnegative(seed, n, d):
    rng = np.random.default_rng(seed)
    P = rng.normal(size=(n, d))
    Q = Rotation.random(random_state=seed).as_matrix()[:d, :d] if d == 3 else None
    if d == 2:
        a = rng.uniform(-np.pi, np.pi)
        Q = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    moved = P @ Q.T + rng.normal(size=d)
    assert similarity(P, moved, "E2") == pytest.approx(0.0, abs=1e-9 * (1 + (P**2).sum()))
    assert similarity(P, moved, "E3") == pytest.approx(0.0, abs=1e-9 * (1 + (P**2).sum()))
    other = P + rng.normal(size=P.shape)
    for m in ("E1", "E2", "E3", "E4"):
        assert similarity(P, other, m) >= 0.0


def arap_reference(P, idx, pos, iterations):
    """Straightforward dense ARAP (SVD local step, dense global solve)."""
    n, d = P.shape
    free = np.setdiff1d(np.arange(n), idx)
    K = np.zeros((n, n))
    for i in range(n - 1):
        K[i, i] += 1
        K[i + 1, i + 1] += 1
        K[i, i + 1] -= 1
        K[i + 1, i] -= 1
    R = np.tile(np.eye(d), (n, 1, 1))
    X = None
    for it in range(iterations + 1):
        if it > 0:
            for i in range(n):
                nb = [j for j in (i - 1, i + 1) if 0 <= j < n]
                R[i] = kabsch(
                    np.array([P[j] - P[i] for j in nb]),
                    np.array([X[j] - X[i] for j in nb]),
                    np.ones(len(nb)),
                )
        b = np.zeros((n, d))
        for i in range(n - 1):
            t = 0.5 * (R[i] + R[i + 1]) @ (P[i + 1] - P[i])
            b[i + 1] += t
            b[i] -= t
        X = np.zeros((n, d))
        X[idx] = pos
        rhs = b[free] - K[np.ix_(free, idx)] @ pos
        X[free] = np.linalg.solve(K[np.ix_(free, free)], rhs)
    return X


def test_arap_matches_dense_reference():
    P = helix(80)
    idx, pos = rotate_far_half(P)
    for k in (0, 1, 4):
        np.testing.assert_allclose(
            arap(P, idx, pos, iterations=k), arap_reference(P, idx, pos, k), atol=1e-9
        )


def test_arap_e2_never_increases():
    P = helix(400)
    idx, pos = rotate_far_half(P)
    energies = [similarity(P, arap(P, idx, pos, iterations=k), "E2") for k in range(12)]
    assert all(b <= a * (1 + 1e-12) for a, b in itertools.pairwise(energies))
    assert energies[-1] < 0.5 * energies[0]


def test_arap_identity_and_constraints(rng):
    P = helix(200)
    idx = np.array([0, 77, 199])
    np.testing.assert_allclose(arap(P, idx, P[idx]), P, atol=1e-10)
    pos = P[idx] + rng.normal(size=(3, 3))
    X = arap(P, idx, pos)
    np.testing.assert_array_equal(X[idx], pos)
