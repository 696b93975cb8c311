"""Arm–obstacle distances and collision checks with python-fcl (sphere obstacles).

The arm's collision geometry comes from the URDF's ``<collision>`` elements (through
Pinocchio's collision model) and is placed by forward kinematics at every sample of a joint
trajectory. Two interchangeable backends compute the same signed distances:

``"fcl"``
    python-fcl objects in a broad-phase manager (``DynamicAABBTreeCollisionManager``): the
    arm's links are moved with ``setTransform`` and ``manager.update()`` at each sample and
    each obstacle is queried against the manager. Any geometry FCL knows works; meshes are
    replaced by their convex hull (an enclosing, conservative approximation) because FCL
    computes penetration depth only for convex shapes.
``"closed_form"``
    Exact closed-form sphere–{sphere, capsule, cylinder, box} signed distances in a compiled
    kernel, with forward kinematics from the same chain kernels — about 30x faster than the
    FCL backend for the WAM4 (benchmarks/bench_robot.py). Only for primitive link geometry
    on the end-effector chain.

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

import fcl
import numpy as np
import pinocchio as pin
from numba import njit

from wamopt._validate import as_positive, as_vector
from wamopt.errors import InputError, RobotError, UnknownNameError
from wamopt.robot import _kernels as K
from wamopt.robot.model import RobotModel

__all__ = ["CollisionChecker", "DistanceReport", "Sphere"]

_SPHERE, _CYLINDER, _CAPSULE, _BOX = 0, 1, 2, 3
_BACKENDS = ("auto", "closed_form", "fcl")

#: The FCL backend queries (link geometry, obstacle) pairs directly, after pruning them with
#: bounding spheres, when there are fewer than this many geometry–obstacle pairs, and uses
#: FCL's broad-phase manager otherwise. Measured on the WAM4 and the Panda (17 geometries),
#: see benchmarks/bench_robot.py: the direct path is faster up to at least THRESHOLD_NOTE.
_BROAD_PHASE_MIN_PAIRS = 10**9

#: python-fcl's ``distance(o1, o2, request, result)`` runs each query on a fresh C++ result
#: and returns that query's distance; it copies the distance, nearest points and geometries
#: into the Python ``result`` only if they beat ``result.min_distance``. A result whose
#: ``min_distance`` is ``-inf`` is therefore never written to — reusing it cannot leak a
#: previous query (the REFERENCE.md pitfall concerns *reading* a reused result) — and saves
#: the ~3 us of numpy conversions per query. Use only the return value with it.
_NO_RESULT = fcl.DistanceResult(-math.inf)


@dataclass(frozen=True)
class Sphere:
    """A spherical obstacle: ``center`` (3,) [m] in the world frame, ``radius`` [m] > 0."""

    center: tuple[float, float, float]
    radius: float

    def __post_init__(self) -> None:
        c = as_vector(self.center, "center", 3)
        object.__setattr__(self, "center", (float(c[0]), float(c[1]), float(c[2])))
        object.__setattr__(self, "radius", as_positive(self.radius, "radius"))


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
        ``"fcl"`` backend, links the broad phase proved farther than the closest one are
        ``inf``.
    link_names : tuple of str
    obstacles : tuple of Sphere
    """

    distance: np.ndarray
    closest_link: np.ndarray
    link_distance: np.ndarray
    link_names: tuple[str, ...]
    obstacles: tuple[Sphere, ...]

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


@dataclass(frozen=True)
class _Geometry:
    name: str
    link: int  # index into link names
    joint: int  # Pinocchio parent joint id
    placement: np.ndarray  # (4, 4) in the parent joint frame
    kind: int  # _SPHERE / _CYLINDER / _CAPSULE / _BOX, or -1 (mesh/other)
    params: tuple[float, float, float]
    fcl_geometry: Any
    bounding_center: tuple[float, float, float]  # a point inside the body, own frame [m]
    bounding_radius: float  # radius about bounding_center enclosing the body [m]


