"""Scenario files: schema defaults, unknown keys, range checks, TOML errors, overrides."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from wamopt.errors import InputError
from wamopt.scenario import apply_overrides, describe, load_scenario, parse_scenario
from wamopt.scenario.config import PathConfig, tomllib
from wamopt.scenario.path import demonstrated_path, sinusoid

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


def test_defaults_of_an_empty_scenario():
    cfg = parse_scenario({}, name="empty")
    assert cfg.name == "empty"
    assert cfg.safety_margin == 0.02
    assert cfg.robot.urdf == "wam4"
    assert cfg.path.samples == 200
    assert cfg.deformation.omega == math.inf
    assert cfg.optimizer.e_prime_limit == 0.01
    assert cfg.obstacles == ()
    assert cfg.waypoints.start and cfg.waypoints.end


@pytest.mark.parametrize(
    ("data", "key", "hint"),
    [
        ({"optimiser": {}}, "optimiser", "optimizer"),
        ({"optimizer": {"e_prime_limt": 1.0}}, "optimizer.e_prime_limt", "e_prime_limit"),
        ({"obstacles": [{"centre": [0, 0, 0], "radius": 0.1}]}, "obstacles[0].centre", "center"),
        ({"waypoints": {"via": [{"tim": 1.0}]}}, "waypoints.via[0].tim", "time"),
        ({"safety_marign": 0.1}, "safety_marign", "safety_margin"),
    ],
)
def test_unknown_keys_name_the_key_and_the_closest_valid_one(data, key, hint):
    with pytest.raises(InputError) as e:
        parse_scenario(data, name="x")
    msg = str(e.value)
    assert e.value.argument == key
    assert "unknown key" in msg
    assert hint in msg


@pytest.mark.parametrize(
    ("data", "key"),
    [
        ({"safety_margin": -0.1}, "safety_margin"),
        ({"path": {"samples": 3}}, "path.samples"),
        ({"path": {"samples": 2.5}}, "path.samples"),
        ({"path": {"start": [0, 0]}}, "path.start"),
        ({"path": {"kind": "spline"}}, "path.kind"),
        ({"path": {"start": [1, 1, 1], "end": [1, 1, 1]}}, "path.end"),
        ({"obstacles": [{"center": [0, 0, 0], "radius": 0}]}, "obstacles[0].radius"),
        ({"obstacles": [{"radius": 0.1}]}, "obstacles[0].center"),
        ({"deformation": {"n_support": 2}}, "deformation.n_support"),
        ({"deformation": {"n_support": 500}}, "deformation.n_support"),
        ({"deformation": {"join": "c3"}}, "deformation.join"),
        ({"optimizer": {"shrink": 1.5}}, "optimizer.shrink"),
        ({"optimizer": {"max_iterations": True}}, "optimizer.max_iterations"),
        ({"ik": {"tolerance": "small"}}, "ik.tolerance"),
        ({"waypoints": {"start": 1}}, "waypoints.start"),
        ({"name": ""}, "name"),
    ],
)
def test_values_are_range_checked(data, key):
    with pytest.raises(InputError) as e:
        parse_scenario(data, name="x")
    assert e.value.argument == key


def test_deformation_join_reaches_the_plan():
    from wamopt.deformation.multires import JOINS
    from wamopt.scenario.runner import prepare

    assert parse_scenario({}, name="x").deformation.join == "c2"  # scenarios: smooth motion
    for join in ("c1", "c2"):
        cfg = parse_scenario({"deformation": {"join": join}}, name="x")
        assert prepare(cfg).problem.plan.join == JOINS.get(join)


def test_toml_syntax_error_reports_line(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text('name = "bad"\n[path]\nsamples = = 3\n')
    with pytest.raises(InputError) as e:
        load_scenario(f)
    assert "line 3" in str(e.value)


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match="not found"):
        load_scenario(tmp_path / "nope.toml")


def test_overrides_set_nested_keys_and_list_items():
    data = {"obstacles": [{"center": [0, 0, 0], "radius": 0.1}]}
    out = apply_overrides(
        data,
        ["optimizer.e_prime_limit=0.5", "obstacles.0.radius=0.2", "path.start=[0.1, 0.2, 0.3]"],
    )
    cfg = parse_scenario(out, name="x")
    assert cfg.optimizer.e_prime_limit == 0.5
    assert cfg.obstacles[0].radius == 0.2
    assert cfg.path.start == (0.1, 0.2, 0.3)
    assert data["obstacles"][0]["radius"] == 0.1  # the input is not modified


@pytest.mark.parametrize(
    "override", ["optimizer.e_prime_limt=1", "optimizr.step=1", "nokey", "obstacles.3.radius=1"]
)
def test_bad_overrides_are_input_errors(override):
    data = {"obstacles": [{"center": [0, 0, 0], "radius": 0.1}]}
    with pytest.raises(InputError):
        parse_scenario(apply_overrides(data, [override]), name="x")


def test_describe_is_a_toml_file_of_the_defaults():
    text = describe()
    for key in ("e_prime_limit", "n_support", "safety_margin", "radius", "omega", "init_rounds"):
        assert key in text
    data = tomllib.loads(text)
    obstacles = data.pop("obstacles")
    # the centre has no default; the other shapes' keys are comments
    assert obstacles == [{"shape": "sphere", "rpy": [0.0, 0.0, 0.0], "radius": 0.05}]
    assert data["waypoints"].pop("via") == [{"time": 0.0}]  # an example via table
    assert parse_scenario(data, name="x") == parse_scenario({}, name="x")


def test_sinusoid_path_parameters():
    cfg = PathConfig(samples=101, duration=2.0, amplitude=0.1, periods=1.0)
    t, P = sinusoid(cfg)
    assert t.shape == (101,) and P.shape == (101, 3)
    assert np.allclose(P[0], cfg.start) and np.allclose(P[-1], cfg.end)
    assert t[-1] == 2.0
    # quarter period: the full amplitude along z
    assert P[25, 2] - cfg.start[2] == pytest.approx(0.1)


def test_csv_path_is_resampled_uniformly(tmp_path, rng):
    t = np.r_[0.5, np.sort(rng.uniform(0.6, 3.4, 38)), 3.5]
    X = np.c_[t, np.sin(t), np.cos(t)]
    f = tmp_path / "demo.csv"
    np.savetxt(f, np.c_[t, X], delimiter=",", header="t,x,y,z", comments="")
    cfg = parse_scenario(
        {"path": {"kind": "csv", "csv": "demo.csv", "samples": 50}}, name="c", base_dir=tmp_path
    )
    times, P = demonstrated_path(cfg)
    assert times.shape == (50,) and times[0] == 0.0 and times[-1] == pytest.approx(3.0)
    assert np.allclose(np.diff(times), times[1])
    assert np.allclose(P[:, 0], times + 0.5)  # x = t is linear: interpolation is exact
    assert np.allclose(P[[0, -1]], X[[0, -1]])


def test_shipped_scenarios_are_valid():
    files = sorted(SCENARIOS.glob("*.toml"))
    assert any(f.name == "wam4_ball.toml" for f in files)
    for f in files:
        cfg = load_scenario(f)
        assert cfg.name == f.stem


def test_options_listing_names_the_allowed_values_of_every_choice():
    import dataclasses

    from wamopt.scenario.config import _SECTIONS, choices, describe

    blocks = {b.splitlines()[0]: b.splitlines()[1:] for b in describe().split("\n\n")}
    checked = []
    for section, cls in _SECTIONS.items():
        for f in dataclasses.fields(cls):
            if f.metadata.get("kind") != "choice":
                continue
            # an unset key (default None) is listed commented out: "# name = ..."
            line = next(
                t
                for t in blocks[f"[{section}]"]
                if t.startswith((f"{f.name} = ", f"# {f.name} = "))
            )
            listed = ", ".join(f'"{c}"' for c in choices(f.metadata))
            assert line.endswith("one of " + listed), (section, line)
            checked.append(f"{section}.{f.name}")
    assert len(checked) == 8, checked  # path.kind, five deformation keys, two optimizer keys


def test_choice_keys_take_their_names_from_the_registries():
    """Each choice key accepts exactly its registry's names (no copied list to update)."""
    import dataclasses

    from wamopt.deformation.downsample import DOWNSAMPLERS
    from wamopt.deformation.laplacian import WEIGHTS
    from wamopt.deformation.multires import ADAPTIONS, JOINS, SCALINGS
    from wamopt.optimize import METHODS
    from wamopt.optimize.descent import DIRECTIONS
    from wamopt.scenario.config import DeformationConfig, OptimizerConfig, choices

    meta = {f.name: f.metadata for c in (DeformationConfig, OptimizerConfig)
            for f in dataclasses.fields(c)}  # fmt: skip
    for key, registry in (
        ("weights", WEIGHTS),
        ("downsample", DOWNSAMPLERS),
        ("adaption", ADAPTIONS),
        ("scaling", SCALINGS),
        ("join", JOINS),
        ("method", METHODS),
        ("direction", DIRECTIONS),
    ):
        assert choices(meta[key]) == registry.names(), key


