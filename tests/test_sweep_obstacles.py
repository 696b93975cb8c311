"""Scenario sweeps over obstacle poses and sizes (any shape): ``obstacles.<i>.<key>`` axes."""

from __future__ import annotations

from pathlib import Path

import pytest

from wamopt.errors import InputError
from wamopt.robot import Box, Sphere
from wamopt.sweep.spec import load_sweep, scenario_config

ROOT = Path(__file__).resolve().parents[1]
BASE = ROOT / "scenarios" / "wam4_table.toml"


def test_sweep_varies_box_size_and_ball_centre(tmp_path):
    f = tmp_path / "table.toml"
    f.write_text(
        f'kind = "scenario"\nbase = "{BASE}"\n[grid]\n'
        '"obstacles.0.size" = [[0.5, 1.2, 0.04], [0.6, 1.0, 0.08]]\n'
        '"obstacles.1.center" = [[0.65, 0.0, 0.45], [0.7, 0.05, 0.5]]\n'
    )
    spec = load_sweep(f)
    assert len(spec.points) == 4
    assert set(spec.varying) == {"obstacles.0.size", "obstacles.1.center"}
    got = []
    for p in spec.points:
        cfg = scenario_config(spec.base_data, p.params, BASE.parent, "wam4_table")
        table, ball = (o.obstacle for o in cfg.obstacles)
        assert isinstance(table, Box) and isinstance(ball, Sphere)
        assert table.center == (0.6, 0.0, 0.30) and table.name == "table"  # pose kept
        got.append((table.size, ball.center))
    assert got == [
        ((0.5, 1.2, 0.04), (0.65, 0.0, 0.45)),
        ((0.5, 1.2, 0.04), (0.7, 0.05, 0.5)),
        ((0.6, 1.0, 0.08), (0.65, 0.0, 0.45)),
        ((0.6, 1.0, 0.08), (0.7, 0.05, 0.5)),
    ]


def test_bad_obstacle_axis_value_fails_before_running(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text(
        f'kind = "scenario"\nbase = "{BASE}"\n[grid]\n"obstacles.0.size" = [[0.5, 0.0, 0.04]]\n'
    )
    with pytest.raises(InputError) as info:
        load_sweep(f)
    assert info.value.argument == "obstacles[0].size"
