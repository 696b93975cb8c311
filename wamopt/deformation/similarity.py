"""Similarity measures between an original path ``P`` and a deformed path ``P_s`` (§3.2).

From the journal follow-up (Auton. Robots 2016, §4.1):

* ``E1 = ‖L P_s − Δ‖²_F`` with ``Δ = L P`` — local shape only;
* ``E2 = Σ_i Σ_{j∈N_i} w_ij ‖(p_j − p_i) − R_is (p_js − p_is)‖²`` — the paper's Eq. (8),
  ``R_is`` the reflection-free Arun rotation that best aligns the deformed 1-ring with the
  original one;
* ``E3`` — ``E2`` with the best per-vertex scalar scale ``c_i`` in front of ``R_is``
  (local similarity instead of local rigidity);
* ``E4 = Σ_i ‖p_is − p_i‖²`` — plain displacement.

All are sums of squares [m²] (E2/E3 with "scale" weights: [m]), hence ``≥ 0``; E2 and E3
vanish for a rigid motion, E3 also for a uniform scaling.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from wamopt._validate import as_points
from wamopt.deformation.laplacian import apply_bands, bands_from_edge_weights, edge_weights
from wamopt.deformation.rings import ring_energy
from wamopt.errors import ShapeError
from wamopt.registry import Registry

__all__ = ["MEASURES", "similarity"]

MEASURES: Registry = Registry("measure")


@MEASURES.register("E1")
def _e1(P: np.ndarray, Ps: np.ndarray, w: np.ndarray) -> float:
    bands = bands_from_edge_weights(w)
    return float(((apply_bands(*bands, Ps) - apply_bands(*bands, P)) ** 2).sum())


@MEASURES.register("E2")
def _e2(P: np.ndarray, Ps: np.ndarray, w: np.ndarray) -> float:
    return float(ring_energy(P, Ps, w, False))


@MEASURES.register("E3")
def _e3(P: np.ndarray, Ps: np.ndarray, w: np.ndarray) -> float:
    return float(ring_energy(P, Ps, w, True))


@MEASURES.register("E4")
def _e4(P: np.ndarray, Ps: np.ndarray, w: np.ndarray) -> float:
    return float(((Ps - P) ** 2).sum())


def similarity(P: Any, P_s: Any, measure: str = "E2", weights: str = "uniform") -> float:
    """Deviation of the deformed path ``P_s`` from the original ``P``.

    Parameters
    ----------
    P, P_s : array_like, shape (n, d)
        Original and deformed paths [m]; E2/E3 need ``d`` in {2, 3}.
    measure : {"E1", "E2", "E3", "E4"}
        See the module docstring.
    weights : {"uniform", "scale"}
        Edge weights ``w_ij``, taken from the original path ``P``.

    Returns
    -------
    float
        ``≥ 0``; 0 when ``P_s`` equals ``P``.
    """
    fn = MEASURES.get(measure)
    P = as_points(P)
    P_s = as_points(P_s, "P_s")
    if P_s.shape != P.shape:
        raise ShapeError("P_s", f"the shape of P {P.shape}", f"shape {P_s.shape}")
    if measure in ("E2", "E3") and P.shape[1] not in (2, 3):
        raise ShapeError("P", f"d in 2/3 for measure {measure!r}", f"d = {P.shape[1]}")
    return fn(P, P_s, edge_weights(P, weights))
