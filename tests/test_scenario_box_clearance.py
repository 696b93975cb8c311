"""The box-obstacle scenarios are collision-free by an independent check, not only by the
python-fcl/coal verdict they report: certified lower bounds of every link–box distance from
closed-form support functions along a separating direction (any direction gives a valid
bound; a good one, found by a convex minimisation, makes it tight) — the WAM4's link
cylinders against the table (and closed-form cylinder–ball distances), the convex hulls of
the Panda's link meshes, placed by Pinocchio, against the shelf boards."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from _scenarios import shipped_run
from scipy.optimize import minimize, nnls
from scipy.spatial import ConvexHull
from test_robot_collision import WAM_CYLINDERS, rot_x, sphere_cylinder

from wamopt.robot import RobotModel
from wamopt.so3 import rpy_matrix


def outside_sq(x, c, R, half):
    """Squared distance of world points ``x (..., 3)`` to a box outside it (0 inside)."""
    q = np.maximum(np.abs((x - c) @ R) - half, 0.0)
    return np.sum(q * q, axis=-1)


def box_signed(x, c, R, half):
    q = np.abs((x - c) @ R) - half
    return np.linalg.norm(np.maximum(q, 0.0), axis=-1) + np.minimum(q.max(axis=-1), 0.0)


def box_support(u, c, R, half):
    """``max_{y in box} y·u`` for unit vectors ``u (..., 3)`` (closed form)."""
    return u @ c + np.abs(u @ R) @ half


def cylinder_box(T, r, length, c, R, half):
    """A certified lower bound [m] of the distance between a solid cylinder (axis z of pose
    ``T``) and a box: for any unit ``u``, ``min_{x in cylinder} x·u − max_{y in box} y·u``
    (both closed-form support functions) bounds it from below; ``u`` is the direction
    between the nearest points that SLSQP finds by minimising the convex closed-form
    ``outside_sq`` over the cylinder (so the bound is tight; its accuracy does not matter
    for the bound's validity)."""
    h = length / 2
    f = lambda p: outside_sq(T[:3, :3] @ p + T[:3, 3], c, R, half)  # noqa: E731
    cons = [{"type": "ineq", "fun": lambda p: r * r - p[0] ** 2 - p[1] ** 2}]
    best = None
    for z0 in (-h, 0.0, h):  # a few starts: cheap insurance
        res = minimize(f, np.array([0.0, 0.0, z0]), method="SLSQP", constraints=cons,
                       bounds=[(-r, r), (-r, r), (-h, h)],
                       options={"ftol": 1e-16, "maxiter": 500})  # fmt: skip
        if best is None or res.fun < best.fun:
            best = res
    x = T[:3, :3] @ best.x + T[:3, 3]
    near = c + R @ np.clip((x - c) @ R, -half, half)  # the box point nearest to x
    gap = float(np.linalg.norm(x - near))
    if gap < 1e-12:  # they touch or overlap: no positive bound exists
        return -np.inf
    u = (x - near) / gap
    a = T[:3, 2]
    lowest = u @ T[:3, 3] - h * abs(a @ u) - r * np.sqrt(max(0.0, 1.0 - (a @ u) ** 2))
    return float(lowest - box_support(u, c, R, half))


def test_wam4_table_clear_by_independent_distances():
    r = shipped_run("wam4_table")
    assert r["collision_free"] and r["min_distance"] > r["safety_margin"]
    margin = r["safety_margin"]
    wam = RobotModel.wam4()
    table, ball = r["obstacles"]
    assert table["shape"] == "box" and "shape" not in ball
    c, R, half = np.array(table["center"]), rpy_matrix(table["rpy"]), np.array(table["size"]) / 2
    Q = np.asarray(r["q_optimized"])
    closest = np.inf
    for q in Q:
        for link, xyz, ax, rad, length in WAM_CYLINDERS:
            local = np.eye(4)
            local[:3, :3] = rot_x(ax)
            local[:3, 3] = xyz
            T = wam.frame_pose(link, q) @ local
            closest = min(closest, cylinder_box(T, rad, length, c, R, half))
            assert sphere_cylinder(ball["center"], ball["radius"], T, rad, length) > margin
    assert closest > margin
    # the table matters: the demonstrated motion comes within the margin of it
    Q0 = np.asarray(r["q_initial"])
    demo = np.inf
    for q in Q0:
        link, xyz, ax, rad, length = WAM_CYLINDERS[1]
        local = np.eye(4)
        local[:3, :3] = rot_x(ax)
        local[:3, 3] = xyz
        demo = min(demo, cylinder_box(wam.frame_pose(link, q) @ local, rad, length, c, R, half))
    assert demo < margin
    # and the tool path stays clear of both
    X = np.asarray(r["path_optimized"])
    assert box_signed(X, c, R, half).min() > margin
    assert np.linalg.norm(X - ball["center"], axis=1).min() - ball["radius"] > margin


def _hulls(robot):
    """Per collision geometry: hull vertices in its own frame (box corners for boxes)."""
    out = []
    for o in robot.collision_model.geometryObjects:
        g = o.geometry
        if type(g).__name__ == "Box":
            hs = np.asarray(g.halfSide)
            V = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * hs
        else:
            V = np.asarray(g.vertices(), dtype=float).reshape(-1, 3)
            V = V[ConvexHull(V).vertices]
        out.append(V)
    return out


def hull_box_lower_bound(W, c, R, half):
    """A certified lower bound [m] of the distance between the convex hull of points
    ``W (p, 3)`` and a box: the hull minus the box is the hull of the differences ``D`` of
    ``W`` and the box corners, and for any unit ``u`` its distance from the origin is at
    least ``min_d d·u``. ``u``: the minimum-norm point of ``hull(D)`` by non-negative least
    squares (the sum-to-one row weighted by 1e3)."""
    corners = c + (np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
                   * half) @ R.T  # fmt: skip
    D = (W[:, None, :] - corners[None, :, :]).reshape(-1, 3)
    A = np.vstack([D.T, 1e3 * np.ones(D.shape[0])])
    lam, _ = nnls(A, np.array([0.0, 0.0, 0.0, 1e3]), maxiter=50 * D.shape[0])
    v = D.T @ lam
    if np.linalg.norm(v) < 1e-12:  # the origin lies in hull(D): they overlap
        return -np.inf
    return float((D @ (v / np.linalg.norm(v))).min())


def test_panda_shelf_clear_by_certified_bounds():
    r = shipped_run("panda_shelf")
    assert r["collision_free"] and r["min_distance"] > r["safety_margin"]
    margin = r["safety_margin"]
    from wamopt.scenario import load_scenario
    from wamopt.scenario.runner import load_robot

    robot = load_robot(load_scenario(
        __import__("pathlib").Path(__file__).resolve().parents[1] / "scenarios" / "panda_shelf.toml"
    ))  # fmt: skip
    hulls = _hulls(robot)
    data, gdata = robot.model.createData(), pin.GeometryData(robot.collision_model)
    boards = [
        (np.array(b["center"]), rpy_matrix(b["rpy"]), np.array(b["size"]) / 2)
        for b in r["obstacles"]
    ]
    assert [b["shape"] for b in r["obstacles"]] == ["box", "box"]
    worst = np.inf
    for q in np.asarray(r["q_optimized"]):
        pin.updateGeometryPlacements(robot.model, data, robot.collision_model, gdata, q)
        for k, V in enumerate(hulls):
            M = gdata.oMg[k]
            W = V @ np.asarray(M.rotation).T + np.asarray(M.translation)
            for c, R, half in boards:
                worst = min(worst, hull_box_lower_bound(W, c, R, half))
    assert worst > margin
    X = np.asarray(r["path_optimized"])
    for c, R, half in boards:
        assert box_signed(X, c, R, half).min() > margin


@pytest.mark.parametrize("name", ["wam4_table", "panda_shelf"])
def test_box_scenarios_record_their_shapes(name):
    r = shipped_run(name)
    assert all(o["shape"] == "box" for o in r["obstacles"] if "radius" not in o)
    assert r["min_distance_demonstrated"] < r["safety_margin"]  # the demonstration collides
