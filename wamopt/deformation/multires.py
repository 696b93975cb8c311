"""Multiresolution Laplacian trajectory editing, §3.3–3.5 of the paper.

Notation (the paper's; see also :mod:`wamopt.deformation`):

* ``P`` (n, d) original path, ``P'`` (m, d) its support sampling points ``P[S]``;
* ``L'``, ``Δ' = L'P'`` (Eq. (9)): the scale-dependent Laplacian of the support points and
  their Laplacian coordinates; ``T'`` tangents (Eqs. (11)–(12)), ``e'`` edge lengths (Eq. (13));
* the adaption (§3.4) returns ``P̂`` (retargeted support points), ``T̂``, the rotations
  ``R̂_k`` (m, d, d) and the stretch ``ŝ_k = ê_k / e'_k`` of every coarse edge;
* the reconstruction (§3.5) fills in the samples between support points: per segment an
  LTE solve whose Laplacian coordinates are rotated by ``R̂`` interpolated along the segment
  (SLERP), with the two end points and their neighbours fixed by the C¹ boundary
  constraints of Eqs. (14)–(18).

Adaption variants (``adaption=``):

* ``"tangent"`` — the paper's Table 1: alternate the LTE solve of the support points with
  rotating each ``δ'_k`` by the minimal rotation between ``t'_k`` and ``t̂_k``;
* ``"arun"`` — the journal's variant: the same iteration, but each rotation is Arun's fit of
  the support point's 1-ring (fixes the twist a tangent cannot see, journal §3.2);

  both run ``u`` rounds as printed, or (``adaptive``) as long as the coarse E2 of Eq. (8)
  strictly decreases — the iteration's fixed point can be worse than its first iterates on
  strongly turning paths, so the adaptive count keeps the last iterate that lowered it;
* ``"arap"`` — ARAP on the support points (local Arun fits / global solve). Laplacian
  coordinates do not control edge lengths, so the two LTE iterations settle with
  compressed coarse edges; ARAP keeps them, at a cost that is independent of ``n``.

Where a 1-ring cannot fix a rotation (3-D end points, collinear neighbours) the rotation is
the nearest well-determined neighbour's, corrected by the minimal rotation that takes the
rotated tangent onto ``t̂_k``.

Joins (``join=``, how the reconstruction meets at the support points):

* ``"c1"`` — the paper's §3.5: independent segment solves, each with its two ends and the
  C¹ handles of Eq. (18) fixed. The first differences match across a support point, but
  each segment's least-squares residual is its own linear function, so the second
  differences (curvature, and acceleration along a uniformly timed path) jump there.
* ``"c2"`` — one LTE solve (Eq. (5)) of the whole path with every interior row of ``L``,
  the support samples' own rows included, and the support points as hard constraints (no
  handles). The rotated coordinates are continuous across support points (the SLERP ends
  at ``R̂_k`` from both sides; the stretch is interpolated, :func:`join_scale`). The
  residual ``r = L X − D̃`` is then orthogonal to every free column, i.e. its second
  difference vanishes on free samples: ``r`` is one continuous piecewise-linear function
  with kinks only at support points, and the second differences ``−2(D̃ + r)`` (uniform
  weights) are continuous across them. O(n): the banded QR, or for uniform weights the
  closed form of :func:`_c2_closed_form` (a cubic spline's moment equations). The
  displacement a support point causes is a discrete cubic spline's cardinal function:
  it decays by about 0.27 per segment with alternating sign. The two end rows of ``L``
  are left out: they are first differences (``p_0 − p_1``) and would pin the original end
  speed of a path sampled at uniform times, however much its first and last segments
  shrink (on ``wam4_ball`` that was a joint-acceleration peak at both ends with
  ``scaling="none"``); without them ``r`` vanishes at the ends (a natural boundary) and
  the end speed follows the segment, so "none" and "reconstruction" nearly agree.

Scaling (``scaling=``, the paper's Fig. 3): ``"none"``; ``"reconstruction"`` (Scaling1: the
segment's Laplacian coordinates are scaled by ``ŝ_k`` and the tangential part of the C¹
handles by the mean stretch of the two edges at the support point, Eq. (18); with the c2
join the coordinates are scaled by :func:`join_scale`, continuous across support points);
``"both"`` (Scaling2: the support points' Laplacian coordinates are also scaled during the
adaption — only meaningful for the two Laplacian-coordinate adaptions).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp

from wamopt.deformation._multires_kernels import (
    JOIN_C1,
    JOIN_C2,
    NO_IDX,
    adapt_kernel,
    align_unit_edges,
    arap_adapt_kernel,
    reconstruct_c1_kernel,
    reconstruct_c2_kernel,
    segment_tau,
    support_weight_values,
)
from wamopt.deformation.banded import banded_lstsq
from wamopt.deformation.geometry import edge_lengths, tangents
from wamopt.deformation.laplacian import apply_bands, bands_from_edge_weights
from wamopt.errors import InputError, SolverError
from wamopt.registry import Registry

__all__ = ["ADAPTIONS", "JOINS", "SCALINGS", "MultiresPlan"]

#: Adaption variants by name → kernel code.
ADAPTIONS: Registry[int] = Registry("adaption")
ADAPTIONS.register("tangent")(0)
ADAPTIONS.register("arun")(1)
ADAPTIONS.register("arap")(2)

#: Scaling variants by name → (scale in reconstruction, scale in adaption).
SCALINGS: Registry[tuple[bool, bool]] = Registry("scaling")
SCALINGS.register("none")((False, False))
SCALINGS.register("reconstruction")((True, False))
SCALINGS.register("both")((True, True))

#: Reconstruction joins by name → kernel code (module docstring).
JOINS: Registry[int] = Registry("join")
JOINS.register("c1")(JOIN_C1)
JOINS.register("c2")(JOIN_C2)


class MultiresPlan:
    """Everything of the multiresolution method that depends only on the path, the
    constraint indices and the options; :meth:`deform` does the rest.

    Parameters
    ----------
    P : array, shape (n, d)
        Validated path [m], ``d`` in {2, 3}.
    idx : array of int64, shape (p,)
        Validated constraint indices (sorted, unique).
    S : array of int64, shape (m,)
        Support indices (contain 0, n − 1 and ``idx``).
    adaption, scaling, weights, join : str
        Variant names (validated by the caller).
    iterations : int
        Adaption iterations: ARAP rounds, or ``u`` of Table 1 — its cap if ``adaptive``.
    omega : float
        Constraint weight (``inf`` = hard).
    bands : tuple of arrays
        The fine Laplacian bands for ``weights``.
    adaptive : bool
        "tangent"/"arun" only: stop the Table 1 iteration when the coarse E2 stops
        decreasing (:func:`adapt`) instead of running ``iterations`` rounds.

    Attributes
    ----------
    last_iterations : int
        Iterations whose result the last :meth:`adapt` returned (0 before the first).
    """

    def __init__(
        self,
        P: np.ndarray,
        idx: np.ndarray,
        S: np.ndarray,
        *,
        adaption: str,
        scaling: str,
        weights: str,
        iterations: int,
        omega: float,
        bands: tuple[np.ndarray, np.ndarray, np.ndarray],
        join: str = "c1",
        adaptive: bool = False,
    ) -> None:
        self.P = P
        self.S = S
        n, d = P.shape
        m = S.shape[0]
        self.variant = ADAPTIONS.get(adaption)
        self.scale_recon, self.scale_adapt = SCALINGS.get(scaling)
        if self.scale_adapt and self.variant == ADAPTIONS.get("arap"):
            raise InputError(
                "scaling",
                '"none" or "reconstruction" with adaption="arap" (ARAP keeps edge lengths itself)',
                scaling,
            )
        self.join = JOINS.get(join)
        self.on_support = np.zeros(n, dtype=np.bool_)
        self.on_support[S] = True
        # c2 rows: all of L but the two end rows, which are first differences and would hold
        # the original end speed however much the first and last segments stretch
        self.row_w = np.ones(n)
        self.row_w[0] = self.row_w[-1] = 0.0
        self.adaptive = adaptive and self.variant != ADAPTIONS.get("arap")
        self.iterations = iterations
        self.last_iterations = 0
        self.warm_start = True
        self.omega = omega
        self.uniform = weights == "uniform"
        self.bands = bands
        self.delta = apply_bands(*bands, P)
        self.tau = segment_tau(P, S)
        # Coarse level: scale-dependent weights as in Eq. (9).
        Pc = np.ascontiguousarray(P[S])
        ec = edge_lengths(Pc)
        tiny = np.flatnonzero(ec <= 1e-12 * max(1.0, float(np.abs(Pc).max())))
        if tiny.size:
            k = int(tiny[0])
            raise InputError(
                "n_support",
                "support points at distinct positions",
                f"samples {int(S[k])} and {int(S[k + 1])} coincide",
            )
        self.Pc = Pc
        self.ec = ec
        self.wc = 1.0 / ec
        # Coarse ARAP weighs relative edge errors (1/l²): coarse edges range from one fine
        # edge (adjacent constrained samples) to a whole segment, and with 1/l weights the
        # short ones — which carry the end orientations a user fixes — would not count.
        self.wa = self.wc * self.wc
        self.cbands = bands_from_edge_weights(self.wc)
        self.delta_c = apply_bands(*self.cbands, Pc)
        self.Tc = np.empty_like(Pc)
        tangents(Pc, self.Tc)
        self.cpos = np.searchsorted(S, idx).astype(np.int64)
        self.fixed = np.zeros(m, dtype=np.bool_)
        if math.isinf(omega):
            self.fixed[self.cpos] = True
        if self.adaptive and self.fixed.all():
            # every iterate is the hard positions (the optimiser's setting, where the
            # Jacobian takes P̂ = Y): the second would only confirm the first
            self.iterations = 1
        self._out_shape = (n, d)
        self._weights: sp.csr_array | None = None

    def adapt(self, pos: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Run the adaption for constraint positions ``pos`` (p, d): ``P̂, R̂, ŝ, T̂``."""
        m, d = self.Pc.shape
        Phat = np.empty((m, d))
        Rhat = np.empty((m, d, d))
        shat = np.ones(m - 1)
        That = np.empty((m, d))
        taken = np.zeros(1, dtype=np.int64)
        fixval = np.zeros((m, d))
        if math.isinf(self.omega):
            fixval[self.cpos] = pos
            cidx, cval, cw = NO_IDX, pos[:0], 1.0
        else:
            cidx, cval, cw = self.cpos, pos, self.omega
        if self.variant == ADAPTIONS.get("arap"):
            rc = arap_adapt_kernel(
                self.Pc, self.wa, *self.cbands, self.delta_c, self.Tc, self.ec, self.fixed,
                fixval, cidx, cval, cw, self.iterations, self.warm_start, Phat, Rhat, shat,
                That, taken,
            )  # fmt: skip
        else:
            rc = adapt_kernel(
                self.Pc, self.wc, *self.cbands, self.delta_c, self.Tc, self.ec, self.fixed,
                fixval, cidx, cval, cw, self.variant, self.iterations, self.adaptive,
                self.scale_adapt, Phat, Rhat, shat, That, taken,
            )  # fmt: skip
        if rc != 0:
            raise SolverError("the support-point system is singular")
        self.last_iterations = int(taken[0])
        align_unit_edges(Rhat, Phat, self.P, self.S, np.empty(m, dtype=np.int64))
        return Phat, Rhat, shat, That

    def support_weights(self) -> sp.csr_array:
        """The linear map from support points to the path for fixed rotations.

        The reconstruction (§3.5) is linear in ``P̂`` once ``R̂, ŝ, T̂`` are fixed: every
        sample of segment ``k`` is ``X_i = α_i p̂_k + (1 − α_i) p̂_{k+1} + r_i(R̂, ŝ)``, the
        same scalar weights in every coordinate (the C¹ handles move with their support
        point). With the c2 join every ``X_i`` is a combination of all ``p̂_k`` (one global
        solve; the weights decay away from sample ``i``). Returns ``W``,
        ``scipy.sparse.csr_array, shape (n, m)``, with
        ``X(P̂ + dP̂) − X(P̂) = W dP̂`` exactly for fixed rotations — what an optimiser moving
        the support points needs for its gradient (``∂c/∂P̂ = Wᵀ ∂c/∂X``).
        """
        if self._weights is None and self.join == JOIN_C2:
            # one global solve: every support point moves the whole path (the columns of
            # the c2 solve's response to unit support positions, Laplacian coordinates 0)
            n, m = self._out_shape[0], self.S.size
            fixval = np.zeros((n, m))
            fixval[self.S, np.arange(m)] = 1.0
            W = np.empty((n, m))
            zero = np.zeros((n, m))
            banded_lstsq(*self.bands, zero, self.row_w, self.on_support, fixval, NO_IDX,
                         zero[:0], 1.0, W)  # fmt: skip
            self._weights = sp.csr_array(W)
        if self._weights is None:
            n = self._out_shape[0]
            alpha = support_weight_values(self.S, n, self.uniform, *self.bands)
            seg = np.searchsorted(self.S, np.arange(n), side="right") - 1
            seg = np.minimum(seg, self.S.size - 2)
            is_support = np.zeros(n, dtype=bool)
            is_support[self.S] = True
            rows = np.arange(n)
            left = np.where(is_support, 0.0, alpha)
            left[self.S[:-1]] = 1.0
            right = np.where(is_support, 0.0, 1.0 - alpha)
            right[-1] = 1.0
            data = np.concatenate([left, right])
            r = np.concatenate([rows, rows])
            c = np.concatenate([seg, seg + 1])
            keep = data != 0.0
            self._weights = sp.csr_array((data[keep], (r[keep], c[keep])), shape=(n, self.S.size))
        return self._weights

    def reconstruct(
        self, Phat: np.ndarray, Rhat: np.ndarray, shat: np.ndarray, That: np.ndarray
    ) -> np.ndarray:
        """§3.5 for given adaption outputs: the full path, ``array, shape (n, d)`` [m]."""
        X = np.empty(self._out_shape)
        reconstruct = reconstruct_c2_kernel if self.join == JOIN_C2 else reconstruct_c1_kernel
        rc = reconstruct(
            self.P,
            self.S,
            self.delta,
            self.tau,
            np.ascontiguousarray(Phat, dtype=np.float64),
            np.ascontiguousarray(Rhat, dtype=np.float64),
            np.ascontiguousarray(shat, dtype=np.float64),
            np.ascontiguousarray(That, dtype=np.float64),
            self.scale_recon,
            self.uniform,
            self.join,
            self.on_support,
            self.row_w,
            *self.bands,
            X,
        )
        if rc != 0:  # pragma: no cover - fixed segment ends make every solve regular
            raise SolverError("a reconstruction solve is singular")
        return X

    def deform(self, pos: np.ndarray) -> np.ndarray:
        """The deformed path, ``array, shape (n, d)`` [m], for validated ``pos`` (p, d)."""
        return self.reconstruct(*self.adapt(pos))
