"""The lower level: Laplacian trajectory deformation (§3 of the paper).

Notation, used throughout this package
--------------------------------------
``P``       original path, ``array, shape (n, d)`` [m], samples ``p_1 … p_n`` (d = 2 or 3;
            the Laplacian/LTE parts work for any d ≥ 1). Rows are samples.
``N_i``     neighbours of sample ``i`` on the path graph: ``{i − 1, i + 1}`` ∩ [0, n).
``w_ij``    umbrella weights, Eq. (1): ``1`` ("uniform") or ``1/‖p_i − p_j‖`` ("scale").
``L``       Laplacian matrix, Eq. (3), tridiagonal, rows sum to zero.
``Δ``       Laplacian coordinates ``L P``, Eqs. (2) and (4), rows ``δ_i``.
``P̄, C``   positional constraints ``p_i = c_i`` (Eqs. (6)–(7)); here ``indices`` (p,) and
            ``positions`` (p, d).
``ω``       constraint weight of Eq. (5); ``inf`` = hard constraints.
``E1…E4``   similarity measures (§3.2; E2 is Eq. (8)).
``S, P'``   support sample indices (m,) and support points ``P[S]`` (§3.3).
``L', Δ'``  their scale-weighted Laplacian and coordinates, Eq. (9).
``T', e'``  tangents and edge lengths of ``P'``, Eqs. (11)–(13).
``P̂, T̂, R̂, ŝ``  adaption output (§3.4, Table 1): retargeted support points, tangents,
            per-support-point rotations (m, d, d) and coarse edge stretch (m − 1,).

Modules follow the method: :mod:`.laplacian` (Eqs. 1–4) → :mod:`.banded` and :mod:`.lte`
(Eq. 5) → :mod:`.similarity` (Eq. 8) → :mod:`.downsample` (§3.3) → :mod:`.multires`
(§3.4–3.5) → :mod:`.jacobian` (its exact derivative w.r.t. the support points) →
:mod:`.deformer` (reusable, precomputed deformers); :mod:`.arap` is the baseline.
:mod:`.rotations`, :mod:`.rings` and :mod:`.geometry` are shared kernels.
This package imports nothing from the robot, collision or visualisation code.
"""

from wamopt.deformation.deformer import (
    ArapOptions,
    Deformer,
    LteOptions,
    MultiresOptions,
    arap,
    lte,
    multires,
)
from wamopt.deformation.downsample import downsample
from wamopt.deformation.jacobian import multires_jacobian, multires_jacobian_dense, multires_vjp
from wamopt.deformation.laplacian import laplacian, laplacian_coordinates
from wamopt.deformation.similarity import similarity

__all__ = [
    "ArapOptions",
    "Deformer",
    "LteOptions",
    "MultiresOptions",
    "arap",
    "downsample",
    "laplacian",
    "laplacian_coordinates",
    "lte",
    "multires",
    "multires_jacobian",
    "multires_jacobian_dense",
    "multires_vjp",
    "similarity",
]
