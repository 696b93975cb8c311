"""``[[obstacles]]`` schema: every shape, the defaults of ball-only files, one-line errors
naming the key."""

from __future__ import annotations

import numpy as np
import pytest

from wamopt.errors import InputError
from wamopt.robot import Box, Capsule, Cylinder, Mesh, Sphere
from wamopt.robot.obstacles import SHAPES
from wamopt.scenario import apply_overrides, parse_scenario
from wamopt.scenario.obstacles import SHAPE_KEYS, parse_obstacles

CUBE_OBJ = """v -1 -1 -1
v 1 -1 -1
v -1 1 -1
v 1 1 -1
v -1 -1 1
v 1 -1 1
v -1 1 1
v 1 1 1
f 1 2 4
f 1 4 3
f 5 7 8
f 5 8 6
f 1 5 6
f 1 6 2
f 3 4 8
f 3 8 7
f 1 3 7
f 1 7 5
f 2 6 8
f 2 8 4
"""


def test_every_shape_parses_to_its_obstacle(tmp_path):
    (tmp_path / "meshes").mkdir()
    (tmp_path / "meshes" / "cube.obj").write_text(CUBE_OBJ)
    raw = [
        {"center": [0.5, 0, 0.4], "radius": 0.06},
        {"shape": "box", "size": [0.8, 1.2, 0.04], "center": [0.5, 0, 0.2], "name": "table"},
        {
            "shape": "capsule",
            "radius": 0.03,
            "length": 0.4,
            "center": [0, 0.5, 0.5],
            "rpy": [1.5707963267948966, 0, 0],
        },
        {"shape": "cylinder", "radius": 0.04, "length": 0.5, "center": [0.3, 0.3, 0.25]},
        {"shape": "mesh", "path": "meshes/cube.obj", "scale": 0.05, "center": [0.2, -0.4, 0.3]},
    ]
    cfgs = parse_obstacles(raw, tmp_path)
    obs = [c.obstacle for c in cfgs]
    assert [type(o) for o in obs] == [Sphere, Box, Capsule, Cylinder, Mesh]
    assert obs[0] == Sphere((0.5, 0.0, 0.4), 0.06)
    assert obs[1].name == "table" and obs[1].size == (0.8, 1.2, 0.04)
    assert cfgs[4].scale == (0.05, 0.05, 0.05)
    # the mesh is found relative to the scenario folder; its hull is the scaled cube
    np.testing.assert_allclose(np.abs(obs[4].hull[0]), 0.05)
    # the rpy turns the capsule's axis onto y: a point 0.2 m along y is at its tip
    tip = np.array([[0.0, 0.5 + 0.2 + 0.03, 0.5]])
    assert obs[2].signed_distance(tip)[0] == pytest.approx(0.0, abs=1e-12)


def test_ball_only_tables_keep_their_meaning():
    cfg = parse_scenario({"obstacles": [{"center": [0.1, 0.2, 0.3]}]}, name="x")
    (o,) = cfg.obstacles
    assert o.shape == "sphere" and o.radius == 0.05 and o.obstacle == Sphere((0.1, 0.2, 0.3), 0.05)
    assert o.obstacle.parameters() == {"center": [0.1, 0.2, 0.3], "radius": 0.05}


def test_schema_lists_exactly_the_registered_shapes():
    assert tuple(SHAPE_KEYS) == SHAPES.names()


