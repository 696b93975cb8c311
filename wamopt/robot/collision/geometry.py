"""The arm's collision geometry: extracted from Pinocchio's collision model (primitives,
convex hulls of meshes), with the bounding capsules the pruning uses and the tool point where
the arm leaves it uncovered; :class:`ArmGeometry` places it by forward kinematics and prunes
(sample, geometry, obstacle) pairs by the bounding capsules, for every backend."""

from __future__ import annotations

import math
import weakref
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import coal
import fcl
import numpy as np
import pinocchio as pin

from wamopt.errors import RobotError, UnknownNameError
from wamopt.robot.collision.closed_form import (
    BOX,
    CAPSULE,
    CYLINDER,
    SPHERE,
    candidate_pairs_kernel,
    geometry_poses_kernel,
)
from wamopt.robot.collision.gjk import CONVEX
from wamopt.robot.model import RobotModel
from wamopt.robot.obstacles import (
    Box,
    Capsule,
    Cylinder,
    Mesh,
    Obstacle,
    Sphere,
    coal_convex,
    coal_distance,
    coal_requests,
)


@dataclass(frozen=True)
class LinkGeometry:
    name: str
    link: int  # index into link names
    joint: int  # Pinocchio parent joint id
    placement: np.ndarray  # (4, 4) in the parent joint frame
    kind: int  # SPHERE / CYLINDER / CAPSULE / BOX, or -1 (mesh/other)
    params: tuple[float, float, float]
    fcl_geometry: Any
    coal_geometry: Any  # the same body for coal (meshes: the convex hull)
    # bounding capsule in the geometry's own frame: a segment (end points a, b) lying inside
    # the body and a radius about it that encloses the body [m]
    bounding_segment: tuple[tuple[float, float, float], tuple[float, float, float]]
    bounding_radius: float
    # a mesh's convex-hull vertices (k, 3) in the geometry's frame [m]; None for primitives
    hull: np.ndarray | None = None


