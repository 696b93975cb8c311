"""The ``"fcl"`` backend of :class:`~wamopt.robot.collision.checker.CollisionChecker`:
python-fcl and coal distance queries, pair by pair.

The link objects are placed from one batched forward-kinematics call
(:meth:`ArmGeometry.poses`); the bounding capsules first drop the (link, obstacle) pairs
provably farther than the closest link (:meth:`ArmGeometry.candidate_pairs`), so only the
remaining pairs reach FCL. Balls: FCL's plain distance query (closed-form for
sphere–primitive pairs) gives separated distances; for pairs in contact, FCL's collision
query gives the exact contact depth of sphere–primitive pairs and its GJK/EPA
signed-distance query that of convex meshes. Other obstacle shapes: coal (the maintained FCL
fork, which Pinocchio brings), GJK at a tight tolerance and EPA in contact. Meshes are
replaced by their convex hull (an enclosing, conservative approximation) because FCL
computes penetration depth only for convex shapes.

Signed distance: ``> 0`` separation [m], ``< 0`` penetration depth [m].
"""

from __future__ import annotations

import math
from typing import Any

import coal
import fcl
import numpy as np
import pinocchio as pin

from wamopt.robot.collision.closed_form import quaternion_kernel, witness_gradient_kernel
from wamopt.robot.collision.geometry import POINT_KIND, ArmGeometry, ObstacleArrays
from wamopt.robot.obstacles import (
    Obstacle,
    Sphere,
    coal_distance,
    coal_geometry,
    coal_requests,
)

#: python-fcl's ``distance(o1, o2, request, result)`` runs each query on a fresh C++ result
#: and returns that query's distance; it copies the distance, nearest points and geometries
#: into the Python ``result`` only if they beat ``result.min_distance``. A result whose
#: ``min_distance`` is ``-inf`` is therefore never written to — reusing it cannot leak a
#: previous query (python-fcl's pitfall concerns *reading* a reused result) — and saves
#: the ~3 us of numpy conversions per query. Use only the return value with it.
_NO_RESULT = fcl.DistanceResult(-math.inf)


