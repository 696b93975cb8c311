"""Obstacle shapes: point and arm signed distances and their gradients vs independent
closed forms and central finite differences."""

from __future__ import annotations

import numpy as np
import pytest
from _collision import every_pair_distances

from wamopt.errors import InputError
from wamopt.robot import Box, Capsule, CollisionChecker, Cylinder, Mesh, RobotModel, Sphere
from wamopt.robot.collision import tool_clearance
from wamopt.robot.obstacles import SHAPES


def rpy(r, p, y):
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


# --- independent point formulas (local frame, nearest points by clamping) --------------------


def point_box(x, half):
    near = np.clip(x, -half, half)
    if np.any(np.abs(x) > half):
        return float(np.linalg.norm(x - near))
    return -float(np.min(half - np.abs(x)))


def point_capsule(x, r, length):
    z = min(max(x[2], -length / 2), length / 2)
    return float(np.linalg.norm(x - np.array([0.0, 0.0, z]))) - r


def point_cylinder(x, r, length):
    rho = np.hypot(x[0], x[1])
    if rho <= r and abs(x[2]) <= length / 2:
        return -min(r - rho, length / 2 - abs(x[2]))
    near_rho = min(rho, r)
    near_z = np.clip(x[2], -length / 2, length / 2)
    return float(np.hypot(rho - near_rho, x[2] - near_z))


def write_box_obj(path, half):
    corners = [(sx * half[0], sy * half[1], sz * half[2])
               for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]  # fmt: skip
    faces = [(1, 2, 4), (1, 4, 3), (5, 7, 8), (5, 8, 6), (1, 5, 6), (1, 6, 2),
             (3, 4, 8), (3, 8, 7), (1, 3, 7), (1, 7, 5), (2, 6, 8), (2, 8, 4)]  # fmt: skip
    lines = [f"v {a} {b} {c}" for a, b, c in corners] + [f"f {a} {b} {c}" for a, b, c in faces]
    path.write_text("\n".join(lines) + "\n")
    return path


POSE = {"center": (0.3, -0.1, 0.4), "rpy": (0.3, -0.7, 1.1)}


def shapes(tmp_path):
    half = np.array([0.1, 0.15, 0.05])
    mesh = Mesh(str(write_box_obj(tmp_path / "box.obj", half)), **POSE)
    return [
        (Box(tuple(2 * half), **POSE), lambda x: point_box(x, half)),
        (Capsule(0.06, 0.3, **POSE), lambda x: point_capsule(x, 0.06, 0.3)),
        (Cylinder(0.08, 0.25, **POSE), lambda x: point_cylinder(x, 0.08, 0.25)),
        (mesh, lambda x: point_box(x, half)),
    ]


def test_point_signed_distance_and_gradient(tmp_path):
    rng = np.random.default_rng(150)
    R, c = rpy(*POSE["rpy"]), np.array(POSE["center"])
    for ob, ref in shapes(tmp_path):
        X = c + rng.normal(0.0, 0.15, (300, 3))
        expected = np.array([ref((x - c) @ R) for x in X])
        d = ob.signed_distance(X)
        assert (expected < 0).sum() > 20 and (expected > 0).sum() > 20  # both sides tested
        # assimp reads mesh vertices as float32: ~1e-8 m
        tol = 2e-8 if ob.shape == "mesh" else 1e-12
        np.testing.assert_allclose(d, expected, atol=tol, err_msg=ob.shape)
        _, V, N = ob.core_distance(X)
        G = V / N[:, None]
        h = 1e-6
        for a in range(3):
            step = np.zeros(3)
            step[a] = h
            fd = (ob.signed_distance(X + step) - ob.signed_distance(X - step)) / (2 * h)
            # away from the medial axis and edges (where the gradient jumps) the two agree
            smooth = np.abs(fd - G[:, a]) < 1e-3
            assert smooth.mean() > 0.9, ob.shape
            np.testing.assert_allclose(G[smooth, a], fd[smooth], atol=1e-6)


def test_sphere_keeps_its_formula():
    s = Sphere((0.1, 0.2, 0.3), 0.05)
    X = np.array([[0.4, 0.2, 0.3], [0.1, 0.2, 0.3]])
    e, V, _ = s.core_distance(X)
    np.testing.assert_array_equal(e, np.linalg.norm(X - s.center, axis=1))
    np.testing.assert_array_equal(V, X - np.array(s.center))
    assert s.parameters() == {"center": [0.1, 0.2, 0.3], "radius": 0.05}


