"""Options flow: scenario sections convert to their options objects in one place, unset
means "the default", and the options classes check every field."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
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
    cfg = parse_scenario({"ik": {"tolerance": 1e-8, "max_iterations": 7, "seed": 3}}, name="x")
    opts = cfg.ik.to_options()
    assert isinstance(opts, IKOptions)
    for f in dataclasses.fields(cfg.ik):
        assert getattr(opts, f.name) == getattr(cfg.ik, f.name), f.name
    assert (
        opts.rotation_tolerance == IKOptions().rotation_tolerance
    )  # not in the scenario: the option's default


def test_deformation_section_converts_and_unset_means_default():
    cfg = parse_scenario({"deformation": {"adaption": "arun", "join": "c1"}}, name="x")
    opts = cfg.deformation.to_options()
    assert isinstance(opts, MultiresOptions)
    for f in dataclasses.fields(cfg.deformation):
        given = getattr(cfg.deformation, f.name)
        if given is None:  # unset: the option's own default (for scaling, the adaption's)
            default = getattr(MultiresOptions(adaption=opts.adaption), f.name)
            assert getattr(opts, f.name) == default, f.name
        else:
            assert getattr(opts, f.name) == given, f.name
    assert cfg.deformation.iterations is None and opts.iterations is None  # the default
    assert cfg.deformation.scaling is None and opts.scaling == "reconstruction"  # arun's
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


def test_problem_takes_the_deformation_options_object():
    from _scenarios import small_problem

    from wamopt.optimize import Problem

    pb = small_problem()  # n_support=8, default MultiresOptions
    args = (pb.robot, pb.times, pb.P, pb.waypoint_indices, pb.waypoint_positions, pb.obstacles)
    same = Problem(*args, deformation=MultiresOptions(n_support=8))
    np.testing.assert_array_equal(same.S, pb.S)
    np.testing.assert_array_equal(same.path(pb.Y0), pb.path(pb.Y0))
    c1 = Problem(*args, n_support=8, deformation=MultiresOptions(join="c2", n_support=30))
    assert c1.S.size == 8 and c1.deformer.options.join == "c2"  # n_support= wins
    with pytest.raises(InputError, match="deformation"):
        Problem(*args, n_support=8, deformation={"join": "c2"})
