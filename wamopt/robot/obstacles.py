"""Obstacle shapes: spheres, boxes, capsules, cylinders and convex meshes, with a pose.

Every obstacle has a ``center`` (3,) [m] and roll–pitch–yaw angles ``rpy`` (3,) [rad] (the
URDF convention, :func:`wamopt.so3.rpy_matrix`) placing its own frame in the frame the
arm's collision checks use (the robot's base frame inside the optimiser), and an optional
``name``. In its own frame:

``Sphere(center, radius)``
    the ball of ``radius`` [m] about the origin (``rpy`` is meaningless and is not stored);
``Box(size, center, rpy)``
    ``|x| <= size[0]/2``, ``|y| <= size[1]/2``, ``|z| <= size[2]/2`` [m];
``Capsule(radius, length, center, rpy)``
    the points within ``radius`` of the segment ``z ∈ [−length/2, length/2]`` on the z axis;
``Cylinder(radius, length, center, rpy)``
    ``x² + y² <= radius²``, ``|z| <= length/2``;
``Mesh(path, scale, center, rpy)``
    the **convex hull** of an STL/OBJ/DAE file's vertices times ``scale`` — every distance is
    that of the hull, an enclosing, conservative stand-in for a non-convex mesh (the
    signed distance and penetration depth exist for convex bodies).

Point distances (the tool path's clearance, the repulsion start) use
:meth:`Obstacle.core_distance`: the distance ``e`` to the obstacle's *core* — the centre of
a sphere, the axis segment of a capsule, the body itself otherwise — so that the signed
distance is ``e − offset`` (``offset`` the sphere's or the capsule's radius, else 0). Keeping
the sphere's formula ``‖x − c‖`` makes ball scenarios compute exactly what they always did.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from wamopt._validate import as_positive, as_vector
from wamopt.errors import InputError
from wamopt.registry import Registry
from wamopt.so3 import rpy_matrix

__all__ = [
    "SHAPES",
    "Box",
    "Capsule",
    "Cylinder",
    "Mesh",
    "Obstacle",
    "Sphere",
    "convex_hull",
    "obstacle_points",
    "plot_obstacle",
    "surface_from_parameters",
]

#: Obstacle classes by shape name (``[[obstacles]] shape = "..."``).
SHAPES: Registry[type] = Registry("shape")


def _vec3(value: Any, argument: str) -> tuple[float, float, float]:
    v = as_vector(value, argument, 3)
    return (float(v[0]), float(v[1]), float(v[2]))


def _rpy_of(R: np.ndarray) -> tuple[float, float, float]:
    """Roll–pitch–yaw ``(r, p, y)`` [rad] with ``rpy_matrix((r, p, y)) = R`` (3, 3)."""
    p = math.asin(max(-1.0, min(1.0, -float(R[2, 0]))))
    if abs(math.cos(p)) > 1e-9:
        r = math.atan2(float(R[2, 1]), float(R[2, 2]))
        y = math.atan2(float(R[1, 0]), float(R[0, 0]))
    else:  # gimbal lock: roll and yaw share one axis; put it all in yaw
        r = 0.0
        y = math.atan2(-float(R[0, 1]), float(R[1, 1]))
    return (r, p, y)


def convex_hull(vertices: Any) -> tuple[np.ndarray, np.ndarray]:
    """The convex hull of points ``(k, 3)``: its vertices ``(h, 3)`` and outward-oriented
    triangles ``(f, 3)`` (indices into the hull vertices). Raises ``ValueError`` (scipy's
    QhullError) for fewer than 4 points or a flat set."""
    from scipy.spatial import ConvexHull

    v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    hull = ConvexHull(v)
    remap = np.full(v.shape[0], -1, dtype=np.int64)
    remap[hull.vertices] = np.arange(hull.vertices.size)
    faces = remap[hull.simplices]
    hv = v[hull.vertices]
    # qhull's simplices are not consistently oriented: flip those whose normal points inward
    inner = hv.mean(axis=0)
    a, b, c = hv[faces[:, 0]], hv[faces[:, 1]], hv[faces[:, 2]]
    flip = np.einsum("ij,ij->i", np.cross(b - a, c - a), a - inner) < 0
    faces[flip] = faces[flip][:, ::-1]
    return hv, faces


@dataclass(frozen=True)
class Obstacle:
    """Common base of the obstacle shapes (module docstring): pose, name, distances."""

    shape: ClassVar[str] = ""

    @property
    def rotation(self) -> np.ndarray:
        """Orientation of the obstacle's frame, ``array, shape (3, 3)``."""
        return rpy_matrix(getattr(self, "rpy", (0.0, 0.0, 0.0)))

    @property
    def offset(self) -> float:
        """Signed distance = core distance − ``offset`` [m] (module docstring)."""
        return 0.0

    @property
    def inner_radius(self) -> float:
        """Radius [m] of a ball about ``center`` inside the obstacle (0 if none is known)."""
        raise NotImplementedError

    @property
    def outer_radius(self) -> float:
        """Radius [m] of a ball about ``center`` that encloses the obstacle."""
        raise NotImplementedError

    def _local(self, X: np.ndarray) -> np.ndarray:
        return (X - np.asarray(self.center)) @ self.rotation

    def _core_local(self, L: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Core distance ``(n,)`` and its unit gradient ``(n, 3)`` for local points ``L``."""
        raise NotImplementedError

    def core_distance(self, X: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Distance ``e (n,)`` [m] of the points ``X (n, 3)`` to the core (module docstring)
        and its gradient ``∂e/∂x = V / N``: ``V (n, 3)``, ``N (n,)`` (for a sphere ``V = x − c``
        and ``N = e``; else ``V`` is the unit gradient and ``N = 1``). Where the gradient is
        not unique (a point on the core) ``V`` is one of the valid directions."""
        X = np.asarray(X, dtype=np.float64).reshape(-1, 3)
        e, U = self._core_local(self._local(X))
        return e, U @ self.rotation.T, np.ones(X.shape[0])

    def signed_distance(self, X: Any) -> np.ndarray:
        """Signed distance ``(n,)`` [m] of the points ``X (n, 3)`` (negative inside)."""
        return self.core_distance(X)[0] - self.offset

    def transformed(self, R: Any, p: Any) -> Obstacle:
        """The same obstacle seen from a frame in which the current frame's pose is
        ``x ↦ Rᵀ (x − p)`` (``R (3, 3)``, ``p (3,)`` [m]): e.g. world → robot base."""
        R = np.asarray(R, dtype=np.float64)
        c = ((np.asarray(self.center)[None] - np.asarray(p, dtype=np.float64)) @ R)[0]
        kw: dict[str, Any] = {"center": tuple(float(v) for v in c)}
        if hasattr(self, "rpy"):
            kw["rpy"] = _rpy_of(R.T @ self.rotation)
        import dataclasses

        return dataclasses.replace(self, **kw)

    def parameters(self) -> dict[str, Any]:
        """The shape's parameters for ``result.json`` (``shape`` and its keys, ``center``,
        ``rpy``, ``name`` when set)."""
        raise NotImplementedError

    def surface(self, resolution: int = 24) -> tuple[np.ndarray, np.ndarray]:
        """A triangle mesh of the surface in the obstacle's parent frame: vertices
        ``(k, 3)`` [m] and triangles ``(f, 3)`` (for drawing)."""
        V, F = self._local_surface(resolution)
        return V @ self.rotation.T + np.asarray(self.center), F

    def _local_surface(self, resolution: int) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def _pose(self) -> dict[str, Any]:
        out: dict[str, Any] = {"center": list(self.center)}
        if hasattr(self, "rpy"):
            out["rpy"] = list(self.rpy)
        if self.name:  # type: ignore[attr-defined]
            out["name"] = self.name  # type: ignore[attr-defined]
        return out


def _unit_or(U: np.ndarray, n: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    ok = n > 1e-300
    out = np.where(ok[:, None], U / np.where(ok, n, 1.0)[:, None], fallback)
    return out


def _round_surface(profile: np.ndarray, resolution: int) -> tuple[np.ndarray, np.ndarray]:
    """A surface of revolution about z from a profile ``(k, 2)`` of ``(ρ, z)`` points."""
    t = np.linspace(0.0, 2 * np.pi, resolution, endpoint=False)
    k = profile.shape[0]
    V = np.column_stack(
        [
            np.outer(profile[:, 0], np.cos(t)).ravel(),
            np.outer(profile[:, 0], np.sin(t)).ravel(),
            np.repeat(profile[:, 1], resolution),
        ]
    )
    F = []
    for a in range(k - 1):
        for b in range(resolution):
            i0, i1 = a * resolution + b, a * resolution + (b + 1) % resolution
            j0, j1 = i0 + resolution, i1 + resolution
            F += [(i0, i1, j1), (i0, j1, j0)]
    return V, np.array(F, dtype=np.int64)


class _Rounded:
    """Shapes that are a core (a point, a segment) grown by ``radius``: the signed distance
    is the core distance minus the radius, and the ball of that radius about the centre
    lies inside."""

    radius: float

    @property
    def offset(self) -> float:
        return self.radius

    @property
    def inner_radius(self) -> float:
        return self.radius


@SHAPES.register("sphere")
@dataclass(frozen=True)
class Sphere(_Rounded, Obstacle):
    """A ball: ``center`` (3,) [m], ``radius`` [m] > 0, optional ``name``."""

    shape: ClassVar[str] = "sphere"
    center: tuple[float, float, float]
    radius: float
    name: str = ""

    def __post_init__(self) -> None:
        c = as_vector(self.center, "center", 3)
        object.__setattr__(self, "center", (float(c[0]), float(c[1]), float(c[2])))
        object.__setattr__(self, "radius", as_positive(self.radius, "radius"))

    @property
    def outer_radius(self) -> float:
        return self.radius

    def core_distance(self, X: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        X = np.asarray(X, dtype=np.float64).reshape(-1, 3)
        D = X - np.asarray(self.center)
        e = np.linalg.norm(D, axis=1)
        return e, D, e

    def parameters(self) -> dict[str, Any]:
        # the layout of the ball-only result files, unchanged: {"center", "radius"}
        out: dict[str, Any] = {"center": list(self.center), "radius": self.radius}
        if self.name:
            out["name"] = self.name
        return out

    def _local_surface(self, resolution: int) -> tuple[np.ndarray, np.ndarray]:
        v = np.linspace(0.0, np.pi, max(resolution // 2, 3))
        prof = np.column_stack([self.radius * np.sin(v), -self.radius * np.cos(v)])
        return _round_surface(prof, resolution)


@SHAPES.register("box")
@dataclass(frozen=True)
class Box(Obstacle):
    """A box of edge lengths ``size`` (3,) [m] > 0, centred at ``center`` (3,) [m], turned
    by ``rpy`` (3,) [rad]."""

    shape: ClassVar[str] = "box"
    size: tuple[float, float, float]
    center: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    name: str = ""

    def __post_init__(self) -> None:
        s = _vec3(self.size, "size")
        if min(s) <= 0.0:
            raise InputError("size", "3 edge lengths > 0 [m]", list(s))
        object.__setattr__(self, "size", s)
        object.__setattr__(self, "center", _vec3(self.center, "center"))
        object.__setattr__(self, "rpy", _vec3(self.rpy, "rpy"))

    @property
    def half(self) -> np.ndarray:
        return 0.5 * np.asarray(self.size)

    @property
    def inner_radius(self) -> float:
        return float(self.half.min())

    @property
    def outer_radius(self) -> float:
        return float(np.linalg.norm(self.half))

    def _core_local(self, L: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        h = self.half
        q = np.abs(L) - h
        sg = np.where(L < 0.0, -1.0, 1.0)
        out = np.maximum(q, 0.0)
        no = np.linalg.norm(out, axis=1)
        inside = no <= 0.0
        k = np.argmax(q, axis=1)
        e = np.where(inside, q[np.arange(q.shape[0]), k], no)
        U_in = np.zeros_like(L)
        U_in[np.arange(L.shape[0]), k] = sg[np.arange(L.shape[0]), k]
        U = np.where(inside[:, None], U_in, sg * out / np.where(inside, 1.0, no)[:, None])
        return e, U

    def parameters(self) -> dict[str, Any]:
        return {"shape": "box", "size": list(self.size), **self._pose()}

    def _local_surface(self, resolution: int) -> tuple[np.ndarray, np.ndarray]:
        h = self.half
        V = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * h
        F = np.array(
            [[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
             [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]]
        )  # fmt: skip
        return V, F


@dataclass(frozen=True)
class _Round(Obstacle):
    """Capsule and cylinder: ``radius`` [m] > 0, ``length`` [m] > 0 along the local z axis."""

    radius: float
    length: float
    center: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    name: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "radius", as_positive(self.radius, "radius"))
        object.__setattr__(self, "length", as_positive(self.length, "length"))
        object.__setattr__(self, "center", _vec3(self.center, "center"))
        object.__setattr__(self, "rpy", _vec3(self.rpy, "rpy"))

    def parameters(self) -> dict[str, Any]:
        return {"shape": self.shape, "radius": self.radius, "length": self.length, **self._pose()}


@SHAPES.register("capsule")
@dataclass(frozen=True)
class Capsule(_Rounded, _Round):
    """The points within ``radius`` [m] of a segment of ``length`` [m] on the local z axis."""

    shape: ClassVar[str] = "capsule"

    @property
    def outer_radius(self) -> float:
        return self.radius + 0.5 * self.length

    def _core_local(self, L: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        h = 0.5 * self.length
        W = L.copy()
        W[:, 2] -= np.clip(L[:, 2], -h, h)
        e = np.linalg.norm(W, axis=1)
        side = np.zeros_like(L)
        side[:, 0] = 1.0
        return e, _unit_or(W, e, side)

    def _local_surface(self, resolution: int) -> tuple[np.ndarray, np.ndarray]:
        h, r = 0.5 * self.length, self.radius
        v = np.linspace(0.0, 0.5 * np.pi, max(resolution // 4, 2))
        low = np.column_stack([r * np.sin(v), -h - r * np.cos(v)])
        high = np.column_stack([r * np.cos(v), h + r * np.sin(v)])
        return _round_surface(np.vstack([low, high]), resolution)


@SHAPES.register("cylinder")
@dataclass(frozen=True)
class Cylinder(_Round):
    """``x² + y² <= radius²``, ``|z| <= length/2`` in the local frame [m]."""

    shape: ClassVar[str] = "cylinder"

    @property
    def inner_radius(self) -> float:
        return min(self.radius, 0.5 * self.length)

    @property
    def outer_radius(self) -> float:
        return math.hypot(self.radius, 0.5 * self.length)

    def _core_local(self, L: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        h, r = 0.5 * self.length, self.radius
        rho = np.hypot(L[:, 0], L[:, 1])
        radial = np.zeros_like(L)
        ok = rho > 1e-300
        radial[ok, 0] = L[ok, 0] / rho[ok]
        radial[ok, 1] = L[ok, 1] / rho[ok]
        radial[~ok, 0] = 1.0
        axial = np.zeros_like(L)
        axial[:, 2] = np.where(L[:, 2] < 0.0, -1.0, 1.0)
        dr, dz = rho - r, np.abs(L[:, 2]) - h
        a, b = np.maximum(dr, 0.0), np.maximum(dz, 0.0)
        no = np.hypot(a, b)
        inside = no <= 0.0
        e = np.where(inside, np.maximum(dr, dz), no)
        U_out = (a / np.where(inside, 1.0, no))[:, None] * radial + (b / np.where(inside, 1.0, no))[
            :, None
        ] * axial
        U_in = np.where((dr >= dz)[:, None], radial, axial)
        return e, np.where(inside[:, None], U_in, U_out)

    def _local_surface(self, resolution: int) -> tuple[np.ndarray, np.ndarray]:
        h, r = 0.5 * self.length, self.radius
        prof = np.array([[0.0, -h], [r, -h], [r, h], [0.0, h]])
        return _round_surface(prof, resolution)


@SHAPES.register("mesh")
@dataclass(frozen=True)
class Mesh(Obstacle):
    """The convex hull of a mesh file's vertices (STL, OBJ, DAE; read by coal's assimp
    loader) scaled by ``scale`` (a number or 3 numbers), placed at ``center``/``rpy``.
    The file's origin is the obstacle's frame. Non-convex meshes are replaced by their
    convex hull (module docstring)."""

    shape: ClassVar[str] = "mesh"
    path: str
    scale: Any = 1.0
    center: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    name: str = ""
    _hull: tuple = field(default=(), init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        s = self.scale
        if isinstance(s, int | float) and not isinstance(s, bool):
            s = (s, s, s)
        s = _vec3(s, "scale")
        if min(s) <= 0.0:
            raise InputError("scale", "a scale > 0 (one number or 3)", self.scale)
        object.__setattr__(self, "scale", s)
        object.__setattr__(self, "center", _vec3(self.center, "center"))
        object.__setattr__(self, "rpy", _vec3(self.rpy, "rpy"))
        object.__setattr__(self, "path", str(self.path))
        object.__setattr__(self, "_hull", convex_hull_of_file(self.path, s))

    @property
    def hull(self) -> tuple[np.ndarray, np.ndarray]:
        """Hull vertices ``(h, 3)`` [m] (local frame, scaled) and triangles ``(f, 3)``."""
        return self._hull

    @property
    def inner_radius(self) -> float:
        V, F = self._hull
        a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
        nrm = np.cross(b - a, c - a)
        nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
        # the origin's depth inside the hull (0 if the origin lies outside it)
        return max(0.0, float(np.min(-np.einsum("ij,ij->i", nrm, a))))

    @property
    def outer_radius(self) -> float:
        return float(np.linalg.norm(self._hull[0], axis=1).max())

    def _core_local(self, L: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        import coal

        g = coal_geometry(self)
        reqs = coal_requests()
        point = coal.Sphere(1e-12)
        e = np.empty(L.shape[0])
        U = np.empty_like(L)
        I3 = np.eye(3)
        T = coal.Transform3s()
        for i, x in enumerate(L):
            d, res = coal_distance(point, coal.Transform3s(I3, x), g, T, reqs)
            e[i] = d + 1e-12
            U[i] = -np.asarray(res.normal)  # coal's normal points from the point to the hull
        return e, U

    def parameters(self) -> dict[str, Any]:
        V, F = self._hull
        return {
            "shape": "mesh",
            "path": self.path,
            "scale": list(self.scale),
            **self._pose(),
            "vertices": V.tolist(),
            "faces": F.tolist(),
        }

    def _local_surface(self, resolution: int) -> tuple[np.ndarray, np.ndarray]:
        return self._hull


#: coal's GJK stops when the distance is known to this relative accuracy. Measured on
#: WAM4 cylinders against boxes, capsules and cylinders: coal's default (1e-6) leaves ~1e-4 m
#: distance errors on curved shapes (python-fcl 0.7, whose tolerance cannot be set, up to
#: 3e-4 m); at 1e-11 the distance matches the closed forms to ~1e-15 m and the witness points
#: give joint gradients within ~2e-6 of finite differences (tests/test_robot_obstacles.py).
#: Not tighter: at 1e-13 coal 3.0.3's GJK returned a distance 0.0136 m for a true 0.0315 m
#: (a cylinder–box pair, a 1e-16 change of the pose flipping it), a known failure mode of
#: GJK tolerances near rounding.
COAL_GJK_TOLERANCE = 1e-11
COAL_GJK_MAX_ITERATIONS = 1000
#: EPA (penetration depth) tolerances: tight first; curved pairs where EPA fails (coal then
#: returns -DBL_MAX) are retried with the loose one.
COAL_EPA_TOLERANCES = (1e-8, 1e-5)


def coal_requests() -> tuple[Any, ...]:
    """coal distance requests: one per EPA tolerance of ``COAL_EPA_TOLERANCES``."""
    import coal

    out = []
    for tol in COAL_EPA_TOLERANCES:
        r = coal.DistanceRequest()
        r.gjk_tolerance = COAL_GJK_TOLERANCE
        r.gjk_max_iterations = COAL_GJK_MAX_ITERATIONS
        r.epa_tolerance = tol
        r.epa_max_iterations = 128
        out.append(r)
    return tuple(out)


def coal_distance(g1: Any, T1: Any, g2: Any, T2: Any, requests: tuple[Any, ...]) -> tuple:
    """coal's signed distance [m] of two placed geometries and its ``DistanceResult``
    (nearest points, normal from body 1 to body 2); EPA failures retried (see above).

    Raises
    ------
    SolverError
        EPA failed at every tolerance.
    """
    import coal

    for req in requests:
        res = coal.DistanceResult()
        d = float(coal.distance(g1, T1, g2, T2, req, res))
        if abs(d) < 1e6:
            return d, res
    from wamopt.errors import SolverError

    raise SolverError("coal's EPA found no penetration depth for a pair in contact")


def convex_hull_of_file(path: str, scale: tuple[float, float, float]) -> tuple:
    """Hull vertices and triangles of a mesh file (``path``) scaled by ``scale`` (3,).

    Raises
    ------
    InputError
        ``path`` missing, unreadable, or without a 3-D hull (fewer than 4 points, flat).
    """
    import coal

    p = Path(path)
    if not p.is_file():
        raise InputError("path", "an existing STL/OBJ/DAE mesh file", str(path))
    try:
        bvh = coal.MeshLoader().load(str(p), np.asarray(scale, dtype=np.float64))
        V = np.asarray(bvh.vertices(), dtype=np.float64).reshape(-1, 3)
    except (ValueError, RuntimeError) as exc:
        first = str(exc).strip().splitlines()
        why = next((s for s in first if s.startswith("message:")), first[0] if first else "")
        raise InputError("path", "a readable STL/OBJ/DAE mesh file", str(path),
                         detail=why.replace("message: ", "")) from None  # fmt: skip
    try:
        return convex_hull(V)
    except Exception:  # scipy's QhullError: fewer than 4 points, or all in a plane
        raise InputError(
            "path", "a mesh with a 3-D convex hull (not flat)", str(path),
            detail=f"{V.shape[0]} vertices",
        ) from None  # fmt: skip


def coal_geometry(obstacle: Obstacle) -> Any:
    """The obstacle as a coal collision geometry in its own frame (convex hull for meshes)."""
    import coal

    if isinstance(obstacle, Sphere):
        return coal.Sphere(obstacle.radius)
    if isinstance(obstacle, Box):
        return coal.Box(*obstacle.size)
    if isinstance(obstacle, Capsule):
        return coal.Capsule(obstacle.radius, obstacle.length)
    if isinstance(obstacle, Cylinder):
        return coal.Cylinder(obstacle.radius, obstacle.length)
    if isinstance(obstacle, Mesh):
        return coal_convex(obstacle.hull[0])
    raise InputError(
        "obstacle", "a Sphere, Box, Capsule, Cylinder or Mesh", type(obstacle).__name__
    )


def coal_convex(vertices: np.ndarray) -> Any:
    """A coal convex body: the hull of ``vertices (k, 3)``."""
    import coal

    pts = coal.StdVec_Vec3s()
    for x in np.asarray(vertices, dtype=np.float64):
        pts.append(x)
    return coal.Convex.convexHull(pts, False, None)


def surface_from_parameters(
    params: dict[str, Any], resolution: int = 24
) -> tuple[np.ndarray, np.ndarray]:
    """The surface triangles of an obstacle given by its :meth:`Obstacle.parameters` (as
    ``result.json`` records them; no ``shape``: a ball): vertices ``(k, 3)`` [m] in the
    frame of ``center``/``rpy`` and triangles ``(f, 3)``. A mesh is drawn from its recorded
    hull, without its file."""
    shape = params.get("shape", "sphere")
    if shape == "mesh":
        V = np.asarray(params["vertices"], dtype=np.float64).reshape(-1, 3)
        F = np.asarray(params["faces"], dtype=np.int64).reshape(-1, 3)
        R = rpy_matrix(params.get("rpy", (0.0, 0.0, 0.0)))
        return V @ R.T + np.asarray(params["center"], dtype=np.float64), F
    keys = {"sphere": ("center", "radius", "name"), "box": ("size", "center", "rpy", "name"),
            "capsule": ("radius", "length", "center", "rpy", "name"),
            "cylinder": ("radius", "length", "center", "rpy", "name")}[shape]  # fmt: skip
    ob = SHAPES.get(shape)(**{k: params[k] for k in keys if k in params})
    return ob.surface(resolution)


def plot_obstacle(ax: Any, params: dict, *, alpha: float, resolution: int = 24) -> None:
    """Draw an obstacle as ``result.json`` records it (a ball: ``center``, ``radius``; other
    shapes: their ``shape`` and parameters, :meth:`wamopt.robot.Obstacle.parameters`) in
    translucent green with its true shape and pose: box faces, capsule and cylinder
    surfaces, mesh hull triangles."""
    from wamopt.plotting import plot_sphere

    if params.get("shape", "sphere") == "sphere":
        plot_sphere(ax, params["center"], params["radius"], alpha=alpha, resolution=resolution)
        return
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    V, F = surface_from_parameters(params, resolution)
    ax.add_collection3d(
        Poly3DCollection(V[F], facecolor="green", alpha=alpha, edgecolor=(0, 0.4, 0, 0.3), lw=0.3)
    )


def obstacle_points(params: dict) -> np.ndarray:
    """Points ``(k, 3)`` [m] whose bounding box is the obstacle's (for axis limits)."""
    from wamopt.plotting import sphere_box

    if params.get("shape", "sphere") == "sphere":
        return sphere_box(params["center"], params["radius"])
    return surface_from_parameters(params, 8)[0]
