"""The multiresolution method (§3.3–3.5): the paper's spatial comparison and invariants."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import helix, rotate_far_half
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from wamopt import Deformer, arap, downsample, lte, multires, similarity
from wamopt.deformation.geometry import turning_angles

ADAPTIONS = ["tangent", "arun", "arap"]


@pytest.fixture(scope="module")
def spatial_comparison():
    P = helix(500)
    idx, pos = rotate_far_half(P)
    return P, idx, pos


def test_default_meets_constraints_is_c1_and_close_to_arap(spatial_comparison):
    P, idx, pos = spatial_comparison
    d = Deformer(P, idx)
    X = d.deform(pos)
    length = np.linalg.norm(np.diff(P, axis=0), axis=1).sum()
    assert np.abs(X[idx] - pos).max() <= 1e-3 * length
    S = d.support_indices
    own_turning = turning_angles(P).max()
    assert turning_angles(X)[S[1:-1] - 1].max() <= own_turning * (1 + 1e-6)
    e2 = similarity(P, X, "E2")
    assert e2 <= 1.5 * similarity(P, arap(P, idx, pos, iterations=10), "E2")


def test_paper_tangent_variant_halves_lte(spatial_comparison):
    P, idx, pos = spatial_comparison
    e2_tangent = similarity(P, multires(P, idx, pos, adaption="tangent"), "E2")
    assert e2_tangent <= 0.5 * similarity(P, lte(P, idx, pos), "E2")


@pytest.mark.parametrize("adaption", ADAPTIONS)
@pytest.mark.parametrize("downsample_method", ["every", "sma", "fft"])
def test_identity_when_nothing_moves(adaption, downsample_method):
    P = helix(300)
    idx = np.array([0, 120, 299])
    X = multires(P, idx, P[idx], adaption=adaption, downsample=downsample_method)
    np.testing.assert_allclose(X, P, atol=1e-9)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), adaption=st.sampled_from(ADAPTIONS))
def test_rigid_motion_equivariance(seed, adaption):
    rng = np.random.default_rng(seed)
    P = helix(200) + 0.01 * rng.normal(size=(200, 3))
    idx = np.array([0, 60, 140, 199])
    pos = P[idx] + rng.normal(scale=0.3, size=(4, 3))
    Q = Rotation.random(random_state=seed).as_matrix()
    t = rng.normal(size=3)
    X = multires(P, idx, pos, adaption=adaption)
    Y = multires(P @ Q.T + t, idx, pos @ Q.T + t, adaption=adaption)
    np.testing.assert_allclose(Y, X @ Q.T + t, atol=1e-7)


def test_lte_and_arap_equivariance(rng):
    P = helix(150)
    idx = np.array([0, 75, 149])
    pos = P[idx] + rng.normal(scale=0.2, size=(3, 3))
    Q = Rotation.random(random_state=3).as_matrix()
    t = np.array([0.3, -1.0, 2.0])
    for f in (lte, arap):
        np.testing.assert_allclose(
            f(P @ Q.T + t, idx, pos @ Q.T + t), f(P, idx, pos) @ Q.T + t, atol=1e-9
        )


def test_deformer_equals_function_and_is_reusable(spatial_comparison, rng):
    P, idx, pos = spatial_comparison
    d = Deformer(P, idx, n_support=24, adaption="arun", scaling="none")
    for _ in range(3):
        new = pos + rng.normal(scale=0.05, size=pos.shape)
        np.testing.assert_array_equal(
            d.deform(new), multires(P, idx, new, n_support=24, adaption="arun", scaling="none")
        )
    for method in ("lte", "arap"):
        np.testing.assert_array_equal(
            Deformer(P, idx, method=method).deform(pos),
            (lte if method == "lte" else arap)(P, idx, pos),
        )


def test_closed_form_segments_match_banded_qr(spatial_comparison):
    """The uniform-weight closed form and the general banded QR solve the same problem."""
    P, idx, pos = spatial_comparison
    d = Deformer(P, idx, n_support=12)
    X_closed = d.deform(pos)
    d.plan.uniform = False
    X_qr = d.deform(pos)
    np.testing.assert_allclose(X_closed, X_qr, atol=1e-9)


@pytest.mark.parametrize("scaling", ["none", "reconstruction", "both"])
def test_scaling_variants_and_planar_paths(scaling):
    t = np.linspace(0, 4 * np.pi, 400)
    P = np.c_[t, np.sin(t)]
    idx = np.array([0, 200, 399])
    pos = P[idx] + [[0, 0], [0, 1.0], [0.5, 0.5]]
    X = multires(P, idx, pos, adaption="arun", scaling=scaling)
    np.testing.assert_allclose(X[idx], pos, atol=1e-12)
    assert np.isfinite(X).all()


def test_soft_constraints_approach_hard_ones(spatial_comparison):
    P, idx, pos = spatial_comparison
    hard = multires(P, idx, pos)
    soft = multires(P, idx, pos, omega=1e6)
    np.testing.assert_allclose(soft, hard, atol=1e-6)


@pytest.mark.parametrize("method", ["every", "sma", "fft"])
def test_downsample_contract(rng, method):
    P = helix(300) + 0.01 * rng.normal(size=(300, 3))
    keep = [5, 150, 151]
    S = downsample(P, 20, method=method, keep=keep)
    assert S.size == 20
    assert np.all(np.diff(S) > 0)
    assert {0, 299, *keep} <= set(S.tolist())


def test_lowpass_downsampling_prefers_points_near_the_smooth_curve():
    # A clean sinusoid with a few outliers: the low-pass choice avoids them (Fig. 1).
    t = np.linspace(0, 4 * np.pi, 400)
    P = np.c_[t, np.sin(t), np.zeros_like(t)]
    outliers = np.arange(10, 390, 20)
    P[outliers, 2] += 0.5
    picked_sma = np.intersect1d(downsample(P, 20, method="sma"), outliers).size
    picked_every = np.intersect1d(downsample(P, 20, method="every"), outliers).size
    assert picked_sma == 0
    assert picked_every > 0


@pytest.mark.parametrize("weights", ["uniform", "scale"])
def test_support_weights_are_the_exact_linear_map_for_fixed_rotations(
    spatial_comparison, rng, weights
):
    P, idx, pos = spatial_comparison
    plan = Deformer(P, idx, n_support=20, weights=weights).plan
    Phat, Rhat, shat, That = plan.adapt(pos)
    W = plan.support_weights()
    assert W.shape == (P.shape[0], plan.S.size)
    np.testing.assert_allclose(W.sum(axis=1), 1.0, atol=1e-12)  # translations move X rigidly
    dP = rng.normal(scale=0.1, size=Phat.shape)
    X0 = plan.reconstruct(Phat, Rhat, shat, That)
    X1 = plan.reconstruct(Phat + dP, Rhat, shat, That)
    np.testing.assert_allclose(X1 - X0, W @ dP, atol=1e-10)
    np.testing.assert_allclose(X0, plan.deform(pos), atol=1e-12)
