"""Result-directory loading for the viewer: valid results load; bad input gives one clear
error naming the file and key (an InputError), and the CLI prints it without a traceback."""

from __future__ import annotations

import copy
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from _example_result import example_result

from wamopt.errors import InputError
from wamopt.io import write_json
from wamopt.viz import ResultFormatError, display_robot, load_result, parse_result


@pytest.fixture(scope="module")
def doc() -> dict:
    """A valid result document as plain JSON types."""
    return json.loads(json.dumps(example_result("wam4", n=40), default=lambda a: a.tolist()))


def _write(tmp_path: Path, doc: dict) -> Path:
    d = tmp_path / "res"
    write_json(d / "result.json", doc)
    return d


def test_valid_result_loads(tmp_path, doc):
    data = load_result(_write(tmp_path, doc))
    assert data.n == 40 and data.dof == 4
    assert data.path_optimized.shape == (40, 3) and data.q_initial.shape == (40, 4)
    assert data.obstacles[0].radius == pytest.approx(0.07)
    assert data.robot == "wam4" and data.ee_frame == "tool"
    np.testing.assert_array_equal(data.base, np.eye(4))
    # A result.json path works as well as its directory.
    assert load_result(tmp_path / "res" / "result.json").n == 40
    # The robot is rebuilt with matching joints and visual geometry.
    robot = display_robot(data)
    assert robot.robot.dof == 4 and len(robot.visual_model.geometryObjects) > 0


def test_runner_fields_without_optional_keys_load(tmp_path, doc):
    d = {k: v for k, v in doc.items() if k not in ("format", "robot", "base_position", "base_rpy")}
    data = load_result(_write(tmp_path, d))
    assert data.robot is None and data.path_start is None


def test_base_pose_is_read(tmp_path, doc):
    d = dict(doc, base_position=[0.1, 0.2, 0.3], base_rpy=[0.0, 0.0, np.pi / 2])
    data = load_result(_write(tmp_path, d))
    np.testing.assert_allclose(data.base[:3, 3], [0.1, 0.2, 0.3])
    np.testing.assert_allclose(data.base[:3, :3] @ [1, 0, 0], [0, 1, 0], atol=1e-12)


def test_missing_directory(tmp_path):
    with pytest.raises(ResultFormatError, match="not found") as e:
        load_result(tmp_path / "nope")
    assert isinstance(e.value, InputError) and isinstance(e.value, ValueError)


def test_directory_without_result_json(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(ResultFormatError, match=r"result\.json not found"):
        load_result(tmp_path / "empty")


def test_not_json(tmp_path):
    (tmp_path / "r").mkdir()
    (tmp_path / "r" / "result.json").write_text("{not json")
    with pytest.raises(ResultFormatError, match="a JSON document"):
        load_result(tmp_path / "r")


@pytest.mark.parametrize(
    "key", ["scenario", "urdf", "ee_frame", "times", "q_optimized", "obstacles", "support_indices"]
)
def test_missing_field_names_file_and_key(tmp_path, doc, key):
    d = {k: v for k, v in doc.items() if k != key}
    with pytest.raises(ResultFormatError) as e:
        load_result(_write(tmp_path, d))
    msg = str(e.value)
    assert "result.json" in msg and key in msg and "missing key" in msg


def test_other_format_version(tmp_path, doc):
    with pytest.raises(ResultFormatError, match="another wamopt version"):
        load_result(_write(tmp_path, dict(doc, format="wamopt-result/99")))


@pytest.mark.parametrize(
    ("key", "value", "match"),
    [
        (
            "path_optimized",
            [[0.0, 0.0]] * 40,
            r"path_optimized: expected an array of shape \(40, 3\)",
        ),
        ("q_initial", [[0.0] * 3] * 40, r"q_initial: expected an array of shape \(40, 4\)"),
        ("times", [0.0, 1.0], r"path_initial: expected an array of shape \(2, 3\)"),
        ("times", list(range(40, 0, -1)), "non-decreasing"),
        ("times", "soon", "times: expected an array"),
        ("waypoint_indices", [0, 40], r"waypoint_indices: expected indices in \[0, 39\]"),
        ("support_indices", [0.5], "support_indices: expected a list of sample indices"),
        ("obstacles", {"center": [0, 0, 0]}, "obstacles: expected a list"),
        ("obstacles", [{"center": [0, 0, 0]}], r"obstacles\[0\]: expected an object"),
        ("obstacles", [{"center": [0, 0, 0], "radius": -1}], r"obstacles\[0\].radius"),
        ("obstacles", [{"center": [0, 0], "radius": 1}], r"obstacles\[0\].center"),
        ("scenario", 3, "scenario: expected a non-empty string"),
    ],
)
def test_malformed_field(tmp_path, doc, key, value, match):
    with pytest.raises(ResultFormatError, match=match):
        load_result(_write(tmp_path, dict(doc, **{key: value})))


def test_non_finite_value(tmp_path, doc):
    d = copy.deepcopy(doc)
    d["path_optimized"][3][1] = float("nan")
    with pytest.raises(ResultFormatError, match="path_optimized: expected finite numbers"):
        parse_result(d, "x/result.json")


def test_joint_count_must_match_robot(tmp_path, doc):
    d = dict(doc)
    d["q_optimized"] = [[*row, 0.0] for row in doc["q_optimized"]]
    d["q_initial"] = [[*row, 0.0] for row in doc["q_initial"]]
    data = load_result(_write(tmp_path, d))
    with pytest.raises(ResultFormatError, match="4 joint columns for robot wam4"):
        display_robot(data)


def test_unloadable_urdf(tmp_path, doc):
    data = load_result(_write(tmp_path, dict(doc, robot="mystery", urdf=str(tmp_path / "x.urdf"))))
    with pytest.raises(ResultFormatError, match="urdf: expected a loadable robot"):
        display_robot(data)


@pytest.mark.parametrize("case", ["missing_dir", "missing_field", "toml_missing"])
def test_cli_bad_input_is_one_line_without_traceback(tmp_path, doc, case):
    if case == "missing_dir":
        arg = str(tmp_path / "nope")
    elif case == "missing_field":
        arg = str(_write(tmp_path, {k: v for k, v in doc.items() if k != "q_optimized"}))
    else:
        arg = str(tmp_path / "nope.toml")
    out = subprocess.run(
        [sys.executable, "-m", "wamopt.viz", "view", arg, "--no-open"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 2, out.stderr
    assert "Traceback" not in out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("wamopt: error: "), out.stderr
    if case == "missing_field":
        assert "result.json: q_optimized" in lines[0]


def test_relative_urdf_path_is_found_from_another_directory(tmp_path, doc, monkeypatch):
    """`wamopt run` writes the URDF path relative to its working directory; a result viewed
    from elsewhere still finds it next to (or above) the result folder."""
    from wamopt.robot import WAM4_URDF

    project = tmp_path / "project"
    (project / "robots").mkdir(parents=True)
    (project / "robots" / "arm.urdf").write_text(WAM4_URDF.read_text())
    d = dict(doc, robot="my_arm", urdf="robots/arm.urdf")
    write_json(project / "results" / "run1" / "result.json", d)
    monkeypatch.chdir(tmp_path)
    robot = display_robot(load_result(project / "results" / "run1"))
    assert robot.robot.urdf_path == project / "robots" / "arm.urdf"
    assert robot.robot.dof == 4
