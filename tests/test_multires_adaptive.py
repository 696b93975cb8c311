"""The adaption's iteration count (§3.4, Table 1): fixed ``u`` and the adaptive default.

The case is a 2-turn helix (n = 600) whose far half is rotated by 60° and lifted 0.3 m
through four constraints (both end pairs). On it the Table 1 iteration as printed diverges:
its coarse E2 falls once, then grows for tens of rounds. The adaptive default iterates
while the coarse E2 decreases and keeps the last iterate that lowered it.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import helix, rotate_far_half

from wamopt import Deformer, lte, multires, similarity
from wamopt.deformation._multires_kernels import NO_IDX, align_unit_edges, fix_degenerate
from wamopt.deformation.banded import banded_lstsq
from wamopt.deformation.deformer import ADAPTIVE_CAP
from wamopt.deformation.geometry import tangents
from wamopt.deformation.rings import ring_rotations
from wamopt.deformation.rotations import minimal_rotation
from wamopt.errors import InputError

LAPLACIAN_ADAPTIONS = ["tangent", "arun"]


@pytest.fixture(scope="module")
def lifted_helix():
    P = helix(600, turns=2.0)
    idx, pos = rotate_far_half(P)
    pos[2:] += [0.0, 0.0, 0.3]
    return P, idx, pos


def _e2(P, X):
    return similarity(P, X, "E2")


def _table1(plan, pos, u):
    """Table 1 as printed, ``u`` rounds, written out in Python (hard constraints): the
    reference for ``iterations=u``."""
    m, d = plan.Pc.shape
    fixval = np.zeros((m, d))
    fixval[plan.cpos] = pos
    delta_hat = plan.delta_c.copy()
    Phat, That = np.empty((m, d)), np.empty((m, d))
    Rhat = np.empty((m, d, d))
    shat = np.ones(m - 1)
    cond, origin = np.empty(m), np.empty(m, dtype=np.int64)
    for _ in range(u):
        banded_lstsq(*plan.cbands, delta_hat, np.ones(m), plan.fixed, fixval, NO_IDX,
                     pos[:0], 1.0, Phat)  # fmt: skip
        tangents(Phat, That)
        shat = np.linalg.norm(np.diff(Phat, axis=0), axis=1) / plan.ec
        if plan.variant == 0:
            for k in range(m):
                minimal_rotation(plan.Tc[k], That[k], Rhat[k])
        else:
            ring_rotations(plan.Pc, Phat, plan.wc, Rhat, cond)
            fix_degenerate(Rhat, cond, plan.Tc, That, origin)
        # the mean stretch of the coarse edges at each support point (Scaling2 only)
        s_ext = np.r_[shat[0], shat, shat[-1]]
        f = 0.5 * (s_ext[:-1] + s_ext[1:]) if plan.scale_adapt else np.ones(m)
        delta_hat = f[:, None] * np.einsum("krc,kc->kr", Rhat, plan.delta_c)
    align_unit_edges(Rhat, Phat, plan.P, plan.S, np.empty(m, dtype=np.int64))
    return Phat, plan.reconstruct(Phat, Rhat, shat, That)


@pytest.mark.parametrize("adaption", LAPLACIAN_ADAPTIONS)
@pytest.mark.parametrize("scaling", ["none", "both"])
@pytest.mark.parametrize("u", [1, 3, 7])
def test_fixed_iterations_are_table1_as_printed(lifted_helix, adaption, scaling, u):
    P, idx, pos = lifted_helix
    d = Deformer(P, idx, adaption=adaption, scaling=scaling, iterations=u)
    assert not d.plan.adaptive
    X = d.deform(pos)
    assert d.plan.last_iterations == u
    _, X_ref = _table1(d.plan, pos, u)
    np.testing.assert_allclose(X, X_ref, rtol=0.0, atol=1e-12)


def _coarse_e2(plan, Phat):
    # Eq. (8) on the support points with the coarse (scale, 1/e') weights of Eq. (9)
    return similarity(plan.Pc, Phat, "E2", weights="scale")


@pytest.mark.parametrize("adaption", LAPLACIAN_ADAPTIONS)
@pytest.mark.parametrize("scaling", ["none", "reconstruction"])
@pytest.mark.parametrize("n_support", [8, None, 100])
def test_adaptive_default_stops_where_the_coarse_e2_stops_falling(
    lifted_helix, adaption, scaling, n_support
):
    """The default is the fixed-``u`` result for the ``u`` found by an independent loop:
    the last round before the coarse E2 first fails to decrease (at most the cap)."""
    P, idx, pos = lifted_helix
    opts = dict(adaption=adaption, scaling=scaling, n_support=n_support)
    d = Deformer(P, idx, **opts)
    assert d.plan.adaptive
    X = d.deform(pos)
    plan = Deformer(P, idx, iterations=1, **opts).plan
    errors = [_coarse_e2(plan, _table1(plan, pos, 1)[0])]
    for u in range(2, ADAPTIVE_CAP + 1):
        errors.append(_coarse_e2(plan, _table1(plan, pos, u)[0]))
        if not errors[-1] < errors[-2]:
            errors.pop()
            break
    u_star = len(errors)
    assert d.plan.last_iterations == u_star
    np.testing.assert_allclose(X, _table1(plan, pos, u_star)[1], rtol=0.0, atol=1e-12)
    assert errors[-1] <= errors[0]


def test_adaptive_tangent_halves_lte_on_the_lifted_helix(lifted_helix):
    """The paper's variant at its defaults (the adaptive iteration count, and Scaling1,
    the default scaling of the Laplacian-coordinate adaptions): E2 ≤ 0.5× plain LTE's
    (ω = 1e3)."""
    P, idx, pos = lifted_helix
    e_lte = _e2(P, lte(P, idx, pos, omega=1e3))
    X = multires(P, idx, pos, adaption="tangent")
    np.testing.assert_array_equal(
        X, multires(P, idx, pos, adaption="tangent", scaling="reconstruction")
    )
    assert np.abs(X[idx] - pos).max() < 1e-9
    assert _e2(P, X) <= 0.5 * e_lte


@pytest.mark.parametrize(("adaption", "scaling"), [("arap", "none"), ("tangent", "reconstruction"),
                                                  ("arun", "reconstruction")])  # fmt: skip
def test_the_default_scaling_is_the_adaptions_measured_best(adaption, scaling):
    from wamopt.deformation.deformer import MultiresOptions

    assert MultiresOptions(adaption=adaption).scaling == scaling
    assert MultiresOptions(adaption=adaption, scaling="none").scaling == "none"


@pytest.mark.parametrize("adaption", LAPLACIAN_ADAPTIONS)
@pytest.mark.parametrize("scaling", ["none", "reconstruction"])
def test_adaptive_default_improves_on_one_round_with_a_fine_coarse_level(
    lifted_helix, adaption, scaling
):
    """With 100 support points one round leaves E2 at 0.75× LTE's or worse; the default's
    second round lowers it by a quarter or more (Arun with Scaling1: below half LTE's)."""
    P, idx, pos = lifted_helix
    opts = dict(adaption=adaption, scaling=scaling, n_support=100)
    e_1 = _e2(P, multires(P, idx, pos, iterations=1, **opts))
    d = Deformer(P, idx, **opts)
    e_default = _e2(P, d.deform(pos))
    assert d.plan.last_iterations > 1
    assert e_default <= 0.75 * e_1
    if adaption == "arun" and scaling == "reconstruction":
        # one round misses half of LTE's E2, the default meets it
        assert e_1 > 0.5 * _e2(P, lte(P, idx, pos, omega=1e3)) >= e_default


@pytest.mark.parametrize("adaption", LAPLACIAN_ADAPTIONS)
@pytest.mark.parametrize("scaling", ["none", "both"])
def test_adaptive_default_does_not_diverge_where_table1_does(lifted_helix, adaption, scaling):
    """Fixed ``u`` diverges (E2 grows several-fold by u = 10); the default's coarse E2 is at
    most the first round's and its path's E2 stays at the first round's level. (The path's
    E2 is not bounded by the first round's: here the second round lowers the coarse E2
    and raises the path's slightly, 0.1 % for "tangent" without scaling.)"""
    P, idx, pos = lifted_helix
    opts = dict(adaption=adaption, scaling=scaling)
    fixed = {u: Deformer(P, idx, iterations=u, **opts) for u in (1, 10, ADAPTIVE_CAP)}
    e = {u: _e2(P, d.deform(pos)) for u, d in fixed.items()}
    assert e[10] > 3.0 * e[1] and e[ADAPTIVE_CAP] > 3.0 * e[1]  # Table 1 as printed diverges
    d = Deformer(P, idx, **opts)
    e_default = _e2(P, d.deform(pos))
    assert np.isfinite(e_default)
    assert e_default < e[10] / 3.0
    coarse_1 = _coarse_e2(fixed[1].plan, fixed[1].plan.adapt(pos)[0])
    assert _coarse_e2(d.plan, d.plan.adapt(pos)[0]) <= coarse_1


@pytest.mark.parametrize("adaption", LAPLACIAN_ADAPTIONS)
def test_adaptive_default_with_every_support_point_fixed_is_one_round(adaption, rng):
    """The optimiser's setting: every iterate is the hard positions, so one round is the
    whole adaption for any count (what the Jacobian, derived at ``P̂ = Y``, assumes)."""
    P = helix(200, turns=2.0)
    S = np.arange(0, 200, 10)
    S[-1] = 199
    d = Deformer(P, S, n_support=S.size, adaption=adaption, scaling="both")
    Y = P[S] + rng.normal(scale=0.02, size=(S.size, 3))
    X = d.deform(Y)
    assert d.plan.last_iterations == 1
    for u in (1, 4):
        fixed = Deformer(P, S, n_support=S.size, adaption=adaption, scaling="both", iterations=u)
        np.testing.assert_array_equal(fixed.deform(Y), X)


@pytest.mark.parametrize("bad", [0, -1, 2.5, True, "3"])
def test_iterations_must_be_a_positive_integer_or_none(lifted_helix, bad):
    P, idx, pos = lifted_helix
    with pytest.raises(InputError, match=r"iterations.*an integer") as info:
        multires(P, idx, pos, adaption="tangent", iterations=bad)
    assert "\n" not in str(info.value)
