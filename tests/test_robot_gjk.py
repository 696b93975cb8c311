"""The compiled GJK distances (robot/collision/gjk.py) and the ``"compiled"`` backend:
against closed forms (box–box, sphere–box, cylinder above a box face), against coal's
queries of every pair, and their joint gradients against central finite differences."""

from __future__ import annotations

import numpy as np
import pytest
from _collision import every_pair_distances
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from wamopt.optimize import central_differences
from wamopt.robot import Box, Capsule, CollisionChecker, Cylinder, Mesh, RobotModel, Sphere
from wamopt.robot.collision.closed_form import BOX, CYLINDER, SPHERE
from wamopt.robot.collision.gjk import (
    CONVEX,
    GJK_STALL_TOLERANCE,
    MIN_SEPARATION,
    box_face_distance,
    gjk,
)

_NO_VERTICES = np.zeros((0, 3))


def _gjk(ka, pa, Ra, ta, kb, pb, Rb, tb, Va=_NO_VERTICES):
    """:func:`gjk` of two placed shapes: distance and nearest points."""
    out_a, out_b = np.empty(3), np.empty(3)
    c = np.asarray(ta, float) - np.asarray(tb, float)
    S, F, X = np.empty((7, 4, 3)), np.empty((5, 4)), np.empty((4, 4), dtype=np.int64)
    d = gjk(
        ka, np.asarray(pa, float), Va, 0, Va.shape[0], np.asarray(Ra, float),
        np.asarray(ta, float), kb, np.asarray(pb, float), _NO_VERTICES, 0, 0,
        np.asarray(Rb, float), np.asarray(tb, float), c[0], c[1], c[2], np.inf, out_a, out_b, S, F,
        X,
    )  # fmt: skip
    return d, out_a, out_b


def _point_box(x, half):
    q = np.abs(x) - half
    return float(np.linalg.norm(np.maximum(q, 0.0)) + min(q.max(), 0.0))


@settings(max_examples=300, deadline=None, derandomize=True)
@given(st.integers(0, 2**32 - 1), st.lists(st.sampled_from([-1, 0, 1]), min_size=3, max_size=3))
def test_sphere_box_matches_the_closed_form(seed, region):
    """A ball against a turned box with its centre in a face (one nonzero of ``region``),
    edge (two) or corner (three) region: the centre's box distance minus the radius, and
    nearest points on both surfaces."""
    assume(any(region))
    rng = np.random.default_rng(seed)
    half = rng.uniform(0.02, 0.4, 3)
    R = Rotation.random(random_state=rng).as_matrix()
    c = rng.normal(0, 0.3, 3)
    r = rng.uniform(0.01, 0.2)
    y = np.array(
        [s * (h + r + rng.uniform(2 * MIN_SEPARATION, 0.3)) if s else rng.uniform(-h, h)
         for s, h in zip(region, half, strict=True)]
    )  # fmt: skip
    x = c + R @ y
    expected = _point_box(y, half) - r
    d, pa, pb = _gjk(SPHERE, (r, 0, 0), np.eye(3), x, BOX, half, R, c)
    assert d == pytest.approx(expected, abs=1e-12)
    assert np.linalg.norm(pa - pb) == pytest.approx(expected, abs=1e-12)
    assert _point_box(R.T @ (pb - c), half) == pytest.approx(0.0, abs=1e-12)  # on the box
    assert np.linalg.norm(pa - x) == pytest.approx(r, abs=1e-12)  # on the ball


def test_box_box_and_convex_hulls_exact():
    """Axis-aligned boxes apart along x (their distance: the gap), turned together, and the
    same boxes as convex hulls of their corners: exact to rounding (polytopes)."""
    rng = np.random.default_rng(4)
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    for _ in range(100):
        ha, hb = rng.uniform(0.05, 0.5, 3), rng.uniform(0.05, 0.5, 3)
        ha[1:] *= rng.choice([0.2, 1.0])  # half of the cases: a's face fits over b's
        gap = rng.uniform(1e-4, 0.5)
        dy, dz = rng.uniform(-1, 1, 2) * np.minimum(ha[1:], hb[1:])  # faces overlapping
        R = Rotation.random(random_state=rng).as_matrix()
        ta, tb = np.zeros(3), R @ np.array([ha[0] + hb[0] + gap, dy, dz])
        d, pa, pb = _gjk(BOX, ha, R, ta, BOX, hb, R, tb)
        assert d == pytest.approx(gap, abs=1e-12)
        assert np.linalg.norm(pa - pb) == pytest.approx(gap, abs=1e-12)
        d2 = _gjk(CONVEX, (0, 0, 0), R, ta, BOX, hb, R, tb, Va=corners * ha)[0]
        assert d2 == pytest.approx(gap, abs=1e-12)
        face = box_face_distance(
            BOX, ha, _NO_VERTICES, 0, 0, R, ta, hb, R, tb, np.inf, *np.empty((3, 3))
        )  # a corner of a's nearest face: certified when it lies over b's face
        inside = np.all(np.abs([dy, dz]) + ha[1:] <= hb[1:])
        if inside:
            assert face == pytest.approx(gap, abs=1e-12)
        else:
            assert np.isnan(face) or face == pytest.approx(gap, abs=1e-12)


