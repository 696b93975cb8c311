"""Obstacles of every shape in result.json, the meshcat scene and the run's PNG: true shape
and pose; ball-only results load as before."""

from __future__ import annotations

import copy
import json
import math

import meshcat
import numpy as np
import pytest
import umsgpack
from _example_result import example_result

from wamopt.io import write_json
from wamopt.robot import Box, Capsule, Cylinder
from wamopt.robot.obstacles import obstacle_points, plot_obstacle
from wamopt.viz import NODES, ResultFormatError, build_scene, display_robot, load_result

BOX = Box((0.4, 0.2, 0.1), center=(0.5, 0.1, 0.2), rpy=(0.0, 0.0, math.pi / 2), name="table")


@pytest.fixture(scope="module")
def doc() -> dict:
    d = json.loads(json.dumps(example_result("wam4", n=40), default=lambda a: a.tolist()))
    corners = [[x, y, z] for x in (-0.05, 0.05) for y in (-0.05, 0.05) for z in (-0.05, 0.05)]
    faces = [[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
             [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]]  # fmt: skip
    cube = {"shape": "mesh", "path": "cube.obj", "scale": [1.0, 1.0, 1.0],
            "center": [0.2, -0.3, 0.4], "rpy": [0.0, 0.0, 0.0],
            "vertices": corners, "faces": faces}  # fmt: skip
    d["obstacles"] = [
        *d["obstacles"],
        BOX.parameters(),
        Capsule(0.03, 0.3, center=(0.4, 0.0, 0.6), rpy=(1.0, 0.0, 0.0)).parameters(),
        Cylinder(0.05, 0.2, center=(0.6, -0.2, 0.3)).parameters(),
        cube,
    ]
    return d


def _write(tmp_path, doc):
    write_json(tmp_path / "res" / "result.json", doc)
    return tmp_path / "res"


def _box_corners():
    R, c = BOX.rotation, np.array(BOX.center)
    local = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * BOX.half
    return local @ R.T + c


def test_result_with_every_shape_loads(tmp_path, doc):
    data = load_result(_write(tmp_path, doc))
    shapes = [o.shape for o in data.obstacles]
    assert shapes == ["sphere", "box", "capsule", "cylinder", "mesh"]
    assert data.obstacles[0].vertices is None  # a ball stays a centre and a radius
    box = data.obstacles[1]
    # the box's surface: its 8 turned corners, the enclosing radius its half diagonal
    got = sorted(map(tuple, np.round(box.vertices, 12)))
    assert got == sorted(map(tuple, np.round(_box_corners(), 12)))
    assert box.radius == pytest.approx(float(np.linalg.norm(BOX.half)))
    np.testing.assert_allclose(data.obstacles[4].vertices.mean(axis=0), [0.2, -0.3, 0.4])


@pytest.mark.parametrize(
    ("index", "change", "key"),
    [
        (1, {"size": [0.1, -1.0, 0.1]}, "obstacles[1]"),
        (2, {"length": None}, "obstacles[2]"),
        (1, {"shape": "cone"}, "obstacles[1]"),
        (4, {"faces": [[0, 1, 99]]}, "obstacles[4].faces"),
    ],
)
def test_bad_obstacle_entries_name_the_key(tmp_path, doc, index, change, key):
    bad = copy.deepcopy(doc)
    bad["obstacles"][index].update(change)
    bad["obstacles"][index] = {k: v for k, v in bad["obstacles"][index].items() if v is not None}
    with pytest.raises(ResultFormatError) as info:
        load_result(_write(tmp_path, bad))
    assert f": {key}" in str(info.value) and "\n" not in str(info.value)


class _Window:
    def __init__(self) -> None:
        self.commands: list[dict] = []

    def send(self, command) -> None:
        self.commands.append(umsgpack.unpackb(umsgpack.packb(command.lower())))


def test_scene_draws_true_shapes(tmp_path, doc):
    window = _Window()
    data = load_result(_write(tmp_path, doc))
    build_scene(meshcat.Visualizer(window=window), data, display_robot(data))
    objects = {c["path"]: c for c in window.commands if c["type"] == "set_object"}
    ball = objects[f"/meshcat/{NODES['obstacles']}/obstacle_0"]["object"]["geometries"][0]
    assert ball["type"] == "SphereGeometry"
    box = objects[f"/meshcat/{NODES['obstacles']}/obstacle_1"]["object"]["geometries"][0]
    assert box["type"] == "BufferGeometry"
    pos = np.frombuffer(box["data"]["attributes"]["position"]["array"].data, dtype=np.float32)
    np.testing.assert_allclose(
        sorted(map(tuple, pos.reshape(-1, 3))), sorted(map(tuple, _box_corners())), atol=1e-6
    )
    index = np.frombuffer(box["data"]["index"]["array"].data, dtype=np.uint32)
    assert index.size == 12 * 3 and index.max() == 7  # 12 triangles of the 8 corners


def test_png_draws_box_faces():
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure()
    ax = fig.add_subplot(projection="3d")
    plot_obstacle(ax, BOX.parameters(), alpha=0.3)
    FigureCanvasAgg(fig).draw()  # projects the 3-D polygons
    (poly,) = ax.collections
    assert len(poly.get_paths()) == 12  # 6 faces, two triangles each
    pts = obstacle_points(BOX.parameters())
    np.testing.assert_allclose(pts.min(axis=0), _box_corners().min(axis=0))
    np.testing.assert_allclose(pts.max(axis=0), _box_corners().max(axis=0))