def test_a_newly_registered_variant_is_accepted_by_scenario_and_sweep_files(tmp_path):
    from wamopt.deformation.downsample import DOWNSAMPLERS
    from wamopt.sweep import parse_sweep

    data = {"deformation": {"downsample": "every_other"}}
    with pytest.raises(InputError, match=r"deformation\.downsample: expected one of"):
        parse_scenario(data, name="x")
    DOWNSAMPLERS.register("every_other")(DOWNSAMPLERS.get("every"))
    try:
        cfg = parse_scenario(data, name="x")
        assert cfg.deformation.downsample == "every_other"
        assert "every_other" in describe()
        sweep = {"kind": "deformation", "grid": {"downsample": ["every_other", "sma"]}}
        spec = parse_sweep(sweep, name="s", base_dir=tmp_path)
        assert [p.params["downsample"] for p in spec.points] == ["every_other", "sma"]
    finally:
        DOWNSAMPLERS.unregister("every_other")
    with pytest.raises(InputError, match="downsample: expected one of"):
        parse_scenario(data, name="x")


@pytest.mark.parametrize(("old", "new"), [("tol", "tolerance"), ("max_iter", "max_iterations")])
def test_renamed_ik_key_names_its_new_spelling(old, new):
    with pytest.raises(
        InputError, match=rf"ik\.{old}: expected 'ik\.{new}' \(the key was renamed\)"
    ):
        parse_scenario({"ik": {old: 1}}, name="x")
