"""``[[obstacles]]`` tables of a scenario: shape, size, pose and name, validated in one place.

Each table is one obstacle in the world frame::

    [[obstacles]]
    shape = "box"                 # "sphere" (default), "box", "capsule", "cylinder", "mesh"
    size = [0.8, 1.2, 0.04]       # box: edge lengths [m]
    center = [0.55, 0.0, 0.3]     # every shape: centre [m] (required)
    rpy = [0.0, 0.0, 0.0]         # every shape: roll, pitch, yaw [rad] (URDF convention)
    name = "table"                # optional

Keys per shape: ``sphere`` ``radius`` (default 0.05 m); ``box`` ``size``; ``capsule`` and
``cylinder`` ``radius``, ``length`` (along the local z axis); ``mesh`` ``path`` (an STL, OBJ
or DAE file, relative to the scenario file) and ``scale`` (a number or 3, default 1) — a
mesh is replaced by its convex hull (see :mod:`wamopt.robot.obstacles`). Errors are
:class:`~wamopt.errors.InputError` naming the key, e.g. ``obstacles[1].size``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from wamopt._validate import as_choice, as_float, as_number_list, as_str
from wamopt.errors import InputError, UnknownNameError

if TYPE_CHECKING:
    from wamopt.robot.obstacles import Obstacle

__all__ = ["SHAPE_KEYS", "ObstacleConfig", "describe_obstacles", "parse_obstacles"]

#: The keys of each shape (with their documentation), beside the common ones; the shapes
#: are those of :data:`wamopt.robot.obstacles.SHAPES` (a test checks it).
SHAPE_KEYS: dict[str, dict[str, str]] = {
    "sphere": {"radius": "radius [m]"},
    "box": {"size": "edge lengths [x, y, z] [m] (required)"},
    "capsule": {"radius": "radius [m] (required)", "length": "axis length [m] (required)"},
    "cylinder": {"radius": "radius [m] (required)", "length": "axis length [m] (required)"},
    "mesh": {
        "path": "STL/OBJ/DAE file relative to the scenario (required; its convex hull is used)",
        "scale": "scale factor: a number or [sx, sy, sz]",
    },
}
#: Keys every obstacle takes.
COMMON_KEYS = {
    "shape": "one of " + ", ".join(f'"{s}"' for s in SHAPE_KEYS),
    "center": "centre [m] in the world frame (required)",
    "rpy": "roll, pitch, yaw [rad] of the obstacle's frame (URDF convention)",
    "name": "optional label",
}
#: A ball's radius when the table gives none [m] (the layout before other shapes existed).
DEFAULT_RADIUS = 0.05
_MAX_SIZE = 100.0  # [m]: any obstacle dimension


@dataclass(frozen=True)
class ObstacleConfig:
    """One validated ``[[obstacles]]`` table; ``obstacle`` is the robot-layer object in the
    world frame (:mod:`wamopt.robot.obstacles`). Keys the shape does not take are ``None``."""

    shape: str = "sphere"
    center: tuple = (0.0, 0.0, 0.0)
    rpy: tuple = (0.0, 0.0, 0.0)
    name: str = ""
    radius: float | None = None
    size: tuple | None = None
    length: float | None = None
    path: str | None = None
    scale: Any = None
    obstacle: Obstacle | None = field(default=None, compare=False, repr=False)


def _size(key: str, value: Any) -> float:
    return as_float(value, key, lo=1e-6, hi=_MAX_SIZE, unit="m")


def _one(table: Any, prefix: str, base_dir: Path, bound: float) -> ObstacleConfig:
    # lazy: reading a scenario file should not load the robot libraries
    from wamopt.robot.obstacles import SHAPES

    if not isinstance(table, dict):
        raise InputError(prefix.rstrip("."), "a table", table)
    shape = as_choice(table.get("shape", "sphere"), f"{prefix}shape", SHAPE_KEYS)
    valid = [*COMMON_KEYS, *SHAPE_KEYS[shape]]
    for key in table:
        if key not in valid:  # e.g. a box's size given to a sphere
            raise UnknownNameError(prefix + key, key, valid, kind=f"key for a {shape}",
                                   prefix=prefix)  # fmt: skip
    if "center" not in table:
        raise InputError(f"{prefix}center", "a centre [x, y, z]", detail="missing")
    center = as_number_list(table["center"], f"{prefix}center", length=3, bound=bound)
    rpy = as_number_list(table.get("rpy", [0.0, 0.0, 0.0]), f"{prefix}rpy", length=3)
    name = as_str(table.get("name", ""), f"{prefix}name")
    kw: dict[str, Any] = {}
    for key in SHAPE_KEYS[shape]:
        if key not in table:
            if shape == "sphere":
                kw["radius"] = DEFAULT_RADIUS
            elif key != "scale":
                raise InputError(prefix + key, SHAPE_KEYS[shape][key], detail="missing")
            continue
        v = table[key]
        if key in ("radius", "length"):
            kw[key] = _size(prefix + key, v)
        elif key == "size":
            kw[key] = as_number_list(v, prefix + key, length=3)
            for edge in kw[key]:
                _size(prefix + key, edge)
        elif key == "path":
            p = Path(as_str(v, prefix + key, nonempty=True))
            kw[key] = str(p if p.is_absolute() else Path(base_dir) / p)
        else:  # scale
            kw[key] = v
    args = {"center": center, "name": name, **kw}
    if shape != "sphere":
        args["rpy"] = rpy
    try:
        obstacle = SHAPES.get(shape)(**args)
    except InputError as exc:
        raise exc.with_argument(prefix + exc.argument) from None
    stored = {k: getattr(obstacle, k) for k in kw}  # normalised (scale as 3 numbers)
    return ObstacleConfig(shape=shape, center=center, rpy=rpy, name=name, obstacle=obstacle,
                          **stored)  # fmt: skip


def parse_obstacles(
    raw: Any, base_dir: Path | None = None, max_coordinate: float = 1e3
) -> tuple[ObstacleConfig, ...]:
    """Validate the scenario's ``obstacles`` array (decoded TOML); mesh paths are resolved
    against ``base_dir`` (the scenario's folder; default the working directory), centre
    coordinates must lie in ``[-max_coordinate, max_coordinate]`` [m].

    Raises
    ------
    InputError
        Naming the key: not an array of tables, unknown shape (listing the valid ones), a
        key the shape does not take, a missing or non-positive size, a missing or
        unreadable mesh.
    """
    if not isinstance(raw, list):
        raise InputError("obstacles", "an array of tables [[obstacles]]", raw)
    base = Path.cwd() if base_dir is None else Path(base_dir)
    return tuple(_one(t, f"obstacles[{i}].", base, max_coordinate) for i, t in enumerate(raw))


def describe_obstacles() -> list[str]:
    """The ``[[obstacles]]`` block of :func:`wamopt.scenario.describe`: a default ball, the
    other shapes' keys commented."""
    lines = [
        "[[obstacles]]",
        f"{'shape = ' + chr(34) + 'sphere' + chr(34):<34} # {COMMON_KEYS['shape']}",
    ]
    lines.append(f"{'# center = ...':<34} # {COMMON_KEYS['center']}")
    lines.append(f"{'rpy = [0.0, 0.0, 0.0]':<34} # {COMMON_KEYS['rpy']}")
    lines.append(f"{'# name = ...':<34} # {COMMON_KEYS['name']}")
    lines.append(f"{'radius = ' + repr(DEFAULT_RADIUS):<34} # sphere: radius [m]")
    for shape, keys in SHAPE_KEYS.items():
        if shape == "sphere":
            continue
        for key, doc in keys.items():
            lines.append(f"{'# ' + key + ' = ...':<34} # {shape}: {doc}")
    return lines
