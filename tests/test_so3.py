"""The one SO(3) logarithm (wamopt.so3) against SciPy's, at every angle including near 0
and near the half turn, and its round trip with the exponential and the hat map."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, seed, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from wamopt.so3 import log_axis_angle, log_into, rodrigues_into, skew_into

#: Angles [rad]: generic, near 0 and near π (to within 1e-12 of both), the half turn itself.
ANGLES = [
    0.0,
    1e-15,
    1e-12,
    1e-9,
    1e-6,
    1e-4,
    0.3,
    1.0,
    2.0,
    2.2142974355881813,  # 2 atan 2: where the axis formula switches
    2.5,
    np.pi - 1e-2,
    np.pi - 1e-4,
    np.pi - 1e-6,
    np.pi - 1e-9,
    np.pi - 1e-12,
    np.pi,
]

unit_axes = (
    st.tuples(*[st.floats(-1.0, 1.0)] * 3)
    .filter(lambda a: np.linalg.norm(a) > 0.1)
    .map(lambda a: np.asarray(a) / np.linalg.norm(a))
)


def _reference(R: np.ndarray) -> np.ndarray:
    """SciPy's rotation vector of ``R`` (via its quaternion), ``array, shape (3,)``."""
    return Rotation.from_matrix(R).as_rotvec()


def _assert_log_matches(R: np.ndarray, th: float) -> None:
    w = np.empty(3)
    log_into(R, w)
    ref = _reference(R)
    if np.pi - th < 1e-12:  # a half turn: θ a and −θ a are the same rotation
        ref = ref if ref @ w >= 0 else -ref
    np.testing.assert_allclose(w, ref, rtol=0, atol=4e-16 * max(1.0, th))
    axis = np.empty(3)
    angle = log_axis_angle(R, axis)
    assert 0.0 <= angle <= np.pi
    assert abs(angle - np.linalg.norm(ref)) <= 4e-16 * max(1.0, th)
    assert abs(np.linalg.norm(axis) - 1.0) <= 4e-16


@pytest.mark.parametrize("th", ANGLES)
def test_log_matches_scipy_at_every_angle(th, rng):
    for _ in range(50):
        a = rng.normal(size=3)
        a /= np.linalg.norm(a)
        _assert_log_matches(Rotation.from_rotvec(th * a).as_matrix(), th)


@seed(20261215)
@settings(max_examples=200, deadline=None)
@given(
    a=unit_axes,
    th=st.one_of(
        st.floats(0.0, np.pi),
        st.floats(-12.0, -1.0).map(lambda e: 10.0**e),
        st.floats(-12.0, -1.0).map(lambda e: np.pi - 10.0**e),
    ),
)
def test_log_matches_scipy_property(a, th):
    _assert_log_matches(Rotation.from_rotvec(th * a).as_matrix(), th)


def test_identity_has_angle_zero_and_the_x_axis():
    axis = np.empty(3)
    assert log_axis_angle(np.eye(3), axis) == 0.0
    assert axis.tolist() == [1.0, 0.0, 0.0]


@pytest.mark.parametrize("th", ANGLES[1:])
def test_exp_of_log_is_the_rotation(th, rng):
    a = rng.normal(size=3)
    a /= np.linalg.norm(a)
    R = Rotation.from_rotvec(th * a).as_matrix()
    axis = np.empty(3)
    angle = log_axis_angle(R, axis)
    E = np.empty((3, 3))
    rodrigues_into(axis[0], axis[1], axis[2], np.cos(angle), np.sin(angle), E)
    np.testing.assert_allclose(E, R, rtol=0, atol=2e-15)


def test_skew_is_the_cross_product(rng):
    a, b = rng.normal(size=(2, 3))
    K = np.empty((3, 3))
    skew_into(a, K)
    np.testing.assert_allclose(K @ b, np.cross(a, b), rtol=0, atol=1e-15)
    np.testing.assert_array_equal(K, -K.T)