class FclBackend:
    """python-fcl/coal signed distances and witness-point gradients (module docstring) of
    the geometry ``arm`` against ``obstacles`` (``ob``: the same as arrays)."""

    def __init__(
        self, arm: ArmGeometry, obstacles: tuple[Obstacle, ...], ob: ObstacleArrays
    ) -> None:
        self.arm, self.ob, self._obstacles = arm, ob, obstacles
        geoms = arm.geoms
        self._objects = [fcl.CollisionObject(g.fcl_geometry, fcl.Transform()) for g in geoms]
        # balls: python-fcl's closed-form sphere–primitive queries; every other shape: coal:
        # python-fcl 0.7 cannot set GJK's tolerance, and its box–capsule/cylinder distances
        # were measured up to 3e-4 m too large (see obstacles.COAL_GJK_TOLERANCE)
        self._obstacle_objects = [
            fcl.CollisionObject(fcl.Sphere(o.radius), fcl.Transform(np.array(o.center)))
            if isinstance(o, Sphere)
            else None
            for o in obstacles
        ]
        self.coal_obstacles = [
            (coal_geometry(o), coal.Transform3s(o.rotation, np.array(o.center))) for o in obstacles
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
        self._exact_depth = [g.kind >= 0 or g.kind == POINT_KIND for g in geoms]
        self._witness: Any = None

    # --- distances ------------------------------------------------------------------------------

    def link_objects(self, poses: list[np.ndarray]) -> list[fcl.CollisionObject]:
        """Fresh python-fcl objects of the geometries at world poses ``poses`` (``(4, 4)``)."""
        return [
            fcl.CollisionObject(g.fcl_geometry, fcl.Transform(T[:3, :3], T[:3, 3]))
            for g, T in zip(self.arm.geoms, poses, strict=True)
        ]

    def distances(self, Rw: np.ndarray, pw: np.ndarray) -> np.ndarray:
        """``(n, G, m)``: signed distances [m] of the candidate (sample, geometry, obstacle)
        pairs (:meth:`ArmGeometry.candidate_pairs`) at geometry poses ``Rw (n, G, 3, 3)``,
        ``pw (n, G, 3)``; ``inf`` for the pruned ones."""
        n, G = pw.shape[:2]
        per_geom = np.full((n, G, self.ob.centers.shape[0]), np.inf)
        if per_geom.size:
            I, K_, J = np.nonzero(self.arm.candidate_pairs(Rw, pw, self.ob))
            other = ~self.ob.spheres[J]
            if other.any():  # not balls: coal (see __init__)
                per_geom[I[other], K_[other], J[other]] = self.coal_pairs(
                    Rw, pw, I[other], K_[other], J[other]
                )
            self._ball_pairs(Rw, pw, I[~other], K_[~other], J[~other], per_geom)
        return per_geom

    def _contact_distance(self, k: int, link_obj: Any, obstacle_obj: Any) -> float:
        """Signed distance (<= 0) of link geometry ``k`` and an obstacle that the plain query
        found in contact: exact contact depth for primitives, GJK/EPA otherwise."""
        if self._exact_depth[k]:
            res = fcl.CollisionResult()
            if fcl.collide(link_obj, obstacle_obj, self._contact_request, res) and res.contacts:
                return -float(res.contacts[0].penetration_depth)
        # touching only, or a convex mesh
        return fcl.distance(link_obj, obstacle_obj, self._signed_request, fcl.DistanceResult())

    def _ball_pairs(
        self, Rw: np.ndarray, pw: np.ndarray, I: np.ndarray, K_: np.ndarray, J: np.ndarray,
        per_geom: np.ndarray,
    ) -> None:  # fmt: skip
        """python-fcl's distances of the ball pairs ``I, K_, J`` (sample, geometry, obstacle)
        into ``per_geom``: one plain query, plus a contact query for pairs in contact."""
        n, G = pw.shape[:2]
        objects, obstacles, contact = self._objects, self._obstacle_objects, self._contact_distance
        request, no_result, distance = self._request, _NO_RESULT, fcl.distance
        quat = None
        if self.arm.on_chain:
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

    def coal_pairs(
        self, Rw: np.ndarray, pw: np.ndarray, I: np.ndarray, K_: np.ndarray, J: np.ndarray
    ) -> list[float]:
        """coal's signed distances [m] of the (sample, geometry, obstacle) pairs ``I, K_, J``
        (sample by sample; each geometry placed once per sample)."""
        Transform, first = coal.Transform3s, self._coal_requests[0]
        links = [g.coal_geometry for g in self.arm.geoms]
        obstacles = self.coal_obstacles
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

    def coal_pair(
        self, k: int, R: np.ndarray, p: np.ndarray, j: int
    ) -> tuple[float, coal.DistanceResult]:
        """coal's signed distance [m] (GJK; EPA in contact) between link geometry ``k`` at
        pose ``(R, p)`` and obstacle ``j``, and its result (nearest points, normal)."""
        geom, T = self.coal_obstacles[j]
        link = self.arm.geoms[k].coal_geometry
        return coal_distance(link, coal.Transform3s(R, p), geom, T, self._coal_requests)

    # --- gradients ------------------------------------------------------------------------------

    def witness_gradients(
        self, Q: np.ndarray, pairs: np.ndarray, exact: bool
    ) -> list[tuple[float, np.ndarray]]:
        """:meth:`CollisionChecker.witness_gradients` (checked ``Q (n, dof)``, ``pairs (P,
        2)``)."""
        other = ~self.ob.spheres[pairs[:, 1]] if pairs.size else np.zeros(0, dtype=np.bool_)
        if self.arm.on_chain and other.any():  # not balls: compiled, see _witness_batch
            out = self._witness_pairs(Q, pairs, other, exact)
            for t, pair in zip(np.flatnonzero(other).tolist(),
                               self._witness_batch(Q, pairs[other]), strict=True):  # fmt: skip
                out[t] = pair
            return out
        return self._witness_pairs(Q, pairs, np.zeros(pairs.shape[0], dtype=np.bool_), exact)

    def _witness_batch(self, Q: np.ndarray, pairs: np.ndarray) -> list[tuple[float, np.ndarray]]:
        """:meth:`witness_gradients` of non-ball pairs, geometry on the chain: poses and
        candidate geometries for all samples in one compiled call each, coal per candidate,
        the gradients by :func:`witness_gradient_kernel`."""
        arm = self.arm
        order = np.argsort(pairs[:, 0], kind="stable")
        samples_u, inverse = np.unique(pairs[order, 0], return_inverse=True)
        Rw, pw = arm.poses(Q[samples_u])
        need = arm.candidate_pairs(Rw, pw, self.ob)
        P = pairs.shape[0]
        dist = np.empty(P)
        geoms = np.empty(P, dtype=np.int64)
        points = np.empty((P, 3))
        normals = np.empty((P, 3))
        for t, (s, o) in enumerate(zip(inverse.tolist(), order.tolist(), strict=True)):
            j = int(pairs[o, 1])
            best = None
            for k in np.flatnonzero(need[s, :, j]).tolist():
                d, res = self.coal_pair(k, Rw[s, k], pw[s, k], j)
                if best is None or d < best[0]:
                    best = (d, res, k)
            d, res, k = best
            dist[t], geoms[t] = d, k
            points[t] = res.getNearestPoint1()
            normals[t] = -np.asarray(res.normal)  # moving the link against it grows d
        grad = np.zeros((P, arm.robot.dof))
        witness_gradient_kernel(
            Q, *arm.robot.chain.args, arm.g_chain, pairs[order, 0], geoms, points, normals, grad,
        )  # fmt: skip
        out: list[Any] = [None] * P
        for t, o in enumerate(order.tolist()):
            out[o] = (float(dist[t]), grad[t])
        return out

    def _witness_pairs(
        self, Q: np.ndarray, pairs: np.ndarray, skip: np.ndarray, exact: bool
    ) -> list[Any]:
        """:meth:`witness_gradients` pair by pair (balls: python-fcl; other shapes off the
        chain: coal), Pinocchio Jacobians; ``None`` for the pairs in ``skip``."""
        arm = self.arm
        if self._witness is None:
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
            self._witness = (balls, arm.robot.model.createData(), requests)
        balls, data, (plain, signed) = self._witness
        model = arm.robot.model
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
                poses = arm.homogeneous(Q[i])
                link_objects = need = None
                pin.computeJointJacobians(model, data, Q[i])
            best = None
            if balls[j] is not None:
                if link_objects is None:
                    link_objects = self.link_objects(poses)
                for obj, g in zip(link_objects, arm.geoms, strict=True):
                    res = fcl.DistanceResult()  # fresh: a reused one keeps the smaller distance
                    d = fcl.distance(obj, balls[j], plain if exact else signed, res)
                    if exact and d < 0.0:
                        res = fcl.DistanceResult()
                        d = fcl.distance(obj, balls[j], signed, res)
                    if best is None or d < best[0]:
                        best = (d, res, g.joint)
                d, res, jid = best
                p = np.asarray(res.nearest_points[0], dtype=np.float64)
                u = p - self.ob.centers[j]
                nu = math.sqrt(float(u @ u))
                if nu < 1e-9:  # the centre lies on the link's surface
                    u = p - np.asarray(res.nearest_points[1], dtype=np.float64)
                    nu = math.sqrt(float(u @ u))
                u = u / max(nu, 1e-12)
            else:
                if need is None:  # only the geometries the bounds cannot rule out
                    Rw, pw = arm.poses(Q[i : i + 1])
                    need = arm.candidate_pairs(Rw, pw, self.ob)[0]
                for k in np.flatnonzero(need[:, j]).tolist():
                    d, res = self.coal_pair(k, Rw[0, k], pw[0, k], j)
                    if best is None or d < best[0]:
                        best = (d, res, arm.geoms[k].joint)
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
