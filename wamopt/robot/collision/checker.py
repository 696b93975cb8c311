"""Arm–obstacle signed distances and collision checks: the :class:`CollisionChecker`.

The arm's collision geometry comes from the URDF's ``<collision>`` elements (through
Pinocchio's collision model) and is placed by forward kinematics at every sample of a joint
trajectory. Three interchangeable backends compute the same signed distances:

``"fcl"``
    python-fcl (balls) and coal (other shapes) distance queries between each link geometry
    and each obstacle (:mod:`~wamopt.robot.collision.fcl_backend`), after the bounding
    capsules dropped the pairs provably farther than the closest link. Any geometry FCL
    knows works; meshes are replaced by their convex hull (an enclosing, conservative
    approximation). FCL's broad-phase manager (``DynamicAABBTreeCollisionManager``) is not
    used: measured (python-fcl 0.7, 2 cpus), the pruned per-pair path was 2.5-13x faster in
    every case tried (WAM4 and Panda with 1-256 obstacles, dense clusters about the hand,
    65 536 synthetic pairs), because python-fcl calls back into Python for every pair the
    broad phase reports and the tree must be refit at every sample. Independent of the
    compiled code below apart from the placement and the pruning: the final verification
    of a run uses it.
``"closed_form"``
    Exact closed-form sphere–{sphere, capsule, cylinder, box} signed distances in a compiled
    kernel, with forward kinematics from the same chain kernels — several times faster than
    the FCL backend for the WAM4 (benchmarks/bench_robot.py). Only for primitive link
    geometry on the end-effector chain and ball obstacles.
``"compiled"``
    Any obstacle shape, geometry on the end-effector chain (primitives or convex hulls):
    all pairs of a trajectory in compiled kernels
    (:mod:`~wamopt.robot.collision.compiled_backend`) — the closed forms for primitive–ball
    pairs, a box face where it certifies the distance, GJK
    (:mod:`~wamopt.robot.collision.gjk`) otherwise, branch and bound over the geometries
    of each sample–obstacle pair; coal's EPA only for pairs in contact.

``backend="auto"`` (default) takes ``"closed_form"`` when the geometry and obstacles allow,
else ``"compiled"`` when the geometry hangs on the end-effector chain, else ``"fcl"``. The
tests check the backends against each other, against coal's queries of every pair and
against independent closed-form formulas.

Signed distance: ``> 0`` separation [m], ``< 0`` penetration depth (minimal translation that
separates the two bodies) [m].
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import fcl
import numpy as np

from wamopt._validate import as_vector
from wamopt.errors import InputError, RobotError, UnknownNameError
from wamopt.robot.collision.closed_form import closed_form_kernel, distance_gradient_kernel
from wamopt.robot.collision.compiled_backend import CompiledBackend
from wamopt.robot.collision.fcl_backend import FclBackend
from wamopt.robot.collision.geometry import ArmGeometry, ObstacleArrays
from wamopt.robot.model import RobotModel
from wamopt.robot.obstacles import Obstacle

_BACKENDS = ("auto", "closed_form", "compiled", "fcl")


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
        ``"fcl"`` backend, links proved farther than the closest one (by bounding capsules)
        are not queried and are ``inf``.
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
    """Signed distances between a robot's collision geometry and obstacles.

    Parameters
    ----------
    robot : RobotModel
    obstacles : iterable of Obstacle
        :class:`Sphere`, :class:`Box`, :class:`Capsule`, :class:`Cylinder`, :class:`Mesh`.
    links : sequence of str, optional
        Restrict the check to these links (URDF link names); default: every link with
        collision geometry.
    backend : {"auto", "closed_form", "compiled", "fcl"}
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
        The robot has no collision geometry, or ``"closed_form"``/``"compiled"`` was asked
        for geometry it cannot handle.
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
        self._ob = ObstacleArrays(obs)
        self._arm = ArmGeometry(robot, links, tool_point)
        balls = bool(self._ob.spheres.all())
        if backend == "closed_form" and not balls:
            raise InputError("backend", "'fcl' or 'auto' for obstacles other than spheres", backend)
        # primitive link geometry on the chain: the closed forms apply to ball obstacles
        closed_ok = self._arm.primitive_chain and balls
        if backend == "closed_form" and not closed_ok:
            raise RobotError(
                "closed_form backend needs sphere/cylinder/box geometry on the end-effector "
                "chain; use backend='fcl'"
            )
        if backend == "compiled" and not self._arm.on_chain:
            raise RobotError(
                "compiled backend needs the collision geometry on the end-effector chain; "
                "use backend='fcl'"
            )
        if backend == "auto":
            backend = "closed_form" if closed_ok else "compiled" if self._arm.on_chain else "fcl"
        self._backend = backend
        self._fcl_backend: FclBackend | None = None
        self._compiled = (
            CompiledBackend(self._arm, self._ob, lambda: self._fcl)
            if backend == "compiled"
            else None
        )

    @property
    def _fcl(self) -> FclBackend:
        """The python-fcl/coal backend, built on first use (also for witness points)."""
        if self._fcl_backend is None:
            self._fcl_backend = FclBackend(self._arm, self._obstacles, self._ob)
        return self._fcl_backend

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
        return self._arm.link_names

    @property
    def geometry_names(self) -> tuple[str, ...]:
        return tuple(g.name for g in self._arm.geoms)

    def distances(self, q: Any) -> DistanceReport:
        """Signed arm–obstacle distances for a configuration ``(dof,)`` or a joint trajectory
        ``(n, dof)``. Returns a :class:`DistanceReport` (``n = 1`` for a single ``q``)."""
        G = self._geometry_distances(q)
        n, m, arm = G.shape[0], len(self._obstacles), self._arm
        per_link = arm.per_link(G)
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
            link_names=arm.link_names,
            obstacles=self._obstacles,
        )

    def obstacle_distances(self, q: Any) -> np.ndarray:
        """``DistanceReport.distance`` alone, ``array, shape (n, m)`` [m]: the minimum over the
        arm's geometries per sample and obstacle, without the per-link tables (the
        optimiser's inner loop needs only these)."""
        G = self._geometry_distances(q)
        return G.min(axis=1) if G.shape[2] else np.zeros((G.shape[0], 0))

    def _geometry_distances(self, q: Any) -> np.ndarray:
        """Signed distances ``(n, G, m)`` [m] of every geometry to every obstacle for ``q``
        ``(dof,)`` or ``(n, dof)`` (``inf``: provably farther than the closest link)."""
        Q = np.asarray(q, dtype=np.float64)
        Q = self._robot.check_trajectory(Q[None, :] if Q.ndim == 1 else Q, "q")
        n, m, arm = Q.shape[0], len(self._obstacles), self._arm
        if self._backend == "closed_form":
            G = np.empty((n, len(arm.geoms), m))
            closed_form_kernel(
                Q, *self._robot.chain.args, arm.g_chain, arm.g_R, arm.g_p, arm.g_kind,
                arm.g_par, self._ob.centers, self._ob.radii, G,
            )  # fmt: skip
            return G
        if self._compiled is not None:
            return self._compiled.distances(Q)
        return self._fcl.distances(*arm.poses(Q))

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
            geometry other than primitives on the chain, penetration, a box link closest)
            and, with the ``"compiled"`` backend, GJK's nearest points do not either (a
            candidate geometry in contact): the caller must use another method there
            (:meth:`witness_gradients`). The ``"compiled"`` backend's other pairs: the
            normal velocity of GJK's nearest point on the closest geometry.
        """
        Q = self._robot.check_trajectory(np.asarray(Q, dtype=np.float64), "q")
        pairs = np.ascontiguousarray(np.asarray(pairs, dtype=np.int64).reshape(-1, 2))
        P = pairs.shape[0]
        dist = np.full(P, np.nan)
        grad = np.zeros((P, self._robot.dof))
        exact = np.zeros(P, dtype=np.bool_)
        arm = self._arm
        if arm.primitive_chain and P:  # the ball pairs (all of them for "closed_form")
            balls = np.flatnonzero(self._ob.spheres[pairs[:, 1]])
            sub = np.ascontiguousarray(pairs[balls])
            d = np.full(sub.shape[0], np.nan)
            g = np.zeros((sub.shape[0], grad.shape[1]))
            ok = np.zeros(sub.shape[0], dtype=np.bool_)
            distance_gradient_kernel(
                Q, *self._robot.chain.args, arm.g_chain, arm.g_R, arm.g_p, arm.g_kind,
                arm.g_par, self._ob.centers, self._ob.radii, sub, d, g, ok,
            )  # fmt: skip
            dist[balls], grad[balls], exact[balls] = d, g, ok
        if self._compiled is not None and P:  # the other pairs: GJK's nearest points
            rest = (
                np.flatnonzero(~self._ob.spheres[pairs[:, 1]])
                if arm.primitive_chain
                else np.arange(P)
            )
            if rest.size:
                d, g, ok = self._compiled.gradients(Q, np.ascontiguousarray(pairs[rest]))
                dist[rest], grad[rest], exact[rest] = d, g, ok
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
        return self._fcl.witness_gradients(Q, pairs, exact)

    def fcl_link_objects(self, q: Any) -> list[fcl.CollisionObject]:
        """python-fcl objects of the arm's collision geometry placed at configuration ``q``
        (fresh objects; meshes as convex hulls) — for inspection and custom queries."""
        q = as_vector(q, "q", self._robot.dof)
        return self._fcl.link_objects(self._arm.homogeneous(q))
