"""The constrained upper level (optimizer.method = "constrained").

Gradients of every new term against central differences (E′ with its rotations refitted,
c_τ, arm–ball distances and the tube through IK and deformation), the constraints at the
result by python-fcl, c_τ non-increasing in ε, independence of a 1e-9 m perturbation of the
start, and the E′ limit below the minimal-deviation start.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from _scenarios import SMALL_WORLD, rel

from wamopt.errors import InfeasibleError
from wamopt.optimize import (
    ConstrainedOptions,
    Problem,
    central_differences,
    constrained_solve,
    frontier,
    minimal_deviation_start,
    warm_resolve,
)
from wamopt.optimize import constrained as C
from wamopt.robot import CollisionChecker, Sphere


def test_e_prime_gradient_is_exact(problem, rng):
    Y = problem.Y0 + rng.normal(scale=0.03, size=problem.Y0.shape)
    value, g = problem.e_prime_and_gradient(Y)
    assert value == pytest.approx(problem.e_prime(Y), rel=1e-12)
    fd = central_differences(problem.e_prime, Y, 1e-6)
    assert rel(g, fd) < 1e-7


def test_batched_sensitivity_jvp_matches_single_columns(problem, start, rng):
    from wamopt.robot import path_sensitivity

    sens = path_sensitivity(problem.robot, start.tracking)
    dX = rng.normal(size=(problem.P.shape[0], 3, 4))
    many = sens.jvp(dX)
    for k in range(4):
        np.testing.assert_allclose(many[:, :, k], sens.jvp(dX[:, :, k]), rtol=0, atol=1e-13)


@pytest.mark.parametrize("objective", ["c_tau", "start"])
def test_objective_and_constraint_gradients_are_exact(problem, start, objective):
    """What SLSQP sees, in its changed variables z: objective, E′ limit, every near-active
    distance and the tube, against central differences of the same functions."""
    o = ConstrainedOptions(e_prime_limit=0.01, max_deviation=0.05, constraint_activation=0.05)
    model = C._Model(problem, start.Y)
    y = model.y(start.Y)
    pt = model.point(y)
    assert model.linearise(pt)
    H = model.gauss_newton(pt)
    s = C._Solve(model, objective, y, H, o, o.e_prime_limit)
    assert s.activate(pt) and s.pairs.shape[0] >= 3 and s.tube.size == problem.P.shape[0] - 2
    z = 1e-3 * np.linspace(-1.0, 1.0, y.size)  # off the start, away from any kink
    g, Jc = s.jac(z), s.cons_jac(z)
    # z is scaled so that the Hessian is about I: h = 1e-4 keeps the truncation error tiny
    # and the rounding error of E′ ≈ 1e-9 m² (its sum of squares, 1e-17 m²) far below
    h = 1e-4
    fd_g = np.zeros_like(z)
    fd_c = np.zeros_like(Jc)
    for k in range(z.size):
        zp, zm = z.copy(), z.copy()
        zp[k] += h
        zm[k] -= h
        fd_g[k] = (s.fun(zp) - s.fun(zm)) / (2 * h)
        fd_c[:, k] = (s.cons(zp) - s.cons(zm)) / (2 * h)
    assert rel(g, fd_g) < 1e-5
    for r in range(Jc.shape[0]):
        assert rel(Jc[r], fd_c[r]) < 1e-5, r


def test_recentre_moves_the_frame_to_the_lagrangian_metric_only_where_e_prime_binds(
    problem, start, rng
):
    """A later active-set round restarts at ``y`` with ``Tᵀ (H_GN(y) + μ |∂²E′|) T / f₀ = I``,
    ``μ = λ f₀ / ε``, ``|∂²E′|`` the exact Hessian (dense central differences of the exact
    gradient here) with its eigenvalues' absolute values; with the E′ row's multiplier 0
    the frame stays. The changed variables still map to what SLSQP's callbacks see
    (gradient against central differences)."""
    o = ConstrainedOptions(e_prime_limit=0.01)
    model = C._Model(problem, start.Y)
    y_s = model.y(start.Y)
    pt = model.point(y_s)
    assert model.linearise(pt)
    s = C._Solve(model, "c_tau", y_s, model.gauss_newton(pt), o, o.e_prime_limit)
    y = y_s + 1e-3 * rng.standard_normal(y_s.size)
    T0 = s.T.copy()
    assert not s.recentre(y, np.array([0.0, 0.3]))  # E′ does not bind: nothing moves
    assert np.array_equal(s.T, T0) and s.origin is y_s
    lam = 0.02
    assert s.recentre(y, np.array([lam, 0.3]))
    np.testing.assert_allclose(s.yz(np.zeros(y.size)), y, rtol=0, atol=0)
    q = model.point(y)
    Y, cols, h = model.Y(y), model.cols, 1e-6
    HE = np.zeros((cols.size, cols.size))
    for k, c in enumerate(cols):
        dY = np.zeros(Y.size)
        dY[c] = h
        gp = problem.e_prime_and_gradient(Y + dY.reshape(Y.shape))[1].ravel()[cols]
        gm = problem.e_prime_and_gradient(Y - dY.reshape(Y.shape))[1].ravel()[cols]
        HE[:, k] = (gp - gm) / (2 * h)
    ev, V = np.linalg.eigh(0.5 * (HE + HE.T))
    H = model.gauss_newton(q) + lam * s.f0 / s.e_scale * (V * np.abs(ev)) @ V.T
    M = s.T.T @ H @ s.T / s.f0
    np.testing.assert_allclose(M, np.eye(y.size), rtol=0, atol=1e-5)
    z = 1e-3 * np.linspace(-1.0, 1.0, y.size)
    h = 1e-4
    fd = np.array([(s.fun(z + h * e) - s.fun(z - h * e)) / (2 * h) for e in np.eye(y.size)])
    assert rel(s.jac(z), fd) < 1e-5


def test_start_is_collision_free_with_small_deviation(problem, start):
    assert start.e_prime < 1e-4
    assert start.min_distance > problem.required_distance
    assert np.linalg.norm(start.X - problem.P, axis=1).max() < 0.1  # about the ball's size


def _check_feasible(problem, ev, limit, max_deviation=None):
    assert ev.e_prime <= limit
    fcl_report = CollisionChecker(problem.robot, problem.obstacles, backend="fcl")
    assert fcl_report.distances(ev.tracking.q).distance.min() > problem.margin
    lo, hi = problem.robot.lower, problem.robot.upper
    assert np.all((lo <= ev.tracking.q) & (ev.tracking.q <= hi))
    np.testing.assert_allclose(ev.X[problem.waypoint_indices], problem.waypoint_positions,
                               atol=1e-9)  # fmt: skip
    if max_deviation is not None:
        assert np.linalg.norm(ev.X - problem.P, axis=1).max() <= max_deviation + 1e-9


def test_result_is_feasible_and_c_tau_non_increasing_in_the_limit(problem, start):
    costs = []
    for eps in (2e-4, 1e-3, 5e-3):
        res = constrained_solve(problem, start, ConstrainedOptions(e_prime_limit=eps))
        _check_feasible(problem, res.evaluation, eps)
        assert res.evaluation.c_tau < start.c_tau
        costs.append(res.evaluation.c_tau)
    assert costs[0] >= costs[1] >= costs[2]


def test_tube_is_kept(problem, start):
    free = constrained_solve(problem, start, ConstrainedOptions(e_prime_limit=5e-3))
    dev = np.linalg.norm(free.evaluation.X - problem.P, axis=1).max()
    tube = 0.7 * dev
    res = constrained_solve(
        problem, start, ConstrainedOptions(e_prime_limit=5e-3, max_deviation=tube)
    )
    _check_feasible(problem, res.evaluation, 5e-3, tube)
    assert res.evaluation.c_tau >= free.evaluation.c_tau - 1e-9


def test_a_1e_9_perturbation_of_the_start_does_not_move_the_result(problem, start, rng):
    o = ConstrainedOptions(e_prime_limit=1e-3)
    base = constrained_solve(problem, start, o).evaluation.c_tau
    Y = start.Y.copy()
    Y[problem.free] += 1e-9 * rng.standard_normal(Y[problem.free].shape)
    moved = problem.evaluate(Y)
    again = constrained_solve(problem, moved, o).evaluation.c_tau
    assert abs(again - base) <= 1e-6 * base


def test_below_the_minimal_e_prime_is_infeasible_and_names_it(problem, start):
    with pytest.raises(InfeasibleError, match=f"{start.e_prime:.4g}") as err:
        constrained_solve(problem, start, ConstrainedOptions(e_prime_limit=0.5 * start.e_prime))
    assert err.value.reason == "e_prime_limit"
    res = constrained_solve(problem, start, ConstrainedOptions(e_prime_limit=1.05 * start.e_prime))
    _check_feasible(problem, res.evaluation, 1.05 * start.e_prime)


def test_warm_re_solve_after_the_ball_moves(problem, start):
    o = ConstrainedOptions(e_prime_limit=1e-3)
    first = constrained_solve(problem, start, o).evaluation
    for shift in ([0.01, 0, 0], [-0.01, 0, 0], [0, 0.01, 0], [0, -0.01, 0], [0, 0, 0.01]):
        moved = problem.with_obstacles([Sphere(tuple(np.add((0.65, 0.0, 0.45), shift)), 0.06)])
        warm = moved.evaluate(first.Y)
        if warm.min_distance < moved.required_distance:  # the moved ball reaches the arm
            break
    assert warm.min_distance < moved.required_distance
    res = warm_resolve(moved, first, o)  # SLSQP restores the margin
    _check_feasible(moved, res.evaluation, 1e-3)
    cold = constrained_solve(moved, minimal_deviation_start(moved, o), o)
    assert res.evaluation.c_tau <= cold.evaluation.c_tau * (1 + 1e-3)
    # the re-solve's looser default tolerance costs c_τ only in its last digits
    tight = warm_resolve(moved, first, o, tolerance=None)
    _check_feasible(moved, tight.evaluation, 1e-3)
    assert tight.iterations >= res.iterations
    assert abs(res.evaluation.c_tau - tight.evaluation.c_tau) <= 1e-5 * tight.evaluation.c_tau


def test_closed_form_distance_gradients_are_exact(problem, start, rng):
    checker = problem.checker
    assert checker.backend == "closed_form"
    Q = start.tracking.q + rng.normal(scale=0.05, size=start.tracking.q.shape)
    D = checker.distances(Q).distance
    pairs = np.argwhere(D < 0.3)
    d, g, exact = checker.distance_gradients(Q, pairs)
    np.testing.assert_allclose(d, D[pairs[:, 0], pairs[:, 1]], rtol=0, atol=1e-14)
    assert exact[d > 0].all() and exact.sum() >= 10
    h = 1e-6
    for t in np.flatnonzero(exact):
        i, j = pairs[t]
        fd = np.zeros(Q.shape[1])
        for a in range(Q.shape[1]):
            Qp, Qm = Q[i].copy(), Q[i].copy()
            Qp[a] += h
            Qm[a] -= h
            fd[a] = checker.distances(Qp).distance[0, j] - checker.distances(Qm).distance[0, j]
            fd[a] /= 2 * h
        np.testing.assert_allclose(g[t], fd, rtol=0, atol=1e-8 * max(1.0, np.abs(fd).max()))


SMALL = SMALL_WORLD + '[optimizer]\nmethod = "constrained"\ne_prime_limit = 1e-12\n'


def test_cli_below_the_minimal_e_prime_exits_1_naming_it_and_runs_at_1_05_times(tmp_path, capsys):
    import json
    import re

    from wamopt.cli import main

    f = tmp_path / "s.toml"
    f.write_text(SMALL)
    assert main(["run", str(f), "--out", str(tmp_path / "no"), "--quiet"]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "smallest E' found" in err
    e_min = float(re.search(r"found for a collision-free path, ([0-9.e+-]+)", err).group(1))
    out = tmp_path / "yes"
    assert main(["run", str(f), "--out", str(out), "--quiet", "--no-plot",
                 "--set", f"optimizer.e_prime_limit={1.05 * e_min!r}"]) == 0  # fmt: skip
    r = json.loads((out / "result.json").read_text())
    assert r["method"] == "constrained" and r["collision_free"]
    assert r["e_prime"] <= 1.05 * e_min
    for key in ("jerk_integral", "peak_joint_acceleration", "ripple_index", "max_turning_deg",
                "max_deviation"):  # fmt: skip
        assert np.isfinite(r[key]) and key in r["quality_demonstration"]


def test_a_ball_on_the_path_gives_a_detour_of_about_its_size(problem):
    """The tool must pass a ball centred on its path: forearm radius 0.05 + margin 0.02 +
    ball radius 0.05 = 0.12 m at least; the start may not wander off by metres (the
    repulsion start's failure mode)."""
    P = problem.P
    n = P.shape[0]
    pb = Problem(problem.robot, problem.times, P, [0, n - 1], P[[0, n - 1]],
                 [Sphere(tuple(P[n // 2]), 0.05)], n_support=8)  # fmt: skip
    start = minimal_deviation_start(pb)
    assert start.min_distance > pb.required_distance
    dev = np.linalg.norm(start.X - P, axis=1).max()
    assert 0.12 <= dev <= 0.3
    res = constrained_solve(pb, start, ConstrainedOptions(e_prime_limit=1e-3))
    _check_feasible(pb, res.evaluation, 1e-3)
    assert np.linalg.norm(res.evaluation.X - P, axis=1).max() <= 0.3


def test_method_registry_and_scenario_key_agree():
    import dataclasses

    from wamopt.errors import InputError, UnknownNameError
    from wamopt.optimize import METHODS
    from wamopt.scenario.config import OptimizerConfig, choices

    meta = {f.name: f for f in dataclasses.fields(OptimizerConfig)}["method"].metadata
    assert meta["kind"] == "choice"
    assert set(choices(meta)) == set(METHODS.names())
    with pytest.raises(UnknownNameError, match="'constrained', 'paper'"):
        METHODS.get("sqp")
    with pytest.raises(InputError, match="method"):
        OptimizerConfig(method="sqp")
    # every constrained option is an [optimizer] key (the runner passes them by name)
    names = {f.name for f in dataclasses.fields(OptimizerConfig)}
    assert {f.name for f in dataclasses.fields(ConstrainedOptions)} <= names


@pytest.mark.parametrize("name", ["wam4_ball", "wam4_two_balls", "wam4_via", "panda_ball"])
def test_shipped_scenarios_solve_with_the_constrained_method(name):
    from pathlib import Path

    from wamopt.scenario import load_scenario, run_scenario

    f = Path(__file__).resolve().parents[1] / "scenarios" / f"{name}.toml"
    r = run_scenario(load_scenario(f, ['optimizer.method="constrained"'])).result
    assert r["method"] == "constrained"
    assert r["collision_free"] and r["min_distance"] > r["safety_margin"]
    assert r["within_joint_limits"] and r["waypoint_error_max"] < 1e-9
    assert r["e_prime"] <= r["e_prime_limit"]
    assert r["cost_final"] < r["cost_initial"]


def test_a_collision_free_demonstration_is_its_own_start_and_a_zero_limit_works(problem):
    n = problem.P.shape[0]
    far = Problem(problem.robot, problem.times, problem.P, [0, n - 1], problem.P[[0, n - 1]],
                  [Sphere((0.65, 0.0, 1.45), 0.06)], n_support=8)  # fmt: skip
    start = minimal_deviation_start(far)
    np.testing.assert_array_equal(start.Y, far.Y0)
    res = constrained_solve(far, start, ConstrainedOptions(e_prime_limit=0.0))
    _check_feasible(far, res.evaluation, 1e-20)  # only E′-invisible (rigid) motions
    assert res.evaluation.c_tau <= start.c_tau


def test_a_short_screen_in_the_better_basin_is_finished():
    """At ε = 3e-4 on ``wam4_ball`` the start candidate that detours in front of the ball
    ends its screen a hair outside the limits. Ranked by its violation-inflated c_τ it is
    the one finished, so the result lies in the same basin as at 5e-4 (c_τ ≈ 14), not in
    the one above the ball (≈ 21) that ranking by strictly feasible points alone kept."""
    from pathlib import Path

    from wamopt.scenario import load_scenario, prepare

    f = Path(__file__).resolve().parents[1] / "scenarios" / "wam4_ball.toml"
    pb = prepare(load_scenario(f)).problem
    o3, o5 = ConstrainedOptions(e_prime_limit=3e-4), ConstrainedOptions(e_prime_limit=5e-4)
    st = minimal_deviation_start(pb, o3)
    c3 = constrained_solve(pb, st, o3).evaluation.c_tau
    c5 = constrained_solve(pb, st, o5).evaluation.c_tau
    assert c5 <= c3 <= 1.05 * c5


def test_frontier_is_feasible_monotone_and_in_the_given_order(problem, start):
    limits = [1e-3, 2e-4, 5e-3]
    runs = frontier(problem, start, limits, ConstrainedOptions())
    for eps, r in zip(limits, runs, strict=True):
        _check_feasible(problem, r.evaluation, eps)
    c = {eps: r.evaluation.c_tau for eps, r in zip(limits, runs, strict=True)}
    assert c[2e-4] >= c[1e-3] >= c[5e-3]
    assert c[5e-3] < start.c_tau


def test_homotopy_pulls_back_onto_the_limit(problem, start):
    free = constrained_solve(problem, start, ConstrainedOptions(e_prime_limit=np.inf))
    e_free = free.evaluation.e_prime
    for eps in (0.1 * e_free, 0.5 * e_free):
        Y = C._homotopy(problem, start.Y, free.evaluation.Y, eps)
        assert 0.999 * eps <= problem.e_prime(Y) <= eps
        t = (Y - start.Y) / (free.evaluation.Y - start.Y + 1e-300)
        moved = np.abs(free.evaluation.Y - start.Y) > 1e-9
        assert np.ptp(t[moved]) < 1e-9  # on the segment from the start to the free optimum
    Y = C._homotopy(problem, start.Y, free.evaluation.Y, 2.0 * e_free)
    np.testing.assert_array_equal(Y, free.evaluation.Y)  # the limit holds there already


@pytest.mark.parametrize("join", ["c2", "c1"])
def test_continuation_reaches_the_basin_in_front_of_the_ball_at_small_limits(join):
    """At ε = 1e-4 on ``wam4_ball`` a descent from the minimal-deviation start ends above the
    ball (c_τ 22.4); continuing from the free optimum down to ε keeps the detour in front of
    it (c_τ within 10 % of the one at 5e-4). The free optimum is no worse than the screened
    solve at a limit that does not bind (2e-3) — with the C¹ join SLSQP finds it only with
    the loose E′ row (without it, c_τ 20.1 against 13.8)."""
    from pathlib import Path

    from wamopt.scenario import load_scenario, prepare

    f = Path(__file__).resolve().parents[1] / "scenarios" / "wam4_ball.toml"
    pb = prepare(load_scenario(f, [f'deformation.join="{join}"'])).problem
    st = minimal_deviation_start(pb)
    o2 = ConstrainedOptions(e_prime_limit=2e-3)
    direct = constrained_solve(pb, st, o2, _direct=True).evaluation
    assert direct.e_prime < 2e-3  # does not bind: a free optimum
    free = C._free_optimum(pb, st, o2).evaluation
    assert free.c_tau <= direct.c_tau * (1 + 1e-6)
    c1 = constrained_solve(pb, st, ConstrainedOptions(e_prime_limit=1e-4)).evaluation.c_tau
    c5 = constrained_solve(pb, st, ConstrainedOptions(e_prime_limit=5e-4)).evaluation.c_tau
    assert free.c_tau <= c5 <= c1 <= 1.1 * c5


@pytest.mark.parametrize("ratio", [1.0, 0.5, True, "4", float("inf")])
def test_continuation_ratio_is_validated(ratio):
    from wamopt.errors import InputError

    with pytest.raises(InputError, match="continuation_ratio"):
        ConstrainedOptions(continuation_ratio=ratio)


def test_the_start_itself_is_screened_only_if_no_candidate_beats_it(problem, start, monkeypatch):
    """A screened solve runs ``start_candidates − 1`` shortened Newton steps; the start itself
    (where SLSQP's first step is about the full Newton step) only if none got below its c_τ."""
    firsts = []
    real = C._Solve.__init__

    def record(self, model, objective, y_s, *args, **kwargs):
        firsts.append(np.array(y_s))
        real(self, model, objective, y_s, *args, **kwargs)

    monkeypatch.setattr(C._Solve, "__init__", record)
    opts = ConstrainedOptions(e_prime_limit=0.05, start_candidates=3)
    res = C.constrained_solve(problem, start, opts, _direct=True)
    y_s = C._Model(problem, start.Y).y(start.Y)
    screened = firsts[:-1]  # the last one is the finish
    assert len(screened) == 2
    assert all(np.linalg.norm(y0 - y_s) > 1e-6 for y0 in screened)
    assert res.evaluation.c_tau < start.c_tau


def test_screens_shorten_on_while_none_beats_the_start(problem, start, monkeypatch):
    """If no screened start got below the start's c_τ, the start itself and up to
    ``_EXTRA_CANDIDATES`` further halvings of the Newton-step target are screened; one that
    does stops the search."""
    calls = []
    real = C._screen_value

    def none_better(s):
        value, y = real(s)
        calls.append(value)
        if len(calls) <= 4:
            return math.inf, y
        # the 5th screen succeeds: below the start's c_τ whatever its own value
        return min(value, 0.5 * start.c_tau), y

    monkeypatch.setattr(C, "_screen_value", none_better)
    opts = ConstrainedOptions(e_prime_limit=0.05, start_candidates=3)
    res = C.constrained_solve(problem, start, opts, _direct=True)
    assert len(calls) == 5  # 2 candidates, the start, 2 more: the second halving beat it
    assert res.evaluation.c_tau <= start.c_tau


def test_row_multipliers_fit_agrees_with_scipys():
    """Without SciPy's multipliers (SciPy < 1.15) the least-squares fit on the active rows
    gives the same KKT multipliers: min ‖z − a‖² s.t. b + A (z − z0) ≥ 0, two rows active."""
    import scipy.optimize as so

    a = np.array([2.0, 1.0, 1.0])
    A = np.array([[-1.0, 0.0, 0.0], [0.0, -1.0, -1.0], [0.0, 0.0, 1.0]])
    z0 = np.zeros(3)
    b = np.array([1.0, 0.5, 5.0])  # z_0 ≤ 1 and z_1 + z_2 ≤ 0.5 bind, z_2 ≥ -5 does not

    def value(z):
        return float((z - a) @ (z - a)), 2.0 * (z - a)

    res = so.minimize(value, z0, jac=True, method="SLSQP",
                      constraints=[C._linear_rows(A, b, z0)], options={"ftol": 1e-12})  # fmt: skip
    scipy_lam = C._row_multipliers(res, value, A, b, z0)
    del res["multipliers"]
    fit = C._row_multipliers(res, value, A, b, z0)
    # the closed form: z = (1, 0.25, 0.25), ∇f = 2 (z − a) = Aᵀ λ: λ = (2, 1.5, 0)
    np.testing.assert_allclose(res.x, [1.0, 0.25, 0.25], atol=1e-8)
    np.testing.assert_allclose(fit, [2.0, 1.5, 0.0], atol=1e-7)
    np.testing.assert_allclose(scipy_lam, fit, atol=1e-7)


def test_linearised_start_finishes_a_creeping_start_lower_and_feasible(monkeypatch):
    """``wam4_table``: the first SLSQP round creeps along the table's margin and stops at its
    cap; the linearised finish ends collision-free (python-fcl) with a lower start objective
    than that round's best point."""
    from pathlib import Path

    from wamopt.scenario import load_scenario, prepare

    f = Path(__file__).resolve().parents[1] / "scenarios" / "wam4_table.toml"
    pb = prepare(load_scenario(f)).problem
    o = ConstrainedOptions()
    seen = []
    real = C._linearised_start

    def spy(s, pairs):
        # it starts at the capped round's best point: that point's objective
        seen.append(C._start_objective(pb, s.m.Y(s.y_s), o.start_weight)[0])
        return real(s, pairs)

    monkeypatch.setattr(C, "_linearised_start", spy)
    st = minimal_deviation_start(pb, o)
    assert len(seen) == 1  # the round did not converge within its cap
    f_start = C._start_objective(pb, st.Y, o.start_weight)[0]
    assert f_start < seen[0]
    fcl = CollisionChecker(pb.robot, pb.obstacles, backend="fcl", tool_point=pb.tool_point)
    assert fcl.distances(st.tracking.q).distance.min() >= pb.required_distance


def test_start_hessian_matches_dense_central_differences(problem, rng):
    """The banded start Hessian (rotations re-fitted, 30 gradients) equals central differences
    of the exact gradient one coordinate at a time, and is not the fixed-rotation one."""
    Y = problem.Y0 + rng.normal(scale=0.01, size=problem.Y0.shape)
    w, h = 1e-3, 1e-6
    H = C._start_hessian(problem, Y, w, h)
    K = Y.size
    dense = np.empty((K, K))
    for k in range(K):
        E = np.zeros(K)
        E[k] = h
        E = E.reshape(Y.shape)
        gp = C._start_objective(problem, Y + E, w)[1]
        gm = C._start_objective(problem, Y - E, w)[1]
        dense[:, k] = ((gp - gm) / (2.0 * h)).ravel()
    dense = 0.5 * (dense + dense.T)
    np.testing.assert_allclose(H, dense, rtol=0.0, atol=1e-9 * np.abs(dense).max())
    fixed = problem.e_prime_hessian() + 2.0 * w / Y.shape[0] * np.eye(K)
    assert np.abs(H - fixed).max() > 1e-3 * np.abs(fixed).max()


def test_batched_e_prime_gradients_match_single_ones(problem, rng):
    """``Problem.e_prime_gradients`` gives ``e_prime_and_gradient``'s gradient path by path."""
    Ys = problem.Y0 + rng.normal(scale=0.02, size=(4, *problem.Y0.shape))
    G = problem.e_prime_gradients(Ys)
    for Y, g in zip(Ys, G, strict=True):
        np.testing.assert_allclose(g, problem.e_prime_and_gradient(Y)[1], rtol=0.0, atol=1e-14)


def test_start_subproblem_matches_plain_slsqp(problem, rng):
    """The linearised subproblem in the exact Hessian's metric (restarted) reaches the
    minimiser of plain SLSQP in ``d`` (identity metric, the trust region as bounds, run to a
    tight tolerance): min f(y_k + d) s.t. c + J d ≥ 0, |d|∞ ≤ Δ, with three rows that keep
    ``y_k + d`` 5 mm off the unconstrained minimiser ``y0`` (the demonstration)."""
    import scipy.optimize as so

    model = C._Model(problem, problem.Y0)
    y_k = model.y(problem.Y0) + rng.normal(scale=0.01, size=model.cols.size)
    K, w, f0, delta = y_k.size, 1e-3, 1e-4, 0.02
    J = rng.normal(size=(3, K))
    J /= np.linalg.norm(J, axis=1)[:, None]
    y0 = model.y(problem.Y0)
    c = J @ (y_k - y0) - 5e-3  # at d = y0 − y_k each row is 5 mm short
    floor = 2.0 * w / problem.Pc.shape[0] / f0
    d, f, lam = C._start_subproblem(model, y_k, c, J, delta, f0, w, floor, 500, 1e-12)

    def value(d):
        f, gY = C._start_objective(problem, model.Y(y_k + d), w)
        return f / f0, gY[model.rows].ravel() / f0

    ref = so.minimize(
        value, np.zeros(K), jac=True, method="SLSQP", bounds=[(-delta, delta)] * K,
        constraints=[C._linear_rows(J, c, np.zeros(K))], options={"maxiter": 5000, "ftol": 1e-14},
    )  # fmt: skip
    assert ref.success
    assert np.all(c + J @ d >= -1e-9) and np.abs(d).max() <= delta * (1 + 1e-9)
    assert f == pytest.approx(value(d)[0], rel=1e-12)
    assert ref.fun > 1e-3  # not the trivial return to y0
    assert f <= ref.fun * (1 + 1e-7)
    np.testing.assert_allclose(d, ref.x, atol=1e-6)
    assert lam.max() > 0.0  # a row binds
