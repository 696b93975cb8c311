"""A synthetic result directory for the viewer's tests (not an optimisation result).

:func:`write_example_result` writes a ``result.json`` with every field ``wamopt run``
writes that the viewer reads: a demonstrated arc in front of the arm, one sphere obstacle on
it, and an "optimised" path bent around the obstacle by a smooth bump, both tracked with the
robot layer's IK so the joint trajectories are real.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from wamopt.io import write_json
from wamopt.robot import RobotModel, track_path

__all__ = ["example_result", "write_example_result"]


def example_result(robot: str = "wam4", n: int = 120, duration: float = 4.0) -> dict:
    """The ``result.json`` document (numpy arrays inside) for ``robot`` (``"wam4"`` or an
    example-robot-data arm such as ``"panda"``); ``n`` samples over ``duration`` [s]."""
    model = RobotModel.wam4() if robot == "wam4" else RobotModel.from_example_robot_data(robot)
    home = model.fk(model.q_home)
    times = np.linspace(0.0, duration, n)
    s = np.linspace(0.0, 1.0, n)
    ang = 0.6 * (s - 0.5)
    r = float(np.linalg.norm(home[:2]))
    phi0 = float(np.arctan2(home[1], home[0]))
    P = np.c_[r * np.cos(phi0 + ang), r * np.sin(phi0 + ang), np.full(n, home[2])]
    center = P[n // 2] + np.array([0.0, 0.0, -0.02])
    radius = 0.07
    bump = np.sin(np.pi * s) ** 4
    X = P + np.outer(bump, [0.0, 0.0, 0.13])
    initial = track_path(model, P, times)
    final = track_path(model, X, times)
    waypoints = np.array([0, n - 1])
    return {
        "format": "wamopt-result/1",
        "scenario": f"{robot}_example",
        "robot": model.name,
        "urdf": str(model.urdf_path),
        "ee_frame": model.ee_frame,
        "base_position": [0.0, 0.0, 0.0],
        "base_rpy": [0.0, 0.0, 0.0],
        "joint_names": list(model.joint_names),
        "times": times,
        "path_initial": P,
        "path_optimized": X,
        "q_initial": initial.q,
        "q_optimized": final.q,
        "support_indices": np.arange(0, n, 10),
        "waypoint_indices": waypoints,
        "obstacles": [{"center": center, "radius": radius}],
        "safety_margin": 0.02,
        "cost_initial": 1.0,
        "cost_final": 0.8,
        "e_prime": 0.01,
        "e_prime_limit": 0.05,
        "min_distance": 0.03,
        "collision_free": True,
        "tracking_error_max": float(final.max_error),
        "iterations": 0,
        "timing": {"total_s": 0.0},
    }


def write_example_result(out_dir: str | os.PathLike[str], robot: str = "wam4", **kw) -> Path:
    """Write :func:`example_result` as ``out_dir/result.json``; returns ``out_dir``."""
    out = Path(out_dir)
    write_json(out / "result.json", example_result(robot, **kw))
    return out