class CollisionChecker:
    """Signed distances between a robot's collision geometry and sphere obstacles.

    Parameters
    ----------
    robot : RobotModel
    obstacles : iterable of Sphere
    links : sequence of str, optional
        Restrict the check to these links (URDF link names); default: every link with
        collision geometry.
    backend : {"auto", "closed_form", "fcl"}
        See the module docstring.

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
        obstacles: Iterable[Sphere] = (),
        *,
        links: Sequence[str] | None = None,
        backend: str = "auto",
    ) -> None:
        if backend not in _BACKENDS:
            raise UnknownNameError("backend", backend, _BACKENDS)
        obs = tuple(obstacles)
        for j, o in enumerate(obs):
            if not isinstance(o, Sphere):
                raise InputError("obstacles", "Sphere objects", type(o).__name__, index=j)
        self._robot = robot
        self._obstacles = obs
        self._geoms, self._link_names = _extract_geometry(robot, links)
        closed_ok = all(g.kind >= 0 for g in self._geoms) and all(
            g.joint == 0 or g.joint in robot.chain.joint_ids for g in self._geoms
        )
        if backend == "closed_form" and not closed_ok:
            raise RobotError(
                "closed_form backend needs sphere/cylinder/box geometry on the end-effector "
                "chain; use backend='fcl'"
            )
        self._backend = "closed_form" if backend == "auto" and closed_ok else backend
        if self._backend == "auto":
            self._backend = "fcl"
        self._centers = np.array([o.center for o in obs], dtype=np.float64).reshape(-1, 3)
        self._radii = np.array([o.radius for o in obs], dtype=np.float64)
        self._link_of = np.array([g.link for g in self._geoms], dtype=np.int64)
        self._gdata = pin.GeometryData(robot.collision_model)
        self._pdata = robot.model.createData()
        self._gids = [robot.collision_model.getGeometryId(g.name) for g in self._geoms]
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
    def obstacles(self) -> tuple[Sphere, ...]:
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
            _closed_form_kernel(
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

    def fcl_link_objects(self, q: Any) -> list[fcl.CollisionObject]:
        """python-fcl objects of the arm's collision geometry placed at configuration ``q``
        (fresh objects; meshes as convex hulls) — for inspection and custom queries."""
        q = as_vector(q, "q", self._robot.dof)
        poses = self._geometry_poses(q)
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
        self._obstacle_objects = [
            fcl.CollisionObject(fcl.Sphere(o.radius), fcl.Transform(np.array(o.center)))
            for o in self._obstacles
        ]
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
        self._exact_depth = [g.kind >= 0 for g in self._geoms]
        # bounding sphere of each geometry in its own frame: centre (inside the body) + radius
        self._bs_center = np.array([g.bounding_center for g in self._geoms]).reshape(-1, 3)
        self._bs_radius = np.array([g.bounding_radius for g in self._geoms], dtype=np.float64)
        self._link_geoms = [
            np.flatnonzero(self._link_of == link) for link in range(len(self._link_names))
        ]

    def _geometry_poses(self, q: np.ndarray) -> list[np.ndarray]:
        # Pinocchio places the geometry (independent of the compiled chain kernels)
        pin.updateGeometryPlacements(
            self._robot.model, self._pdata, self._robot.collision_model, self._gdata, q
        )
        return [self._gdata.oMg[k].homogeneous for k in self._gids]

    def _fcl_poses(self, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World poses ``R (n, G, 3, 3)``, ``p (n, G, 3)`` of the collision geometries."""
        n, G = Q.shape[0], len(self._geoms)
        Rw = np.empty((n, G, 3, 3))
        pw = np.empty((n, G, 3))
        if self._on_chain:
            # all geometry hangs on the end-effector chain: one batched compiled FK call
            _geometry_poses_kernel(
                Q, *self._robot.chain.args, self._g_chain, self._g_R, self._g_p, Rw, pw
            )
        else:
            for i in range(n):
                for k, T in enumerate(self._geometry_poses(Q[i])):
                    Rw[i, k] = T[:3, :3]
                    pw[i, k] = T[:3, 3]
        return Rw, pw

    def _pose_setter(self, Rw: np.ndarray, pw: np.ndarray):
        """``place(i, k)``: move FCL link object ``k`` to its pose at sample ``i``."""
        objects = self._objects
        if self._on_chain:
            n, G = pw.shape[:2]
            # quaternion (as Python floats) + translation setters: ~3x cheaper than building
            # an fcl.Transform; the setters take any indexable for the quaternion
            quat = _quaternions(Rw.reshape(-1, 3, 3)).reshape(n, G, 4).tolist()

            def place(i: int, k: int) -> None:
                obj = objects[k]
                obj.setQuatRotation(quat[i][k])
                obj.setTranslation(pw[i, k])

        else:

            def place(i: int, k: int) -> None:
                objects[k].setTransform(fcl.Transform(Rw[i, k], pw[i, k]))

        return place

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
            if G * m >= _BROAD_PHASE_MIN_PAIRS:
                self._fcl_broad_phase(Rw, pw, per_geom)
            else:
                self._fcl_direct(Rw, pw, per_geom)
        per_link = np.full((n, L, m), np.inf)
        for g, link in enumerate(self._link_of):
            np.minimum(per_link[:, link, :], per_geom[:, g, :], out=per_link[:, link, :])
        return per_link

    def _candidate_pairs(self, Rw: np.ndarray, pw: np.ndarray) -> np.ndarray:
        """``need (n, G, m)``: the (sample, geometry, obstacle) pairs to query with FCL.

        Bounding spheres give, per pair, ``lower = |c − b| − ρ − r <= d <= upper = |c − b| − r``
        (``b``, ``ρ``: the geometry's bounding-sphere centre — a point inside the body — and
        radius; ``c``, ``r``: the obstacle). A link is skipped (distance ``inf``) when the
        smallest lower bound of its geometries exceeds the smallest upper bound over all
        links, i.e. when it is provably farther than the closest link; inside a queried link,
        a geometry is skipped when it is provably farther than another geometry of that link.
        So every queried link gets its exact minimum and the closest link is always queried.
        """
        b = pw + np.einsum("ngab,gb->nga", Rw, self._bs_center)
        D = np.linalg.norm(self._centers[None, None, :, :] - b[:, :, None, :], axis=3)
        upper = D - self._radii
        lower = upper - self._bs_radius[:, None]
        slack = 1e-9  # [m], against rounding in the bounds
        best = upper.min(axis=1, keepdims=True) + slack
        need = np.zeros(D.shape, dtype=bool)
        for idx in self._link_geoms:
            lo, up = lower[:, idx, :], upper[:, idx, :]
            link_needed = lo.min(axis=1, keepdims=True) <= best
            need[:, idx, :] = link_needed & (lo <= up.min(axis=1, keepdims=True) + slack)
        return need

    def _fcl_direct(self, Rw: np.ndarray, pw: np.ndarray, per_geom: np.ndarray) -> None:
        """Few pairs: query each candidate (link geometry, obstacle) pair directly."""
        I, K_, J = np.nonzero(self._candidate_pairs(Rw, pw))
        place = self._pose_setter(Rw, pw)
        objects, obstacles = self._objects, self._obstacle_objects
        request, no_result, distance = self._request, _NO_RESULT, fcl.distance
        out = np.empty(I.shape[0])
        placed = [-1] * len(objects)  # sample at which each link object was last placed
        for t, (i, k, j) in enumerate(zip(I.tolist(), K_.tolist(), J.tolist(), strict=True)):
            if placed[k] != i:
                place(i, k)
                placed[k] = i
            d = distance(objects[k], obstacles[j], request, no_result)
            if d <= 0.0:
                d = self._contact_distance(k, objects[k], obstacles[j])
            out[t] = d
        per_geom[I, K_, J] = out

    def _fcl_broad_phase(self, Rw: np.ndarray, pw: np.ndarray, per_geom: np.ndarray) -> None:
        """Many pairs: the arm's objects in FCL's dynamic AABB tree, each obstacle queried
        against it (the broad phase prunes links whose boxes are farther than the best)."""
        n, G = pw.shape[:2]
        place = self._pose_setter(Rw, pw)
        index = self._geom_index
        objects = self._objects
        for i in range(n):
            for k in range(G):
                place(i, k)
            self._manager.update()  # the objects moved: refit the broad-phase tree
            for j, obj in enumerate(self._obstacle_objects):
                row = per_geom[i, :, j]
                state = [np.inf]

                def callback(o1, o2, _data, row=row, state=state):
                    # a fresh DistanceResult: its o1/o2 identify the link geometry
                    res = fcl.DistanceResult()
                    d = fcl.distance(o1, o2, self._request, res)
                    link_first = id(res.o1) in index
                    k = index[id(res.o1) if link_first else id(res.o2)]
                    if d <= 0.0:
                        d = self._contact_distance(k, *((o1, o2) if link_first else (o2, o1)))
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
        self._g_kind = np.array([g.kind for g in self._geoms], dtype=np.int64)
        self._g_par = np.array([g.params for g in self._geoms], dtype=np.float64)
        self._g_R = self._g_R.reshape(-1, 3, 3)
        self._g_p = self._g_p.reshape(-1, 3)
        self._g_par = self._g_par.reshape(-1, 3)


