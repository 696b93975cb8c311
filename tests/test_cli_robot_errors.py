"""A bad ``[robot]`` table ends `wamopt run` with exit 2 and one stderr line that names the
user's key (``robot.urdf``, ``robot.ee_frame``), never the library's argument names, and
nothing of Pinocchio's C++ URDF parser leaks to stderr."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def run(*sets: str) -> subprocess.CompletedProcess:
    args = [sys.executable, "-m", "wamopt.cli", "run", "scenarios/wam4_ball.toml", "--quiet"]
    args += ["--no-plot"]
    for s in sets:
        args += ["--set", s]
    return subprocess.run(args, cwd=ROOT, capture_output=True, text=True, timeout=300)


def one_error_line(out: subprocess.CompletedProcess, key: str) -> str:
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1, out.stderr
    assert lines[0].startswith(f"wamopt: error: {key}: "), lines[0]
    return lines[0]


def test_unknown_example_robot_names_robot_urdf():
    line = one_error_line(run('robot.urdf="example-robot-data:kuka"'), "robot.urdf")
    assert "example-robot-data:NAME" in line and "'panda'" in line and "kuka" in line


def test_unknown_frame_names_robot_ee_frame():
    line = one_error_line(run('robot.ee_frame="no_such_frame"'), "robot.ee_frame")
    assert "'tool'" in line


def test_missing_urdf_names_robot_urdf_before_the_frame(tmp_path):
    one_error_line(run(f'robot.urdf="{tmp_path / "none.urdf"}"'), "robot.urdf")


@pytest.mark.parametrize(
    "text",
    [
        "this is not XML\n",
        '<robot name="r"><link name="a"/><joint name="j" type="bogus">'
        '<parent link="a"/><child link="b"/></joint></robot>\n',
        "<notarobot/>\n",
    ],
    ids=["not-xml", "bad-joint", "no-robot-element"],
)
def test_unparsable_urdf_is_one_line_without_urdfdom_output(tmp_path, text):
    urdf = tmp_path / "bad.urdf"
    urdf.write_text(text)
    out = run(f'robot.urdf="{urdf}"', 'robot.ee_frame="a"')
    line = one_error_line(out, "robot.urdf")
    assert str(urdf) in line
    assert "urdf_parser" not in out.stderr and "urdf_path" not in out.stderr