def primitive_arrays(obs: tuple[Obstacle, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Closed-form kind (or -1), parameters (as for link geometry: radius and half length,
    or half sizes) and rotation of each obstacle, for the compiled kernels."""
    m = len(obs)
    kind = np.full(m, -1, dtype=np.int64)
    par = np.zeros((m, 3))
    R = np.zeros((m, 3, 3))
    for j, o in enumerate(obs):
        R[j] = o.rotation
        if isinstance(o, Box):
            kind[j], par[j] = BOX, o.half
        elif isinstance(o, Capsule | Cylinder):
            kind[j] = CAPSULE if isinstance(o, Capsule) else CYLINDER
            par[j] = (o.radius, 0.5 * o.length, 0.0)
    return kind, par, R


TOOL_RADIUS = 1e-9  # [m]: the tool point as a ball FCL and coal accept
POINT_KIND = -2  # marks the tool point among the geometries (a ball of TOOL_RADIUS)


def hull_capsule(V: np.ndarray, planes: np.ndarray) -> tuple[tuple, float]:
    """A bounding capsule of the convex hull of ``V (k, 3)`` (facets ``planes (f, 4)``,
    ``n·x + d <= 0`` inside): the segment of the hull's longest principal axis through the
    centroid that lies inside the hull, and the largest distance of a vertex to it (1e-12
    relative slack for rounding)."""
    c = V.mean(axis=0)  # inside the convex hull
    e = np.linalg.svd(V - c, full_matrices=False)[2][0]  # the longest principal axis
    # c + t e stays inside every facet n·x + d <= 0 for t in [lo, hi]
    ne = planes[:, :3] @ e
    slack = -(planes[:, :3] @ c + planes[:, 3])  # >= 0 at an inner point
    lo = max([-s / -n for n, s in zip(ne, slack, strict=True) if n < -1e-15], default=0.0)
    hi = min([s / n for n, s in zip(ne, slack, strict=True) if n > 1e-15], default=0.0)
    lo, hi = 0.999 * lo, 0.999 * hi  # strictly inside
    a, b = c + lo * e, c + hi * e
    ab = b - a
    t = np.clip((V - a) @ ab / max(float(ab @ ab), 1e-300), 0.0, 1.0)
    radius = float(np.linalg.norm(V - (a + t[:, None] * ab), axis=1).max())
    return (tuple(map(float, a)), tuple(map(float, b))), radius * (1 + 1e-12) + 1e-12


def tool_point_geometry(robot: RobotModel, link: int) -> LinkGeometry:
    frame = robot.model.frames[robot.model.getFrameId(robot.ee_frame)]
    r = TOOL_RADIUS
    return LinkGeometry(
        name=f"{robot.ee_frame} (tool point)",
        link=link,
        joint=int(frame.parentJoint),
        placement=np.array(frame.placement.homogeneous),
        kind=POINT_KIND,
        params=(r, 0.0, 0.0),
        fcl_geometry=fcl.Sphere(r),
        coal_geometry=coal.Sphere(r),
        bounding_segment=((0.0, 0.0, 0.0),) * 2,
        bounding_radius=r,
    )


def tool_clearance(robot: RobotModel) -> float:
    """Signed distance [m] of the end-effector frame's origin to the collision geometry
    fixed to the same joint (``inf`` if there is none): configuration-independent. At or
    below 0 the arm's own geometry covers the tool point, so that an arm kept ``margin``
    clear keeps the tool point clear too; above ``margin`` it does not
    (:class:`CollisionChecker`'s ``tool_point``)."""
    model, gm = robot.model, robot.collision_model
    frame = model.frames[model.getFrameId(robot.ee_frame)]
    point = coal.Sphere(TOOL_RADIUS)
    tip = coal.Transform3s(frame.placement.rotation, frame.placement.translation)
    best = math.inf
    for o in gm.geometryObjects:
        if int(o.parentJoint) != int(frame.parentJoint):
            continue
        g = coal_convex(np.asarray(o.geometry.vertices())) if is_mesh(o.geometry) else o.geometry
        T = coal.Transform3s(o.placement.rotation, o.placement.translation)
        best = min(best, coal_distance(g, T, point, tip, coal_requests())[0] + TOOL_RADIUS)
    return best


def is_mesh(g: Any) -> bool:
    return hasattr(g, "vertices") and hasattr(g, "num_vertices")


#: Each robot's extracted geometry per ``links`` selection: a run builds several checkers of
#: one robot (the in-loop one, python-fcl's for witness points, the final verdict's), and a
#: mesh's convex hull costs ~1 ms (the Panda's 15 ms per checker).
_EXTRACTED: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def extract_geometry(
    robot: RobotModel, links: Sequence[str] | None
) -> tuple[list[LinkGeometry], tuple[str, ...]]:
    """The collision geometries of ``robot`` (of ``links`` only, if given) and the names of
    the links they hang on; computed once per robot and selection (:data:`_EXTRACTED`: the
    geometries are immutable), a new list each call."""
    key = None if links is None else tuple(links)
    done = _EXTRACTED.setdefault(robot, {})
    if key not in done:
        done[key] = _extract_geometry(robot, links)
    geoms, names = done[key]
    return list(geoms), names


def _extract_geometry(
    robot: RobotModel, links: Sequence[str] | None
) -> tuple[list[LinkGeometry], tuple[str, ...]]:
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
        kind, params, fg, cg, segment, radius, hull = convert(o)
        geoms.append(
            LinkGeometry(
                name=o.name,
                link=all_links.index(link),
                joint=int(o.parentJoint),
                placement=np.array(o.placement.homogeneous),
                kind=kind,
                params=params,
                fcl_geometry=fg,
                coal_geometry=cg,
                bounding_segment=segment,
                bounding_radius=radius,
                hull=hull,
            )
        )
    return geoms, tuple(all_links)


def convert(obj: Any) -> tuple[int, tuple[float, float, float], Any, Any, Any, float, Any]:
    """(closed-form kind, parameters, python-fcl geometry, coal geometry, bounding-capsule
    segment and radius in the geometry's frame, a mesh's hull vertices ``(k, 3)`` or None)
    of a Pinocchio/coal geometry."""
    g = obj.geometry
    t = type(g).__name__
    if t == "Sphere":
        r = float(g.radius)
        return SPHERE, (r, 0.0, 0.0), fcl.Sphere(r), g, ((0.0, 0.0, 0.0),) * 2, r, None
    if t in ("Cylinder", "Capsule"):
        r, h = float(g.radius), float(g.halfLength)
        segment = ((0.0, 0.0, -h), (0.0, 0.0, h))  # the axis; radius r encloses both shapes
        if t == "Cylinder":
            return CYLINDER, (r, h, 0.0), fcl.Cylinder(r, 2 * h), g, segment, r, None
        return CAPSULE, (r, h, 0.0), fcl.Capsule(r, 2 * h), g, segment, r, None
    if t == "Box":
        half = [float(v) for v in g.halfSide]
        box = fcl.Box(*(2 * v for v in half))
        axis = int(np.argmax(half))  # segment along the longest axis
        a = [0.0, 0.0, 0.0]
        a[axis] = half[axis]
        b = [0.0, 0.0, 0.0]
        b[axis] = -half[axis]
        radius = math.hypot(*(v for i, v in enumerate(half) if i != axis))
        return BOX, tuple(half), box, g, (tuple(a), tuple(b)), radius, None
    if is_mesh(g):
        from scipy.spatial import ConvexHull

        v = np.asarray(g.vertices(), dtype=np.float64).reshape(-1, 3)
        hull = ConvexHull(v)
        remap = {int(a): i for i, a in enumerate(hull.vertices)}
        faces = np.array([[3, remap[a], remap[b], remap[c]] for a, b, c in hull.simplices])
        hv = v[hull.vertices]
        segment, radius = hull_capsule(hv, hull.equations)
        fg = fcl.Convex(hv, len(faces), faces.ravel())
        return -1, (0.0, 0.0, 0.0), fg, coal_convex(hv), segment, radius, hv
    raise RobotError(f"collision geometry {obj.name!r} has unsupported type {t}")


BOUND_SLACK = 1e-9  # [m]: pruning by bounds keeps pairs within this of the bound, for rounding


def _stack(hulls: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Vertex rows ``vs (k + 1,)`` and the stacked vertices ``V (N, 3)`` of ``k`` hulls
    (hull ``g``: ``V[vs[g]:vs[g + 1]]``)."""
    vs = np.zeros(len(hulls) + 1, dtype=np.int64)
    vs[1:] = np.cumsum([h.shape[0] for h in hulls])
    V = np.concatenate([h.reshape(-1, 3) for h in hulls]) if hulls else np.zeros((0, 3))
    return vs, np.ascontiguousarray(V.reshape(-1, 3), dtype=np.float64)


class ObstacleArrays:
    """The obstacles as arrays for the compiled kernels (``m`` obstacles): ``centers (m, 3)``
    [m]; ``radii``/``outer_radii (m,)`` [m], radii of balls about the centre inside and around
    the obstacle (both the radius for a ball); ``kind (m,)``, ``par (m, 3)``, ``R (m, 3, 3)``
    of :func:`primitive_arrays`; ``spheres (m,)`` bool, the balls; ``gjk_kind``,
    ``gjk_par``, ``vs``, ``V``: the shapes for :mod:`~wamopt.robot.collision.gjk` (meshes:
    hull vertices ``V[vs[j]:vs[j + 1]]`` in the obstacle's frame)."""

    def __init__(self, obstacles: tuple[Obstacle, ...]) -> None:
        self.spheres = np.array([isinstance(o, Sphere) for o in obstacles], dtype=np.bool_)
        self.centers = np.array([o.center for o in obstacles], dtype=np.float64).reshape(-1, 3)
        self.radii = np.array([o.inner_radius for o in obstacles], dtype=np.float64)
        self.outer_radii = np.array([o.outer_radius for o in obstacles], dtype=np.float64)
        self.kind, self.par, self.R = primitive_arrays(obstacles)
        # the shapes for GJK (gjk.py): balls and meshes too, meshes by their hull vertices
        self.gjk_kind = self.kind.copy()
        self.gjk_par = self.par.copy()
        hulls = [np.zeros((0, 3))] * len(obstacles)
        for j, o in enumerate(obstacles):
            if isinstance(o, Sphere):
                self.gjk_kind[j], self.gjk_par[j, 0] = SPHERE, o.radius
            elif isinstance(o, Mesh):
                self.gjk_kind[j], hulls[j] = CONVEX, np.asarray(o.hull[0], dtype=np.float64)
        self.vs, self.V = _stack(hulls)


class ArmGeometry:
    """The arm's collision geometries (``G`` of them, on ``L`` links), placed by forward
    kinematics: one batched compiled call when all hang on the end-effector chain
    (``on_chain``), Pinocchio otherwise.

    Attributes
    ----------
    geoms : list of LinkGeometry
    link_names : tuple of str
    link_of : array, shape (G,), int
        Link index of each geometry.
    on_chain : bool
    primitive_chain : bool
        On the chain and primitives only (sphere, cylinder, capsule, box, the tool point).
    g_chain, g_R, g_p, g_kind, g_par : arrays, shapes (G,), (G, 3, 3), (G, 3), (G,), (G, 3)
        Chain frame index (``-1``: the world), placement in it [m], closed-form kind and
        parameters (for the compiled kernels; set when ``on_chain``).
    gjk_kind, vs, V : arrays, shapes (G,), (G + 1,), (N, 3)
        The shapes for :mod:`~wamopt.robot.collision.gjk` (set when ``on_chain``): meshes
        as :data:`CONVEX`, hull vertices ``V[vs[g]:vs[g + 1]]`` [m] in their frame.
    """

    def __init__(self, robot: RobotModel, links: Sequence[str] | None, tool_point: bool) -> None:
        self.robot = robot
        self.geoms, self.link_names = extract_geometry(robot, links)
        if tool_point:
            self.geoms.append(tool_point_geometry(robot, len(self.link_names)))
            self.link_names = (*self.link_names, self.geoms[-1].name)
        geoms = self.geoms
        ids = robot.chain.joint_ids
        self.on_chain = all(g.joint == 0 or g.joint in ids for g in geoms)
        self.primitive_chain = self.on_chain and all(
            g.kind >= 0 or g.kind == POINT_KIND for g in geoms
        )
        self.link_of = np.array([g.link for g in geoms], dtype=np.int64)
        self._gdata = pin.GeometryData(robot.collision_model)
        self._pdata = robot.model.createData()
        # -1: the tool point, not in Pinocchio's collision model
        self._gids = [
            robot.collision_model.getGeometryId(g.name) if g.kind != POINT_KIND else -1
            for g in geoms
        ]
        if self.on_chain:
            self.g_chain = np.array(
                [ids.index(g.joint) if g.joint != 0 else -1 for g in geoms], dtype=np.int64
            )
            self.g_R = np.array([g.placement[:3, :3] for g in geoms]).reshape(-1, 3, 3)
            self.g_p = np.array([g.placement[:3, 3] for g in geoms]).reshape(-1, 3)
            self.g_kind = np.array(
                [SPHERE if g.kind == POINT_KIND else g.kind for g in geoms], dtype=np.int64
            )
            self.g_par = np.array([g.params for g in geoms], dtype=np.float64).reshape(-1, 3)
            # the shapes for GJK: meshes by their hull vertices
            self.gjk_kind = np.where(self.g_kind < 0, CONVEX, self.g_kind)
            self.vs, self.V = _stack(
                [g.hull if g.hull is not None else np.zeros((0, 3)) for g in geoms]
            )
        # bounding capsules (segment inside the body, radius enclosing it), own frames
        seg = np.array([g.bounding_segment for g in geoms], dtype=np.float64)
        self._bc_a = seg[:, 0, :].reshape(-1, 3)
        self._bc_b = seg[:, 1, :].reshape(-1, 3)
        self._bc_radius = np.array([g.bounding_radius for g in geoms], dtype=np.float64)

    def homogeneous(self, q: np.ndarray) -> list[np.ndarray]:
        """World poses ``(4, 4)`` of the geometries at configuration ``q (dof,)``, placed by
        Pinocchio (independent of the compiled chain kernels)."""
        pin.updateGeometryPlacements(
            self.robot.model, self._pdata, self.robot.collision_model, self._gdata, q
        )
        return [
            self._gdata.oMg[k].homogeneous
            if k >= 0
            else self._pdata.oMi[g.joint].homogeneous @ g.placement
            for k, g in zip(self._gids, self.geoms, strict=True)
        ]

    def poses(self, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World poses ``R (n, G, 3, 3)``, ``p (n, G, 3)`` [m] of the geometries along the
        joint trajectory ``Q (n, dof)``."""
        n, G = Q.shape[0], len(self.geoms)
        Rw = np.empty((n, G, 3, 3))
        pw = np.empty((n, G, 3))
        if self.on_chain:
            # all geometry hangs on the end-effector chain: one batched compiled FK call
            geometry_poses_kernel(
                Q, *self.robot.chain.args, self.g_chain, self.g_R, self.g_p, Rw, pw
            )
        else:
            for i in range(n):
                for k, T in enumerate(self.homogeneous(Q[i])):
                    Rw[i, k] = T[:3, :3]
                    pw[i, k] = T[:3, 3]
        return Rw, pw

    def candidate_pairs(self, Rw: np.ndarray, pw: np.ndarray, ob: ObstacleArrays) -> np.ndarray:
        """``need (n, G, m)``: the (sample, geometry, obstacle) pairs to query exactly, for
        geometry poses ``Rw (n, G, 3, 3)``, ``pw (n, G, 3)`` (:meth:`bounds`)."""
        return self.bounds(Rw, pw, ob)[0]

    def bounds(
        self, Rw: np.ndarray, pw: np.ndarray, ob: ObstacleArrays
    ) -> tuple[np.ndarray, np.ndarray]:
        """``need (n, G, m)``: the (sample, geometry, obstacle) pairs to query exactly, for
        geometry poses ``Rw (n, G, 3, 3)``, ``pw (n, G, 3)``, and ``low (n, G, m)``: lower
        bounds [m] of their signed distances.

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
        exact minimum and the closest link is always queried. Boxes, capsules, cylinders
        tighten the bounds by closed-form point distances, boxes also by the half-spaces
        behind their faces (the segment's distance to a face's plane, minus ``ρ``).
        """
        n, G, m = pw.shape[0], pw.shape[1], ob.centers.shape[0]
        need = np.empty((n, G, m), dtype=np.bool_)
        low = np.empty((n, G, m))
        candidate_pairs_kernel(
            Rw, pw, self._bc_a, self._bc_b, self._bc_radius, self.link_of,
            len(self.link_names), ob.centers, ob.radii, ob.outer_radii, ob.kind, ob.par, ob.R,
            BOUND_SLACK, need, low,
        )  # fmt: skip
        return need, low

    def per_link(self, per_geom: np.ndarray) -> np.ndarray:
        """``(n, L, m)``: the minimum over each link's geometries of ``per_geom (n, G, m)``."""
        n, _, m = per_geom.shape
        out = np.full((n, len(self.link_names), m), np.inf)
        for g, link in enumerate(self.link_of):
            np.minimum(out[:, link, :], per_geom[:, g, :], out=out[:, link, :])
        return out