def _quaternions(R: np.ndarray) -> np.ndarray:
    """Unit quaternions ``(w, x, y, z)`` (python-fcl's order) of rotations ``R (N, 3, 3)``.

    Shepperd's method: pick the largest of ``w², x², y², z²`` for numerical stability."""
    tr = np.trace(R, axis1=1, axis2=2)
    d = np.stack([tr, R[:, 0, 0], R[:, 1, 1], R[:, 2, 2]], axis=1)
    case = np.argmax(d, axis=1)
    q = np.empty((R.shape[0], 4))
    for c in range(4):
        sel = case == c
        if not sel.any():
            continue
        M = R[sel]
        if c == 0:
            s = 2.0 * np.sqrt(1.0 + tr[sel])
            q[sel] = np.stack(
                [0.25 * s, (M[:, 2, 1] - M[:, 1, 2]) / s, (M[:, 0, 2] - M[:, 2, 0]) / s,
                 (M[:, 1, 0] - M[:, 0, 1]) / s], axis=1)  # fmt: skip
        else:
            i = c - 1
            j, k = (i + 1) % 3, (i + 2) % 3
            s = 2.0 * np.sqrt(np.maximum(1.0 + M[:, i, i] - M[:, j, j] - M[:, k, k], 1e-300))
            out = np.empty((M.shape[0], 4))
            out[:, 0] = (M[:, k, j] - M[:, j, k]) / s
            out[:, 1 + i] = 0.25 * s
            out[:, 1 + j] = (M[:, j, i] + M[:, i, j]) / s
            out[:, 1 + k] = (M[:, k, i] + M[:, i, k]) / s
            q[sel] = out
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _extract_geometry(
    robot: RobotModel, links: Sequence[str] | None
) -> tuple[list[_Geometry], tuple[str, ...]]:
    gm = robot.collision_model
    model = robot.model
    objs = list(gm.geometryObjects)
    if not objs:
        raise RobotError(f"robot {robot.name!r} has no collision geometry")
    all_links = []
    for o in objs:
        name = model.frames[o.parentFrame].name
        if name not in all_links:
            all_links.append(name)
    if links is not None:
        wanted = list(links)
        for name in wanted:
            if name not in all_links:
                raise UnknownNameError("links", name, all_links)
        all_links = [name for name in all_links if name in wanted]
    geoms = []
    for o in objs:
        link = model.frames[o.parentFrame].name
        if link not in all_links:
            continue
        kind, params, fg, center, radius = _convert(o)
        geoms.append(
            _Geometry(
                name=o.name,
                link=all_links.index(link),
                joint=int(o.parentJoint),
                placement=np.array(o.placement.homogeneous),
                kind=kind,
                params=params,
                fcl_geometry=fg,
                bounding_center=center,
                bounding_radius=radius,
            )
        )
    return geoms, tuple(all_links)