def test_cylinder_above_a_box_face_and_contact_handed_back():
    """A tilted cylinder above a box's top face: the lowest rim point's height minus the
    face's (a face certifies it, GJK agrees); in contact both hand the pair back (nan)."""
    rng = np.random.default_rng(5)
    half = np.array([0.5, 0.6, 0.02])
    for _ in range(100):
        r, h = rng.uniform(0.02, 0.1), rng.uniform(0.05, 0.3)
        R = Rotation.from_rotvec(rng.normal(0, 0.6, 3)).as_matrix()
        z = R[:, 2]
        low = h * abs(z[2]) + r * np.sqrt(max(0.0, 1 - z[2] ** 2))  # centre above lowest point
        gap = rng.uniform(-0.01, 0.3)
        t = np.array([*rng.uniform(-0.2, 0.2, 2), half[2] + low + gap])
        args = (CYLINDER, np.array([r, h, 0.0]), _NO_VERTICES, 0, 0, R, t)
        face = box_face_distance(*args, half, np.eye(3), np.zeros(3), np.inf, *np.empty((3, 3)))
        d = _gjk(CYLINDER, (r, h, 0), R, t, BOX, half, np.eye(3), np.zeros(3))[0]
        if gap > MIN_SEPARATION:
            assert face == pytest.approx(gap, abs=1e-12)
            assert d == pytest.approx(gap, abs=1e-11)
        else:
            assert np.isnan(face) and np.isnan(d)


def _obstacles(rng, X):
    lo, hi = X.min(axis=0) - 0.25, X.max(axis=0) + 0.25
    obs = [
        Box(tuple(rng.uniform(0.05, 0.5, 3)), tuple(rng.uniform(lo, hi)), tuple(rng.normal(size=3)))
        for _ in range(4)
    ]
    obs.append(Capsule(0.05, 0.4, tuple(rng.uniform(lo, hi)), tuple(rng.normal(size=3))))
    obs.append(Cylinder(0.1, 0.2, tuple(rng.uniform(lo, hi)), tuple(rng.normal(size=3))))
    obs.append(Sphere(tuple(rng.uniform(lo, hi)), 0.1))
    return obs


@pytest.mark.parametrize("arm", ["wam4", "panda"])
def test_compiled_backend_matches_every_pair_queries(arm, tmp_path):
    """The compiled backend's distances equal coal's queries of every (geometry, obstacle)
    pair — boxes, capsules, cylinders, balls and a mesh — separated and in contact; every
    finite per-link distance is that link's exact minimum."""
    robot = RobotModel.wam4() if arm == "wam4" else RobotModel.from_example_robot_data("panda")
    rng = np.random.default_rng(160)
    Q = np.clip(robot.q_home + rng.normal(0, 0.4, (30, robot.dof)), robot.lower, robot.upper)
    X = np.array([robot.fk(q) for q in Q])
    obs = _obstacles(rng, X)
    stl = tmp_path / "tetra.stl"
    _write_stl(stl, np.array([[0, 0, 0], [0.2, 0, 0], [0, 0.2, 0], [0, 0, 0.2]]))
    obs.append(Mesh(str(stl), center=tuple(X[5]), rpy=(0.3, 0.2, 0.1)))
    checker = CollisionChecker(robot, obs)
    assert checker.backend == "compiled"
    rep = checker.distances(Q)
    # the optimiser's table alone: the same numbers, without the per-link tables
    np.testing.assert_array_equal(checker.obstacle_distances(Q), rep.distance)
    brute = every_pair_distances(checker, Q)
    assert (brute < 0).sum() > 5 and (brute > 0).sum() > 100
    sep = brute > 1e-3
    # both GJKs return the distance of two points of the bodies, an upper bound; ours stops
    # within GJK_TOLERANCE (GJK_STALL_TOLERANCE where rounding stalls it) of its lower
    # bound, coal's at a relative tolerance (obstacles.COAL_GJK_TOLERANCE; measured up to
    # 2.5e-10 relative above ours)
    assert np.all(rep.distance[sep] <= brute[sep] + GJK_STALL_TOLERANCE)
    np.testing.assert_allclose(rep.distance[sep], brute[sep], rtol=1e-9, atol=0)
    np.testing.assert_allclose(rep.distance, brute, rtol=0, atol=1e-6)  # EPA in contact
    # finite link entries: the link's every-pair minimum; the closest link is finite
    per_link = np.full(rep.link_distance.shape, np.inf)
    for i, q in enumerate(Q):
        for k, T in enumerate(checker._arm.homogeneous(q)):
            link = checker._arm.link_of[k]
            for j in range(len(obs)):
                d = checker._fcl.coal_pair(k, T[:3, :3], T[:3, 3], j)[0]
                per_link[i, link, j] = min(per_link[i, link, j], d)
    fin = np.isfinite(rep.link_distance)
    np.testing.assert_allclose(rep.link_distance[fin], per_link[fin], rtol=1e-9, atol=1e-6)
    assert np.all(per_link[~fin] >= rep.distance[:, None, :].repeat(fin.shape[1], 1)[~fin] - 1e-9)


