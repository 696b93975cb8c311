"""Every shipped scenario solves (a few iterations each, to keep the suite fast)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from wamopt.scenario import load_scenario, run_scenario

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


@pytest.mark.parametrize("name", ["wam4_two_balls", "wam4_via", "panda_ball"])
def test_shipped_scenario_solves(name):
    cfg = load_scenario(
        SCENARIOS / f"{name}.toml",
        ['optimizer.method="paper"', 'deformation.join="c1"', "optimizer.max_iterations=5"],
    )
    r = run_scenario(cfg).result
    assert r["initialisation_rounds"] >= 1  # each demonstration collides
    assert r["collision_free"] and r["min_distance"] > r["safety_margin"]
    assert r["e_prime"] <= r["e_prime_limit"]
    # the descent lowers its objective c_tau + clearance penalty at every iteration
    assert r["cost_final"] + r["penalty_final"] < r["cost_initial"] + r["penalty_initial"]
    assert r["waypoint_error_max"] < 1e-9
    X = np.asarray(r["path_optimized"])
    for wp in r["waypoints"]:
        assert np.allclose(X[wp["index"]], wp["position"], atol=1e-9)
    if name == "wam4_via":
        assert len(r["waypoints"]) == 3
        assert not np.allclose(r["waypoints"][1]["position"], r["path_initial"][100])
    if name == "panda_ball":
        assert np.shape(r["q_optimized"])[1] == 7


def test_paper_method_with_a_table_and_a_ball():
    """The paper's repulsion start and descent through the general signed distances: the
    repulsion pushes the path off the table top's surface (its outward normal), not only
    away from ball centres."""
    cfg = load_scenario(
        SCENARIOS / "wam4_table.toml",
        ['optimizer.method="paper"', 'deformation.join="c1"', "optimizer.max_iterations=5",
         "optimizer.e_prime_limit=0.005"],
    )  # fmt: skip
    r = run_scenario(cfg).result
    assert r["initialisation_rounds"] >= 1
    assert r["collision_free"] and r["min_distance"] > r["safety_margin"]
    table = r["obstacles"][0]
    assert table["shape"] == "box"
    top = table["center"][2] + table["size"][2] / 2
    X = np.asarray(r["path_optimized"])
    assert X[:, 2].min() > top + r["safety_margin"]  # the tool stays above the table
    assert r["e_prime"] <= r["e_prime_limit"]