def _convert(
    obj: Any,
) -> tuple[int, tuple[float, float, float], Any, tuple[float, float, float], float]:
    """(closed-form kind, parameters, python-fcl geometry, bounding-sphere centre and radius
    in the geometry's frame) of a Pinocchio/coal geometry."""
    g = obj.geometry
    t = type(g).__name__
    origin = (0.0, 0.0, 0.0)
    if t == "Sphere":
        r = float(g.radius)
        return _SPHERE, (r, 0.0, 0.0), fcl.Sphere(r), origin, r
    if t == "Cylinder":
        r, h = float(g.radius), float(g.halfLength)
        return _CYLINDER, (r, h, 0.0), fcl.Cylinder(r, 2 * h), origin, math.hypot(r, h)
    if t == "Capsule":
        r, h = float(g.radius), float(g.halfLength)
        return _CAPSULE, (r, h, 0.0), fcl.Capsule(r, 2 * h), origin, r + h
    if t == "Box":
        hx, hy, hz = (float(v) for v in g.halfSide)
        box = fcl.Box(2 * hx, 2 * hy, 2 * hz)
        return _BOX, (hx, hy, hz), box, origin, math.sqrt(hx * hx + hy * hy + hz * hz)
    if hasattr(g, "vertices") and hasattr(g, "num_vertices"):
        from scipy.spatial import ConvexHull

        v = np.asarray(g.vertices(), dtype=np.float64).reshape(-1, 3)
        hull = ConvexHull(v)
        remap = {int(a): i for i, a in enumerate(hull.vertices)}
        faces = np.array([[3, remap[a], remap[b], remap[c]] for a, b, c in hull.simplices])
        hv = v[hull.vertices]
        c = hv.mean(axis=0)  # inside the convex hull
        radius = float(np.linalg.norm(hv - c, axis=1).max()) * (1 + 1e-12) + 1e-12
        center = (float(c[0]), float(c[1]), float(c[2]))
        return -1, (0.0, 0.0, 0.0), fcl.Convex(hv, len(faces), faces.ravel()), center, radius
    raise RobotError(f"collision geometry {obj.name!r} has unsupported type {t}")


