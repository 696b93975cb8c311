"""The robot's base pose: moving the robot together with the path and the obstacles changes
nothing but the world coordinates of the results."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from wamopt.scenario import parse_scenario, run_scenario
from wamopt.so3 import rpy_matrix

BASE = {
    "path": {"samples": 60, "start": [0.55, -0.35, 0.45], "end": [0.55, 0.35, 0.45]},
    "obstacles": [{"center": [0.65, 0.0, 0.45], "radius": 0.06}],
    "deformation": {"n_support": 8},
    "optimizer": {"e_prime_limit": 0.05, "max_iterations": 6},
}


def _moved(p, R, t):
    return (R @ np.asarray(p, dtype=float) + t).tolist()


def test_rpy_is_the_urdf_convention():
    # URDF roll-pitch-yaw: fixed axes x, y, z, i.e. R = Rz(yaw) Ry(pitch) Rx(roll)
    rpy = (0.1, -0.2, 0.3)
    assert np.allclose(rpy_matrix(rpy), Rotation.from_euler("xyz", rpy).as_matrix())


@pytest.mark.parametrize("rpy", [(0.0, 0.0, 0.0), (0.0, 0.0, 0.7), (0.2, -0.1, 0.4)])
def test_base_pose_invariance(rpy):
    ref = run_scenario(parse_scenario(BASE, name="ref")).result
    R, t = rpy_matrix(rpy), np.array([1.0, -2.0, 0.3])
    moved = {
        "robot": {"base_position": t.tolist(), "base_rpy": list(rpy)},
        "path": {
            **BASE["path"],
            "start": _moved(BASE["path"]["start"], R, t),
            "end": _moved(BASE["path"]["end"], R, t),
        },
        "obstacles": [{"center": _moved([0.65, 0.0, 0.45], R, t), "radius": 0.06}],
        "deformation": BASE["deformation"],
        "optimizer": BASE["optimizer"],
    }
    if rpy != (0.0, 0.0, 0.0):
        # the sinusoid's oscillation direction is given in the world frame: rotate it too
        moved["path"]["direction"] = _moved([0.0, 0.0, 1.0], R, np.zeros(3))
    r = run_scenario(parse_scenario(moved, name="moved")).result
    assert r["cost_final"] == pytest.approx(ref["cost_final"], rel=1e-6)
    assert r["min_distance"] == pytest.approx(ref["min_distance"], abs=1e-6)
    X = np.asarray(ref["path_optimized"]) @ R.T + t
    assert np.allclose(r["path_optimized"], X, atol=1e-6)
