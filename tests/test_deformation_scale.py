"""Paths of any finite magnitude and very large constraint weights.

The deformations are scale-equivariant, ``f(sP, s·C) = s·f(P, C)`` (Eq. (5) with hard
constraints, ARAP, §3.3–3.5), so the result of a scaled problem must be the scaled result —
at 1e-100 as at 1e160, where squares of coordinates under- or overflow. A weight ω far
above any useful soft weight must give the hard-constraint result.
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import rotate_far_half

from wamopt import Deformer, arap, downsample, lte, multires
from wamopt.errors import InputError

ROOT = Path(__file__).resolve().parents[1]


def _problem():
    """A helix sampled at growing spacing: evenly spaced samples would make the choice of
    support points (§3.3) a tie that rounding breaks differently at every scale."""
    t = np.linspace(0.0, 1.0, 200) ** 1.2 * 3 * np.pi
    P = np.c_[np.cos(t), np.sin(t), 0.3 * t]
    idx, pos = rotate_far_half(P)
    idx = np.r_[idx[:2], 100, idx[2:]]
    pos = np.vstack([pos[:2], P[100] + [0.0, 0.3, 0.2], pos[2:]])
    return P, idx, pos


METHODS = {
    "lte": lambda P, i, c, **kw: lte(P, i, c, **kw),
    "arap": lambda P, i, c, **kw: arap(P, i, c, **kw),
    "multires": lambda P, i, c, **kw: multires(P, i, c, **kw),
    "Deformer-multires": lambda P, i, c, **kw: Deformer(P, i, **kw).deform(c),
    "Deformer-lte": lambda P, i, c, **kw: Deformer(P, i, method="lte", **kw).deform(c),
    "Deformer-arap": lambda P, i, c, **kw: Deformer(P, i, method="arap", **kw).deform(c),
}


@pytest.mark.parametrize("s", [1e-100, 1e100, 1e160])
@pytest.mark.parametrize("method", sorted(METHODS))
def test_scale_equivariance(method, s):
    f = METHODS[method]
    P, idx, pos = _problem()
    ref = f(P, idx, pos)
    X = f(P * s, idx, pos * s)
    assert np.isfinite(X).all()
    np.testing.assert_allclose(X / s, ref, rtol=0, atol=1e-9 * np.abs(ref).max())


@pytest.mark.parametrize("s", [1e-300, 1e-100, 1e160, 1e300])
@pytest.mark.parametrize("method", ["every", "sma", "fft"])
def test_downsampling_is_scale_invariant(method, s):
    P, idx, _ = _problem()
    ref = downsample(P, 20, method=method, keep=idx)
    np.testing.assert_array_equal(downsample(P * s, 20, method=method, keep=idx), ref)


@pytest.mark.parametrize("method", ["lte", "arap", "multires"])
def test_path_near_the_float64_limit(method):
    """A path reaching 1.5e308 (its squares are inf): the scaled unit result, finite."""
    P, idx, pos = _problem()
    s = 1.5e308 / np.abs(np.r_[P, pos]).max()
    X = METHODS[method](P * s, idx, pos * s)
    ref = METHODS[method](P, idx, pos)
    assert np.isfinite(X).all()
    np.testing.assert_allclose(X / s, ref, rtol=0, atol=1e-9 * np.abs(ref).max())


@pytest.mark.parametrize("weights", ["uniform", "scale"])
def test_soft_weight_keeps_its_meaning_at_any_scale(weights):
    """The umbrella Laplacians are normalised by their weight sums, so both terms of Eq. (5)
    scale with the coordinates: ``f(sP, sC; ω) = s·f(P, C; ω)`` for soft ω as well."""
    P, idx, pos = _problem()
    s = 1e-100
    X = lte(P * s, idx, pos * s, omega=1.0, weights=weights) / s
    ref = lte(P, idx, pos, omega=1.0, weights=weights)
    assert np.abs(ref[idx] - pos).max() > 1e-3  # soft: the constraints are not met
    np.testing.assert_allclose(X, ref, rtol=0, atol=1e-9 * np.abs(ref).max())
    for adaption in ("tangent", "arun"):  # the coarse level's LTE iterations
        kw = {"omega": 1.0, "weights": weights, "adaption": adaption}
        Xm = multires(P * s, idx, pos * s, **kw) / s
        refm = multires(P, idx, pos, **kw)
        np.testing.assert_allclose(Xm, refm, rtol=0, atol=1e-9 * np.abs(refm).max())


@pytest.mark.parametrize("omega", [1e8, 1e13, 1e15, 1e300])
@pytest.mark.parametrize("method", ["lte", "multires", "Deformer-lte"])
def test_huge_finite_omega_is_a_hard_constraint(method, omega):
    f = METHODS[method]
    P, idx, pos = _problem()
    X = f(P, idx, pos, omega=omega)
    hard = f(P, idx, pos, omega=math.inf)
    np.testing.assert_allclose(X, hard, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(X[idx], pos)


def test_soft_omega_below_the_threshold_stays_soft():
    P, idx, pos = _problem()
    X = lte(P, idx, pos, omega=1e3)
    assert 0 < np.abs(X[idx] - pos).max() < 1e-3


def test_position_far_beyond_the_path_is_rejected():
    P, idx, pos = _problem()
    with pytest.raises(InputError, match=r"^positions: expected coordinates of magnitude"):
        lte(P, idx, pos * 1e30)


def test_scenario_path_beyond_float_range_is_one_line_exit_2():
    out = subprocess.run(
        [
            *(sys.executable, "-m", "wamopt.cli", "run", "scenarios/wam4_ball.toml"),
            *("--quiet", "--no-plot", "--set", "path.start=[1e308,0,0]"),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("wamopt: error: path.start:"), out.stderr


def test_result_beyond_the_float64_range_is_an_input_error():
    """One hard constraint translates the path; here past 1.8e308."""
    P = np.c_[np.linspace(0.0, 1e308, 50), np.zeros(50), np.linspace(0.0, 1e307, 50)]
    with pytest.raises(InputError, match=r"^positions: expected values whose deformed path"):
        lte(P, [0], [[1.7e308, 0.0, 0.0]])
    X = lte(P, [0], [[-1e307, 0.0, 0.0]])  # in range: the exact translation
    np.testing.assert_allclose(X, P + np.array([-1e307, 0.0, 0.0]), rtol=1e-12)
