"""The joint-acceleration limit of the constrained upper level (|q̈_ij| ≤ a_max).

The operator against ``numpy.gradient`` twice (what ``peak_joint_acceleration`` reports), the
constraint rows' gradients against central differences, the limit at the result, its cost in
c_τ, and the error naming the key (the scenarios' figures: ``test_scenario_quality.py``).
"""

from __future__ import annotations

import numpy as np
import pytest
from _scenarios import rel

from wamopt.errors import InfeasibleError
from wamopt.optimize import ConstrainedOptions, constrained_solve
from wamopt.optimize import constrained as C
from wamopt.optimize.quality import peak_joint_acceleration


def test_operator_is_numpy_gradient_twice(problem, rng):
    model = C._Model(problem, problem.Y0)
    Q = rng.normal(size=(problem.times.size, 4))
    ref = np.gradient(np.gradient(Q, problem.times, axis=0), problem.times, axis=0)
    np.testing.assert_allclose(model.A @ Q, ref, rtol=0, atol=1e-9 * np.abs(ref).max())
    assert peak_joint_acceleration(Q, problem.times) == pytest.approx(np.abs(ref).max())


def test_acceleration_rows_gradients_are_exact(problem, start):
    """Every acceleration row SLSQP sees, in its variables z, against central differences."""
    model = C._Model(problem, start.Y)
    y = model.y(start.Y)
    pt = model.point(y)
    assert model.linearise(pt)
    peak = float(np.abs(pt.A).max())
    o = ConstrainedOptions(e_prime_limit=0.01, max_joint_acceleration=0.9 * peak)
    a_max = model.acceleration_limit(o)
    assert a_max == pytest.approx(0.9 * peak)
    s = C._Solve(model, "c_tau", y, model.gauss_newton(pt), o, o.e_prime_limit, a_max)
    s.activate(pt)
    assert s.acc.shape[0] >= 2 and set(np.unique(s.acc[:, 2])) <= {-1, 1}
    first = 1 + s.pairs.shape[0]  # after the E′ row and the distance rows
    rows = slice(first, first + s.acc.shape[0])
    z = 1e-3 * np.linspace(-1.0, 1.0, y.size)
    Jc = s.cons_jac(z)[rows]
    h = 1e-4
    fd = np.zeros_like(Jc)
    for k in range(z.size):
        zp, zm = z.copy(), z.copy()
        zp[k] += h
        zm[k] -= h
        fd[:, k] = (s.cons(zp)[rows] - s.cons(zm)[rows]) / (2 * h)
    for r in range(Jc.shape[0]):
        assert rel(Jc[r], fd[r]) < 1e-5, r


def test_the_limit_holds_at_the_result_and_costs_c_tau(problem, start):
    free = constrained_solve(
        problem, start, ConstrainedOptions(e_prime_limit=2e-3, acceleration_factor=None)
    ).evaluation
    peak = peak_joint_acceleration(free.tracking.q, problem.times)
    a_max = 0.8 * peak
    o = ConstrainedOptions(e_prime_limit=2e-3, max_joint_acceleration=a_max)
    capped = constrained_solve(problem, start, o).evaluation
    assert peak_joint_acceleration(capped.tracking.q, problem.times) <= a_max
    assert capped.e_prime <= 2e-3 and capped.min_distance > problem.required_distance
    assert capped.c_tau >= free.c_tau * (1 - 1e-9)  # a constraint more cannot help


def test_a_factor_of_zero_is_no_limit(problem):
    model = C._Model(problem, problem.Y0)
    assert model.acceleration_limit(ConstrainedOptions(acceleration_factor=0.0)) is None
    demo = problem.track(problem.P).q
    a = model.acceleration_limit(ConstrainedOptions(acceleration_factor=2.0))
    assert a == pytest.approx(2.0 * peak_joint_acceleration(demo, problem.times))


def test_an_unreachable_limit_names_its_key(problem, start):
    o = ConstrainedOptions(e_prime_limit=2e-3, max_joint_acceleration=1e-3, max_iterations=20)
    with pytest.raises(InfeasibleError, match=r"optimizer\.max_joint_acceleration") as exc:
        constrained_solve(problem, start, o)
    assert exc.value.reason == "joint_acceleration"


def test_c_tau_non_increasing_in_the_limit_with_a_binding_acceleration_limit(problem, start):
    """0.5 rad/s² binds at the tighter E′ limits (their peaks end on it)."""
    costs, peaks = [], []
    for eps in (2e-4, 1e-3, 5e-3):
        o = ConstrainedOptions(e_prime_limit=eps, max_joint_acceleration=0.5)
        ev = constrained_solve(problem, start, o).evaluation
        assert ev.e_prime <= eps and ev.min_distance > problem.required_distance
        peaks.append(peak_joint_acceleration(ev.tracking.q, problem.times))
        costs.append(ev.c_tau)
    assert max(peaks) <= 0.5
    assert peaks[0] > 0.5 * (1 - 1e-5)  # active
    assert costs[0] >= costs[1] >= costs[2]
