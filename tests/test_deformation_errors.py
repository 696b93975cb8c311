"""Bad input gets a WamoptError (and ValueError) naming the argument; inputs never change."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import helix

from wamopt import (
    ConstraintConflictError,
    Deformer,
    NonFiniteError,
    ShapeError,
    UnknownNameError,
    WamoptError,
    arap,
    downsample,
    laplacian,
    lte,
    multires,
    similarity,
)

P = helix(50)
IDX = np.array([0, 25, 49])
POS = P[IDX] + 0.1


def raises(exc, match, fn, *args, **kwargs):
    with pytest.raises(exc, match=match) as info:
        fn(*args, **kwargs)
    assert isinstance(info.value, WamoptError) and isinstance(info.value, ValueError)
    return info.value


@pytest.mark.parametrize("fn", [lte, arap, multires])
def test_bad_paths_and_constraints(fn):
    bad = P.copy()
    bad[7, 1] = np.nan
    err = raises(NonFiniteError, r"P\[7\]", fn, bad, IDX, POS)
    assert err.index == 7
    raises(ShapeError, "P: expected", fn, P[:, 0], IDX, POS)
    raises(ShapeError, "at least 3 points", fn, P[:2], [0], P[:1])
    err = raises(WamoptError, r"indices\[1\]", fn, P, [0, 50], P[:2])
    assert err.value == 50
    raises(WamoptError, "indices", fn, P, [-1, 3], P[:2])
    raises(ShapeError, r"positions: expected an array of shape \(3, 3\)", fn, P, IDX, POS[:2])
    pos = POS.copy()
    pos[1, 0] = np.inf
    raises(NonFiniteError, r"positions\[1\]", fn, P, IDX, pos)
    raises(ConstraintConflictError, "indices", fn, P, [3, 3], [P[3], P[3] + 1])
    raises(WamoptError, "at least 1", fn, P, [], np.zeros((0, 3)))


def test_repeated_index_with_same_position_is_merged():
    np.testing.assert_array_equal(lte(P, [0, 0, 49], P[[0, 0, 49]]), lte(P, [0, 49], P[[0, 49]]))


def test_zero_length_edges_with_scale_weights():
    Q = P.copy()
    Q[11] = Q[10]
    for fn in (
        lambda: lte(Q, IDX, POS, weights="scale"),
        lambda: laplacian(Q, "scale"),
        lambda: arap(Q, IDX, POS, weights="scale"),
    ):
        with pytest.raises(WamoptError, match="edge 10–11") as info:
            fn()
        assert info.value.index == 10
    lte(Q, IDX, POS)  # uniform weights do not need edge lengths


@pytest.mark.parametrize("omega", [0.0, -1.0, math.nan, "x"])
def test_bad_omega(omega):
    raises(WamoptError, "omega", lte, P, IDX, POS, omega=omega)
    raises(WamoptError, "omega", multires, P, IDX, POS, omega=omega)


def test_n_support_out_of_range():
    raises(WamoptError, "n_support", multires, P, IDX, POS, n_support=1)
    raises(WamoptError, "n_support", multires, P, IDX, POS, n_support=51)
    raises(WamoptError, "n_support", downsample, P, 1)
    raises(WamoptError, "n_support", downsample, P, 60)
    raises(
        WamoptError,
        "n_support",
        multires,
        P,
        [0, 10, 20, 30, 49],
        P[[0, 10, 20, 30, 49]],
        n_support=3,
    )


def test_unknown_names_list_the_valid_ones():
    err = raises(UnknownNameError, "'lte', 'multires'", Deformer, P, IDX, method="nope")
    assert "arap" in err.choices
    raises(UnknownNameError, "'tangent'", multires, P, IDX, POS, adaption="x")
    raises(UnknownNameError, "'both', 'none', 'reconstruction'", multires, P, IDX, POS, scaling="x")
    raises(UnknownNameError, "'every', 'fft', 'sma'", downsample, P, 10, method="x")
    raises(UnknownNameError, "join.*'c1', 'c2'", multires, P, IDX, POS, join="c3")
    raises(UnknownNameError, "'scale', 'uniform'", lte, P, IDX, POS, weights="x")
    raises(UnknownNameError, "'E1', 'E2', 'E3', 'E4'", similarity, P, P, "E9")
    raises(WamoptError, "did you mean 'n_support'", multires, P, IDX, POS, n_suport=5)
    raises(WamoptError, "scaling", multires, P, IDX, POS, adaption="arap", scaling="both")


@pytest.mark.parametrize(
    ("option", "own_name"),
    [("downsample", "method"), ("weights", "weights"), ("adaption", "adaption")],
)
def test_unknown_names_are_reported_under_the_callers_argument(option, own_name):
    """``multires(downsample="x")`` names ``downsample``, not the registry's ``method``
    (the argument of ``downsample()``); a close name is suggested."""
    err = raises(UnknownNameError, f"^{option}: expected one of", multires, P, IDX, POS,
                 **{option: "x"})  # fmt: skip
    assert err.argument == option and err.value == "x"
    if own_name != option:
        raises(UnknownNameError, f"^{own_name}: expected", downsample, P, 10, method="x")
    raises(UnknownNameError, "did you mean 'sma'", multires, P, IDX, POS, downsample="smaa")


def test_bad_iterations():
    raises(WamoptError, "iterations", arap, P, IDX, POS, iterations=-1)
    raises(WamoptError, "iterations", multires, P, IDX, POS, iterations=0)
    raises(WamoptError, "iterations", arap, P, IDX, POS, iterations=2.5)


def test_similarity_shapes():
    raises(ShapeError, "P_s", similarity, P, P[:-1])
    raises(
        ShapeError,
        "d in 2/3",
        similarity,
        np.zeros((5, 4)) + np.arange(5)[:, None],
        np.zeros((5, 4)),
    )


@pytest.mark.parametrize("fn", [lte, arap, multires])
def test_inputs_are_never_modified(fn):
    Pc, idx, pos = P.copy(), IDX.copy(), POS.copy()
    fn(Pc, idx, pos)
    np.testing.assert_array_equal(Pc, P)
    np.testing.assert_array_equal(idx, IDX)
    np.testing.assert_array_equal(pos, POS)
