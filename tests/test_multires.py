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


@pytest.mark.parametrize("join", ["c1", "c2"])
def test_closed_form_segments_match_banded_qr(spatial_comparison, join):
    """The uniform-weight closed form and the general banded QR solve the same problem."""
    P, idx, pos = spatial_comparison
    d = Deformer(P, idx, n_support=12, join=join)
    X_closed = d.deform(pos)
    d.plan.uniform = False
    X_qr = d.deform(pos)
    np.testing.assert_allclose(X_closed, X_qr, atol=1e-9)


def test_c2_closed_form_on_long_and_unit_segments(rng):
    """Support spacings from 1 to 9 000 samples: the moment equations and the banded QR agree."""
    P = helix(10_000, turns=5.0)
    S = np.array([0, 1, 2, 5, 9, 10, 30, 31, 100, 200, 201, 9_200, 9_997, 9_998, 9_999])
    d = Deformer(P, S, n_support=S.size, join="c2", scaling="reconstruction")
    Y = P[S] + rng.normal(scale=0.05, size=(S.size, 3))
    X_closed = d.deform(Y)
    d.plan.uniform = False
    np.testing.assert_allclose(X_closed, d.deform(Y), atol=1e-8)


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


@pytest.mark.parametrize("join", ["c1", "c2"])
@pytest.mark.parametrize("weights", ["uniform", "scale"])
def test_support_weights_are_the_exact_linear_map_for_fixed_rotations(
    spatial_comparison, rng, weights, join
):
    P, idx, pos = spatial_comparison
    plan = Deformer(P, idx, n_support=20, weights=weights, join=join).plan
    Phat, Rhat, shat, That = plan.adapt(pos)
    W = plan.support_weights()
    assert W.shape == (P.shape[0], plan.S.size)
    np.testing.assert_allclose(W.sum(axis=1), 1.0, atol=1e-12)  # translations move X rigidly
    dP = rng.normal(scale=0.1, size=Phat.shape)
    X0 = plan.reconstruct(Phat, Rhat, shat, That)
    X1 = plan.reconstruct(Phat + dP, Rhat, shat, That)
    np.testing.assert_allclose(X1 - X0, W @ dP, atol=1e-10)
    np.testing.assert_allclose(X0, plan.deform(pos), atol=1e-12)


# --- the curvature-continuous join (join="c2", §3.5 with the support points' own rows) ---


def _c2_reference(plan, Phat, Rhat, shat, scale):
    """The c2 reconstruction by a dense least-squares solve: the interior rows of ``L``
    (Eq. (3)), their targets the SLERPed (scipy) and stretched ``δ_i``, the support points
    eliminated."""
    from scipy.spatial.transform import Slerp

    from wamopt.deformation import laplacian

    P, S = plan.P, plan.S
    n, m = P.shape[0], S.size
    L = laplacian(P, "scale" if not plan.uniform else "uniform").toarray()
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))]
    sbar = np.array([shat[max(k - 1, 0) : k + 1].mean() for k in range(m)])
    D = np.empty_like(P)
    for k in range(m - 1):
        a, b = S[k], S[k + 1]
        rows = np.arange(a, b + 1 if k == m - 2 else b)
        tau = (s[rows] - s[a]) / (s[b] - s[a])
        Ri = Slerp([0.0, 1.0], Rotation.from_matrix(Rhat[k : k + 2]))(tau).as_matrix()
        f = (1 - tau) * sbar[k] + tau * sbar[k + 1] if scale else np.ones_like(tau)
        D[rows] = f[:, None] * np.einsum("iab,ib->ia", Ri, L[rows] @ P)
    free = np.setdiff1d(np.arange(n), S)
    X = np.empty_like(P)
    X[S] = Phat
    rows = slice(1, n - 1)
    X[free] = np.linalg.lstsq(L[rows][:, free], (D - L[:, S] @ Phat)[rows], rcond=None)[0]
    return X


@pytest.mark.parametrize("scaling", ["none", "reconstruction"])
@pytest.mark.parametrize("weights", ["uniform", "scale"])
def test_c2_join_equals_a_dense_reference_solve(rng, scaling, weights):
    P = helix(90) + 0.01 * rng.normal(size=(90, 3))
    idx = np.array([0, 30, 31, 89])
    pos = P[idx] + rng.normal(scale=0.2, size=(4, 3))
    plan = Deformer(P, idx, n_support=9, join="c2", scaling=scaling, weights=weights).plan
    Phat, Rhat, shat, That = plan.adapt(pos)
    X = plan.reconstruct(Phat, Rhat, shat, That)
    np.testing.assert_array_equal(X[plan.S], Phat)  # support points are hard
    X_ref = _c2_reference(plan, Phat, Rhat, shat, scaling != "none")
    np.testing.assert_allclose(X, X_ref, atol=1e-10)