def test_transformed_pose_round_trip():
    rng = np.random.default_rng(151)
    R, p = rpy(0.4, -0.2, 2.0), np.array([0.1, -0.3, 0.2])
    for ob in (Box((0.2, 0.3, 0.1), **POSE), Cylinder(0.05, 0.2, **POSE), Sphere((1, 2, 3), 0.2)):
        moved = ob.transformed(R, p)
        X = rng.normal(0.0, 0.5, (50, 3))
        # the same points in the other frame have the same distances
        np.testing.assert_allclose(moved.signed_distance((X - p) @ R), ob.signed_distance(X),
                                   atol=1e-12)  # fmt: skip


# --- arm–obstacle distances ----------------------------------------------------------------

PRIMS_URDF = """<robot name="prims">
  <link name="base"/>
  <link name="l1">
    <collision><origin xyz="0.1 0 0.2" rpy="0.3 0 0"/><geometry><box size="0.1 0.2 0.3"/>
    </geometry></collision>
  </link>
  <link name="l2">
    <collision><origin xyz="0 0 0.1"/><geometry><sphere radius="0.07"/></geometry></collision>
  </link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/>
  </joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0 0 0.4" rpy="0.2 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <link name="ee"/>
  <joint name="jee" type="fixed"><parent link="l2"/><child link="ee"/>
    <origin xyz="0 0 0.2"/></joint>
</robot>"""


@pytest.fixture(scope="module")
def prims(tmp_path_factory):
    path = tmp_path_factory.mktemp("prims") / "prims.urdf"
    path.write_text(PRIMS_URDF)
    return RobotModel(path, "ee")


def pose(robot, link, q, xyz, r=(0.0, 0.0, 0.0)):
    local = np.eye(4)
    local[:3, :3] = rpy(*r)
    local[:3, 3] = xyz
    return robot.frame_pose(link, q) @ local


@pytest.mark.parametrize("backend", ["fcl", "compiled"])
def test_sphere_link_to_box_obstacle_closed_form(prims, backend):
    """Sphere (link l2) against a turned box: the centre's box distance minus the radius, in
    penetration too."""
    rng = np.random.default_rng(152)
    box = Box((0.3, 0.2, 0.16), center=(0.05, 0.1, 0.55), rpy=(0.2, 0.4, -0.3))
    checker = CollisionChecker(prims, [box], links=["l2"], backend=backend)
    R, c = box.rotation, np.array(box.center)
    signs = set()
    for _ in range(80):
        q = rng.uniform(-1.5, 1.5, 2)
        x = pose(prims, "l2", q, (0, 0, 0.1))[:3, 3]
        expected = point_box((x - c) @ R, box.half) - 0.07
        got = checker.distances(q).distance[0, 0]
        signs.add(bool(expected < 0))
        assert got == pytest.approx(expected, abs=1e-7 if expected > 0 else 2e-6)
    assert signs == {True, False}  # separated and penetrating cases both occurred


def test_capsule_obstacle_to_box_link_face(prims):
    """A capsule hovering over the box link's +z face, its axis within the face: the distance
    is the lower end's height above the face minus the radius."""
    rng = np.random.default_rng(153)
    half = np.array([0.05, 0.1, 0.15])
    for _ in range(40):
        q = rng.uniform(-2, 2, 2)
        T = pose(prims, "l1", q, (0.1, 0, 0.2), (0.3, 0, 0))
        # end points in the box frame above the face, inside its footprint
        a = np.append(rng.uniform(-0.8, 0.8, 2) * half[:2], half[2] + rng.uniform(0.08, 0.2))
        b = np.append(rng.uniform(-0.8, 0.8, 2) * half[:2], half[2] + rng.uniform(0.08, 0.2))
        r = 0.03
        mid, axis = (a + b) / 2, b - a
        length = float(np.linalg.norm(axis))
        z = axis / length
        # rpy that turns the local z axis onto `axis` (in the box frame, then the world)
        Rl = _frame_with_z(z)
        Rw = T[:3, :3] @ Rl
        cap = Capsule(r, length, center=tuple(T[:3, :3] @ mid + T[:3, 3]), rpy=_rpy(Rw))
        expected = min(a[2], b[2]) - half[2] - r
        got = CollisionChecker(prims, [cap], links=["l1"]).distances(q).distance[0, 0]
        assert got == pytest.approx(expected, abs=1e-8)


