"""LTE (Eq. (5)) against independent dense references; accuracy at large n and ω."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg
import scipy.sparse as sp
from conftest import helix

from wamopt import laplacian, laplacian_coordinates, lte
from wamopt.deformation.laplacian import laplacian_bands
from wamopt.deformation.lte import solve_lte


def dense_reference(P, idx, pos, omega, weights):
    """Dense QR least squares of the stacked system [ω P̄; L] X = [ω C; Δ].

    The heavy rows go first and the QR pivots columns: plain Householder QR of a stiff
    weighted system (ω = 1e6) is not accurate — it disagrees with itself by 1e-7 between
    row orders — whereas row sorting plus column pivoting is (Powell & Reid).
    """
    L = laplacian(P, weights).toarray()
    n = P.shape[0]
    if math.isinf(omega):
        free = np.setdiff1d(np.arange(n), idx)
        rhs = L @ P - L[:, idx] @ pos
        Q, R = np.linalg.qr(L[:, free])
        X = P.copy()
        X[idx] = pos
        X[free] = np.linalg.solve(R, Q.T @ rhs)
        return X
    Pbar = np.zeros((idx.size, n))
    Pbar[np.arange(idx.size), idx] = 1.0
    A = np.vstack([omega * Pbar, L])
    b = np.vstack([omega * pos, L @ P])
    Q, R, piv = scipy.linalg.qr(A, mode="economic", pivoting=True)
    X = np.empty((n, P.shape[1]))
    X[piv] = scipy.linalg.solve_triangular(R, Q.T @ b)
    return X


def test_laplacian_matches_eq3(rng):
    P = rng.normal(size=(7, 3))
    for weights in ("uniform", "scale"):
        L = laplacian(P, weights)
        assert sp.issparse(L)
        D = L.toarray()
        np.testing.assert_allclose(D.sum(axis=1), 0.0, atol=1e-14)
        np.testing.assert_allclose(np.diag(D), 1.0)
        assert np.count_nonzero(np.triu(D, 2)) == 0 and np.count_nonzero(np.tril(D, -2)) == 0
    # Scale-dependent weights: row i = p_i − (l_i p_{i−1} + l_{i−1} p_{i+1}) / (l_{i−1} + l_i).
    l = np.linalg.norm(np.diff(P, axis=0), axis=1)
    D = laplacian(P, "scale").toarray()
    assert D[3, 2] == pytest.approx(-l[3] / (l[2] + l[3]))
    assert D[3, 4] == pytest.approx(-l[2] / (l[2] + l[3]))
    np.testing.assert_allclose(laplacian_coordinates(P, "scale"), D @ P, atol=1e-14)


# n = 2000 with one weight scheme only: the dense reference costs seconds per case.
DENSE_CASES = [(n, w) for n in (5, 60, 700) for w in ("uniform", "scale")] + [(2000, "uniform")]


@pytest.mark.parametrize(("n", "weights"), DENSE_CASES)
@pytest.mark.parametrize("omega", [1e-1, 1.0, 1e3, 1e6, math.inf])
def test_lte_matches_dense_qr(rng, n, omega, weights):
    P = helix(n) + 0.01 * rng.normal(size=(n, 3))
    p = min(5, n - 1)
    idx = np.sort(rng.choice(n, p, replace=False))
    pos = P[idx] + rng.normal(scale=0.3, size=(p, 3))
    X = lte(P, idx, pos, omega=omega, weights=weights)
    ref = dense_reference(P, idx, pos, omega, weights)
    extent = np.ptp(P, axis=0).max()
    assert np.abs(X - ref).max() / extent < 1e-8


def test_lte_any_dimension(rng):
    for d in (1, 2, 5):
        P = rng.normal(size=(40, d))
        idx = np.array([0, 17, 39])
        pos = rng.normal(size=(3, d))
        X = lte(P, idx, pos, omega=10.0)
        np.testing.assert_allclose(X, dense_reference(P, idx, pos, 10.0, "uniform"), atol=1e-9)


def test_identity_when_nothing_moves(rng):
    P = helix(300)
    idx = np.array([0, 100, 299])
    for omega in (1.0, 1e9, math.inf):
        np.testing.assert_allclose(lte(P, idx, P[idx], omega=omega), P, atol=1e-10)


def test_hard_constraints_met_exactly(rng):
    P = helix(500)
    idx = np.array([0, 250, 499])
    pos = P[idx] + 0.5
    X = lte(P, idx, pos)
    np.testing.assert_array_equal(X[idx], pos)


@pytest.mark.parametrize("omega", [1.0, 1e9, math.inf])
def test_accurate_at_one_million_samples(omega):
    """A consistent system (Δ = L Y*) has the exact solution Y*: the solver must find it.

    Normal equations would lose about κ² ε ≈ n⁴ ω² ε here (the condition number of
    LᵀL + ω²P̄ᵀP̄ grows like n⁴ω²); the banded QR is backward stable.
    """
    n = 1_000_000
    s = np.linspace(0.0, 1.0, n)
    P = np.c_[s, np.sin(6 * s), np.cos(4 * s)]
    Y = np.c_[s + 0.2 * s**2, np.sin(6 * s) + 0.3 * s**3, np.cos(4 * s) - 0.1 * np.sin(9 * s)]
    bands = laplacian_bands(P, "uniform")
    L = laplacian(P)
    delta = L @ Y
    idx = np.array([0, n // 3, n - 1])
    X = solve_lte(bands, delta, idx, Y[idx], omega)
    assert np.abs(X - Y).max() < 1e-6 * np.ptp(Y, axis=0).max()


def test_inconsistent_large_problem_is_optimal():
    """At n = 2·10⁵ the solution satisfies the normal equations to working accuracy."""
    n = 200_000
    P = helix(n, turns=20)
    idx = np.array([0, n // 2, n - 1])
    pos = P[idx] + [[0, 0, 0], [0.5, 0.2, 0.0], [0, 0, 1.0]]
    omega = 1e3
    X = lte(P, idx, pos, omega=omega)
    L = laplacian(P)
    r = L @ X - L @ P
    g = L.T @ r
    g[idx] += omega**2 * (X[idx] - pos)
    scale = np.abs(L.T @ (L @ P)).max() + omega**2 * np.abs(pos).max()
    assert np.abs(g).max() < 1e-9 * scale
