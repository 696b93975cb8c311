"""The robot package's public surface (its layering is checked in test_layering.py)."""

from __future__ import annotations

import wamopt.robot as robot_pkg


def test_public_names_resolve():
    for name in robot_pkg.__all__:
        assert getattr(robot_pkg, name) is not None