def _frame_with_z(z):
    t = np.array([1.0, 0, 0]) if abs(z[0]) < 0.9 else np.array([0, 1.0, 0])
    x = np.cross(t, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def _rpy(R):
    p = np.arcsin(-R[2, 0])
    return (np.arctan2(R[2, 1], R[2, 2]), p, np.arctan2(R[1, 0], R[0, 0]))


def test_backend_choice(prims, tmp_path):
    wam = RobotModel.wam4()
    assert CollisionChecker(wam, [Sphere((0.5, 0, 0.5), 0.1)]).backend == "closed_form"
    mixed = [Sphere((0.5, 0, 0.5), 0.1), Box((1, 1, 1))]
    assert CollisionChecker(wam, mixed).backend == "compiled"  # geometry on the chain
    assert CollisionChecker(wam, mixed, backend="fcl").backend == "fcl"
    with pytest.raises(InputError, match="backend"):
        CollisionChecker(wam, [Box((1, 1, 1))], backend="closed_form")


def _fd_distance(checker, q, j, h=1e-5):
    g = np.zeros(q.size)
    for a in range(q.size):
        qp, qm = q.copy(), q.copy()
        qp[a] += h
        qm[a] -= h
        dp = checker.distances(qp).distance[0, j]
        dm = checker.distances(qm).distance[0, j]
        g[a] = (dp - dm) / (2 * h)
    return g


def test_arm_distance_gradients_match_finite_differences(tmp_path):
    """WAM4 cylinders against every shape: the witness-point gradient vs central finite
    differences of the distance, separated and penetrating."""
    wam = RobotModel.wam4()
    rng = np.random.default_rng(154)
    half = np.array([0.06, 0.05, 0.04])
    obstacles = [
        Box((0.12, 0.1, 0.08), rpy=(0.2, 0.1, 0.5)),
        Capsule(0.04, 0.15, rpy=(0.5, 0.2, 0.0)),
        Cylinder(0.05, 0.12, rpy=(0.1, 0.7, 0.0)),
        Mesh(str(write_box_obj(tmp_path / "m.obj", half)), rpy=(0.3, 0.3, 0.3)),
    ]
    checked = {"sep": 0, "pen": 0}
    pen_err = []
    for _ in range(30):
        q = rng.uniform(wam.lower, wam.upper) * 0.8
        T = wam.frame_pose("wam_link4", q)
        # obstacles near the forearm's axis (its cylinder runs along local -y)
        centre = T[:3, :3] @ np.array([-0.045, -rng.uniform(0.05, 0.3), 0.0]) + T[:3, 3]
        centre = centre + rng.normal(0.0, 0.1, 3)
        obs = [type(o)(**{**o.__dict__, "center": tuple(centre)}) if not isinstance(o, Mesh)
               else Mesh(o.path, center=tuple(centre), rpy=o.rpy) for o in obstacles]  # fmt: skip
        checker = CollisionChecker(wam, obs, backend="fcl")
        grads = checker.witness_gradients(q[None], [(0, j) for j in range(len(obs))])
        D = checker.distances(q).distance[0]
        for j, (d, g) in enumerate(grads):
            assert d == pytest.approx(D[j], abs=1e-9)
            fd = _fd_distance(checker, q, j)
            if d > 0:  # GJK's witness points: exact to its tolerance
                np.testing.assert_allclose(g, fd, atol=1e-5, err_msg=f"{obs[j].shape} d={d}")
                checked["sep"] += 1
            else:
                # EPA's normal on curved bodies is less accurate (and the deepest points of
                # two nearly coaxial cylinders barely unique): most agree closely, and every
                # gradient still points out of the obstacle
                pen_err.append(float(np.abs(g - fd).max()))
                assert g @ fd > 0.5 * (fd @ fd), (obs[j].shape, d)
                checked["pen"] += 1
    assert checked["sep"] > 30 and checked["pen"] > 10
    assert np.median(pen_err) < 1e-4


def test_mesh_errors(tmp_path):
    with pytest.raises(InputError, match=r"path.*existing"):
        Mesh(str(tmp_path / "missing.stl"))
    bad = tmp_path / "bad.stl"
    bad.write_text("this is not a mesh")
    with pytest.raises(InputError, match="path"):
        Mesh(str(bad))
    flat = tmp_path / "flat.obj"
    flat.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 4 3\n")
    with pytest.raises(InputError, match="3-D convex hull"):
        Mesh(str(flat))
    with pytest.raises(InputError, match="size"):
        Box((0.1, 0.0, 0.1))
    with pytest.raises(InputError, match="length"):
        Capsule(0.1, -1.0)


def test_shape_registry():
    assert set(SHAPES.names()) == {"sphere", "box", "capsule", "cylinder", "mesh"}


def test_uncovered_tool_point_is_checked(prims):
    """The prims arm's tool point lies 3 cm outside its last link's ball: with
    ``tool_point`` it is a checked point of its own, for balls (both backends) and boxes."""
    assert tool_clearance(prims) == pytest.approx(0.03, abs=1e-9)
    assert tool_clearance(RobotModel.wam4()) <= 0.0  # the forearm cylinder covers the tool
    rng = np.random.default_rng(155)
    box = Box((0.2, 0.2, 0.1), center=(0.0, 0.1, 0.7), rpy=(0.3, 0.0, 0.2))
    for _ in range(20):
        q = rng.uniform(-1.5, 1.5, 2)
        x = prims.frame_pose("ee", q)[:3, 3]
        ball = Sphere(tuple(x + rng.normal(0, 0.05, 3)), 0.02)
        for backend in ("fcl", "closed_form"):
            rep = CollisionChecker(prims, [ball], backend=backend, tool_point=True).distances(q)
            assert rep.link_names[-1] == "ee (tool point)"
            expected = np.linalg.norm(x - ball.center) - ball.radius
            got = rep.link_distance[0, -1, 0]
            if backend == "closed_form" or np.isfinite(got):  # fcl prunes provably farther
                assert got == pytest.approx(expected, abs=1e-8)
            assert rep.distance[0, 0] <= expected + 1e-8
        rep = CollisionChecker(prims, [box], tool_point=True).distances(q)
        expected = point_box((x - np.array(box.center)) @ box.rotation, box.half)
        got = rep.link_distance[0, -1, 0]
        if np.isfinite(got):  # not pruned (pruned only if provably farther than a link)
            assert got == pytest.approx(expected, abs=1e-8)
        assert rep.distance[0, 0] <= expected + 1e-8


def test_pruning_keeps_the_closest_link(tmp_path):
    """The bounding-capsule pruning (with closed-form point distances for primitives) never
    drops the closest link: pruned distances equal every-pair queries, near and in contact."""
    wam = RobotModel.wam4()
    rng = np.random.default_rng(156)
    Q = rng.uniform(wam.lower, wam.upper, (60, 4)) * 0.9
    X = np.array([wam.frame_pose("wam_link4", q)[:3, 3] for q in Q])
    lo, hi = X.min(axis=0) - 0.2, X.max(axis=0) + 0.2
    obs = [
        Box(tuple(rng.uniform(0.05, 0.6, 3)), tuple(rng.uniform(lo, hi)), tuple(rng.normal(size=3)))
        for _ in range(4)
    ] + [
        Capsule(0.05, 0.4, tuple(rng.uniform(lo, hi))),
        Cylinder(0.1, 0.02, tuple(rng.uniform(lo, hi))),
    ]
    checker = CollisionChecker(wam, obs)
    D = checker.distances(Q).distance
    brute = every_pair_distances(checker, Q)
    assert (brute < 0).sum() > 5 and (brute > 0).sum() > 50
    np.testing.assert_allclose(D, brute, atol=1e-12)


def test_ball_pairs_keep_the_closed_form_among_other_shapes():
    """With a box beside a ball, the ball's pairs still get the closed-form distances and
    gradients of the ball-only checker; the box's pairs are left to the witness points."""
    wam = RobotModel.wam4()
    rng = np.random.default_rng(157)
    Q = rng.uniform(wam.lower, wam.upper, (30, 4)) * 0.8
    ball = Sphere(tuple(wam.frame_pose("wam_link4", Q[0])[:3, 3] + 0.15), 0.08)
    obstacles = [ball, Box((0.3, 0.3, 0.3), (0.5, 0.0, 0.3))]
    alone = CollisionChecker(wam, [ball])
    assert alone.backend == "closed_form"
    pairs = np.array([(i, j) for i in range(30) for j in range(2)])
    d1, g1, ok1 = alone.distance_gradients(Q, pairs[pairs[:, 1] == 0])
    assert ok1.sum() > 10
    for backend in ("fcl", "compiled"):
        mixed = CollisionChecker(wam, obstacles, backend=backend)
        d, g, ok = mixed.distance_gradients(Q, pairs)
        np.testing.assert_array_equal(ok[pairs[:, 1] == 0], ok1)
        np.testing.assert_array_equal(d[pairs[:, 1] == 0], d1)
        np.testing.assert_array_equal(g[pairs[:, 1] == 0], g1)
        box = pairs[:, 1] == 1
        if backend == "fcl":
            assert not ok[box].any()
        else:  # GJK's nearest points where separated, coal's witness points in contact
            D = mixed.distances(Q).distance[pairs[box, 0], 1]
            np.testing.assert_array_equal(ok[box], D > 0)
            np.testing.assert_allclose(d[box][ok[box]], D[D > 0], rtol=0, atol=1e-15)


def test_why_coal_for_shapes_other_than_balls():
    """python-fcl 0.7 (either GJK solver; its tolerance cannot be set) overestimates
    capsule–box distances (here, a capsule above a box face, by up to ~5e-6 m; cylinder–box
    pairs in general poses measured up to 3e-4 m); the checker's coal queries match the
    closed form (the lower end's height minus the radius) to 1e-9 m. If the python-fcl part
    fails, python-fcl became exact: the coal detour may be reconsidered."""
    import fcl

    rng = np.random.default_rng(158)
    half = np.array([0.2, 0.15, 0.1])
    box = fcl.CollisionObject(fcl.Box(*(2 * half)), fcl.Transform())
    wam = RobotModel.wam4()
    errors = {0: [], 1: []}
    coal_errors = []
    for _ in range(300):
        a = np.append(rng.uniform(-0.9, 0.9, 2) * half[:2], half[2] + rng.uniform(0.06, 0.2))
        b = np.append(rng.uniform(-0.9, 0.9, 2) * half[:2], half[2] + rng.uniform(0.06, 0.2))
        length = float(np.linalg.norm(b - a))
        R = _frame_with_z((b - a) / length)
        expected = min(a[2], b[2]) - half[2] - 0.05
        cap = fcl.CollisionObject(fcl.Capsule(0.05, length), fcl.Transform(R, (a + b) / 2))
        for solver in errors:
            req = fcl.DistanceRequest(gjk_solver_type=solver)
            errors[solver].append(fcl.distance(cap, box, req, fcl.DistanceResult()) - expected)
        obstacle = Capsule(0.05, length, center=tuple((a + b) / 2), rpy=_rpy(R))
        target = CollisionChecker(wam, [obstacle], backend="fcl")
        geom, T = target._fcl.coal_obstacles[0]
        import coal

        from wamopt.robot.obstacles import coal_distance, coal_requests

        d, _ = coal_distance(coal.Box(*(2 * half)), coal.Transform3s(), geom, T, coal_requests())
        coal_errors.append(d - expected)
    for solver, err in errors.items():
        assert max(err) > 1e-6, solver  # python-fcl: > 1000x coal's error somewhere
    assert max(map(abs, coal_errors)) < 1e-9


def test_mesh_bounding_capsules_keep_the_closest_link():
    """The Panda's convex-hull links get principal-axis bounding capsules (segment inside the
    hull): pruned distances to boxes and balls still equal every-pair queries."""
    panda = RobotModel.from_example_robot_data("panda")
    rng = np.random.default_rng(159)
    Q = np.clip(panda.q_home + rng.normal(0.0, 0.3, (15, panda.dof)), panda.lower, panda.upper)
    X = np.array([panda.fk(q) for q in Q])  # obstacles about the hand, around the arm
    obs = [Box(tuple(rng.uniform(0.05, 0.3, 3)), tuple(X[k] + rng.normal(0.0, 0.08, 3)),
               tuple(rng.normal(size=3))) for k in range(3)]  # fmt: skip
    obs.append(Sphere(tuple(X[3] + rng.normal(0.0, 0.08, 3)), 0.05))
    checker = CollisionChecker(panda, obs)
    D = checker.distances(Q).distance
    brute = every_pair_distances(checker, Q, range(3))
    balls = CollisionChecker(panda, [obs[-1]], backend="fcl")
    brute[:, 3] = [
        min(float(np.min(r)) for r in [balls.distances(q).link_distance[0, :, 0]]) for q in Q
    ]
    assert (brute < 0.05).sum() > 5
    np.testing.assert_allclose(D, brute, atol=1e-6)