def _third_differences(X):
    """``‖Δ³x‖`` between samples ``i`` and ``i + 3``: the jump of the second difference."""
    return np.linalg.norm(np.diff(X, 3, axis=0), axis=1)


def _jump_ratios(X, S):
    """At every support point with ≥ 6 samples on both sides: the largest jump of the
    second difference across it (``Δ³`` windows touching ``S − 1 … S + 1``) over the
    larger of the jumps three samples away on either side (1 for a smooth curve)."""
    j3 = _third_differences(X)
    return np.array([
        max(j3[s - 2], j3[s - 1]) / max(j3[s - 5], j3[s + 2])
        for k, s in enumerate(S[1:-1], start=1)
        if s - S[k - 1] >= 6 and S[k + 1] - s >= 6
    ])  # fmt: skip


@pytest.mark.parametrize("scaling", ["none", "reconstruction"])
@pytest.mark.parametrize("adaption", ADAPTIONS)
def test_c2_join_has_no_curvature_jump_at_support_points(spatial_comparison, adaption, scaling):
    """C¹ segments meet with a jump of the second difference at support points (measured:
    median ratio 2.8–4.2 on this helix); the c2 join's is the size of its neighbours'."""
    P, idx, pos = spatial_comparison
    ratios = {}
    for join in ("c1", "c2"):
        d = Deformer(P, idx, adaption=adaption, scaling=scaling, join=join)
        X = d.deform(pos)
        np.testing.assert_array_equal(X[idx], pos)
        ratios[join] = _jump_ratios(X, d.support_indices)
    assert np.median(ratios["c1"]) > 2.0  # the C¹ joins are visible: the measure can fail
    assert ratios["c2"].max() < 1.1
    assert ratios["c2"].min() > 0.9


def test_c2_join_is_no_less_similar_than_c1(spatial_comparison):
    P, idx, pos = spatial_comparison
    e2 = {j: similarity(P, multires(P, idx, pos, join=j), "E2") for j in ("c1", "c2")}
    assert e2["c2"] <= e2["c1"]


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), adaption=st.sampled_from(ADAPTIONS))
def test_c2_join_rigid_motion_equivariance_and_identity(seed, adaption):
    rng = np.random.default_rng(seed)
    P = helix(200) + 0.01 * rng.normal(size=(200, 3))
    idx = np.array([0, 60, 140, 199])
    opts = dict(adaption=adaption, join="c2", scaling="reconstruction")
    np.testing.assert_allclose(multires(P, idx, P[idx], **opts), P, atol=1e-9)
    pos = P[idx] + rng.normal(scale=0.3, size=(4, 3))
    Q = Rotation.random(random_state=seed).as_matrix()
    t = rng.normal(size=3)
    X = multires(P, idx, pos, **opts)
    Y = multires(P @ Q.T + t, idx, pos @ Q.T + t, **opts)
    np.testing.assert_allclose(Y, X @ Q.T + t, atol=1e-7)


@pytest.mark.parametrize("scaling", ["none", "reconstruction"])
def test_c2_join_on_planar_paths(scaling):
    t = np.linspace(0, 4 * np.pi, 400)
    P = np.c_[t, np.sin(t)]
    idx = np.array([0, 200, 399])
    pos = P[idx] + [[0, 0], [0, 1.0], [0.5, 0.5]]
    d = Deformer(P, idx, adaption="arun", scaling=scaling, join="c2")
    X = d.deform(pos)
    np.testing.assert_array_equal(X[idx], pos)
    r = _jump_ratios(X, d.support_indices)  # c1 here: median 3.6, max 7.0
    assert r.max() < 1.5  # the sinusoid's own Δ³ varies by up to ±40 % over 6 samples
    assert 0.9 < np.median(r) < 1.1


@pytest.mark.parametrize("shape", ["line", "helix"])
def test_c2_join_spacing_follows_the_support_points(shape):
    """Samples are at uniform times, so their spacing is the tool speed. Shrinking a path
    uniformly through all its support points must shrink every edge alike: the c2 join has
    no handle (and no end row) that keeps an original edge length."""
    n = 120
    s = np.linspace(0.0, 1.0, n)
    P = np.c_[s, 0.5 * s, 0 * s] if shape == "line" else helix(n)
    S = downsample(P, 12, method="every")
    scalings = ["none", "reconstruction"] if shape == "line" else ["reconstruction"]
    for scaling in scalings:
        X = Deformer(P, S, n_support=S.size, join="c2", scaling=scaling).deform(0.6 * P[S])
        np.testing.assert_allclose(X, 0.6 * P, atol=1e-12)
    # the paper's C¹ handles keep the original edge at every support point (the measure fails)
    X = Deformer(P, S, n_support=S.size, join="c1", scaling="none").deform(0.6 * P[S])
    edges = np.linalg.norm(np.diff(X, axis=0), axis=1)
    assert edges.max() / edges.min() > 1.5
