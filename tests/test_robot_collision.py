"""Arm–sphere distances: python-fcl and closed-form backends vs independent formulas."""

from __future__ import annotations

import numpy as np
import pytest
from _collision import every_pair_distances

from wamopt.errors import InputError, NonFiniteError, RobotError, ShapeError, UnknownNameError
from wamopt.robot.collision import CollisionChecker, DistanceReport, Sphere
from wamopt.robot.model import RobotModel

# the WAM4's collision cylinders, as written in robots/wam4.urdf: link, origin, rpy_x, r, length
WAM_CYLINDERS = [
    ("wam_link3", (0.0225, 0.0, 0.275), 0.0, 0.06, 0.61),
    ("wam_link4", (-0.045, -0.175, 0.0), np.pi / 2, 0.05, 0.40),
]


def rot_x(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def sphere_cylinder(center, radius, T, r, length):
    """Signed distance sphere–solid cylinder (axis = z of pose T), written independently."""
    x = T[:3, :3].T @ (np.asarray(center) - T[:3, 3])
    radial = np.hypot(x[0], x[1]) - r
    axial = abs(x[2]) - length / 2
    if radial <= 0 and axial <= 0:
        return max(radial, axial) - radius  # centre inside: distance to the nearest face
    return np.hypot(max(radial, 0.0), max(axial, 0.0)) - radius


def sphere_capsule(center, radius, T, r, length):
    x = T[:3, :3].T @ (np.asarray(center) - T[:3, 3])
    z = np.clip(x[2], -length / 2, length / 2)
    return np.linalg.norm(x - [0, 0, z]) - r - radius


def sphere_box(center, radius, T, half):
    x = np.abs(T[:3, :3].T @ (np.asarray(center) - T[:3, 3])) - half
    return np.linalg.norm(np.maximum(x, 0)) + min(x.max(), 0.0) - radius


def wam_link_distances(wam, q, sphere):
    out = []
    for link, xyz, ax, r, length in WAM_CYLINDERS:
        local = np.eye(4)
        local[:3, :3] = rot_x(ax)
        local[:3, 3] = xyz
        T = wam.frame_pose(link, q) @ local
        out.append(sphere_cylinder(sphere.center, sphere.radius, T, r, length))
    return np.array(out)


@pytest.fixture(scope="module")
def wam():
    return RobotModel.wam4()


def random_cases(wam, rng, count):
    """Random configurations with spheres near the arm: separated and penetrating."""
    cases = []
    while len(cases) < count:
        q = rng.uniform(wam.lower, wam.upper)
        link = rng.integers(2)
        frame = WAM_CYLINDERS[link][0]
        T = wam.frame_pose(frame, q)
        local = np.asarray(WAM_CYLINDERS[link][1]) + rng.normal(0, 0.12, 3)
        cases.append((q, Sphere(T[:3, :3] @ local + T[:3, 3], rng.uniform(0.02, 0.15))))
    return cases


@pytest.mark.parametrize("backend", ["fcl", "closed_form"])
def test_distances_match_closed_form_cylinders(wam, backend):
    rng = np.random.default_rng(30)
    n_pen = n_sep = 0
    for q, sphere in random_cases(wam, rng, 150):
        checker = CollisionChecker(wam, [sphere], backend=backend)
        rep = checker.distances(q)
        expected = wam_link_distances(wam, q, sphere)
        assert checker.link_names == ("wam_link3", "wam_link4")
        got = rep.link_distance[0, :, 0]
        finite = np.isfinite(got)
        assert finite[np.argmin(expected)]  # the closest link is always evaluated
        np.testing.assert_allclose(got[finite], expected[finite], atol=1e-6)
        assert np.all(got[~finite] >= expected.min())  # pruned only if farther
        assert rep.distance[0, 0] == pytest.approx(expected.min(), abs=1e-6)
        assert rep.closest_link[0, 0] == np.argmin(expected)
        n_pen += expected.min() < 0
        n_sep += expected.min() > 0
    assert n_pen > 20 and n_sep > 20  # both regimes were exercised


def test_fcl_and_closed_form_backends_agree_on_trajectory(wam):
    rng = np.random.default_rng(31)
    Q = wam.q_home + np.cumsum(rng.normal(0, 0.02, (60, 4)), axis=0)
    Q = np.clip(Q, wam.lower, wam.upper)
    obstacles = [
        Sphere((0.3, 0.0, 0.8), 0.1),
        Sphere((0.2, 0.3, 0.5), 0.05),
        Sphere((0.05, 0, 0.6), 0.05),
    ]
    a = CollisionChecker(wam, obstacles, backend="closed_form").distances(Q)
    b = CollisionChecker(wam, obstacles, backend="fcl").distances(Q)
    assert isinstance(a, DistanceReport)
    assert a.distance.shape == (60, 3) and a.closest_link.shape == (60, 3)
    np.testing.assert_allclose(a.distance, b.distance, atol=1e-6)
    np.testing.assert_array_equal(a.closest_link, b.closest_link)
    assert CollisionChecker(wam, obstacles).backend == "closed_form"  # auto picks the fast path


@pytest.mark.parametrize("backend", ["fcl", "closed_form"])
def test_obstacle_distances_are_the_reports_distances(wam, backend):
    """``obstacle_distances`` (the optimiser's inner loop) is ``distances(Q).distance``: the
    minimum over the geometries equals the closest link's; one configuration gives one row,
    no obstacles no column."""
    rng = np.random.default_rng(33)
    Q = np.clip(wam.q_home + rng.normal(0, 0.3, (40, 4)), wam.lower, wam.upper)
    obstacles = [Sphere(rng.uniform([-0.5, -0.5, 0.3], [0.8, 0.5, 1.2]), 0.1) for _ in range(5)]
    checker = CollisionChecker(wam, obstacles, backend=backend)
    rep = checker.distances(Q)
    assert (rep.distance < 0).any() and (rep.distance > 0).any()
    np.testing.assert_array_equal(checker.obstacle_distances(Q), rep.distance)
    np.testing.assert_array_equal(checker.obstacle_distances(Q[3]), rep.distance[3:4])
    assert CollisionChecker(wam, [], backend=backend).obstacle_distances(Q).shape == (40, 0)


def test_checkers_of_one_robot_share_its_extracted_geometry():
    """The geometry is extracted once per robot (a run builds several checkers), and a
    checker's tool point does not leak into another's."""
    panda = RobotModel.from_example_robot_data("panda")
    far = [Sphere((2.0, 2.0, 2.0), 0.1)]
    a = CollisionChecker(panda, far, tool_point=True)
    b = CollisionChecker(panda, far, backend="fcl")
    assert len(a.link_names) == len(b.link_names) + 1
    assert all(x is y for x, y in zip(a._arm.geoms, b._arm.geoms, strict=False))
    c = CollisionChecker(panda, far, links=["panda_hand"])
    assert c.link_names == ("panda_hand",)
    assert CollisionChecker(panda, far).link_names == b.link_names
    q = panda.q_home
    np.testing.assert_allclose(
        a.distances(q).distance, CollisionChecker(panda, far).distances(q).distance, atol=1e-12
    )
    with pytest.raises(UnknownNameError):
        CollisionChecker(panda, far, links=["no_such_link"])


def test_several_obstacles_equal_single_obstacle_queries(wam):
    """A checker of several obstacles gives the same per-obstacle answers as separate checks."""
    rng = np.random.default_rng(32)
    Q = np.clip(wam.q_home + rng.normal(0, 0.3, (25, 4)), wam.lower, wam.upper)
    obstacles = [Sphere(rng.uniform([-0.5, -0.5, 0.3], [0.8, 0.5, 1.2]), 0.07) for _ in range(6)]
    together = CollisionChecker(wam, obstacles, backend="fcl")
    rep = together.distances(Q)
    for j, o in enumerate(obstacles):
        alone = CollisionChecker(wam, [o], backend="fcl").distances(Q)
        np.testing.assert_allclose(rep.distance[:, j], alone.distance[:, 0], atol=1e-9)
    # the link objects are moved at every query: repeated queries with other configurations
    # match fresh checkers
    Q2 = Q[::-1].copy()
    np.testing.assert_allclose(
        together.distances(Q2).distance,
        CollisionChecker(wam, obstacles, backend="fcl").distances(Q2).distance,
        atol=1e-12,
    )


def test_closest_link_and_penetration_depth(wam):
    q = wam.q_home
    T4 = wam.frame_pose("wam_link4", q)
    forearm_mid = T4[:3, :3] @ np.array([-0.045, -0.2, 0.0]) + T4[:3, 3]
    T3 = wam.frame_pose("wam_link3", q)
    # a sphere centred on the upper arm's axis, mid-length: depth = r_cyl + r_sphere
    upper_mid = T3[:3, :3] @ np.array([0.0225, 0.0, 0.3]) + T3[:3, 3]
    for backend in ("fcl", "closed_form"):
        c = CollisionChecker(wam, [Sphere(forearm_mid + T4[:3, 2] * 0.2, 0.05)], backend=backend)
        rep = c.distances(q)
        assert c.link_names[rep.closest_link[0, 0]] == "wam_link4"
        assert rep.distance[0, 0] == pytest.approx(0.2 - 0.05 - 0.05, abs=1e-6)
        inside = CollisionChecker(wam, [Sphere(upper_mid, 0.03)], backend=backend).distances(q)
        assert inside.distance[0, 0] == pytest.approx(-(0.06 + 0.03), abs=1e-6)
        assert inside.link_names[inside.closest_link[0, 0]] == "wam_link3"


def test_collision_free_verdict_with_margin(wam):
    rng = np.random.default_rng(33)
    Q = np.clip(wam.q_home + np.cumsum(rng.normal(0, 0.01, (40, 4)), 0), wam.lower, wam.upper)
    far = Sphere((0.0, 0.8, 0.4), 0.1)
    checker = CollisionChecker(wam, [far])
    d_min = checker.min_distance(Q).min()
    assert d_min > 0
    assert checker.is_collision_free(Q)
    assert checker.is_collision_free(Q, margin=d_min - 1e-6)
    assert not checker.is_collision_free(Q, margin=d_min + 1e-6)
    rep = checker.distances(Q)
    assert rep.violations(margin=d_min - 1e-6) == []
    (viol,) = rep.violations(margin=d_min + 1e-12)
    assert viol[1] == 0 and viol[3] == pytest.approx(d_min)
    hit = CollisionChecker(wam, [far, Sphere(wam.fk(Q[20]), 0.02)])
    assert not hit.is_collision_free(Q)
    assert CollisionChecker(wam, []).is_collision_free(Q)


def test_all_primitive_kinds_against_fcl(tmp_path):
    """Sphere, box and cylinder link geometry: both backends vs the test's formulas."""
    urdf = tmp_path / "prims.urdf"
    box = '<box size="0.1 0.2 0.3"/>'
    limit = 'effort="1" velocity="1"'
    urdf.write_text(
        f"""<robot name="prims">
  <link name="base"/>
  <link name="l1">
    <collision><origin xyz="0.1 0 0.2" rpy="0.3 0 0"/><geometry>{box}</geometry></collision>
    <collision><origin xyz="0 0.2 0"/><geometry><sphere radius="0.07"/></geometry></collision>
  </link>
  <link name="l2">
    <collision><origin xyz="0 0 0.15" rpy="0 0.4 0"/>
      <geometry><cylinder radius="0.04" length="0.3"/></geometry></collision>
  </link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" {limit}/></joint>
  <joint name="j2" type="prismatic"><parent link="l1"/><child link="l2"/>
    <origin xyz="0 0 0.4" rpy="0.2 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-0.3" upper="0.3" {limit}/></joint>
  <link name="ee"/>
  <joint name="jee" type="fixed"><parent link="l2"/><child link="ee"/>
    <origin xyz="0 0 0.3"/></joint>
</robot>"""
    )
    robot = RobotModel(urdf, "ee")
    rng = np.random.default_rng(34)
    shapes = [
        ("l1", (0.1, 0, 0.2), 0.3, "box", (0.05, 0.1, 0.15)),
        ("l1", (0, 0.2, 0), 0.0, "sphere", 0.07),
    ]
    for _ in range(60):
        q = rng.uniform(robot.lower, robot.upper)
        s = Sphere(rng.uniform([-0.3, -0.3, 0.0], [0.3, 0.3, 0.8]), rng.uniform(0.02, 0.2))
        T1 = robot.frame_pose("l1", q)
        exp = []
        for _, xyz, ax, kind, par in shapes:
            local = np.eye(4)
            local[:3, :3] = rot_x(ax)
            local[:3, 3] = xyz
            T = T1 @ local
            if kind == "box":
                exp.append(sphere_box(s.center, s.radius, T, np.array(par)))
            else:
                exp.append(np.linalg.norm(np.array(s.center) - T[:3, 3]) - par - s.radius)
        local = np.eye(4)
        c, sn = np.cos(0.4), np.sin(0.4)
        local[:3, :3] = [[c, 0, sn], [0, 1, 0], [-sn, 0, c]]
        local[:3, 3] = (0, 0, 0.15)
        T2 = robot.frame_pose("l2", q) @ local
        expected = np.array([min(exp), sphere_cylinder(s.center, s.radius, T2, 0.04, 0.3)])
        for backend in ("fcl", "closed_form"):
            rep = CollisionChecker(robot, [s], backend=backend).distances(q)
            got = rep.link_distance[0, :, 0]
            fin = np.isfinite(got)
            np.testing.assert_allclose(got[fin], expected[fin], atol=1e-6)
            assert rep.distance[0, 0] == pytest.approx(expected.min(), abs=1e-6)


def test_fcl_sphere_capsule_matches_closed_form():
    """python-fcl's sphere–capsule distance (as the checker queries it) vs the closed form."""
    import fcl

    rng = np.random.default_rng(35)
    plain = fcl.DistanceRequest(gjk_solver_type=fcl.GJKSolverType.GST_INDEP)
    signed = fcl.DistanceRequest(
        enable_signed_distance=True, gjk_solver_type=fcl.GJKSolverType.GST_INDEP
    )
    T = np.eye(4)
    T[:3, :3] = rot_x(0.7)
    T[:3, 3] = (0.1, -0.2, 0.3)
    cap = fcl.CollisionObject(fcl.Capsule(0.05, 0.4), fcl.Transform(T[:3, :3], T[:3, 3]))
    pen = 0
    for _ in range(300):
        c = T[:3, 3] + rng.uniform(-0.35, 0.35, 3)
        r = rng.uniform(0.01, 0.1)
        ball = fcl.CollisionObject(fcl.Sphere(r), fcl.Transform(c))
        d = fcl.distance(cap, ball, plain, fcl.DistanceResult())
        if d <= 0:
            pen += 1
            d = fcl.distance(cap, ball, signed, fcl.DistanceResult())
        assert d == pytest.approx(sphere_capsule(c, r, T, 0.05, 0.4), abs=1e-6)
    assert pen > 10


def test_mesh_robot_uses_fcl_convex_hulls():
    panda = RobotModel.from_example_robot_data("panda")
    far = Sphere((2.0, 2.0, 2.0), 0.1)
    checker = CollisionChecker(panda, [far], backend="fcl")
    assert CollisionChecker(panda, [far]).backend == "compiled"  # auto: GJK, chain geometry
    q = panda.q_home
    d_far = checker.distances(q).distance[0, 0]
    assert 2.0 < d_far < 3.5
    assert CollisionChecker(panda, [far]).distances(q).distance[0, 0] == pytest.approx(d_far)
    ee = panda.fk(q)
    rep = CollisionChecker(panda, [Sphere(ee, 0.05)]).distances(q)
    assert rep.distance[0, 0] < 0
    assert rep.link_names[rep.closest_link[0, 0]] in {
        "panda_hand",
        "panda_leftfinger",
        "panda_rightfinger",
        "panda_link7",
    }
    with pytest.raises(RobotError, match="closed_form"):
        CollisionChecker(panda, [far], backend="closed_form")


def test_ur5_distances():
    ur5 = RobotModel.from_example_robot_data("ur5")
    checker = CollisionChecker(ur5, [Sphere(ur5.fk(ur5.q_home) + np.array([0, 0, 0.5]), 0.05)])
    d = checker.min_distance(np.tile(ur5.q_home, (3, 1)))
    assert d.shape == (3,) and np.all(d > 0) and np.ptp(d) == 0


def test_bad_input(wam):
    with pytest.raises(ShapeError, match="center"):
        Sphere((0.0, 0.0), 0.1)
    with pytest.raises(NonFiniteError, match="center"):
        Sphere((0.0, np.nan, 0.0), 0.1)
    with pytest.raises(InputError, match="radius"):
        Sphere((0.0, 0.0, 0.0), 0.0)
    with pytest.raises(InputError, match="obstacles"):
        CollisionChecker(wam, [((0, 0, 0), 0.1)])
    with pytest.raises(UnknownNameError, match="links"):
        CollisionChecker(wam, [], links=["wam_link9"])
    with pytest.raises(UnknownNameError, match="backend"):
        CollisionChecker(wam, [], backend="bullet")
    checker = CollisionChecker(wam, [Sphere((1, 1, 1), 0.1)], links=["wam_link4"])
    assert checker.link_names == ("wam_link4",)
    with pytest.raises(ShapeError, match="q"):
        checker.distances(np.zeros((5, 3)))
    with pytest.raises(NonFiniteError, match="q"):
        checker.distances(np.full((2, 4), np.nan))
    with pytest.raises(InputError, match="margin"):
        checker.is_collision_free(np.zeros((2, 4)), margin=-0.1)
    assert Sphere((1, 2, 3), 0.5) == Sphere(np.array([1.0, 2.0, 3.0]), 0.5)


def test_fcl_link_objects_are_placed_by_forward_kinematics(wam):
    import fcl

    rng = np.random.default_rng(36)
    sphere = Sphere((0.4, 0.1, 0.7), 0.05)
    checker = CollisionChecker(wam, [sphere], backend="closed_form")
    ball = fcl.CollisionObject(fcl.Sphere(sphere.radius), fcl.Transform(np.array(sphere.center)))
    for _ in range(10):
        q = rng.uniform(wam.lower, wam.upper)
        objs = checker.fcl_link_objects(q)
        assert len(objs) == 2
        expected = wam_link_distances(wam, q, sphere)
        for obj, e in zip(objs, expected, strict=True):
            if e > 0:  # plain FCL query: exact for separated pairs
                assert fcl.distance(obj, ball, fcl.DistanceRequest(), fcl.DistanceResult()) == (
                    pytest.approx(e, abs=1e-9)
                )


_LIMIT = 'effort="1" velocity="1"'
BRANCH_URDF = f"""<robot name="branch">
  <link name="base"/>
  <link name="l1">
    <collision><origin xyz="0 0 0.2"/><geometry><cylinder radius="0.05" length="0.4"/></geometry>
    </collision>
    <collision><origin xyz="0 0.1 0.3" rpy="0.3 0 0"/><geometry><box size="0.1 0.2 0.05"/>
    </geometry></collision>
  </link>
  <link name="l2">
    <collision><origin xyz="0 0 0.15"/><geometry><cylinder radius="0.04" length="0.3"/>
    </geometry></collision>
  </link>
  <link name="side">
    <collision><origin xyz="0.1 0 0"/><geometry><sphere radius="0.06"/></geometry></collision>
  </link>
  <link name="ee"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" {_LIMIT}/>
  </joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0 0 0.4"/><axis xyz="0 1 0"/><limit lower="-2" upper="2" {_LIMIT}/>
  </joint>
  <joint name="js" type="revolute"><parent link="l1"/><child link="side"/>
    <origin xyz="0 0.1 0.2"/><axis xyz="1 0 0"/><limit lower="-2" upper="2" {_LIMIT}/>
  </joint>
  <joint name="jee" type="fixed"><parent link="l2"/><child link="ee"/><origin xyz="0 0 0.3"/>
  </joint>
</robot>"""


def test_fcl_direct_path_matches_the_closed_form(wam):
    """The fcl backend's pruned per-pair path gives the closed-form backend's distances and
    closest links, separated and in contact."""
    rng = np.random.default_rng(37)
    Q = np.clip(wam.q_home + np.cumsum(rng.normal(0, 0.05, (120, 4)), 0), wam.lower, wam.upper)
    obstacles = [Sphere(rng.uniform([-0.6, -0.6, 0.2], [0.9, 0.6, 1.3]), 0.08) for _ in range(12)]
    obstacles += [Sphere(wam.fk(Q[60]) - np.array([0.0, 0.0, 0.1]), 0.08)]
    direct = CollisionChecker(wam, obstacles, backend="fcl").distances(Q)
    assert (direct.distance < 0).sum() > 20 and (direct.distance > 0).sum() > 500
    assert np.isfinite(direct.link_distance).any(axis=1).all()  # a queried link everywhere
    # exact contact depth for primitives
    exact = CollisionChecker(wam, obstacles, backend="closed_form").distances(Q)
    np.testing.assert_allclose(direct.distance, exact.distance, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(direct.closest_link, exact.closest_link)


def test_fcl_geometry_off_the_chain_matches_every_pair_queries(tmp_path):
    """Geometry off the end-effector chain (placed by Pinocchio), several geometries per
    link: the pruned distances equal coal's queries of every (geometry, obstacle) pair."""
    urdf = tmp_path / "branch.urdf"
    urdf.write_text(BRANCH_URDF)
    robot = RobotModel(urdf, "ee")
    rng = np.random.default_rng(37)
    checker = CollisionChecker(robot, [Sphere((0.2, 0.1, 0.5), 0.1)])
    assert checker.backend == "fcl" and not checker._arm.on_chain
    Qb = rng.uniform(robot.lower, robot.upper, (40, robot.dof))
    obs = [Sphere(rng.uniform([-0.4, -0.4, 0.0], [0.4, 0.4, 0.9]), 0.08) for _ in range(8)]
    checker = CollisionChecker(robot, obs)
    rep = checker.distances(Qb)
    brute = every_pair_distances(checker, Qb)
    assert (brute < 0).sum() > 5 and (brute > 0).sum() > 100
    sep = brute > 0
    np.testing.assert_allclose(rep.distance[sep], brute[sep], rtol=0, atol=1e-9)
    np.testing.assert_allclose(rep.distance[~sep], brute[~sep], rtol=0, atol=1e-6)  # EPA


def test_fcl_contact_depth_exact_for_primitives(wam):
    """In contact, the fcl backend's depth of sphere–primitive pairs is FCL's exact contact
    depth (not GJK/EPA's ~1e-6 approximation): it matches the closed form to 1e-12."""
    rng = np.random.default_rng(38)
    cases = random_cases(wam, rng, 200)
    Q = np.array([q for q, _ in cases])
    for q, sphere in cases[:60]:
        got = CollisionChecker(wam, [sphere], backend="fcl").distances(q)
        expected = wam_link_distances(wam, q, sphere)
        assert got.distance[0, 0] == pytest.approx(expected.min(), abs=1e-12)
    spheres = [s for _, s in cases[60:80]]
    a = CollisionChecker(wam, spheres, backend="fcl").distances(Q)
    b = CollisionChecker(wam, spheres, backend="closed_form").distances(Q)
    assert (b.distance < 0).sum() > 50
    np.testing.assert_allclose(a.distance, b.distance, rtol=0, atol=1e-12)


def test_python_fcl_distance_return_value_ignores_result_argument():
    """The direct path passes one never-written DistanceResult (min_distance = -inf) to every
    query and uses only fcl.distance's return value: pin that python-fcl behaviour."""
    import fcl

    from wamopt.robot.collision.fcl_backend import _NO_RESULT

    rng = np.random.default_rng(39)
    request = fcl.DistanceRequest(gjk_solver_type=fcl.GJKSolverType.GST_INDEP)
    cyl = fcl.CollisionObject(fcl.Cylinder(0.06, 0.6), fcl.Transform(rot_x(0.4), [0, 0, 0.3]))
    ball = fcl.CollisionObject(fcl.Sphere(0.05), fcl.Transform())
    for _ in range(200):
        ball.setTranslation(rng.uniform(-0.5, 0.5, 3))
        fresh = fcl.distance(cyl, ball, request, fcl.DistanceResult())
        assert fcl.distance(cyl, ball, request, _NO_RESULT) == fresh
    assert _NO_RESULT.min_distance == -np.inf and _NO_RESULT.o1 is None
