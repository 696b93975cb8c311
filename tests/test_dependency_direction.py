"""The deformation core imports no robot, collision or visualisation code."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

CORE = Path(__file__).resolve().parents[1] / "wamopt" / "deformation"
FORBIDDEN = ("wamopt.robot", "wamopt.viz", "pinocchio", "fcl", "meshcat", "example_robot_data")


def test_core_modules_do_not_import_robot_code():
    for path in CORE.glob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [node.module or ""]
            for name in names:
                assert not name.startswith(FORBIDDEN), f"{path.name} imports {name}"


def test_using_the_core_loads_no_robot_library():
    code = (
        "import sys, numpy as np, wamopt\n"
        "P = np.c_[np.linspace(0, 1, 50), np.zeros(50), np.zeros(50)]\n"
        "wamopt.multires(P, [0, 49], P[[0, 49]] + 0.1)\n"
        "bad = [m for m in ('pinocchio', 'fcl', 'meshcat', 'wamopt.robot') if m in sys.modules]\n"
        "print(bad)\n"
        "assert wamopt.RobotModel.__name__ == 'RobotModel'\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
