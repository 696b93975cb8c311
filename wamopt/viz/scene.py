"""Build the meshcat scene and animation of a result.

Scene tree (every entry a named node that meshcat's controls can show or hide)::

    /meshcat/wamopt/robot_optimized     the robot (Pinocchio MeshcatVisualizer), animated
    /meshcat/wamopt/robot_initial       the robot on the demonstrated motion (hidden by default)
    /meshcat/wamopt/robot_start         on the collision-free start, if the result has it (hidden)
    /meshcat/wamopt/obstacles/<i>       translucent green obstacles (their true shapes)
    /meshcat/wamopt/path_demonstrated   the demonstrated end-effector path (line)
    /meshcat/wamopt/path_optimized      the optimised path (line)
    /meshcat/wamopt/path_start          the collision-free start path (line, hidden), if present
    /meshcat/wamopt/support_points      support samples of the multiresolution plan (points)
    /meshcat/wamopt/waypoints/<i>       fixed waypoints (small spheres, drawn over the robot)
    /meshcat/wamopt/floor               a floor grid at z = 0 (0.1 m cells)

The robots follow their joint trajectories in one meshcat animation clip whose key times are
the result's sample times [s], so meshcat's animation player (play, pause, scrub, speed)
replays the motion in real time. The page opens at the start of the motion (t = 0: every
robot at its first sample, the start waypoint in view) with the clip loaded but paused;
meshcat's Animations → play control (or ``SceneOptions(autoplay=True)``) starts it.
Comparing with the initial motion: show
``robot_initial`` (and hide ``robot_optimized``) in meshcat's controls, or build the scene
with ``SceneOptions(motion="initial")`` / ``"both"``; both robots run on the same clock.

World frame: z up, positions [m]; robots stand at the result's base pose.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import meshcat
import meshcat.geometry as g
import meshcat.transformations as tf
import numpy as np
import pinocchio as pin
from meshcat.animation import Animation
from pinocchio.visualize import MeshcatVisualizer
from pinocchio.visualize.meshcat_visualizer import applyScalingOnHomegeneousTransform

from wamopt.errors import InputError
from wamopt.viz.loader import ResultData
from wamopt.viz.robot import DisplayRobot

__all__ = ["NODES", "ROOT", "Colors", "Scene", "SceneOptions", "build_scene"]

#: Root node of everything wamopt draws (below meshcat's ``/meshcat``).
ROOT = "wamopt"

#: Scene node of each element, relative to the meshcat root.
NODES = {
    "robot_optimized": f"{ROOT}/robot_optimized",
    "robot_initial": f"{ROOT}/robot_initial",
    "robot_start": f"{ROOT}/robot_start",
    "obstacles": f"{ROOT}/obstacles",
    "path_demonstrated": f"{ROOT}/path_demonstrated",
    "path_optimized": f"{ROOT}/path_optimized",
    "path_start": f"{ROOT}/path_start",
    "support_points": f"{ROOT}/support_points",
    "waypoints": f"{ROOT}/waypoints",
}

RGBA = tuple[float, float, float, float]
Motion = Literal["optimized", "initial", "both"]


@dataclass(frozen=True)
class Colors:
    """RGBA colours (components in [0, 1]; alpha < 1 is translucent)."""

    robot_optimized: RGBA = (1.0, 0.55, 0.1, 1.0)  # orange
    robot_initial: RGBA = (0.3, 0.45, 1.0, 0.55)  # translucent blue
    robot_start: RGBA = (0.6, 0.6, 0.6, 0.55)  # translucent grey
    obstacle: RGBA = (0.1, 0.85, 0.2, 0.45)  # translucent green
    path_demonstrated: RGBA = (0.1, 0.3, 1.0, 1.0)  # blue
    path_optimized: RGBA = (0.85, 0.1, 0.85, 1.0)  # magenta
    path_start: RGBA = (0.45, 0.45, 0.45, 1.0)  # grey
    support_points: RGBA = (1.0, 0.85, 0.0, 1.0)  # yellow
    waypoints: RGBA = (0.9, 0.05, 0.05, 1.0)  # red


@dataclass(frozen=True)
class SceneOptions:
    """How a result is drawn.

    Attributes
    ----------
    motion : {"optimized", "initial", "both"}
        Which robot(s) are visible at first (the others are loaded, hidden, on the same clock);
        by default both, the demonstrated one translucent.
    colors : Colors
        Element colours.
    urdf_colors : bool
        Draw the robots with the URDF's own material colours instead of ``colors``.
    fps : float
        Maximum animation key rate [1/s]; samples closer in time than ``1/fps`` are thinned
        (meshcat interpolates between keys). Also meshcat's clip frame rate.
    autoplay : bool
        Start the animation when the page loads. Default ``False``: the page opens at
        t = 0 (the robots at the first sample) and the clip waits for meshcat's play
        control; a clip that has played stops at its last frame, where the arm may hide the
        end waypoint.
    repetitions : int
        How often the animation plays once started (meshcat's player can replay it any
        time).
    line_width : float
        Width [px] of paths drawn as lines (``path_radius = 0``; WebGL may clamp it to 1).
    path_radius : float
        Paths are drawn as tubes of this radius [m]; ``0`` draws 1-px lines.
    support_size : float
        Support point size [m].
    waypoint_radius : float
        Radius of the waypoint markers [m].
    camera_direction : tuple of float
        Direction from the scene centre to the camera (world frame, need not be unit).
    camera_distance : float
        Camera distance from the scene centre, in units of the scene's bounding radius.
    still_time : float or None
        If set, the robots are posed at the sample nearest to this time [s] after the first
        and the animation is loaded paused (for screenshots); ``autoplay`` is ignored.
    collisions : bool
        Also load the collision geometry (hidden; show ``<robot>/collisions`` in the
        controls). Mesh-based arms load faster and give smaller pages without it.
    background : pair of RGB triples or None
        Top and bottom colour of the background gradient (``None``: meshcat's default).
    """

    motion: Motion = "both"
    colors: Colors = field(default_factory=Colors)
    urdf_colors: bool = False
    fps: float = 30.0
    autoplay: bool = False
    repetitions: int = 1
    line_width: float = 3.0
    path_radius: float = 0.004
    support_size: float = 0.03
    waypoint_radius: float = 0.02
    camera_direction: tuple[float, float, float] = (1.5, -1.0, 0.9)
    camera_distance: float = 1.4
    still_time: float | None = None
    collisions: bool = True
    background: tuple[tuple[float, float, float], tuple[float, float, float]] | None = (
        (0.97, 0.97, 0.98),
        (0.72, 0.75, 0.8),
    )

    def __post_init__(self) -> None:
        if self.motion not in ("optimized", "initial", "both"):
            raise InputError("motion", "'optimized', 'initial' or 'both'", self.motion)
        if not (np.isfinite(self.fps) and self.fps > 0):
            raise InputError("fps", "a positive frame rate [1/s]", self.fps)
        if self.still_time is not None and not np.isfinite(self.still_time):
            raise InputError("still_time", "a finite time [s]", self.still_time)
        if not (np.isfinite(self.camera_distance) and self.camera_distance > 0):
            raise InputError("camera_distance", "a positive factor", self.camera_distance)
        if self.repetitions < 1:
            raise InputError("repetitions", "at least 1", self.repetitions)


@dataclass(frozen=True)
class Scene:
    """What :func:`build_scene` drew: node names, the animation's key times [s] and the
    camera target/position (world frame [m])."""

    nodes: dict[str, str]
    key_times: np.ndarray
    duration: float
    camera_target: np.ndarray
    camera_position: np.ndarray
    visualizers: dict[str, MeshcatVisualizer]


def build_scene(
    vis: meshcat.Visualizer,
    data: ResultData,
    robot: DisplayRobot,
    options: SceneOptions | None = None,
) -> Scene:
    """Draw ``data`` into ``vis`` (replacing a previous wamopt scene), the robots posed at the
    first sample (at ``still_time`` if set), and load the animation (playing if
    ``options.autoplay``).

    Parameters
    ----------
    vis : meshcat.Visualizer
        Connected to a running meshcat server.
    data : ResultData
        A validated result (:func:`wamopt.viz.load_result`).
    robot : DisplayRobot
        The result's robot (:func:`wamopt.viz.robot.display_robot`).
    options : SceneOptions, optional
    """
    o = options or SceneOptions()
    vis[ROOT].delete()
    k0 = 0
    if o.still_time is not None:
        k0 = int(np.argmin(np.abs(data.times - data.times[0] - o.still_time)))
    motions, vizs = _draw_robots(vis, data, robot, o, k0)
    nodes = {key: NODES[key] for key in vizs}
    nodes.update(_draw_obstacles(vis, data, o.colors))
    nodes.update(_draw_paths(vis, data, o))
    nodes.update(_draw_markers(vis, data, o))

    keys = _key_indices(data.times, o.fps)
    t0 = float(data.times[0])
    R = _load_animation(vis, data, o, keys, motions, vizs)
    target, position = _camera(vis, data, o, R)
    return Scene(
        nodes=nodes,
        key_times=data.times[keys] - t0,
        duration=float(data.times[-1] - t0),
        camera_target=target,
        camera_position=position,
        visualizers=vizs,
    )


def _draw_robots(
    vis: meshcat.Visualizer, data: ResultData, robot: DisplayRobot, o: SceneOptions, k0: int
) -> tuple[dict[str, tuple[np.ndarray, RGBA]], dict[str, MeshcatVisualizer]]:
    """One robot per motion (optimised, initial, the collision-free start if recorded),
    posed at sample ``k0``; returns the motions (joint trajectory ``(n, dof)``, colour) and
    their visualizers, by node key."""
    c = o.colors
    motions = {"robot_optimized": (data.q_optimized, c.robot_optimized)}
    motions["robot_initial"] = (data.q_initial, c.robot_initial)
    if data.q_start is not None:
        motions["robot_start"] = (data.q_start, c.robot_start)
    visible = {
        "robot_optimized": o.motion in ("optimized", "both"),
        "robot_initial": o.motion in ("initial", "both"),
        "robot_start": False,
    }
    vizs: dict[str, MeshcatVisualizer] = {}
    for key, (Q, color) in motions.items():
        rgba = None if (o.urdf_colors and key == "robot_optimized") else list(color)
        visual = robot.visual_model.copy()
        if rgba is not None:
            # meshcat draws DAE files with their own materials whatever colour is asked for:
            # drop the file reference of unscaled meshes so that Pinocchio sends the loaded
            # triangle mesh, which takes the colour (and translucency).
            for obj in visual.geometryObjects:
                obj.overrideMaterial = True
                if obj.meshPath.lower().endswith(".dae") and np.allclose(obj.meshScale, 1.0):
                    obj.meshPath = ""
        collision = robot.robot.collision_model if o.collisions else pin.GeometryModel()
        v = MeshcatVisualizer(robot.robot.model, collision, visual)
        v.initViewer(viewer=vis)
        v.loadViewerModel(
            rootNodeName=NODES[key], visual_color=rgba, collision_color=[0.7, 0.7, 0.7, 0.5]
        )
        vis[NODES[key]].set_transform(data.base)
        for name, T in _placements(v, Q[k0]):
            vis[name].set_transform(T)
        vis[NODES[key]].set_property("visible", visible[key])
        vizs[key] = v
    return motions, vizs


def _draw_obstacles(vis: meshcat.Visualizer, data: ResultData, c: Colors) -> dict[str, str]:
    """The obstacles: a ball as a sphere, any other shape as its surface triangles."""
    for i, ob in enumerate(data.obstacles):
        node = vis[f"{NODES['obstacles']}/obstacle_{i}"]
        if ob.vertices is None:  # a ball
            node.set_object(g.Sphere(ob.radius), _mesh_material(c.obstacle))
            node.set_transform(tf.translation_matrix(ob.center))
        else:  # its true shape and pose: the surface triangles, in the world
            mesh = g.TriangularMeshGeometry(ob.vertices, ob.faces)
            node.set_object(mesh, _mesh_material(c.obstacle))
    return {"obstacles": NODES["obstacles"]}


def _draw_paths(vis: meshcat.Visualizer, data: ResultData, o: SceneOptions) -> dict[str, str]:
    """The demonstrated, optimised and (hidden) start paths: tubes, or lines for
    ``path_radius = 0``."""
    c = o.colors
    lines = {
        "path_demonstrated": (data.path_initial, c.path_demonstrated, True),
        "path_optimized": (data.path_optimized, c.path_optimized, True),
    }
    if data.path_start is not None:
        lines["path_start"] = (data.path_start, c.path_start, False)
    for key, (P, color, shown) in lines.items():
        if o.path_radius > 0 and P.shape[0] >= 2:
            V, F = _tube(P, o.path_radius)
            vis[NODES[key]].set_object(g.TriangularMeshGeometry(V, F), _mesh_material(color))
        else:
            vis[NODES[key]].set_object(
                g.Line(
                    g.PointsGeometry(np.ascontiguousarray(P.T, dtype=np.float32)),
                    g.LineBasicMaterial(color=_hex(color), linewidth=o.line_width),
                )
            )
        vis[NODES[key]].set_property("visible", shown)
    return {key: NODES[key] for key in lines}


def _draw_markers(vis: meshcat.Visualizer, data: ResultData, o: SceneOptions) -> dict[str, str]:
    """The support points (as points) and fixed waypoints (as spheres drawn on top) on the
    optimised path."""
    c = o.colors
    nodes = {}
    S = data.path_optimized[data.support_indices]
    if S.shape[0]:
        pts = np.ascontiguousarray(S.T, dtype=np.float32)
        cols = np.repeat(np.array(c.support_points[:3], dtype=np.float32)[:, None], S.shape[0], 1)
        vis[NODES["support_points"]].set_object(
            g.Points(
                g.PointsGeometry(pts, cols),
                g.PointsMaterial(size=o.support_size, color=_hex(c.support_points)),
            )
        )
        nodes["support_points"] = NODES["support_points"]
    for j, k in enumerate(data.waypoint_indices):
        node = vis[f"{NODES['waypoints']}/waypoint_{j}"]
        node.set_object(g.Sphere(o.waypoint_radius), _mesh_material(c.waypoints, on_top=True))
        node.set_transform(tf.translation_matrix(data.path_optimized[k]))
    if data.waypoint_indices.size:
        nodes["waypoints"] = NODES["waypoints"]
    return nodes


def _load_animation(
    vis: meshcat.Visualizer,
    data: ResultData,
    o: SceneOptions,
    keys: np.ndarray,
    motions: dict[str, tuple[np.ndarray, RGBA]],
    vizs: dict[str, MeshcatVisualizer],
) -> np.ndarray:
    """Load the robots' animation at the key samples ``keys``; returns the geometry origins
    along the motions, ``array, shape (k, 3)`` [m], world frame (for the camera)."""
    t0 = float(data.times[0])
    anim = Animation(default_framerate=o.fps)
    robot_points = []
    for k in keys:
        frame = anim.at_frame(vis, (float(data.times[k]) - t0) * o.fps)
        for key, v in vizs.items():
            for name, T in _placements(v, motions[key][0][k]):
                frame[name].set_transform(T)
                robot_points.append(T[:3, 3])
    if keys.size > 1:
        # meshcat's player resets a clip it loads without playing it, which leaves the
        # robots at the static poses set above (the first sample, or the still time)
        vis.set_animation(anim, play=o.autoplay and o.still_time is None, repetitions=o.repetitions)
    return np.asarray(robot_points).reshape(-1, 3) @ data.base[:3, :3].T + data.base[:3, 3]


def set_motion(vis: meshcat.Visualizer, motion: Motion) -> None:
    """Show the optimised motion, the initial one, or both, in a live viewer."""
    SceneOptions(motion=motion)  # validates
    vis[NODES["robot_optimized"]].set_property("visible", motion in ("optimized", "both"))
    vis[NODES["robot_initial"]].set_property("visible", motion in ("initial", "both"))


def _placements(v: MeshcatVisualizer, q: np.ndarray) -> list[tuple[str, np.ndarray]]:
    """Node name and 4×4 pose (in the robot's base frame) of every visual and collision
    geometry of ``v``'s robot at configuration ``q``."""
    pin.forwardKinematics(v.model, v.data, np.asarray(q, dtype=np.float64))
    out = []
    for gtype, gm, gd in (
        (pin.GeometryType.VISUAL, v.visual_model, v.visual_data),
        (pin.GeometryType.COLLISION, v.collision_model, v.collision_data),
    ):
        pin.updateGeometryPlacements(v.model, v.data, gm, gd)
        for i, obj in enumerate(gm.geometryObjects):
            T = applyScalingOnHomegeneousTransform(gd.oMg[i].homogeneous, obj.meshScale)
            out.append((v.getViewerNodeName(obj, gtype), T))
    return out


def _tube(P: np.ndarray, radius: float, sides: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """A tube mesh around the polyline ``P (n, 3)`` [m]: vertices ``(n·sides, 3)`` and
    triangles ``(2·(n−1)·sides, 3)``; ring frames by parallel transport (no twist)."""
    P = np.asarray(P, dtype=np.float64)
    keep = np.r_[True, np.linalg.norm(np.diff(P, axis=0), axis=1) > 1e-9]
    P = P[keep]
    if P.shape[0] < 2:
        P = np.vstack([P[:1], P[:1] + np.array([0.0, 0.0, 1e-6])])
    T = np.gradient(P, axis=0)
    T /= np.linalg.norm(T, axis=1, keepdims=True)
    ref = np.array([0.0, 0.0, 1.0]) if abs(T[0, 2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = np.cross(T[0], ref)
    u /= np.linalg.norm(u)
    U = np.empty_like(P)
    for i in range(P.shape[0]):
        u = u - T[i] * (u @ T[i])
        u /= np.linalg.norm(u)
        U[i] = u
    W = np.cross(T, U)
    a = 2 * np.pi * np.arange(sides) / sides
    V = P[:, None, :] + radius * (
        np.cos(a)[None, :, None] * U[:, None, :] + np.sin(a)[None, :, None] * W[:, None, :]
    )
    n = P.shape[0]
    i = np.arange(n - 1)[:, None] * sides
    j = np.arange(sides)[None, :]
    j1 = (j + 1) % sides
    a0, a1, b0, b1 = i + j, i + j1, i + sides + j, i + sides + j1
    F = np.concatenate([np.stack([a0, b0, a1], -1), np.stack([a1, b0, b1], -1)], axis=1)
    return V.reshape(-1, 3).astype(np.float32), F.reshape(-1, 3).astype(np.uint32)


def _key_indices(times: np.ndarray, fps: float) -> np.ndarray:
    """Samples used as animation keys: the first, then each one at least ``1/fps`` s after
    the previous key, and the last."""
    keep = [0]
    for k in range(1, times.shape[0]):
        if times[k] - times[keep[-1]] >= 1.0 / fps - 1e-12:
            keep.append(k)
    if keep[-1] != times.shape[0] - 1 and times[-1] > times[keep[-1]]:
        keep.append(times.shape[0] - 1)
    return np.array(keep, dtype=np.int64)


def _camera(
    vis: meshcat.Visualizer, data: ResultData, o: SceneOptions, robot_points: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Aim meshcat's default camera at the scene: paths, obstacles, robot base and the robot
    geometry origins ``robot_points (m, 3)`` [m] along the motions."""
    pts = [data.path_initial, data.path_optimized, data.base[:3, 3][None], robot_points]
    for ob in data.obstacles:
        if ob.vertices is None:
            pts.append(ob.center[None] + ob.radius * np.vstack([np.eye(3), -np.eye(3)]))
        else:
            pts.append(ob.vertices)
    P = np.vstack(pts)
    lo, hi = P.min(axis=0), P.max(axis=0)
    lo[2] = min(lo[2], float(data.base[2, 3]))
    target = 0.5 * (lo + hi)
    radius = max(0.5 * float(np.linalg.norm(hi - lo)), 0.3)
    d = np.asarray(o.camera_direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    offset = o.camera_distance * radius * d
    # meshcat 0.3's orbit controls always look at the world origin; so the scene is shifted
    # by -target (content, grid and axes alike) and the camera placed at +offset from it.
    shift = tf.translation_matrix(-target)
    vis["/meshcat"].set_transform(shift)
    vis["/Axes"].set_transform(shift)
    # meshcat's own grid cannot be moved without losing its orientation: draw a floor grid
    # (z = 0, 0.1 m cells) inside the shifted content instead.
    vis["/Grid"].set_property("visible", False)
    half = max(1.0, float(np.ceil(np.abs(np.r_[lo[:2], hi[:2]]).max() + 0.3)))
    ticks = np.arange(-half, half + 1e-9, 0.1)
    segs = []
    for t in ticks:
        segs += [(t, -half, 0.0), (t, half, 0.0), (-half, t, 0.0), (half, t, 0.0)]
    vis[f"{ROOT}/floor"].set_object(
        g.LineSegments(
            g.PointsGeometry(np.ascontiguousarray(np.array(segs).T, dtype=np.float32)),
            g.LineBasicMaterial(color=0x9A9FA8, opacity=0.6),
        )
    )
    # meshcat's camera node is y-up: (x, y, z)_world -> (x, z, -y)
    vis["/Cameras/default/rotated/<object>"].set_property(
        "position", [float(offset[0]), float(offset[2]), float(-offset[1])]
    )
    if o.background is not None:
        vis["/Background"].set_property("top_color", list(o.background[0]))
        vis["/Background"].set_property("bottom_color", list(o.background[1]))
    return target, target + offset


def _hex(color: RGBA) -> int:
    r, gr, b = (round(255 * min(max(x, 0.0), 1.0)) for x in color[:3])
    return (r << 16) | (gr << 8) | b


def _mesh_material(color: RGBA, *, on_top: bool = False) -> Any:
    """A shaded material; ``on_top`` draws it over everything (no depth test, in the
    transparent pass after the opaque robot) — for the waypoint markers, which the robot's
    tool covers at the two ends of the motion."""
    if on_top:
        return g.MeshLambertMaterial(
            color=_hex(color), opacity=float(color[3]), transparent=True, depthTest=False
        )
    return g.MeshLambertMaterial(
        color=_hex(color), opacity=float(color[3]), transparent=bool(color[3] < 1.0)
    )
