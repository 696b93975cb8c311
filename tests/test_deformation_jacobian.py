"""The exact Jacobian of the multiresolution deformation against central differences.

Every support point is a hard constraint (the optimiser's setting). The cases exercise each
branch the derivative follows: well-determined 1-ring fits, the rank-1 fallback to a
neighbour's rotation (end points, straight stretches), the tangent-only rotation (a
straight line), the unit-edge alignment (adjacent support samples), segments of 2, 3 and
more edges, every adaption variant, scaling, both Laplacian weights and both joins.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wamopt.deformation import (
    Deformer,
    downsample,
    multires_jacobian,
    multires_jacobian_dense,
    multires_vjp,
)
from wamopt.errors import InputError
from wamopt.optimize import central_differences


def _fd_jacobian(deformer, Y, h=1e-6):
    """``(3n, 3m)``: column ``3k + c`` the central difference along ``Y[k, c]``."""
    fd = central_differences(lambda Z: deformer.deform(Z).ravel(), Y, h)
    return fd.reshape(Y.size, -1).T


def _rel(a, b):
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def _helix(n=240):
    t = np.linspace(0.0, 4.0 * np.pi, n)
    return np.c_[0.3 * np.cos(t), 0.3 * np.sin(t), 0.04 * t]


def _straight_then_curved(n=120):
    s = np.linspace(0.0, 1.0, n)
    bend = s > 0.5
    y = np.where(bend, 1.2 * (s - 0.5) ** 2, 0.0)
    z = np.where(bend, 0.2 * np.sin(6 * (s - 0.5)), 0.0)
    return np.c_[s, y, z]


JOINS = ["c1", "c2"]

#: support samples with adjacent pairs (unit coarse edges) and 2- and 3-edge segments
_MIXED_S = [0, 10, 11, 20, 22, 30, 33, 45, 60, 61, 62, 75, 90, 100, 101, 119]


@pytest.mark.parametrize("join", JOINS)
@pytest.mark.parametrize("adaption", ["arap", "arun", "tangent"])
@pytest.mark.parametrize("scaling", ["none", "reconstruction"])
@pytest.mark.parametrize("weights", ["uniform", "scale"])
def test_jacobian_matches_finite_differences_on_a_helix(adaption, scaling, weights, join, rng):
    P = _helix()
    S = downsample(P, 16, method="sma")
    d = Deformer(
        P, S, n_support=S.size, adaption=adaption, scaling=scaling, weights=weights, join=join
    )
    Y = P[S] + rng.normal(scale=0.02, size=(S.size, 3))
    J = multires_jacobian(d.plan, Y)
    assert J.shape == (3 * P.shape[0], 3 * S.size)
    assert _rel(J.toarray(), _fd_jacobian(d, Y)) < 1e-6


@pytest.mark.parametrize("join", JOINS)
@pytest.mark.parametrize("adaption", ["arap", "arun", "tangent"])
@pytest.mark.parametrize("scaling", ["none", "reconstruction"])
def test_jacobian_on_every_branch(adaption, scaling, join, rng):
    P = _straight_then_curved()
    S = np.array(_MIXED_S)
    d = Deformer(P, S, n_support=S.size, adaption=adaption, scaling=scaling, join=join)
    for Y in (P[S].copy(), P[S] + rng.normal(scale=0.01, size=(S.size, 3))):
        assert _rel(multires_jacobian(d.plan, Y).toarray(), _fd_jacobian(d, Y)) < 1e-6


@pytest.mark.parametrize("join", JOINS)
def test_jacobian_of_a_straight_line_uses_tangent_rotations(join, rng):
    s = np.linspace(0.0, 1.0, 120)
    P = np.c_[s, 2.0 * s, 0.0 * s]  # every 1-ring is rank 1
    S = np.array(_MIXED_S)
    d = Deformer(P, S, n_support=S.size, join=join)
    Y = P[S] + rng.normal(scale=0.01, size=(S.size, 3))
    assert _rel(multires_jacobian(d.plan, Y).toarray(), _fd_jacobian(d, Y)) < 1e-6


@pytest.mark.parametrize("join", JOINS)
def test_jacobian_support_rows_and_translations(join, rng):
    """Rows of support samples are the identity (``X[S] = Y``); a common translation of all
    support points leaves the rotations alone and translates the path: ``J`` and the
    frozen-rotation map ``W`` agree on it."""
    P = _helix()
    S = downsample(P, 16, method="sma")
    d = Deformer(P, S, n_support=S.size, join=join)
    Y = P[S] + rng.normal(scale=0.02, size=(S.size, 3))
    J = multires_jacobian(d.plan, Y).toarray().reshape(P.shape[0], 3, S.size, 3)
    for k, i in enumerate(S):
        assert np.array_equal(J[i, :, k, :], np.eye(3))
    # a common translation is a rigid motion: the path translates with it, exactly
    shift = rng.normal(size=3)
    dX = np.einsum("icka,a->ic", J, shift)
    np.testing.assert_allclose(dX, np.broadcast_to(shift, dX.shape), atol=1e-10)
    W = d.plan.support_weights().toarray()
    np.testing.assert_allclose(W @ np.broadcast_to(shift, (S.size, 3)), dX, atol=1e-12)


@pytest.mark.parametrize("join", JOINS)
def test_jacobian_is_rotation_equivariant(join, rng):
    """Rotating the path and the support points by ``Q`` maps ``J`` to ``Q J Qᵀ`` blockwise."""
    P = _helix()
    S = downsample(P, 16, method="sma")
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    Q *= np.sign(np.linalg.det(Q))
    Y = P[S] + rng.normal(scale=0.02, size=(S.size, 3))
    J = multires_jacobian(Deformer(P, S, n_support=S.size, join=join).plan, Y).toarray()
    Jq = multires_jacobian(
        Deformer(P @ Q.T, S, n_support=S.size, join=join).plan, Y @ Q.T
    ).toarray()
    n, m = P.shape[0], S.size
    J = J.reshape(n, 3, m, 3)
    Jq = Jq.reshape(n, 3, m, 3)
    np.testing.assert_allclose(Jq, np.einsum("ab,ibkc,dc->iakd", Q, J, Q), atol=1e-10)


@pytest.mark.parametrize("adaption", ["tangent", "arun"])
def test_jacobian_for_any_adaption_iteration_count(adaption, rng):
    """The adaptive default (one round when every support point is fixed) and fixed counts
    give the same path and Jacobian, and it matches central differences of the default."""
    P = _helix()
    S = downsample(P, 16, method="sma")
    Y = P[S] + rng.normal(scale=0.02, size=(S.size, 3))
    opts = dict(n_support=S.size, adaption=adaption, scaling="both")
    d = Deformer(P, S, **opts)
    assert d.plan.adaptive
    J = multires_jacobian(d.plan, Y).toarray()
    assert d.plan.last_iterations == 0  # the Jacobian runs no adaption of its own
    assert _rel(J, _fd_jacobian(d, Y)) < 1e-6
    assert d.plan.last_iterations == 1
    fixed = Deformer(P, S, iterations=4, **opts)
    np.testing.assert_array_equal(fixed.deform(Y), d.deform(Y))
    np.testing.assert_array_equal(multires_jacobian(fixed.plan, Y).toarray(), J)


@settings(max_examples=15, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    m=st.integers(4, 12),
    scale=st.floats(0.0, 0.05),
    join=st.sampled_from(JOINS),
)
def test_jacobian_property(seed, m, scale, join):
    rng = np.random.default_rng(seed)
    P = _helix(90)
    S = downsample(P, m, method="every")
    d = Deformer(P, S, n_support=S.size, join=join)
    Y = P[S] + rng.normal(scale=scale, size=(S.size, 3))
    assert _rel(multires_jacobian(d.plan, Y).toarray(), _fd_jacobian(d, Y)) < 1e-5


def test_jacobian_errors():
    P = _helix(60)
    S = downsample(P, 8, method="sma")
    d = Deformer(P, S, n_support=S.size)
    with pytest.raises(InputError, match=r"shape \(8, 3\)"):
        multires_jacobian(d.plan, np.zeros((7, 3)))
    with pytest.raises(InputError, match="every support point a hard constraint"):
        multires_jacobian(Deformer(P, [0, 59], n_support=8).plan, np.zeros((8, 3)))
    with pytest.raises(InputError, match="every support point a hard constraint"):
        multires_jacobian(Deformer(P, S, n_support=S.size, omega=10.0).plan, P[S])
    with pytest.raises(InputError, match="3-D"):
        P2 = P[:, :2].copy()
        multires_jacobian(Deformer(P2, [0, 30, 59], n_support=3).plan, P2[[0, 30, 59]])


@pytest.mark.parametrize("join", JOINS)
def test_vjp_equals_the_transposed_jacobian(join, rng):
    P = _straight_then_curved()
    S = np.array(_MIXED_S)
    d = Deformer(P, S, n_support=S.size, scaling="reconstruction", weights="scale", join=join)
    Y = P[S] + rng.normal(scale=0.01, size=(S.size, 3))
    gX = rng.normal(size=P.shape)
    J = multires_jacobian(d.plan, Y)
    np.testing.assert_allclose(
        multires_vjp(d.plan, Y, gX), (J.T @ gX.ravel()).reshape(-1, 3), rtol=1e-12, atol=1e-12
    )
    with pytest.raises(InputError, match=r"gX.*shape \(120, 3\)"):
        multires_vjp(d.plan, Y, gX[:-1])


@pytest.mark.parametrize("join", JOINS)
def test_dense_jacobian_is_the_sparse_one_and_matches_finite_differences(join, rng):
    P = _straight_then_curved()
    S = np.array(_MIXED_S)
    d = Deformer(P, S, n_support=S.size, scaling="reconstruction", weights="scale", join=join)
    Y = P[S] + rng.normal(scale=0.01, size=(S.size, 3))
    dense = multires_jacobian_dense(d.plan, Y)
    assert dense.shape == (P.shape[0], 3, 3 * S.size)
    np.testing.assert_array_equal(dense.reshape(3 * P.shape[0], -1),
                                  multires_jacobian(d.plan, Y).toarray())  # fmt: skip
    assert _rel(dense.reshape(3 * P.shape[0], -1), _fd_jacobian(d, Y)) < 1e-6
