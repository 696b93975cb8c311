"""The motion-quality figures against closed-form values."""

import numpy as np
import pytest

from wamopt.errors import InputError
from wamopt.optimize import (
    jerk_integral,
    max_deviation,
    max_turning_deg,
    motion_quality,
    peak_joint_acceleration,
    ripple_index,
)

T = np.linspace(0.0, 2.0, 201)


def test_jerk_of_a_cubic_is_its_constant_third_derivative():
    # q = a t³: q⃛ = 6a exactly, and the third difference of a cubic is exact
    a = np.array([0.3, -1.2])
    Q = T[:, None] ** 3 * a[None, :]
    h = T[1] - T[0]
    expected = (T.size - 3) * h * float(np.sum((6 * a) ** 2))
    assert jerk_integral(Q, T) == pytest.approx(expected, rel=1e-9)
    assert jerk_integral(T[:, None] ** 2 * a, T) == pytest.approx(0.0, abs=1e-12)


def test_peak_acceleration_of_a_parabola_and_a_sine():
    Q = 0.5 * 1.7 * T[:, None] ** 2
    assert peak_joint_acceleration(Q, T) == pytest.approx(1.7, rel=1e-9)
    w = 3.0
    S = np.sin(w * T)[:, None]
    assert peak_joint_acceleration(S, T) == pytest.approx(w * w, rel=2e-3)


def test_ripple_of_a_single_hump_and_of_an_oscillation():
    # speed profile s(t) = sin(pi t / 2) on [0, 2] (q = antiderivative): one hump, ends 0
    q = (1 - np.cos(np.pi * T / 2)) * 2 / np.pi
    s = np.sin(np.pi * T / 2)
    hump = 2 * (s.max() - 0.0) / s.mean()
    assert ripple_index(q[:, None], T) == pytest.approx(hump, rel=2e-2)
    # a constant speed 1 with ±0.1 ripple at 5 periods: TV ≈ 4·0.1·5 = 2, mean 1
    qr = T + 0.1 / (2 * np.pi * 2.5) * -np.cos(2 * np.pi * 2.5 * T)
    assert ripple_index(qr[:, None], T) == pytest.approx(2.0, rel=3e-2)
    assert ripple_index(np.zeros((T.size, 2)), T) == 0.0


def test_turning_of_a_straight_path_a_corner_and_a_circle():
    line = np.outer(T, [1.0, 2.0, -0.5])
    assert max_turning_deg(line) == pytest.approx(0.0, abs=1e-6)
    corner = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [1, 1, 0]], dtype=float)  # rest skipped
    assert max_turning_deg(corner) == pytest.approx(90.0)
    phi = np.linspace(0, np.pi, 181)  # 1° per edge
    circle = np.c_[np.cos(phi), np.sin(phi), 0 * phi]
    assert max_turning_deg(circle) == pytest.approx(1.0, rel=1e-9)


def test_deviation_is_the_largest_pointwise_distance():
    P = np.outer(T, [1.0, 0.0, 0.0])
    X = P.copy()
    X[17] += [0.0, 0.03, 0.04]
    assert max_deviation(X, P) == pytest.approx(0.05)
    q = motion_quality(np.c_[T, T], X, P, T)
    assert list(q) == [
        "jerk_integral", "peak_joint_acceleration", "ripple_index", "max_turning_deg",
        "max_deviation",
    ]  # fmt: skip


def test_non_uniform_times_are_rejected():
    t = T.copy()
    t[5] += 1e-3
    with pytest.raises(InputError, match="times"):
        jerk_integral(np.c_[T], t)
