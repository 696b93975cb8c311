"""Reusable deformers: precompute once per path and constraint indices, deform many times.

The real-time use of the method: an optimiser or an interactive user moves the same
constrained samples again and again. :class:`Deformer` computes everything that depends
only on the path, the constrained indices and the options once (Laplacians, downsampling,
segment parameters, the coarse structure) and :meth:`Deformer.deform` only runs the parts
that depend on the constraint positions.

Methods are chosen by name (``method=``): ``"lte"`` (Eq. (5)), ``"arap"`` (the
Sorkine–Alexa baseline) and ``"multires"`` (§3.3–3.5); each has a frozen options class.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from wamopt._validate import (
    OMEGA_HARD,
    as_constraints,
    as_indices,
    as_int,
    as_points,
    as_positive,
    from_normalised,
    scale_exponent,
    to_normalised,
)
from wamopt.deformation.arap import arap_kernel
from wamopt.deformation.downsample import DOWNSAMPLERS, support_indices
from wamopt.deformation.laplacian import WEIGHTS, apply_bands, edge_weights, laplacian_bands
from wamopt.deformation.lte import solve_lte
from wamopt.deformation.multires import ADAPTIONS, JOINS, SCALINGS, MultiresPlan
from wamopt.errors import InputError, SolverError, UnknownNameError
from wamopt.registry import Registry

__all__ = [
    "METHODS",
    "ArapOptions",
    "Deformer",
    "LteOptions",
    "MultiresOptions",
    "arap",
    "auto_n_support",
    "lte",
    "multires",
]

#: Cap of the adaptive Table 1 iteration ("tangent"/"arun" with ``iterations=None``). The
#: Laplacian-coordinate iteration is a fixed-point iteration whose fixed point can be worse
#: than its first iterates on strongly turning paths (on the helix benchmarks the coarse E2
#: falls for one to a few rounds, then grows for tens of rounds), so by default it runs
#: while the coarse E2 (Eq. (8) on the support points) strictly decreases and keeps the
#: last iterate that lowered it; the cap bounds the cost where it keeps decreasing slowly.
ADAPTIVE_CAP = 20

#: Default iterations of ``adaption="arap"``: ARAP's local/global rounds only ever lower its
#: energy; warm-started from the coarse LTE solution, 10 rounds bring the full path's E2 to
#: 0.1–0.6× that of fine ARAP with 10 iterations (n = 500 … 10⁴).
ARAP_ITERATIONS = 10


def auto_n_support(n: int, n_required: int) -> int:
    """Default number of support points for ``n`` samples.

    One support point per 10 samples, at least 8 and at most 64 (the coarse cost grows with
    it, the reconstruction interpolates rotations between support points, so it must
    resolve the path's bends, not its sampling), never fewer than the required points and
    never more than ``n``.
    """
    return min(n, max(n_required, min(64, max(8, n // 10))))


@dataclass(frozen=True)
class LteOptions:
    """Options of ``method="lte"``: constraint weight ``omega`` (``inf`` = hard), ``weights``."""

    omega: float = math.inf
    weights: str = "uniform"

    def __post_init__(self) -> None:
        object.__setattr__(self, "omega", as_positive(self.omega, "omega", allow_inf=True))
        WEIGHTS.check(self.weights, "weights")


@dataclass(frozen=True)
class ArapOptions:
    """Options of ``method="arap"``: local/global ``iterations`` (≥ 0) and ``weights``."""

    iterations: int = 10
    weights: str = "uniform"

    def __post_init__(self) -> None:
        as_int(self.iterations, "iterations", lo=0)
        WEIGHTS.check(self.weights, "weights")


@dataclass(frozen=True)
class MultiresOptions:
    """Options of ``method="multires"`` (see :mod:`wamopt.deformation.multires`).

    Attributes
    ----------
    n_support : int or None
        Number of support points in ``[2, n]``; ``None`` = :func:`auto_n_support`.
    downsample : {"every", "sma", "fft"}
        Downsampling method (§3.3).
    adaption : {"tangent", "arun", "arap"}
        Adaption variant (§3.4). Default "arap": it measures best (lowest E2).
    iterations : int or None
        Adaption iterations. ``None`` (default): for "tangent"/"arun" iterate Table 1 while
        the coarse E2 decreases, at most ``ADAPTIVE_CAP`` rounds, and keep the last iterate
        that lowered it (never above the first iterate's coarse E2); for "arap"
        ``ARAP_ITERATIONS`` rounds. An integer ``u ≥ 1``: exactly ``u`` rounds (Table 1 as
        printed, which can diverge on strongly turning paths).
    scaling : {"none", "reconstruction", "both"} or None
        Scaling variant (Fig. 3). ``None`` (default): the measured best for the adaption —
        "none" for "arap" (ARAP keeps the coarse edges' lengths, and Scaling1 measured a
        slightly higher E2, 2.38e-4 vs 2.34e-4 on the helix benchmark, and a 0.4 % sharper
        turn at support points); "reconstruction" (Scaling1) for "tangent" and "arun", whose
        coarse edges stretch (on a 2-turn helix whose far half is rotated by 60° and lifted
        0.3 m, the tangent adaption's E2 is 0.49× plain LTE's with it, 0.66× without).
    omega : float
        Constraint weight, ``inf`` (default) = hard constraints.
    weights : {"uniform", "scale"}
        Umbrella weights of the fine Laplacian used in the reconstruction.
    join : {"c1", "c2"}
        How the reconstruction (§3.5) joins the segments at the support points: "c1" (the
        default) the paper's per-segment solves with the C¹ handles of Eq. (18); "c2" one
        LTE solve of the whole path with the support points hard, curvature-continuous
        across them and with no handle that keeps an original edge length (sample spacing
        is tool speed). Same cost as c1; helix E2 0.8× c1's at n = 500, 1.2–1.3× at
        n ≥ 10⁴.
    """

    n_support: int | None = None
    downsample: str = "sma"
    adaption: str = "arap"
    iterations: int | None = None
    scaling: str | None = None
    omega: float = math.inf
    weights: str = "uniform"
    join: str = "c1"

    def __post_init__(self) -> None:
        if self.n_support is not None:
            as_int(self.n_support, "n_support", lo=2)
        DOWNSAMPLERS.check(self.downsample, "downsample")
        ADAPTIONS.check(self.adaption, "adaption")
        if self.iterations is not None:
            as_int(self.iterations, "iterations", lo=1)
        if self.scaling is None:
            default = "none" if self.adaption == "arap" else "reconstruction"
            object.__setattr__(self, "scaling", default)
        SCALINGS.check(self.scaling, "scaling")
        object.__setattr__(self, "omega", as_positive(self.omega, "omega", allow_inf=True))
        WEIGHTS.check(self.weights, "weights")
        JOINS.check(self.join, "join")
        if self.scaling == "both" and self.adaption == "arap":
            raise InputError(
                "scaling",
                '"none" or "reconstruction" with adaption="arap" (ARAP keeps edge lengths itself)',
                self.scaling,
            )


class _LtePlan:
    def __init__(self, P: np.ndarray, idx: np.ndarray, opt: LteOptions) -> None:
        self.bands = laplacian_bands(P, opt.weights)
        self.delta = apply_bands(*self.bands, P)
        self.idx = idx
        self.omega = opt.omega

    def deform(self, pos: np.ndarray) -> np.ndarray:
        return solve_lte(self.bands, self.delta, self.idx, pos, self.omega)


class _ArapPlan:
    def __init__(self, P: np.ndarray, idx: np.ndarray, opt: ArapOptions) -> None:
        n, d = P.shape
        self.P = P
        self.idx = idx
        self.iterations = opt.iterations
        self.w = edge_weights(P, opt.weights)
        self.fixed = np.zeros(n, dtype=np.bool_)
        self.fixed[idx] = True
        self.soft_w2 = np.zeros(n)
        self.soft_val = np.zeros((n, d))

    def deform(self, pos: np.ndarray) -> np.ndarray:
        n, d = self.P.shape
        fixval = np.zeros((n, d))
        fixval[self.idx] = pos
        X = np.empty((n, d))
        R = np.empty((n, d, d))
        rc = arap_kernel(
            self.P, self.w, self.fixed, fixval, self.soft_w2, self.soft_val, self.iterations, X, R
        )
        if rc != 0:  # pragma: no cover - at least one constraint is enforced
            raise SolverError("the ARAP system is singular")
        return X


def _multires_plan(P: np.ndarray, idx: np.ndarray, opt: MultiresOptions) -> MultiresPlan:
    n = P.shape[0]
    n_required = np.union1d([0, n - 1], idx).size
    if opt.n_support is None:
        m = auto_n_support(n, n_required)
    else:
        m = as_int(opt.n_support, "n_support", lo=2, hi=n)
    S = support_indices(P, m, opt.downsample, idx)
    adaptive = opt.iterations is None and opt.adaption != "arap"
    if opt.iterations is not None:
        iterations = opt.iterations
    else:
        iterations = ADAPTIVE_CAP if adaptive else ARAP_ITERATIONS
    return MultiresPlan(
        P,
        idx,
        S,
        adaption=opt.adaption,
        scaling=opt.scaling,
        weights=opt.weights,
        iterations=iterations,
        omega=opt.omega,
        bands=laplacian_bands(P, opt.weights),
        join=opt.join,
        adaptive=adaptive,
    )


#: Deformation methods by name → (options class, plan builder, dimensions supported).
METHODS: Registry = Registry("method")
METHODS.register("lte")((LteOptions, _LtePlan, None))
METHODS.register("arap")((ArapOptions, _ArapPlan, (2, 3)))
METHODS.register("multires")((MultiresOptions, _multires_plan, (2, 3)))


def _plan_options(opt: Any) -> Any:
    """``opt`` for the plan: ``ω ≥ OMEGA_HARD`` becomes a hard constraint (``inf``).

    ω needs no conversion to the plan's units: the umbrella Laplacians (Eqs. (1), (9)) are
    normalised by their weight sums, so both terms of Eq. (5) scale with the coordinates.
    (Only the coarse ARAP energy of ``adaption="arap"`` weighs a soft ω against 1/l²-weighted
    edges; for paths of extreme magnitude its ω acts in the plan's units.)
    """
    omega = getattr(opt, "omega", None)
    if omega is None or omega < OMEGA_HARD:
        return opt
    return dataclasses.replace(opt, omega=math.inf)


def _make_options(method: str, cls: type, options: dict[str, Any]) -> Any:
    valid = [f.name for f in dataclasses.fields(cls)]
    for key in options:
        if key not in valid:
            raise UnknownNameError(key, key, valid, kind=f"option of method {method!r}")
    return cls(**options)


class Deformer:
    """A deformation of one path with a fixed set of constrained samples.

    Parameters
    ----------
    P : array_like, shape (n, d)
        Original path [m], ``n ≥ 3`` (``d`` in {2, 3} for "arap" and "multires").
    indices : array_like of int, shape (p,)
        Constrained samples, ``p ≥ 1`` (repeats allowed if their positions agree).
    method : {"lte", "arap", "multires"}
        Deformation method.
    **options
        The method's options (:class:`LteOptions`, :class:`ArapOptions`,
        :class:`MultiresOptions`).

    Paths of extreme magnitude are divided by a power of two first (exact; the methods are
    scale-equivariant) and the result multiplied back, see
    :func:`wamopt._validate.scale_exponent`; :attr:`plan` works in those units. A weight
    ``omega ≥ 1e8`` acts as a hard constraint (``OMEGA_HARD``).

    Examples
    --------
    >>> import numpy as np
    >>> t = np.linspace(0, 2 * np.pi, 200)
    >>> P = np.c_[t, np.sin(t), 0 * t]
    >>> d = Deformer(P, [0, 100, 199])
    >>> X = d.deform(P[[0, 100, 199]] + [0, 0, 0.2])
    >>> bool(np.allclose(X[100], P[100] + [0, 0, 0.2]))
    True
    """

    def __init__(self, P: Any, indices: Any, *, method: str = "multires", **options: Any) -> None:
        cls, build, dims = METHODS.get(method)
        self.options = _make_options(method, cls, options)
        self.method = method
        self._P = as_points(P, dims=dims)
        n = self._P.shape[0]
        self._raw_indices = as_indices(indices, n, min_count=1)
        self.indices = np.unique(self._raw_indices)
        self._e = scale_exponent(self._P)
        Pn = to_normalised(self._P, self._e, "P")
        self._plan = build(Pn, self.indices, _plan_options(self.options))

    @property
    def scale_exponent(self) -> int:
        """``e``: :attr:`plan` works in coordinates divided by ``2**e`` (0 unless the path's
        magnitude is extreme)."""
        return self._e

    @property
    def path(self) -> np.ndarray:
        """The original path, ``array, shape (n, d)`` [m] (a copy)."""
        return self._P.copy()

    @property
    def support_indices(self) -> np.ndarray | None:
        """Support sample indices (multires only), ``array of int64, shape (m,)``."""
        S = getattr(self._plan, "S", None)
        return None if S is None else S.copy()

    @property
    def plan(self) -> Any:
        """The method's precomputed plan (for the optimiser and diagnostics), in coordinates
        divided by ``2**scale_exponent``."""
        return self._plan

    def deform(self, positions: Any) -> np.ndarray:
        """The deformed path for new constraint positions.

        Parameters
        ----------
        positions : array_like, shape (p, d)
            Positions [m] of the constrained samples, in the order of ``indices``.

        Returns
        -------
        array, shape (n, d)
            The deformed path [m].
        """
        n, d = self._P.shape
        _, pos = as_constraints(self._raw_indices, positions, n, d)
        X = self._plan.deform(to_normalised(pos, self._e, "positions"))
        return from_normalised(X, self._e, "positions")


def multires(P: Any, indices: Any, positions: Any, **options: Any) -> np.ndarray:
    """Multiresolution Laplacian trajectory editing (§3.3–3.5) in one call.

    ``multires(P, indices, positions, **options)`` equals
    ``Deformer(P, indices, method="multires", **options).deform(positions)``; see
    :class:`MultiresOptions` for the options (``n_support``, ``downsample``, ``adaption``,
    ``iterations``, ``scaling``, ``omega``, ``weights``, ``join``).

    Returns
    -------
    array, shape (n, d)
        The deformed path [m].
    """
    return Deformer(P, indices, method="multires", **options).deform(positions)


def lte(
    P: Any,
    indices: Any,
    positions: Any,
    *,
    omega: float = math.inf,
    weights: str = "uniform",
) -> np.ndarray:
    """Deform a path by Laplacian trajectory editing, Eq. (5).

    Parameters
    ----------
    P : array_like, shape (n, d)
        Original path [m], ``n ≥ 3``.
    indices : array_like of int, shape (p,)
        Constrained samples, ``p ≥ 1``.
    positions : array_like, shape (p, d)
        Their new positions [m].
    omega : float, optional
        Constraint weight ``ω > 0``; ``numpy.inf`` (default) = hard constraints, met exactly
        (as is any ``ω ≥ 1e8``, see :class:`Deformer`).
    weights : {"uniform", "scale"}
        Umbrella weights of the Laplacian (Eq. (1)).

    Returns
    -------
    array, shape (n, d)
        The deformed path ``P_s`` [m].
    """
    return Deformer(P, indices, method="lte", omega=omega, weights=weights).deform(positions)


def arap(
    P: Any,
    indices: Any,
    positions: Any,
    *,
    iterations: int = 10,
    weights: str = "uniform",
) -> np.ndarray:
    """ARAP deformation of the path ``P`` with hard positional constraints.

    Parameters
    ----------
    P : array_like, shape (n, d)
        Original path [m], ``d`` in {2, 3}, ``n ≥ 3``.
    indices : array_like of int, shape (p,)
        Constrained samples, ``p ≥ 1``.
    positions : array_like, shape (p, d)
        Their new positions [m], met exactly.
    iterations : int
        Local/global rounds after the initial membrane solve (``≥ 0``).
    weights : {"uniform", "scale"}
        Edge weights ``w_ij`` (1 or ``1/l_ij``).

    Returns
    -------
    array, shape (n, d)
        The deformed path [m].
    """
    d = Deformer(P, indices, method="arap", iterations=iterations, weights=weights)
    return d.deform(positions)
