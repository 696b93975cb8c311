"""Meshcat browser visualisation of ``wamopt run`` results: live viewer and static pages.

Typical use::

    from wamopt.viz import view, write_static_html

    session = view("results/wam4_ball")          # starts a meshcat server, draws both motions
    print(session.url)                           # http://127.0.0.1:7000/static/
    session.show_motion("initial")               # compare with the demonstrated motion
    session.close()                              # stops the server this process started

The server listens on 127.0.0.1 alone unless ``view(..., host=...)`` says otherwise, and it
never outlives the process that started it.

    write_static_html("results/wam4_ball", "wam4_ball.html")   # offline, self-contained

Modules: :mod:`.loader` (validated ``result.json``), :mod:`.robot` (the result's robot with
visual geometry), :mod:`.scene` (meshcat scene tree and animation), :mod:`.viewer` (server
session, static page), :mod:`._server` (the meshcat server process), :mod:`.browser`
(headless-Chromium screenshots), :mod:`.cli` (``wamopt view``).

This package depends on the rest of wamopt (the robot layer and the scenario runner's result
format); nothing else in wamopt imports it or meshcat, except that the ``wamopt`` command
line registers ``wamopt view`` through :mod:`wamopt.viz.cli`. The exports below are loaded
lazily, so importing :mod:`wamopt.viz.cli` loads neither meshcat nor Pinocchio.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "RESULT_FILE": "loader",
    "ObstacleData": "loader",
    "ResultData": "loader",
    "ResultFormatError": "loader",
    "load_result": "loader",
    "parse_result": "loader",
    "DisplayRobot": "robot",
    "display_robot": "robot",
    "NODES": "scene",
    "Colors": "scene",
    "Scene": "scene",
    "SceneOptions": "scene",
    "build_scene": "scene",
    "MeshcatServerError": "viewer",
    "ViewerSession": "viewer",
    "static_html": "viewer",
    "view": "viewer",
    "write_static_html": "viewer",
    "BrowserError": "browser",
    "screenshot": "browser",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        value = getattr(importlib.import_module(f"wamopt.viz.{_EXPORTS[name]}"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'wamopt.viz' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_EXPORTS])