@njit(cache=True)
def _sphere_signed_distance(kind, par, R, p, c, r):
    """Signed distance between a sphere (center ``c``, radius ``r``) and a primitive with pose
    ``(R, p)``: the centre's signed distance to the primitive minus ``r`` (exact for convex
    primitives, also in penetration)."""
    x0 = c[0] - p[0]
    x1 = c[1] - p[1]
    x2 = c[2] - p[2]
    # local coordinates: Rᵀ (c − p)
    lx = R[0, 0] * x0 + R[1, 0] * x1 + R[2, 0] * x2
    ly = R[0, 1] * x0 + R[1, 1] * x1 + R[2, 1] * x2
    lz = R[0, 2] * x0 + R[1, 2] * x1 + R[2, 2] * x2
    if kind == _SPHERE:
        return math.sqrt(lx * lx + ly * ly + lz * lz) - par[0] - r
    if kind == _CAPSULE:
        z = min(par[1], max(-par[1], lz))
        dz = lz - z
        return math.sqrt(lx * lx + ly * ly + dz * dz) - par[0] - r
    if kind == _CYLINDER:
        dr = math.sqrt(lx * lx + ly * ly) - par[0]
        dz = abs(lz) - par[1]
        if dr <= 0.0 and dz <= 0.0:
            return max(dr, dz) - r
        a = max(dr, 0.0)
        b = max(dz, 0.0)
        return math.sqrt(a * a + b * b) - r
    # box
    qx = abs(lx) - par[0]
    qy = abs(ly) - par[1]
    qz = abs(lz) - par[2]
    ax = max(qx, 0.0)
    ay = max(qy, 0.0)
    az = max(qz, 0.0)
    return math.sqrt(ax * ax + ay * ay + az * az) + min(max(qx, max(qy, qz)), 0.0) - r


@njit(cache=True)
def _geometry_poses_kernel(Q, Rj, pj, axis, kind, qi, Re, pe, g_chain, g_R, g_p, R_out, p_out):
    """World poses ``R_out (n, G, 3, 3)``, ``p_out (n, G, 3)`` of the collision geometries."""
    k = Rj.shape[0]
    G = g_chain.shape[0]
    R_f = np.empty((k + 1, 3, 3))
    p_f = np.empty((k + 1, 3))
    for i in range(Q.shape[0]):
        K.chain_frames(Q[i], Rj, pj, axis, kind, qi, Re, pe, R_f, p_f)
        for g in range(G):
            c = g_chain[g]
            for a in range(3):
                if c < 0:
                    p_out[i, g, a] = g_p[g, a]
                    for b in range(3):
                        R_out[i, g, a, b] = g_R[g, a, b]
                else:
                    s = p_f[c, a]
                    for t in range(3):
                        s += R_f[c, a, t] * g_p[g, t]
                    p_out[i, g, a] = s
                    for b in range(3):
                        s = 0.0
                        for t in range(3):
                            s += R_f[c, a, t] * g_R[g, t, b]
                        R_out[i, g, a, b] = s


@njit(cache=True)
def _closed_form_kernel(
    Q, Rj, pj, axis, kind, qi, Re, pe, g_chain, g_R, g_p, g_kind, g_par, centers, radii, out
):
    """``out (n, G, m)``: signed distance of geometry ``g`` to sphere ``j`` at sample ``i``."""
    k = Rj.shape[0]
    G = g_chain.shape[0]
    m = centers.shape[0]
    R_f = np.empty((k + 1, 3, 3))
    p_f = np.empty((k + 1, 3))
    Rw = np.empty((3, 3))
    pw = np.empty(3)
    for i in range(Q.shape[0]):
        K.chain_frames(Q[i], Rj, pj, axis, kind, qi, Re, pe, R_f, p_f)
        for g in range(G):
            c = g_chain[g]
            for a in range(3):
                if c < 0:
                    pw[a] = g_p[g, a]
                    for b in range(3):
                        Rw[a, b] = g_R[g, a, b]
                else:
                    s = p_f[c, a]
                    for t in range(3):
                        s += R_f[c, a, t] * g_p[g, t]
                    pw[a] = s
                    for b in range(3):
                        s = 0.0
                        for t in range(3):
                            s += R_f[c, a, t] * g_R[g, t, b]
                        Rw[a, b] = s
            for j in range(m):
                out[i, g, j] = _sphere_signed_distance(
                    g_kind[g], g_par[g], Rw, pw, centers[j], radii[j]
                )
