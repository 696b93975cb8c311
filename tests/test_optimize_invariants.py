"""Optimiser invariants on a small WAM4 problem: waypoints fixed, collision-free with the
margin (python-fcl), E′ within the limit, joint limits kept, cost decreases, larger E′
limits never give a higher final cost, determinism, infeasibility reasons."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from wamopt.errors import InfeasibleError, InputError, UnknownNameError
from wamopt.optimize import DescentOptions, Problem, collision_free_start, gradient_descent
from wamopt.robot import CollisionChecker, RobotModel, Sphere
from wamopt.scenario.config import PathConfig
from wamopt.scenario.path import sinusoid

BALL = Sphere((0.65, 0.0, 0.45), 0.06)


@pytest.fixture(scope="module")
def robot():
    return RobotModel.wam4()


def _problem(robot, obstacles=(BALL,), via=None, n=80, m=10):
    t, P = sinusoid(PathConfig(samples=n))
    idx = [0, n - 1] if via is None else [0, n // 2, n - 1]
    pos = P[idx].copy()
    if via is not None:
        pos[1] = via
    return Problem(robot, t, P, idx, pos, list(obstacles), n_support=m)


@pytest.fixture(scope="module", params=["gradient", "lbfgs"])
def solved(robot, request):
    pb = _problem(robot, via=(0.52, 0.0, 0.5))
    start, rounds = collision_free_start(pb, clearance=0.06)
    opts = DescentOptions(e_prime_limit=0.05, max_iterations=40, direction=request.param)
    return pb, start, rounds, gradient_descent(pb, start, opts), opts


def test_invariants_of_the_final_motion(robot, solved):
    pb, start, rounds, res, opts = solved
    ev = res.evaluation
    assert rounds >= 1
    # fixed waypoints stay where they are (the via point is retargeted)
    assert np.abs(ev.X[pb.waypoint_indices] - pb.waypoint_positions).max() < 1e-9
    assert np.allclose(ev.X[40], (0.52, 0.0, 0.5))
    # collision-free with the margin, by python-fcl
    fcl_check = CollisionChecker(robot, pb.obstacles, backend="fcl")
    assert fcl_check.is_collision_free(ev.tracking.q, margin=pb.margin)
    assert ev.e_prime <= opts.e_prime_limit
    Q = ev.tracking.q
    assert np.all((robot.lower <= Q) & (robot.upper >= Q))
    assert ev.tracking.max_error < 1e-8
    assert ev.c_tau < start.c_tau
    costs = [h["cost"] for h in res.history]
    assert all(b < a for a, b in itertools.pairwise(costs))  # Armijo: monotone


def test_deterministic(robot, solved):
    pb, start, _, res, opts = solved
    again = gradient_descent(pb, start, opts)
    assert again.iterations == res.iterations
    assert np.array_equal(again.evaluation.Y, res.evaluation.Y)


def test_larger_e_prime_limits_never_raise_the_final_cost(robot):
    pb = _problem(robot)
    start, _ = collision_free_start(pb, clearance=0.06)
    finals = []
    for factor in (1.05, 1.5, 4.0):
        limit = factor * start.e_prime
        res = gradient_descent(pb, start, DescentOptions(e_prime_limit=limit, max_iterations=60))
        assert res.evaluation.e_prime <= limit
        finals.append(res.evaluation.value)
    assert finals[0] >= finals[1] >= finals[2]
    assert finals[0] > finals[2]  # the smallest limit binds


def test_descent_options_are_validated():
    with pytest.raises(UnknownNameError, match=r"gradient.*lbfgs"):
        DescentOptions(direction="newton")
    with pytest.raises(InputError, match="window"):
        DescentOptions(window=0)
    with pytest.raises(InputError, match="memory"):
        DescentOptions(memory=0)


def test_no_obstacles_needs_no_initialisation(robot):
    pb = _problem(robot, obstacles=())
    start, rounds = collision_free_start(pb)
    assert rounds == 0
    assert np.array_equal(start.Y, pb.Y0)


def test_unescapable_obstacle_is_infeasible(robot):
    # a ball around the shoulder: no end-effector path moves the upper arm out of it
    pb = _problem(robot, obstacles=(Sphere((0.0, 0.0, 0.5), 0.12),))
    with pytest.raises(InfeasibleError) as e:
        collision_free_start(pb, rounds=3)
    assert e.value.reason in ("no_collision_free_path", "untrackable_path")


def test_forearm_collision_is_resolved(robot):
    """A ball above the path's middle hits the forearm, not the tool: pushing the tool
    radially away from the ball cannot help; the arm repulsion (IK sensitivity of the
    closest link point) does."""
    ball = Sphere((0.55, 0.0, 0.62), 0.06)
    pb = _problem(robot, obstacles=(ball,))
    demo = pb.evaluate(pb.Y0)
    assert demo.min_distance < 0
    tool_gap = np.min(np.linalg.norm(demo.X - ball.center, axis=1)) - ball.radius
    assert tool_gap > pb.margin + 0.05  # the tool point (and its 5 cm link radius) is clear
    start, rounds = collision_free_start(pb, clearance=0.06)
    assert rounds >= 1
    fcl_check = CollisionChecker(robot, [ball], backend="fcl")
    assert fcl_check.is_collision_free(start.tracking.q, margin=pb.margin)
