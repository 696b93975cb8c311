"""Dependency direction: optimize/scenario may import deformation and robot, never the
reverse; no meshcat anywhere in the optimiser or the runner."""

from __future__ import annotations

import ast
from pathlib import Path

PKG = Path(__file__).resolve().parents[1] / "wamopt"


def _imports(folder: Path) -> list[tuple[str, str]]:
    out = []
    for path in folder.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                out += [(path.name, a.name) for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                out.append((path.name, node.module or ""))
    return out


def test_lower_layers_do_not_import_the_optimiser_or_the_runner():
    for sub in ("deformation", "robot"):
        for name, mod in _imports(PKG / sub):
            assert not mod.startswith(("wamopt.optimize", "wamopt.scenario")), (sub, name, mod)


def test_no_meshcat_in_optimize_and_scenario():
    for sub in ("optimize", "scenario"):
        for name, mod in _imports(PKG / sub):
            assert "meshcat" not in mod and not mod.startswith("wamopt.viz"), (sub, name, mod)
