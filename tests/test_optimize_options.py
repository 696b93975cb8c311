"""Options flow: scenario sections convert to their options objects in one place, unset
means "the default", and the options classes check every field."""

from __future__ import annotations

import dataclasses
import math

import pytest

from wamopt.deformation import MultiresOptions
from wamopt.errors import InputError
from wamopt.optimize import DescentOptions
from wamopt.robot import IKOptions
from wamopt.scenario import parse_scenario


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("e_prime_limit", -1e-3),
        ("e_prime_limit", math.nan),
        ("max_iterations", -1),
        ("max_iterations", 2.5),
        ("step", 0.0),
        ("step", math.inf),
        ("max_move", -0.1),
        ("growth", 0.9),
        ("shrink", 0.0),
        ("shrink", 1.0),
        ("armijo", -0.1),
        ("armijo", 1.0),
        ("tolerance", -1.0),
        ("min_step", math.inf),
        ("direction", "newton"),
        ("memory", 0),
        ("window", True),
        ("step", "0.1"),
    ],
)
def test_descent_options_check_every_field(field, value):
    with pytest.raises(InputError) as info:
        DescentOptions(**{field: value})
    assert info.value.argument == field
    assert str(info.value).startswith(f"{field}: expected ")


def test_descent_options_keep_valid_values():
    opts = DescentOptions(step=1, shrink=0.25, armijo=0.0, e_prime_limit=math.inf)
    assert opts.step == 1.0 and isinstance(opts.step, float)
    assert (opts.shrink, opts.armijo, opts.e_prime_limit) == (0.25, 0.0, math.inf)
    assert DescentOptions() == DescentOptions(**dataclasses.asdict(DescentOptions()))


def test_ik_section_converts_field_by_name():
    cfg = parse_scenario({"ik": {"tol": 1e-8, "max_iter": 7, "seed": 3}}, name="x")
    opts = cfg.ik.to_options()
    assert isinstance(opts, IKOptions)
    for f in dataclasses.fields(cfg.ik):
        assert getattr(opts, f.name) == getattr(cfg.ik, f.name), f.name
    assert opts.rot_tol == IKOptions().rot_tol  # not in the scenario: the option's default


def test_deformation_section_converts_and_unset_means_default():
    cfg = parse_scenario({"deformation": {"adaption": "arun", "join": "c1"}}, name="x")
    opts = cfg.deformation.to_options()
    assert isinstance(opts, MultiresOptions)
    for f in dataclasses.fields(cfg.deformation):
        assert getattr(opts, f.name) == getattr(cfg.deformation, f.name), f.name
    assert cfg.deformation.iterations is None and opts.iterations is None  # the default
    three = parse_scenario({"deformation": {"iterations": 3}}, name="x").deformation
    assert three.to_options().iterations == 3
    with pytest.raises(InputError) as info:
        parse_scenario({"deformation": {"iterations": 0}}, name="x")
    assert info.value.argument == "deformation.iterations"


def test_an_options_error_names_the_scenario_key():
    cfg = parse_scenario({"deformation": {"adaption": "arap", "scaling": "both"}}, name="x")
    with pytest.raises(InputError) as info:
        cfg.deformation.to_options()
    assert info.value.argument == "deformation.scaling"
    assert str(info.value).startswith("deformation.scaling: expected ")
