"""Motion quality of the default upper level beyond ``wam4_ball``: every shipped scenario and
the ones a user writes (a UR5 through a via point, a CSV path with two balls). Targets:
no needle (turning <= 20 degrees between consecutive edges), peak |q''| <= 2.5x the
demonstration's, ripple index <= 2x the demonstration's + 0.5. Without the acceleration
limit ``wam4_via`` had 8.4x and an 11 degree corner at its via point, ``ur5_via`` 7.1x.
``wam4_table`` and ``panda_shelf`` have box obstacles (a table top, two shelf boards)."""

from __future__ import annotations

import numpy as np
import pytest
from _scenarios import shipped_run

from wamopt.optimize.quality import max_turning_deg, peak_joint_acceleration

NAMES = [
    "wam4_two_balls", "wam4_via", "panda_ball", "ur5_via", "wam4_csv", "wam4_table",
    "panda_shelf",
]  # fmt: skip


@pytest.mark.parametrize("name", NAMES)
def test_default_method_is_smooth_on_every_scenario(name):
    r = shipped_run(name)
    assert r["method"] == "constrained"
    assert r["collision_free"] and r["min_distance"] > r["safety_margin"]
    assert r["e_prime"] <= r["e_prime_limit"] and r["waypoint_error_max"] < 1e-9
    demo = r["quality_demonstration"]
    # the figures are recomputed here from the written motion, not taken on trust
    Q, t = np.asarray(r["q_optimized"]), np.asarray(r["times"])
    acc = peak_joint_acceleration(Q, t)
    assert acc == pytest.approx(r["peak_joint_acceleration"], rel=1e-12)
    assert acc <= 2.5 * demo["peak_joint_acceleration"]
    assert max_turning_deg(np.asarray(r["path_optimized"])) <= 20
    assert r["ripple_index"] <= 2 * demo["ripple_index"] + 0.5
    assert r["cost_final"] < r["cost_initial"]
