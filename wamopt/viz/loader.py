"""Load and validate a result directory (``result.json`` written by ``wamopt run``).

The viewer reads only what it draws, but it checks every field it reads: a missing key, a
wrong shape or a non-finite number raises :class:`ResultFormatError` (an
:class:`~wamopt.errors.InputError`) naming the file and the key, never a ``KeyError`` or an
``IndexError`` from deep inside the scene code.

Units: positions [m], times [s], joint positions [rad] or [m]; all paths and obstacles are
in the world frame, joint trajectories drive a robot standing at ``base_position`` /
``base_rpy`` (roll-pitch-yaw [rad], ``R = Rz(yaw) Ry(pitch) Rx(roll)``).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from wamopt._validate import as_array, as_float, as_str, json_summary
from wamopt.errors import InputError, ResultFormatError
from wamopt.so3 import rpy_matrix

__all__ = [
    "RESULT_FILE",
    "SUPPORTED_FORMATS",
    "ObstacleData",
    "ResultData",
    "ResultFormatError",
    "load_result",
    "parse_result",
]

#: Name of the result document inside a result directory.
RESULT_FILE = "result.json"

#: Values of the optional ``format`` key this viewer reads (absent = the current format).
SUPPORTED_FORMATS = ("wamopt-result/1",)


@dataclass(frozen=True)
class ObstacleData:
    """An obstacle in the world: ``center (3,)`` [m] and, for a ball (``shape = "sphere"``),
    its ``radius`` [m]; for the other shapes (box, capsule, cylinder, mesh) ``radius`` is
    that of a ball about ``center`` enclosing it, and ``vertices (k, 3)`` [m] / ``faces (f,
    3)`` are its surface triangles in the world (``None`` for a ball). ``parameters``: the
    entry as ``result.json`` records it."""

    center: np.ndarray
    radius: float
    shape: str = "sphere"
    vertices: np.ndarray | None = None
    faces: np.ndarray | None = None
    parameters: dict | None = None


@dataclass(frozen=True)
class ResultData:
    """The validated contents of a ``result.json``.

    Attributes
    ----------
    source : Path
        The ``result.json`` file read.
    scenario : str
        Scenario name.
    robot : str or None
        Robot name as written by the runner (``"wam4"``, ``"panda"``, ...), if present.
    urdf : Path
        The robot's URDF file.
    ee_frame : str
        End-effector frame name.
    base : ndarray, shape (4, 4)
        World pose of the robot base (identity if the file has no ``base_*`` keys).
    times : ndarray, shape (n,)
        Sample times [s], non-decreasing.
    path_initial, path_optimized : ndarray, shape (n, 3)
        Demonstrated and optimised end-effector paths [m], world frame.
    q_initial, q_optimized : ndarray, shape (n, dof)
        Joint trajectories tracking those paths.
    support_indices, waypoint_indices : ndarray of int, shape (m,), (w,)
        Samples that are support points of the multiresolution plan / fixed waypoints.
    obstacles : tuple of ObstacleData
        Sphere obstacles.
    path_start, q_start : ndarray or None
        The collision-free start of the optimisation, if the file has it.
    metrics : dict
        Scalar summary numbers (``cost_initial``, ``cost_final``, ``min_distance``, ...)
        that are present, for the viewer's caption.
    """

    source: Path
    scenario: str
    robot: str | None
    urdf: Path
    ee_frame: str
    base: np.ndarray
    times: np.ndarray
    path_initial: np.ndarray
    path_optimized: np.ndarray
    q_initial: np.ndarray
    q_optimized: np.ndarray
    support_indices: np.ndarray
    waypoint_indices: np.ndarray
    obstacles: tuple[ObstacleData, ...]
    path_start: np.ndarray | None
    q_start: np.ndarray | None
    metrics: dict[str, Any]

    @property
    def n(self) -> int:
        """Number of path samples."""
        return int(self.times.shape[0])

    @property
    def dof(self) -> int:
        """Number of joints of the trajectories."""
        return int(self.q_optimized.shape[1])


_REQUIRED = (
    "scenario",
    "urdf",
    "ee_frame",
    "times",
    "path_initial",
    "path_optimized",
    "q_initial",
    "q_optimized",
    "support_indices",
    "waypoint_indices",
    "obstacles",
)

_METRICS = (
    "safety_margin",
    "cost_demonstrated",
    "cost_initial",
    "cost_final",
    "e_prime",
    "e_prime_limit",
    "min_distance",
    "collision_free",
    "tracking_error_max",
    "iterations",
)


def load_result(source: str | os.PathLike[str]) -> ResultData:
    """Read and validate a result directory (or a ``result.json`` file directly).

    Raises
    ------
    ResultFormatError
        The directory or file does not exist, is not JSON, or a key is missing or malformed.
    """
    path = Path(source)
    if path.is_dir():
        path = path / RESULT_FILE
        if not path.is_file():
            raise ResultFormatError(
                str(path.parent),
                f"a result directory containing {RESULT_FILE} (written by `wamopt run`)",
                detail=f"{RESULT_FILE} not found",
            )
    elif not path.exists():
        raise ResultFormatError(
            str(path), "an existing result directory or result.json file", detail="not found"
        )
    elif not path.is_file():
        raise ResultFormatError(str(path), "a result directory or a result.json file")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ResultFormatError(str(path), "a readable UTF-8 file", detail=str(exc)) from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ResultFormatError(str(path), "a JSON document", detail=str(exc)) from None
    return parse_result(doc, path)


_SHAPED = ("box", "capsule", "cylinder", "mesh")


def _shaped_obstacle(o: Any, key: str, err: Any, array: Any) -> ObstacleData:
    """A box, capsule, cylinder or mesh entry of ``obstacles`` (its surface triangles from
    :func:`wamopt.robot.obstacles.surface_from_parameters`)."""
    from wamopt.robot.obstacles import surface_from_parameters

    if not isinstance(o, dict) or o.get("shape") not in _SHAPED or "center" not in o:
        raise err(key, "an object with a shape (sphere, " + ", ".join(_SHAPED) + ") and a center",
                  json_summary(o))  # fmt: skip
    c = array(f"{key}.center", (3,), o["center"])
    try:
        V, F = surface_from_parameters(o)
    except (InputError, KeyError, TypeError, ValueError) as exc:
        raise err(
            key, f"the parameters of a {o['shape']}", json_summary(o), detail=str(exc)
        ) from None
    if o["shape"] == "mesh" and (F.size == 0 or F.min() < 0 or F.max() >= V.shape[0]):
        raise err(f"{key}.faces", "triangles indexing the vertices", json_summary(o["faces"]))
    radius = float(np.linalg.norm(V - c, axis=1).max())
    return ObstacleData(c, radius, o["shape"], V, F, dict(o))


class _Reader:
    """Reads keys of a parsed ``result.json`` (``doc``) from file ``src``: every error names
    the file, then the key, as a :class:`ResultFormatError`."""

    def __init__(self, doc: dict, src: Path) -> None:
        self.doc = doc
        self.src = src

    def where(self, key: str) -> str:
        return f"{self.src}: {key}"

    def err(self, key: str, expected: str, value: Any = None, detail: str | None = None):
        return ResultFormatError(self.where(key), expected, value, detail=detail)

    def string(self, key: str) -> str:
        return as_str(self.doc[key], self.where(key), nonempty=True, error=ResultFormatError)

    def array(self, key: str, shape: tuple[int | None, ...], value: Any = None) -> np.ndarray:
        v = self.doc[key] if value is None else value
        return as_array(v, self.where(key), shape, error=ResultFormatError)

    def indices(self, key: str, n: int) -> np.ndarray:
        """Sample indices in ``[0, n)``, ``array of int64, shape (m,)``."""
        v = self.doc[key]
        a = np.asarray(v)
        if a.size == 0:
            return np.zeros(0, dtype=np.int64)
        if a.ndim != 1 or not np.issubdtype(a.dtype, np.integer):
            raise self.err(key, "a list of sample indices (integers)", json_summary(v))
        bad = np.flatnonzero((a < 0) | (a >= n))
        if bad.size:
            raise self.err(key, f"indices in [0, {n - 1}]", int(a[bad[0]]))
        return a.astype(np.int64)


def _check_header(rd: _Reader) -> None:
    """The document's ``format`` (if any) is one this viewer reads and no key it needs is
    missing."""
    fmt = rd.doc.get("format")
    if fmt is not None and fmt not in SUPPORTED_FORMATS:
        raise rd.err(
            "format",
            " or ".join(repr(f) for f in SUPPORTED_FORMATS),
            fmt,
            detail="written by another wamopt version; re-run the scenario",
        )
    missing = [k for k in _REQUIRED if k not in rd.doc]
    if missing:
        raise rd.err(
            missing[0],
            "a result.json written by `wamopt run`",
            detail="missing key" + ("s " + ", ".join(missing) if len(missing) > 1 else ""),
        )


def _times(rd: _Reader) -> np.ndarray:
    """The sample times [s], ``array, shape (n,)``: at least one, non-decreasing."""
    times = rd.array("times", (None,))
    if times.shape[0] < 1:
        raise rd.err("times", "at least one sample", "[]")
    if np.any(np.diff(times) < 0):
        raise rd.err("times", "non-decreasing sample times [s]")
    return times


def _obstacles(rd: _Reader) -> tuple[ObstacleData, ...]:
    """The ``obstacles`` list: balls (``center``, ``radius`` [m]) and shaped obstacles."""
    obs_doc = rd.doc["obstacles"]
    if not isinstance(obs_doc, list):
        raise rd.err("obstacles", "a list of {center, radius} objects", json_summary(obs_doc))
    obstacles = []
    for i, o in enumerate(obs_doc):
        key = f"obstacles[{i}]"
        if isinstance(o, dict) and o.get("shape", "sphere") != "sphere":
            obstacles.append(_shaped_obstacle(o, key, rd.err, rd.array))
            continue
        if not isinstance(o, dict) or "center" not in o or "radius" not in o:
            raise rd.err(key, "an object with keys center and radius", json_summary(o))
        c = rd.array(f"{key}.center", (3,), o["center"])
        r = as_float(o["radius"], rd.where(f"{key}.radius"), lo=0.0, lo_open=True,
                     finite=True, unit="m", error=ResultFormatError)  # fmt: skip
        obstacles.append(ObstacleData(c, r))
    return tuple(obstacles)


def _base(rd: _Reader) -> np.ndarray:
    """World pose of the robot base, ``array, shape (4, 4)`` (identity without ``base_*``)."""
    base = np.eye(4)
    if "base_position" in rd.doc:
        base[:3, 3] = rd.array("base_position", (3,))
    if "base_rpy" in rd.doc:
        base[:3, :3] = rpy_matrix(rd.array("base_rpy", (3,)))
    return base


def parse_result(doc: Any, source: str | os.PathLike[str] = RESULT_FILE) -> ResultData:
    """Validate a parsed ``result.json`` document; ``source`` names it in error messages."""
    src = Path(source)
    if not isinstance(doc, dict):
        raise ResultFormatError(f"{src}: <document>", "a JSON object", type(doc).__name__)
    rd = _Reader(doc, src)
    _check_header(rd)
    scenario = rd.string("scenario")
    urdf = Path(rd.string("urdf"))
    ee_frame = rd.string("ee_frame")
    robot = doc.get("robot")
    if robot is not None:
        as_str(robot, rd.where("robot"), error=ResultFormatError)

    times = _times(rd)
    n = times.shape[0]
    path_initial = rd.array("path_initial", (n, 3))
    path_optimized = rd.array("path_optimized", (n, 3))
    q_optimized = rd.array("q_optimized", (n, None))
    dof = q_optimized.shape[1]
    if dof < 1:
        raise rd.err("q_optimized", "at least one joint column", f"shape {q_optimized.shape}")
    q_initial = rd.array("q_initial", (n, dof))
    support = rd.indices("support_indices", n)
    waypoints = rd.indices("waypoint_indices", n)
    obstacles = _obstacles(rd)
    base = _base(rd)

    path_start = q_start = None
    if "path_collision_free_start" in doc and "q_collision_free_start" in doc:
        path_start = rd.array("path_collision_free_start", (n, 3))
        q_start = rd.array("q_collision_free_start", (n, dof))

    metrics = {k: doc[k] for k in _METRICS if k in doc and _is_scalar(doc[k])}
    for a in (times, path_initial, path_optimized, q_initial, q_optimized, base, support):
        a.setflags(write=False)
    return ResultData(
        source=src,
        scenario=scenario,
        robot=robot,
        urdf=urdf,
        ee_frame=ee_frame,
        base=base,
        times=times,
        path_initial=path_initial,
        path_optimized=path_optimized,
        q_initial=q_initial,
        q_optimized=q_optimized,
        support_indices=support,
        waypoint_indices=waypoints,
        obstacles=obstacles,
        path_start=path_start,
        q_start=q_start,
        metrics=metrics,
    )


def _is_scalar(v: Any) -> bool:
    return isinstance(v, (bool, int, float, str))
