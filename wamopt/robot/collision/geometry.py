"""The arm's collision geometry: extracted from Pinocchio's collision model (primitives,
convex hulls of meshes), with the bounding capsules the pruning uses and the tool point where
the arm leaves it uncovered."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import coal
import fcl
import numpy as np

from wamopt.errors import RobotError, UnknownNameError
from wamopt.robot.collision.closed_form import BOX, CAPSULE, CYLINDER, SPHERE
from wamopt.robot.model import RobotModel
from wamopt.robot.obstacles import (
    Box,
    Capsule,
    Cylinder,
    Obstacle,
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


def extract_geometry(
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
        kind, params, fg, cg, segment, radius = convert(o)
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
            )
        )
    return geoms, tuple(all_links)


def convert(obj: Any) -> tuple[int, tuple[float, float, float], Any, Any, Any, float]:
    """(closed-form kind, parameters, python-fcl geometry, coal geometry, bounding-capsule
    segment and radius in the geometry's frame) of a Pinocchio/coal geometry."""
    g = obj.geometry
    t = type(g).__name__
    if t == "Sphere":
        r = float(g.radius)
        return SPHERE, (r, 0.0, 0.0), fcl.Sphere(r), g, ((0.0, 0.0, 0.0),) * 2, r
    if t in ("Cylinder", "Capsule"):
        r, h = float(g.radius), float(g.halfLength)
        segment = ((0.0, 0.0, -h), (0.0, 0.0, h))  # the axis; radius r encloses both shapes
        if t == "Cylinder":
            return CYLINDER, (r, h, 0.0), fcl.Cylinder(r, 2 * h), g, segment, r
        return CAPSULE, (r, h, 0.0), fcl.Capsule(r, 2 * h), g, segment, r
    if t == "Box":
        half = [float(v) for v in g.halfSide]
        box = fcl.Box(*(2 * v for v in half))
        axis = int(np.argmax(half))  # segment along the longest axis
        a = [0.0, 0.0, 0.0]
        a[axis] = half[axis]
        b = [0.0, 0.0, 0.0]
        b[axis] = -half[axis]
        radius = math.hypot(*(v for i, v in enumerate(half) if i != axis))
        return BOX, tuple(half), box, g, (tuple(a), tuple(b)), radius
    if is_mesh(g):
        from scipy.spatial import ConvexHull

        v = np.asarray(g.vertices(), dtype=np.float64).reshape(-1, 3)
        hull = ConvexHull(v)
        remap = {int(a): i for i, a in enumerate(hull.vertices)}
        faces = np.array([[3, remap[a], remap[b], remap[c]] for a, b, c in hull.simplices])
        hv = v[hull.vertices]
        segment, radius = hull_capsule(hv, hull.equations)
        fg = fcl.Convex(hv, len(faces), faces.ravel())
        return -1, (0.0, 0.0, 0.0), fg, coal_convex(hv), segment, radius
    raise RobotError(f"collision geometry {obj.name!r} has unsupported type {t}")
