"""The README's main job, ``scenarios/wam4_ball.toml``, end to end (without writing)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from wamopt.scenario import load_scenario, run_scenario

SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "wam4_ball.toml"
#: the paper's method (§4.2) as published: breaking-criterion descent, C1 join
PAPER = ['optimizer.method="paper"', 'deformation.join="c1"']


@pytest.fixture(scope="module")
def runs():
    out = {}
    for limit in (0.0015, 0.002, 0.004):
        cfg = load_scenario(SCENARIO, [*PAPER, f"optimizer.e_prime_limit={limit}"])
        out[limit] = run_scenario(cfg).result
    return out


def test_default_scenario_meets_the_issue(runs):
    r = runs[load_scenario(SCENARIO).optimizer.e_prime_limit]
    assert r["cost_demonstrated"] > 0
    assert r["initialisation_rounds"] >= 1  # the demonstrated path hits the ball
    assert r["collision_free"] and r["min_distance"] > r["safety_margin"]
    assert r["e_prime"] <= r["e_prime_limit"]
    assert r["cost_final"] < 0.8 * r["cost_initial"]
    assert r["within_joint_limits"] and r["tracking_error_max"] < 1e-8
    P0, P1 = np.asarray(r["path_initial"]), np.asarray(r["path_optimized"])
    assert np.allclose(P1[[0, -1]], P0[[0, -1]], atol=1e-12)


def test_larger_e_prime_limits_do_not_raise_the_final_cost(runs):
    limits = sorted(runs)
    finals = [runs[k]["cost_final"] + runs[k]["penalty_final"] for k in limits]
    for k in limits:
        assert runs[k]["e_prime"] <= k
    assert finals[0] >= finals[1] >= finals[2]
    assert finals[0] > finals[2]  # the smallest limit binds
    c_tau = [runs[k]["cost_final"] for k in limits]
    assert c_tau[0] >= c_tau[1] >= c_tau[2]


def test_fig6_sweep_setting_gives_a_trade_off_curve():
    """The shipped Fig. 6 sweep of the paper's method (ball grazing the last link): the
    start collides, and every limit between the start's E′ and the free optimum's binds,
    with a lower c_τ for a larger limit."""
    from wamopt.sweep.spec import load_sweep, scenario_config

    spec = load_sweep(SCENARIO.parent / "sweeps" / "fig6_paper.toml")
    points = {p.params["optimizer.e_prime_limit"]: p for p in spec.points}
    c_tau = []
    for limit in (0.0006, 0.001, 0.0013):
        cfg = scenario_config(spec.base_data, points[limit].params, spec.base.parent, spec.name)
        r = run_scenario(cfg).result
        assert r["initialisation_rounds"] >= 1 and r["collision_free"]
        assert r["stop_reason"] == "E' limit reached"
        assert abs(r["e_prime"] - limit) <= 1e-3 * limit
        c_tau.append(r["cost_final"])
    assert c_tau[0] > c_tau[1] > c_tau[2]


def test_default_method_gives_smooth_motion():
    """The default upper level (constrained, curvature-continuous join) on the main job: the
    limit holds, the arm clears the ball, and the joint motion is as smooth as a roboticist
    would send to an arm — the figures of a general-purpose trajectory optimiser or better
    (jerk integral <= 150 rad^2/s^5, ripple index <= 2, peak |q''| <= 1.5x the
    demonstration's), with no needle (turning <= 20 degrees between consecutive edges)."""
    r = run_scenario(load_scenario(SCENARIO)).result
    assert r["method"] == "constrained"
    assert r["collision_free"] and r["min_distance"] > r["safety_margin"]
    assert r["e_prime"] <= r["e_prime_limit"]
    demo = r["quality_demonstration"]
    assert r["jerk_integral"] <= 150
    assert r["ripple_index"] <= 2.0
    assert r["peak_joint_acceleration"] <= 1.5 * demo["peak_joint_acceleration"]
    assert r["max_turning_deg"] <= 20
    assert r["cost_final"] < r["cost_demonstrated"]