@pytest.mark.parametrize(
    ("table", "key", "needle"),
    [
        ({"shape": "cone", "center": [0, 0, 0]}, "obstacles[0].shape",
         "'box', 'capsule', 'cylinder', 'mesh', 'sphere'"),
        ({"shape": "box", "center": [0, 0, 0], "size": [0.1, 0, 0.1]}, "obstacles[0].size",
         "[1e-06, 100] [m]"),
        ({"shape": "box", "center": [0, 0, 0], "size": [0.1, 0.1]}, "obstacles[0].size",
         "3 numbers"),
        ({"shape": "box", "center": [0, 0, 0]}, "obstacles[0].size", "missing"),
        ({"shape": "box", "center": [0, 0, 0], "size": [1, 1, 1], "radius": 0.1},
         "obstacles[0].radius", "unknown key for a box"),
        ({"center": [0, 0, 0], "size": [1, 1, 1]}, "obstacles[0].size", "unknown key for a sphere"),
        ({"shape": "capsule", "center": [0, 0, 0], "radius": 0.1, "length": -1},
         "obstacles[0].length", "[1e-06, 100] [m]"),
        ({"shape": "cylinder", "center": [0, 0, 0], "radius": 0.1}, "obstacles[0].length",
         "missing"),
        ({"shape": "mesh", "center": [0, 0, 0], "path": "nowhere.stl"}, "obstacles[0].path",
         "an existing"),
        ({"shape": "mesh", "center": [0, 0, 0], "path": "bad.stl"}, "obstacles[0].path",
         "readable"),
        ({"shape": "mesh", "center": [0, 0, 0], "path": "cube.obj", "scale": 0},
         "obstacles[0].scale", "> 0"),
        ({"shape": "box", "size": [1, 1, 1]}, "obstacles[0].center", "missing"),
        ({"shape": "box", "size": [1, 1, 1], "center": [0, 0, 0], "rpy": [0, 0]},
         "obstacles[0].rpy", "3 numbers"),
        ({"shape": "box", "size": [1, 1, 1], "center": [0, 0, 0], "sise": 1},
         "obstacles[0].sise", "did you mean 'obstacles[0].size'"),
    ],
)  # fmt: skip
def test_errors_name_the_key(tmp_path, table, key, needle):
    (tmp_path / "bad.stl").write_text("solid nothing here\n")
    (tmp_path / "cube.obj").write_text(CUBE_OBJ)
    with pytest.raises(InputError) as info:
        parse_scenario({"obstacles": [table]}, name="x", base_dir=tmp_path)
    msg = str(info.value)
    assert info.value.argument == key, msg
    assert "\n" not in msg and needle in msg, msg


def test_overrides_reach_any_obstacle_key():
    data = {
        "obstacles": [
            {"center": [0, 0, 0], "radius": 0.1},
            {"shape": "box", "size": [0.2, 0.2, 0.2], "center": [1, 0, 0]},
        ]
    }
    data = apply_overrides(data, ["obstacles.1.size=[0.4, 0.3, 0.2]", "obstacles.1.rpy=[0, 0, 1]"])
    cfg = parse_scenario(data, name="x")
    assert cfg.obstacles[1].obstacle == Box((0.4, 0.3, 0.2), (1.0, 0.0, 0.0), (0.0, 0.0, 1.0))


@pytest.mark.parametrize("method", ["constrained", "paper"])
def test_small_scenario_around_a_mesh_and_a_capsule(tmp_path, method):
    """Both upper-level methods run through the general signed distances: a convex mesh (a
    cube file) where the ball of the small scenario was, and a capsule post beside it."""
    from _scenarios import SMALL_WORLD

    from wamopt.scenario import run_scenario

    (tmp_path / "cube.obj").write_text(CUBE_OBJ)
    text = SMALL_WORLD.replace(
        "[[obstacles]]\ncenter = [0.65, 0.0, 0.45]\nradius = 0.06\n",
        '[[obstacles]]\nshape = "mesh"\npath = "cube.obj"\nscale = 0.05\n'
        "center = [0.65, 0.0, 0.45]\nrpy = [0.0, 0.0, 0.4]\n"
        '[[obstacles]]\nshape = "capsule"\nradius = 0.02\nlength = 0.3\n'
        "center = [0.7, 0.25, 0.45]\n",
    )
    assert "mesh" in text
    text += f'[optimizer]\nmethod = "{method}"\ne_prime_limit = 0.05\nmax_iterations = 15\n'
    f = tmp_path / "small_mesh.toml"
    f.write_text(text)
    from wamopt.scenario import load_scenario

    r = run_scenario(load_scenario(f)).result
    assert r["collision_free"] and r["min_distance"] > r["safety_margin"]
    assert r["min_distance_demonstrated"] < r["safety_margin"]  # the cube was in the way
    assert [o["shape"] for o in r["obstacles"]] == ["mesh", "capsule"]
    cube = load_scenario(f).obstacles[0].obstacle
    X = np.asarray(r["path_optimized"])
    assert cube.signed_distance(X).min() > r["safety_margin"]
