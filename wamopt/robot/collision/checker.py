"""Arm–obstacle signed distances and collision checks: the :class:`CollisionChecker`.

The arm's collision geometry comes from the URDF's ``<collision>`` elements (through
Pinocchio's collision model) and is placed by forward kinematics at every sample of a joint
trajectory. Two interchangeable backends compute the same signed distances:

``"fcl"``
    python-fcl distance queries between each link geometry and each obstacle, with the link
    objects placed from one batched forward-kinematics call. Cheap bounding capsules first
    drop the (link, obstacle) pairs provably farther than the closest link, so only the
    remaining pairs reach FCL. FCL's plain distance query (closed-form for sphere–primitive
    pairs) gives separated distances; for pairs in contact, FCL's collision query gives the
    exact contact depth of sphere–primitive pairs and its GJK/EPA signed-distance query that
    of convex meshes. Any geometry FCL knows works; meshes are replaced by their convex hull
    (an enclosing, conservative approximation) because FCL computes penetration depth only
    for convex shapes. A path through FCL's broad-phase manager
    (``DynamicAABBTreeCollisionManager``) gives the same answers; it is slower in every case
    measured (see ``_BROAD_PHASE_MIN_PAIRS``), so it is not used by default.
``"closed_form"``
    Exact closed-form sphere–{sphere, capsule, cylinder, box} signed distances in a compiled
    kernel, with forward kinematics from the same chain kernels — several times faster than
    the FCL backend for the WAM4 (benchmarks/bench_robot.py). Only for primitive link
    geometry on the end-effector chain.

``backend="auto"`` (default) takes ``"closed_form"`` when the geometry allows and ``"fcl"``
otherwise. The tests check both backends against each other and against independent
closed-form formulas.

Signed distance: ``> 0`` separation [m], ``< 0`` penetration depth (minimal translation that
separates the two bodies) [m].
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import coal
import fcl
import numpy as np
import pinocchio as pin

from wamopt._validate import as_vector
from wamopt.errors import InputError, RobotError, UnknownNameError
from wamopt.robot.collision.closed_form import (
    SPHERE,
    candidate_pairs_kernel,
    closed_form_kernel,
    distance_gradient_kernel,
    geometry_poses_kernel,
    quaternion_kernel,
    witness_gradient_kernel,
)
from wamopt.robot.collision.geometry import (
    POINT_KIND,
    extract_geometry,
    primitive_arrays,
    tool_point_geometry,
)
from wamopt.robot.model import RobotModel
from wamopt.robot.obstacles import (
    Obstacle,
    Sphere,
    coal_distance,
    coal_geometry,
    coal_requests,
)

_BACKENDS = ("auto", "closed_form", "fcl")

#: The FCL backend uses FCL's broad-phase manager (``DynamicAABBTreeCollisionManager``)
#: instead of direct pair queries when (link geometries) x (obstacles) >= this; ``None``:
#: never. Measured (python-fcl 0.7, 2 cpus): the direct path with bounding-capsule pruning
#: was 2.5-13x faster in every case tried — WAM4 (2 geometries) with 1-256 obstacles, Panda
#: (17 convex meshes) with 1-256 obstacles, dense obstacle clusters around the hand, and a
#: synthetic link with 1024 spheres against 64 obstacles (65 536 pairs; 168 ms vs 905 ms for
#: 50 samples) — because python-fcl calls back into Python for every pair the broad phase
#: reports and every link must be moved and the tree refit at every sample. Hence ``None``.
_BROAD_PHASE_MIN_PAIRS: int | None = None

#: python-fcl's ``distance(o1, o2, request, result)`` runs each query on a fresh C++ result
#: and returns that query's distance; it copies the distance, nearest points and geometries
#: into the Python ``result`` only if they beat ``result.min_distance``. A result whose
#: ``min_distance`` is ``-inf`` is therefore never written to — reusing it cannot leak a
#: previous query (python-fcl's pitfall concerns *reading* a reused result) — and saves
#: the ~3 us of numpy conversions per query. Use only the return value with it.
_NO_RESULT = fcl.DistanceResult(-math.inf)

_BOUND_SLACK = 1e-9  # [m]: pruning by bounds keeps pairs within this of the bound, for rounding


@dataclass(frozen=True, eq=False)
class DistanceReport:
    """Distances between the arm and each obstacle along a joint trajectory.

    Attributes
    ----------
    distance : array, shape (n, m)
        Minimum signed distance [m] between the arm and obstacle ``j`` at sample ``i``
        (negative: penetration depth).
    closest_link : array, shape (n, m), int
        Index into ``link_names`` of the link closest to obstacle ``j`` at sample ``i``.
    link_distance : array, shape (n, L, m)
        Signed distance per link (minimum over the link's collision geometries). With the
        ``"fcl"`` backend, links proved farther than the closest one (by bounding capsules,
        or by the broad phase) are not queried and are ``inf``.
    link_names : tuple of str
    obstacles : tuple of Obstacle
    """

    distance: np.ndarray
    closest_link: np.ndarray
    link_distance: np.ndarray
    link_names: tuple[str, ...]
    obstacles: tuple[Obstacle, ...]

    @property
    def min_distance(self) -> np.ndarray:
        """Minimum over obstacles per sample, ``array, shape (n,)`` [m] (``inf`` if none)."""
        if self.distance.shape[1] == 0:
            return np.full(self.distance.shape[0], np.inf)
        return self.distance.min(axis=1)

    def collision_free(self, margin: float = 0.0) -> bool:
        """True if every distance exceeds ``margin`` [m] (``margin >= 0``)."""
        return bool(np.all(self.distance > margin))

    def violations(self, margin: float = 0.0) -> list[tuple[int, int, str, float]]:
        """``(sample, obstacle, link, distance)`` for every distance ``<= margin``."""
        i, j = np.nonzero(self.distance <= margin)
        return [
            (int(a), int(b), self.link_names[self.closest_link[a, b]], float(self.distance[a, b]))
            for a, b in zip(i, j, strict=True)
        ]


class CollisionChecker:
    """Signed distances between a robot's collision geometry and sphere obstacles.

    Parameters
    ----------
    robot : RobotModel
    obstacles : iterable of Obstacle
        :class:`Sphere`, :class:`Box`, :class:`Capsule`, :class:`Cylinder`, :class:`Mesh`.
    links : sequence of str, optional
        Restrict the check to these links (URDF link names); default: every link with
        collision geometry.
    backend : {"auto", "closed_form", "fcl"}
        See the module docstring.
    tool_point : bool
        Also check the end-effector frame's origin (a point, a link named
        ``"<ee_frame> (tool point)"``): for arms whose collision geometry leaves the tool
        point uncovered (:func:`tool_clearance`), so that the tool path itself keeps clear.

    Raises
    ------
    InputError
        Bad obstacles, unknown link names or backend.
    RobotError
        The robot has no collision geometry, or ``"closed_form"`` was asked for geometry it
        cannot handle.
    """

    def __init__(
        self,
        robot: RobotModel,
        obstacles: Iterable[Obstacle] = (),
        *,
        links: Sequence[str] | None = None,
        backend: str = "auto",
        tool_point: bool = False,
    ) -> None:
        if backend not in _BACKENDS:
            raise UnknownNameError("backend", backend, _BACKENDS)
        obs = tuple(obstacles)
        for j, o in enumerate(obs):
            if not isinstance(o, Obstacle):
                raise InputError(
                    "obstacles", "Sphere, Box, Capsule, Cylinder or Mesh objects",
                    type(o).__name__, index=j,
                )  # fmt: skip
        self._robot = robot
        self._obstacles = obs
        self._spheres = np.array([isinstance(o, Sphere) for o in obs], dtype=np.bool_)
        self._geoms, self._link_names = extract_geometry(robot, links)
        if tool_point:
            self._geoms.append(tool_point_geometry(robot, len(self._link_names)))
            self._link_names = (*self._link_names, self._geoms[-1].name)
        if backend == "closed_form" and not self._spheres.all():
            raise InputError("backend", "'fcl' or 'auto' for obstacles other than spheres", backend)
        # primitive link geometry on the chain: the closed forms apply to ball obstacles
        self._primitive_chain = all(
            g.kind >= 0 or g.kind == POINT_KIND for g in self._geoms
        ) and all(g.joint == 0 or g.joint in robot.chain.joint_ids for g in self._geoms)
        closed_ok = self._primitive_chain and bool(self._spheres.all())
        if backend == "closed_form" and not closed_ok:
            raise RobotError(
                "closed_form backend needs sphere/cylinder/box geometry on the end-effector "
                "chain; use backend='fcl'"
            )
        self._backend = "closed_form" if backend == "auto" and closed_ok else backend
        if self._backend == "auto":
            self._backend = "fcl"
        self._centers = np.array([o.center for o in obs], dtype=np.float64).reshape(-1, 3)
        # for balls both are the radius: the bounds below are then those of the ball code
        self._radii = np.array([o.inner_radius for o in obs], dtype=np.float64)
        self._radii_out = np.array([o.outer_radius for o in obs], dtype=np.float64)
        # boxes, capsules, cylinders: closed-form point distances tighten the bounds
        # (sphere_signed_distance with radius 0); balls and meshes: -1, the ball bounds
        self._ob_kind, self._ob_par, self._ob_R = primitive_arrays(obs)
        self._link_of = np.array([g.link for g in self._geoms], dtype=np.int64)
        self._gdata = pin.GeometryData(robot.collision_model)
        self._pdata = robot.model.createData()
        # -1: the tool point, not in Pinocchio's collision model
        self._gids = [
            robot.collision_model.getGeometryId(g.name) if g.kind != POINT_KIND else -1
            for g in self._geoms
        ]
        self._on_chain = all(g.joint == 0 or g.joint in robot.chain.joint_ids for g in self._geoms)
        if self._on_chain:
            self._setup_closed_form()
        if self._backend == "fcl":
            self._setup_fcl()

    # --- public ---------------------------------------------------------------------------------

    @property
    def backend(self) -> str:
        return self._backend

    @property
    def obstacles(self) -> tuple[Obstacle, ...]:
        return self._obstacles

    @property
    def link_names(self) -> tuple[str, ...]:
        """Links with collision geometry that are checked (URDF link names)."""
        return self._link_names

    @property
    def geometry_names(self) -> tuple[str, ...]:
        return tuple(g.name for g in self._geoms)

    def distances(self, q: Any) -> DistanceReport:
        """Signed arm–obstacle distances for a configuration ``(dof,)`` or a joint trajectory
        ``(n, dof)``. Returns a :class:`DistanceReport` (``n = 1`` for a single ``q``)."""
        Q = np.asarray(q, dtype=np.float64)
        Q = self._robot.check_trajectory(Q[None, :] if Q.ndim == 1 else Q, "q")
        n, m, L = Q.shape[0], len(self._obstacles), len(self._link_names)
        if self._backend == "closed_form":
            G = np.empty((n, len(self._geoms), m))
            closed_form_kernel(
                Q, *self._robot.chain.args, self._g_chain, self._g_R, self._g_p, self._g_kind,
                self._g_par, self._centers, self._radii, G,
            )  # fmt: skip
            per_link = np.full((n, L, m), np.inf)
            for g, link in enumerate(self._link_of):
                np.minimum(per_link[:, link, :], G[:, g, :], out=per_link[:, link, :])
        else:
            per_link = self._fcl_distances(Q)
        if m == 0:
            closest = np.zeros((n, 0), dtype=np.int64)
            dist = np.zeros((n, 0))
        else:
            closest = per_link.argmin(axis=1)
            dist = np.take_along_axis(per_link, closest[:, None, :], axis=1)[:, 0, :]
        return DistanceReport(
            distance=dist,
            closest_link=closest,
            link_distance=per_link,
            link_names=self._link_names,
            obstacles=self._obstacles,
        )

    def min_distance(self, q: Any) -> np.ndarray:
        """Minimum signed distance over all obstacles per sample, ``array, shape (n,)`` [m]."""
        return self.distances(q).min_distance

    def is_collision_free(self, q: Any, margin: float = 0.0) -> bool:
        """True if the arm stays more than ``margin`` [m] away from every obstacle at every
        sample of the joint trajectory ``q (n, dof)``."""
        margin = float(margin)
        if not math.isfinite(margin) or margin < 0:
            raise InputError("margin", "a finite number >= 0", margin)
        return self.distances(q).collision_free(margin)

    def distance_gradients(self, Q: Any, pairs: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Signed distances and their exact joint gradients for sample–obstacle pairs.

        For a separated pair the distance is ``‖c − p‖ − r`` with ``p`` the closest point
        of the closest geometry (closed form), and a rigid motion of that geometry changes
        it by the velocity of ``p`` along ``(p − c)/‖p − c‖``; the velocity of ``p`` comes
        from the chain's joint axes (revolute: ``z_k × (p − o_k)``, prismatic: ``z_k``).

        Parameters
        ----------
        Q : array_like, shape (n, dof)
            Joint trajectory [rad].
        pairs : array_like, shape (P, 2), int
            ``(sample, obstacle)`` pairs.

        Returns
        -------
        distance : array, shape (P,)
            [m] (minimum over the geometries).
        gradient : array, shape (P, dof)
            ``∂distance/∂q`` [m/rad] where ``exact``, else zero.
        exact : array, shape (P,), bool
            False where the closed form does not apply (an obstacle other than a ball, link
            geometry other than primitives on the chain, penetration, a box link closest):
            the caller must use another method there (:meth:`witness_gradients`).
        """
        Q = self._robot.check_trajectory(np.asarray(Q, dtype=np.float64), "q")
        pairs = np.ascontiguousarray(np.asarray(pairs, dtype=np.int64).reshape(-1, 2))
        P = pairs.shape[0]
        dist = np.full(P, np.nan)
        grad = np.zeros((P, self._robot.dof))
        exact = np.zeros(P, dtype=np.bool_)
        if self._backend == "closed_form" and P:
            distance_gradient_kernel(
                Q, *self._robot.chain.args, self._g_chain, self._g_R, self._g_p, self._g_kind,
                self._g_par, self._centers, self._radii, pairs, dist, grad, exact,
            )  # fmt: skip
        elif self._primitive_chain and P:  # balls among other shapes: the balls' pairs
            balls = np.flatnonzero(self._spheres[pairs[:, 1]])
            sub = np.ascontiguousarray(pairs[balls])
            d = np.full(sub.shape[0], np.nan)
            g = np.zeros((sub.shape[0], grad.shape[1]))
            ok = np.zeros(sub.shape[0], dtype=np.bool_)
            distance_gradient_kernel(
                Q, *self._robot.chain.args, self._g_chain, self._g_R, self._g_p, self._g_kind,
                self._g_par, self._centers, self._radii, sub, d, g, ok,
            )  # fmt: skip
            dist[balls], grad[balls], exact[balls] = d, g, ok
        return dist, grad, exact

    def witness_gradients(
        self, Q: Any, pairs: Any, *, exact: bool = False
    ) -> list[tuple[float, np.ndarray]]:
        """Signed distances and joint gradients from nearest (witness) points, any shape.

        For sample–obstacle pair ``(i, j)``: ``d`` the minimum over the link geometries and
        ``∂d/∂q = uᵀ J_p(q_i)`` with ``p`` the closest geometry's witness point, ``J_p`` its
        point Jacobian (Pinocchio) and ``u`` the unit normal along which moving ``p`` grows
        the distance — exact wherever the nearest points are unique, since a rigid motion
        changes the distance of two convex bodies by the normal velocity of the witness
        point (also in penetration, for the depth). Balls: python-fcl, ``u`` from the centre
        to ``p``; ``exact=False`` takes FCL's GJK signed-distance query (~1e-5 m),
        ``exact=True`` its closed-form sphere–primitive one (GJK/EPA only in contact). Other
        shapes: coal (``exact`` is irrelevant), ``u`` = −coal's normal.

        Parameters
        ----------
        Q : array_like, shape (n, dof)
        pairs : array_like, shape (P, 2), int
            ``(sample, obstacle)``.

        Returns
        -------
        list of (float, array shape (dof,))
            ``(d [m], ∂d/∂q [m/rad])`` per pair.
        """
        Q = self._robot.check_trajectory(np.asarray(Q, dtype=np.float64), "q")
        pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
        other = ~self._spheres[pairs[:, 1]] if pairs.size else np.zeros(0, dtype=np.bool_)
        if self._on_chain and other.any():  # not balls: compiled, see _witness_batch
            out = self._witness_balls(Q, pairs, other, exact)
            for t, pair in zip(np.flatnonzero(other).tolist(),
                               self._witness_batch(Q, pairs[other]), strict=True):  # fmt: skip
                out[t] = pair
            return out
        return self._witness_balls(Q, pairs, np.zeros(pairs.shape[0], dtype=np.bool_), exact)

    def _witness_batch(self, Q: np.ndarray, pairs: np.ndarray) -> list[tuple[float, np.ndarray]]:
        """:meth:`witness_gradients` of non-ball pairs, geometry on the chain: poses and
        candidate geometries for all samples in one compiled call each, coal per candidate,
        the gradients by :func:`witness_gradient_kernel`."""
        if not hasattr(self, "_coal_obstacles"):
            self._setup_fcl()
        order = np.argsort(pairs[:, 0], kind="stable")
        samples_u, inverse = np.unique(pairs[order, 0], return_inverse=True)
        Rw, pw = self._fcl_poses(Q[samples_u])
        need = self._candidate_pairs(Rw, pw)
        P = pairs.shape[0]
        dist = np.empty(P)
        geoms = np.empty(P, dtype=np.int64)
        points = np.empty((P, 3))
        normals = np.empty((P, 3))
        for t, (s, o) in enumerate(zip(inverse.tolist(), order.tolist(), strict=True)):
            j = int(pairs[o, 1])
            best = None
            for k in np.flatnonzero(need[s, :, j]).tolist():
                d, res = self._coal_pair(k, Rw[s, k], pw[s, k], j)
                if best is None or d < best[0]:
                    best = (d, res, k)
            d, res, k = best
            dist[t], geoms[t] = d, k
            points[t] = res.getNearestPoint1()
            normals[t] = -np.asarray(res.normal)  # moving the link against it grows d
        grad = np.zeros((P, self._robot.dof))
        witness_gradient_kernel(
            Q, *self._robot.chain.args, self._g_chain, pairs[order, 0], geoms, points, normals,
            grad,
        )  # fmt: skip
        out: list[Any] = [None] * P
        for t, o in enumerate(order.tolist()):
            out[o] = (float(dist[t]), grad[t])
        return out

    def _witness_balls(
        self, Q: np.ndarray, pairs: np.ndarray, skip: np.ndarray, exact: bool
    ) -> list[Any]:
        """:meth:`witness_gradients` pair by pair (balls: python-fcl; other shapes off the
        chain: coal), Pinocchio Jacobians; ``None`` for the pairs in ``skip``."""
        if not hasattr(self, "_witness"):
            # separated: FCL's closed-form sphere–primitive query, exact nearest points;
            # in contact (it returns −1) GJK/EPA's, accurate to ~1e-5 m only
            requests = (
                fcl.DistanceRequest(enable_nearest_points=True),
                fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=True),
            )
            balls = [
                fcl.CollisionObject(
                    fcl.Sphere(o.radius), fcl.Transform(np.eye(3), np.array(o.center))
                )
                if isinstance(o, Sphere)
                else None
                for o in self._obstacles
            ]
            if not hasattr(self, "_coal_obstacles"):
                self._setup_fcl()
            self._witness = (balls, self._robot.model.createData(), requests)
        balls, data, (plain, signed) = self._witness
        model = self._robot.model
        world = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        out: list[Any] = [None] * pairs.shape[0]
        last = -1  # the sample whose placements and Jacobians are at hand
        # sample by sample (each pair's value does not depend on the order)
        for t in np.argsort(pairs[:, 0], kind="stable").tolist():
            if skip[t]:
                continue
            i, j = pairs[t]
            if i != last:
                last = i
                poses = self._geometry_poses(Q[i])
                link_objects = need = None
                pin.computeJointJacobians(model, data, Q[i])
            best = None
            if balls[j] is not None:
                if link_objects is None:
                    link_objects = self._fcl_objects(poses)
                for obj, g in zip(link_objects, self._geoms, strict=True):
                    res = fcl.DistanceResult()  # fresh: a reused one keeps the smaller distance
                    d = fcl.distance(obj, balls[j], plain if exact else signed, res)
                    if exact and d < 0.0:
                        res = fcl.DistanceResult()
                        d = fcl.distance(obj, balls[j], signed, res)
                    if best is None or d < best[0]:
                        best = (d, res, g.joint)
                d, res, jid = best
                p = np.asarray(res.nearest_points[0], dtype=np.float64)
                u = p - self._centers[j]
                nu = math.sqrt(float(u @ u))
                if nu < 1e-9:  # the centre lies on the link's surface
                    u = p - np.asarray(res.nearest_points[1], dtype=np.float64)
                    nu = math.sqrt(float(u @ u))
                u = u / max(nu, 1e-12)
            else:
                if need is None:  # only the geometries the bounds cannot rule out
                    Rw, pw = self._fcl_poses(Q[i : i + 1])
                    need = self._candidate_pairs(Rw, pw)[0]
                for k in np.flatnonzero(need[:, j]).tolist():
                    d, res = self._coal_pair(k, Rw[0, k], pw[0, k], j)
                    if best is None or d < best[0]:
                        best = (d, res, self._geoms[k].joint)
                d, res, jid = best
                p = np.array(res.getNearestPoint1(), dtype=np.float64)
                u = -np.array(res.normal, dtype=np.float64)
            J = pin.getJointJacobian(model, data, jid, world)
            r = p - data.oMi[jid].translation
            # uᵀ v(p) with v(p) = v_o + ω × r: uᵀ v_o + ωᵀ (r × u) (np.cross costs ~50 µs)
            ru = np.array(
                [r[1] * u[2] - r[2] * u[1], r[2] * u[0] - r[0] * u[2], r[0] * u[1] - r[1] * u[0]]
            )
            out[t] = (float(d), J[:3].T @ u + J[3:].T @ ru)
        return out

    def fcl_link_objects(self, q: Any) -> list[fcl.CollisionObject]:
        """python-fcl objects of the arm's collision geometry placed at configuration ``q``
        (fresh objects; meshes as convex hulls) — for inspection and custom queries."""
        q = as_vector(q, "q", self._robot.dof)
        return self._fcl_objects(self._geometry_poses(q))

    def _fcl_objects(self, poses: list[np.ndarray]) -> list[fcl.CollisionObject]:
        return [
            fcl.CollisionObject(g.fcl_geometry, fcl.Transform(T[:3, :3], T[:3, 3]))
            for g, T in zip(self._geoms, poses, strict=True)
        ]

    # --- FCL backend ----------------------------------------------------------------------------

    def _setup_fcl(self) -> None:
        self._objects = [fcl.CollisionObject(g.fcl_geometry, fcl.Transform()) for g in self._geoms]
        self._geom_index = {id(g.fcl_geometry): k for k, g in enumerate(self._geoms)}
        self._manager = fcl.DynamicAABBTreeCollisionManager()
        self._manager.registerObjects(self._objects)
        self._manager.setup()
        # balls: python-fcl's closed-form sphere–primitive queries; every other shape: coal
        # (the maintained FCL fork, which Pinocchio brings): python-fcl 0.7 cannot set
        # GJK's tolerance, and its box–capsule/cylinder distances were measured up to
        # 3e-4 m too large (see obstacles.COAL_GJK_TOLERANCE)
        self._obstacle_objects = [
            fcl.CollisionObject(fcl.Sphere(o.radius), fcl.Transform(np.array(o.center)))
            if isinstance(o, Sphere)
            else None
            for o in self._obstacles
        ]
        self._coal_obstacles = [
            (coal_geometry(o), coal.Transform3s(o.rotation, np.array(o.center)))
            for o in self._obstacles
        ]
        self._coal_requests = coal_requests()
        # Requests (measured with python-fcl 0.7): the plain distance query uses FCL's
        # closed-form sphere–primitive specialisations, exact for separated pairs, but returns
        # -1 on contact. For pairs in contact, the penetration depth of a sphere–primitive pair
        # comes from FCL's collision query with contacts, whose sphere–{sphere, box, capsule,
        # cylinder} specialisations are exact (~1e-16) and 3-100x cheaper than the signed
        # distance query; that one runs GJK/EPA (accurate to ~1e-6 only, ~100 us per pair for
        # a box) and is kept for convex meshes and as a fallback.
        solver = fcl.GJKSolverType.GST_INDEP  # same accuracy as libccd here, faster
        self._request = fcl.DistanceRequest(gjk_solver_type=solver)
        self._signed_request = fcl.DistanceRequest(
            enable_signed_distance=True, gjk_solver_type=solver
        )
        self._contact_request = fcl.CollisionRequest(
            num_max_contacts=1, enable_contact=True, gjk_solver_type=solver
        )
        self._exact_depth = [g.kind >= 0 or g.kind == POINT_KIND for g in self._geoms]
        # bounding capsules (segment inside the body, radius enclosing it), own frames
        seg = np.array([g.bounding_segment for g in self._geoms], dtype=np.float64)
        self._bc_a = seg[:, 0, :].reshape(-1, 3)
        self._bc_b = seg[:, 1, :].reshape(-1, 3)
        self._bc_radius = np.array([g.bounding_radius for g in self._geoms], dtype=np.float64)

    def _geometry_poses(self, q: np.ndarray) -> list[np.ndarray]:
        # Pinocchio places the geometry (independent of the compiled chain kernels)
        pin.updateGeometryPlacements(
            self._robot.model, self._pdata, self._robot.collision_model, self._gdata, q
        )
        return [
            self._gdata.oMg[k].homogeneous
            if k >= 0
            else self._pdata.oMi[g.joint].homogeneous @ g.placement
            for k, g in zip(self._gids, self._geoms, strict=True)
        ]

    def _fcl_poses(self, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World poses ``R (n, G, 3, 3)``, ``p (n, G, 3)`` of the collision geometries."""
        n, G = Q.shape[0], len(self._geoms)
        Rw = np.empty((n, G, 3, 3))
        pw = np.empty((n, G, 3))
        if self._on_chain:
            # all geometry hangs on the end-effector chain: one batched compiled FK call
            geometry_poses_kernel(
                Q, *self._robot.chain.args, self._g_chain, self._g_R, self._g_p, Rw, pw
            )
        else:
            for i in range(n):
                for k, T in enumerate(self._geometry_poses(Q[i])):
                    Rw[i, k] = T[:3, :3]
                    pw[i, k] = T[:3, 3]
        return Rw, pw

    def _contact_distance(self, k: int, link_obj: Any, obstacle_obj: Any) -> float:
        """Signed distance (<= 0) of link geometry ``k`` and an obstacle that the plain query
        found in contact: exact contact depth for primitives, GJK/EPA otherwise."""
        if self._exact_depth[k]:
            res = fcl.CollisionResult()
            if fcl.collide(link_obj, obstacle_obj, self._contact_request, res) and res.contacts:
                return -float(res.contacts[0].penetration_depth)
        # touching only, or a convex mesh
        return fcl.distance(link_obj, obstacle_obj, self._signed_request, fcl.DistanceResult())

    def _pair_distance(self, k: int, link_obj: Any, obstacle_obj: Any) -> float:
        """Signed distance between link geometry ``k`` and an obstacle at their poses."""
        d = fcl.distance(link_obj, obstacle_obj, self._request, _NO_RESULT)
        return d if d > 0.0 else self._contact_distance(k, link_obj, obstacle_obj)

    def _fcl_distances(self, Q: np.ndarray) -> np.ndarray:
        n, m, G = Q.shape[0], len(self._obstacles), len(self._geoms)
        L = len(self._link_names)
        per_geom = np.full((n, G, m), np.inf)
        if m > 0:
            Rw, pw = self._fcl_poses(Q)
            broad = _BROAD_PHASE_MIN_PAIRS is not None and G * m >= _BROAD_PHASE_MIN_PAIRS
            if broad and self._spheres.all():
                self._fcl_broad_phase(Rw, pw, per_geom)
            else:
                self._fcl_direct(Rw, pw, per_geom)
        per_link = np.full((n, L, m), np.inf)
        for g, link in enumerate(self._link_of):
            np.minimum(per_link[:, link, :], per_geom[:, g, :], out=per_link[:, link, :])
        return per_link

    def _candidate_pairs(self, Rw: np.ndarray, pw: np.ndarray) -> np.ndarray:
        """``need (n, G, m)``: the (sample, geometry, obstacle) pairs to query with FCL.

        Each geometry has a bounding capsule: a segment lying inside the body and a radius
        ``ρ`` about it enclosing the body. With ``e`` the distance from the obstacle's centre
        to the segment and ``r_in``/``r_out`` the radii of balls about that centre inside
        and around the obstacle (both the radius for a ball), ``lower = e − ρ − r_out <= d
        <= upper = e − r_in`` (``d``: the signed distance; the upper bound is the distance
        of a point inside the body to a ball inside the obstacle). A link is skipped (distance
        ``inf``) when the smallest lower bound of its geometries exceeds the smallest upper
        bound over all links, i.e. when it is provably farther than the closest link; inside
        a queried link, a geometry is skipped when it is provably farther than another
        geometry of that link. So every queried link gets its
        exact minimum and the closest link is always queried.
        """
        n, G, m = pw.shape[0], pw.shape[1], len(self._obstacles)
        need = np.empty((n, G, m), dtype=np.bool_)
        candidate_pairs_kernel(
            Rw, pw, self._bc_a, self._bc_b, self._bc_radius, self._link_of,
            len(self._link_names), self._centers, self._radii, self._radii_out, self._ob_kind,
            self._ob_par, self._ob_R, _BOUND_SLACK, need,
        )  # fmt: skip
        return need

    def _fcl_direct(self, Rw: np.ndarray, pw: np.ndarray, per_geom: np.ndarray) -> None:
        """Query each candidate (link geometry, obstacle) pair of :meth:`_candidate_pairs`
        directly: one plain FCL distance query, plus a contact query for pairs in contact."""
        I, K_, J = np.nonzero(self._candidate_pairs(Rw, pw))
        n, G = pw.shape[:2]
        other = ~self._spheres[J]
        if other.any():  # not balls: coal (see _setup_fcl)
            per_geom[I[other], K_[other], J[other]] = self._coal_pairs(
                Rw, pw, I[other], K_[other], J[other]
            )
            I, K_, J = I[~other], K_[~other], J[~other]
        objects, obstacles, contact = self._objects, self._obstacle_objects, self._contact_distance
        request, no_result, distance = self._request, _NO_RESULT, fcl.distance
        quat = None
        if self._on_chain:
            # quaternion (as Python floats) + translation setters: ~3x cheaper than building
            # an fcl.Transform; setQuatRotation takes any indexable
            q = np.empty((n * G, 4))
            quaternion_kernel(Rw.reshape(-1, 3, 3), q)
            quat = q.tolist()
        out: list[float] = []
        append = out.append
        placed = [-1] * G  # sample at which each link object was last placed
        # the pairs come sample by sample: each link object is moved at most once per sample
        for i, k, j in zip(I.tolist(), K_.tolist(), J.tolist(), strict=True):
            obj = objects[k]
            if placed[k] != i:
                placed[k] = i
                if quat is None:
                    obj.setTransform(fcl.Transform(Rw[i, k], pw[i, k]))
                else:
                    obj.setQuatRotation(quat[i * G + k])
                    obj.setTranslation(pw[i, k])
            d = distance(obj, obstacles[j], request, no_result)
            append(d if d > 0.0 else contact(k, obj, obstacles[j]))
        per_geom[I, K_, J] = out

    def _coal_pairs(
        self, Rw: np.ndarray, pw: np.ndarray, I: np.ndarray, K_: np.ndarray, J: np.ndarray
    ) -> list[float]:
        """coal's signed distances of the (sample, geometry, obstacle) pairs ``I, K_, J``
        (sample by sample; each geometry placed once per sample)."""
        Transform, first = coal.Transform3s, self._coal_requests[0]
        links = [g.coal_geometry for g in self._geoms]
        obstacles = self._coal_obstacles
        out: list[float] = []
        append = out.append
        last = (-1, -1)
        T = None
        for i, k, j in zip(I.tolist(), K_.tolist(), J.tolist(), strict=True):
            if last != (i, k):
                last = (i, k)
                T = Transform(Rw[i, k], pw[i, k])
            geom, To = obstacles[j]
            d = coal.distance(links[k], T, geom, To, first, coal.DistanceResult())
            if abs(d) >= 1e6:  # EPA failed (-DBL_MAX): the retries of coal_distance
                d = coal_distance(links[k], T, geom, To, self._coal_requests)[0]
            append(d)
        return out

    def _coal_pair(
        self, k: int, R: np.ndarray, p: np.ndarray, j: int
    ) -> tuple[float, coal.DistanceResult]:
        """coal's signed distance (GJK; EPA in contact) between link geometry ``k`` at pose
        ``(R, p)`` and obstacle ``j``, and its result (nearest points, normal)."""
        geom, T = self._coal_obstacles[j]
        link = self._geoms[k].coal_geometry
        return coal_distance(link, coal.Transform3s(R, p), geom, T, self._coal_requests)

    def _fcl_broad_phase(self, Rw: np.ndarray, pw: np.ndarray, per_geom: np.ndarray) -> None:
        """The arm's objects in FCL's dynamic AABB tree, each obstacle queried against it
        (the broad phase prunes links whose boxes are farther than the best). Same answers
        as :meth:`_fcl_direct` (tested), slower (see ``_BROAD_PHASE_MIN_PAIRS``)."""
        n, G = pw.shape[:2]
        index = self._geom_index
        objects = self._objects
        if self._on_chain:
            quat = np.empty((n, G, 4))
            quaternion_kernel(Rw.reshape(-1, 3, 3), quat.reshape(-1, 4))
        for i in range(n):
            for k, obj in enumerate(objects):
                if self._on_chain:
                    obj.setQuatRotation(quat[i, k])
                    obj.setTranslation(pw[i, k])
                else:
                    obj.setTransform(fcl.Transform(Rw[i, k], pw[i, k]))
            self._manager.update()  # the objects moved: refit the broad-phase tree
            for j, obj in enumerate(self._obstacle_objects):
                row = per_geom[i, :, j]
                state = [np.inf]

                def callback(o1, o2, _data, row=row, state=state):
                    # a fresh DistanceResult: its o1/o2 identify the link geometry
                    res = fcl.DistanceResult()
                    d = fcl.distance(o1, o2, self._request, res)
                    if id(res.o1) in index:
                        k, link_obj, obstacle_obj = index[id(res.o1)], o1, o2
                    elif id(res.o2) in index:
                        k, link_obj, obstacle_obj = index[id(res.o2)], o2, o1
                    else:  # pragma: no cover - FCL always reports the pair's geometries
                        return False, state[0]
                    if d <= 0.0:
                        d = self._contact_distance(k, link_obj, obstacle_obj)
                    row[k] = min(row[k], d)
                    state[0] = min(state[0], d)
                    return False, state[0]

                self._manager.distance(obj, None, callback)
                if state[0] <= 0.0:
                    # penetrating: the broad phase prunes boxes that merely overlap, which may
                    # hide a deeper penetration of another link, so evaluate every link.
                    for k, link_obj in enumerate(objects):
                        row[k] = self._pair_distance(k, link_obj, obj)

    # --- closed-form backend -------------------------------------------------------------------

    def _setup_closed_form(self) -> None:
        ids = self._robot.chain.joint_ids
        self._g_chain = np.array(
            [ids.index(g.joint) if g.joint != 0 else -1 for g in self._geoms], dtype=np.int64
        )
        self._g_R = np.ascontiguousarray(np.array([g.placement[:3, :3] for g in self._geoms]))
        self._g_p = np.ascontiguousarray(np.array([g.placement[:3, 3] for g in self._geoms]))
        self._g_kind = np.array(
            [SPHERE if g.kind == POINT_KIND else g.kind for g in self._geoms], dtype=np.int64
        )
        self._g_par = np.array([g.params for g in self._geoms], dtype=np.float64)
        self._g_R = self._g_R.reshape(-1, 3, 3)
        self._g_p = self._g_p.reshape(-1, 3)
        self._g_par = self._g_par.reshape(-1, 3)