def _write_stl(path, V):
    F = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]
    lines = ["solid t"]
    for f in F:
        lines += ["facet normal 0 0 0", "outer loop"]
        lines += [f"vertex {V[i][0]} {V[i][1]} {V[i][2]}" for i in f]
        lines += ["endloop", "endfacet"]
    path.write_text("\n".join([*lines, "endsolid t"]) + "\n")


@pytest.mark.parametrize("arm", ["wam4", "panda"])
def test_compiled_gradients_match_finite_differences(arm):
    """Joint gradients from GJK's nearest points against central differences of the
    distances (step 1e-6 rad), and the distances equal :meth:`distances`."""
    robot = RobotModel.wam4() if arm == "wam4" else RobotModel.from_example_robot_data("panda")
    rng = np.random.default_rng(161)
    Q = np.clip(robot.q_home + rng.normal(0, 0.4, (20, robot.dof)), robot.lower, robot.upper)
    X = np.array([robot.fk(q) for q in Q])
    obs = _obstacles(rng, X)
    checker = CollisionChecker(robot, obs)
    D = checker.distances(Q).distance
    pairs = np.argwhere(D > 1e-3)
    d, g, ok = checker.distance_gradients(Q, pairs)
    assert ok.mean() > 0.95
    np.testing.assert_allclose(d[ok], D[pairs[ok, 0], pairs[ok, 1]], rtol=0, atol=1e-15)
    worst = 0.0
    for t in np.flatnonzero(ok)[::3]:
        i, j = pairs[t]
        fd = central_differences(lambda q, j=j: checker.distances(q[0]).distance[0, j], Q[i][None])
        worst = max(worst, float(np.abs(fd[0] - g[t]).max()))
    assert worst < 5e-6


def test_problem_takes_the_compiled_gradients_for_balls_on_mesh_links():
    """``panda_ball`` (balls only, the Panda's mesh links): ``Problem.distance_gradients``
    with ``exact=True`` returns the in-loop compiled backend's GJK gradients wherever that
    backend has them (python-fcl pair by pair only where it has not), and they match
    central differences of the distances."""
    from pathlib import Path

    from wamopt.scenario import load_scenario, prepare

    f = Path(__file__).resolve().parents[1] / "scenarios" / "panda_ball.toml"
    pb = prepare(load_scenario(f)).problem
    assert pb.balls_only and pb.checker.backend == "compiled"
    rng = np.random.default_rng(7)
    Q = pb.evaluate(pb.Y0).tracking.q[::10]
    Q = np.clip(Q + rng.normal(0.0, 0.05, Q.shape), pb.robot.lower, pb.robot.upper)
    D = pb.arm_distances(Q)
    pairs = np.argwhere(D < 0.3)
    assert pairs.shape[0] >= 5
    d, g, ok = pb.checker.distance_gradients(Q, pairs)
    got = pb.distance_gradients(Q, pairs, exact=True)
    assert ok.mean() > 0.9
    for t in np.flatnonzero(ok):
        assert got[t][0] == d[t]
        np.testing.assert_array_equal(got[t][1], g[t])
        i, j = pairs[t]
        fd = central_differences(lambda q, j=j: pb.arm_distances(q)[0, j], Q[i][None])
        np.testing.assert_allclose(g[t], fd[0], rtol=0, atol=5e-6)
