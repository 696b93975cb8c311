"""The robot package's public surface and its isolation from the deformation layer."""

from __future__ import annotations

import ast
from pathlib import Path

import wamopt.robot as robot_pkg


def test_public_names_resolve():
    for name in robot_pkg.__all__:
        assert getattr(robot_pkg, name) is not None


def test_robot_layer_does_not_import_deformation_or_meshcat():
    # (the top-level wamopt package imports the deformation layer itself, so this checks
    # the robot modules' own import statements)
    files = sorted(Path(robot_pkg.__file__).parent.glob("*.py"))
    assert len(files) >= 6
    for path in files:
        for node in ast.walk(ast.parse(path.read_text())):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            for name in names:
                assert not name.startswith(("wamopt.deformation", "meshcat")), (path, name)
