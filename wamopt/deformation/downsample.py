"""Downsampling to support sampling points, §3.3.

Support points are a subset of the original samples (so the rest can be interpolated
between them) that (i) contains both end points and every constrained sample, (ii) is
spread evenly along the path, and (iii) — the paper's heuristic — prefers samples lying
close to a low-pass filtered version ``P''`` of the path, so that noise in a demonstration
does not pick the support points. The methods differ in the curve they measure along:

* "every": every q-th sample (even spacing in index, no filtering);
* "sma": a simple moving average over one support spacing (``≈ n/n_support`` samples);
* "fft": a frequency-domain low-pass keeping ``n_support/2`` cycles; the path is
  detrended and mirror-extended (a DCT-II) so the ends do not ring.

For "sma"/"fft" the required points split the filtered curve's arc length into gaps; each
gap receives support points in proportion to its length, placed at even arc-length targets,
and each target takes the sample of least distance ``‖p_i − p''_i‖`` inside a window of
±20 % of a spacing around it (wider windows trade even spacing for closeness).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import scipy.fft
from numba import njit

from wamopt._validate import as_int, as_points, scale_exponent, to_normalised
from wamopt.errors import InputError
from wamopt.registry import Registry

__all__ = ["DOWNSAMPLERS", "downsample", "support_indices"]

DOWNSAMPLERS: Registry = Registry("method")

#: Half-width of a support point's search window, as a fraction of the spacing.
WINDOW = 0.2


@njit(cache=True)
def _param_dist(P, F):
    """Arc length along the filtered curve ``F`` and the distances ``‖p_i − f_i‖``, in one pass."""
    n, d = P.shape
    param = np.empty(n)
    dist = np.empty(n)
    param[0] = 0.0
    for i in range(n):
        acc = 0.0
        seg = 0.0
        for c in range(d):
            t = P[i, c] - F[i, c]
            acc += t * t
            if i > 0:
                u = F[i, c] - F[i - 1, c]
                seg += u * u
        dist[i] = math.sqrt(acc)
        if i > 0:
            param[i] = param[i - 1] + math.sqrt(seg)
    return param, dist


@njit(cache=True)
def _sma_param_dist(P, k):
    """:func:`_param_dist` of the moving average of width ``k``, never materialising it."""
    n, d = P.shape
    h = k // 2
    acc = np.zeros(d)
    prev = np.empty(d)
    cur = np.empty(d)
    param = np.empty(n)
    dist = np.empty(n)
    for j in range(-h, h + 1):
        for c in range(d):
            acc[c] += P[min(max(j, 0), n - 1), c]
    for i in range(n):
        if i > 0:
            hi = min(i + h, n - 1)
            lo = max(i - h - 1, 0)
            for c in range(d):
                acc[c] += P[hi, c] - P[lo, c]
        r = 0.0
        seg = 0.0
        for c in range(d):
            cur[c] = acc[c] / k
            t = P[i, c] - cur[c]
            r += t * t
            if i > 0:
                u = cur[c] - prev[c]
                seg += u * u
            prev[c] = cur[c]
        dist[i] = math.sqrt(r)
        param[i] = 0.0 if i == 0 else param[i - 1] + math.sqrt(seg)
    return param, dist


@DOWNSAMPLERS.register("every")
def _every(P: np.ndarray, n_support: int) -> tuple[np.ndarray, np.ndarray]:
    n = P.shape[0]
    return np.arange(n, dtype=np.float64), np.zeros(n)


@DOWNSAMPLERS.register("sma")
def _sma(P: np.ndarray, n_support: int) -> tuple[np.ndarray, np.ndarray]:
    k = max(1, P.shape[0] // max(n_support - 1, 1)) | 1  # odd width ≈ one support spacing
    return _sma_param_dist(P, k)


@DOWNSAMPLERS.register("fft")
def _fft(P: np.ndarray, n_support: int) -> tuple[np.ndarray, np.ndarray]:
    n = P.shape[0]
    ramp = np.linspace(0.0, 1.0, n)[:, None]
    trend = P[:1] + ramp * (P[-1:] - P[:1])
    coef = scipy.fft.dct(P - trend, type=2, axis=0, norm="ortho")
    coef[max(1, n_support) :] = 0.0  # DCT index k ↔ k/2 cycles: keep n_support/2 cycles
    return _param_dist(P, trend + scipy.fft.idct(coef, type=2, axis=0, norm="ortho"))


@njit(cache=True, inline="always")
def _allocate(param, anchors, m):
    """How many of the ``m − len(anchors)`` free points each gap between consecutive anchors
    gets: largest-remainder allocation proportional to its length ``param[b] − param[a]``,
    limited by its capacity (the samples strictly inside), ``array of int64, shape (gaps,)``."""
    gaps = anchors.shape[0] - 1
    cap = np.empty(gaps, dtype=np.int64)
    length = np.empty(gaps)
    for g in range(gaps):
        cap[g] = anchors[g + 1] - anchors[g] - 1
        length[g] = max(param[anchors[g + 1]] - param[anchors[g]], 0.0)
    alloc = np.zeros(gaps, dtype=np.int64)
    left = m - anchors.shape[0]
    while left > 0:
        best = -1
        best_score = -1.0
        for g in range(gaps):
            if alloc[g] < cap[g]:
                lg = length[g] if length[g] > 0 else 1e-300
                # The gap whose pieces would be longest gets the next point.
                score = lg / (alloc[g] + 1)
                if score > best_score:
                    best_score = score
                    best = g
        if best < 0:
            break
        alloc[best] += 1
        left -= 1
    return alloc


@njit(cache=True, inline="always")
def _pick_in_gap(param, dist, a, b, q, k, out):
    """The ``q`` points of the gap between anchors ``a < b``, written into ``out[k:k + q]``:
    target ``j`` is ``j/(q + 1)`` of the way along ``param``, and the sample of smallest
    ``dist`` within its window (ties: the nearest to the target) is taken. Returns
    ``k + q``."""
    s0 = param[a]
    s1 = param[b]
    lo_idx = a + 1
    for j in range(1, q + 1):
        # Window of target j: ±WINDOW of a spacing around it (so spacings stay within
        # 1 ± 2·WINDOW of even), leaving room for the q − j targets still to come.
        t_lo = s0 + (s1 - s0) * (j - WINDOW) / (q + 1)
        t_hi = s0 + (s1 - s0) * (j + WINDOW) / (q + 1)
        target = s0 + (s1 - s0) * j / (q + 1)
        hi_idx = b - 1 - (q - j)
        i0 = lo_idx
        while i0 < hi_idx and param[i0] < t_lo:
            i0 += 1
        i1 = i0
        while i1 < hi_idx and param[i1 + 1] <= t_hi:
            i1 += 1
        best = i0
        for i in range(i0, i1 + 1):
            if dist[i] < dist[best] or (
                dist[i] == dist[best] and abs(param[i] - target) < abs(param[best] - target)
            ):
                best = i
        out[k] = best
        k += 1
        lo_idx = best + 1
    return k


@njit(cache=True)
def _select(param, dist, anchors, m):
    """Choose ``m`` sorted indices containing ``anchors`` (see module docstring)."""
    gaps = anchors.shape[0] - 1
    alloc = _allocate(param, anchors, m)
    out = np.empty(m, dtype=np.int64)
    k = 0
    for g in range(gaps):
        out[k] = anchors[g]
        k = _pick_in_gap(param, dist, anchors[g], anchors[g + 1], alloc[g], k + 1, out)
    out[k] = anchors[gaps]
    return out[: k + 1]


def support_indices(P: np.ndarray, n_support: int, method: str, keep: np.ndarray) -> np.ndarray:
    """:func:`downsample` for validated inputs (``keep`` sorted, unique, in range)."""
    fn = DOWNSAMPLERS.get(method)
    n = P.shape[0]
    anchors = np.union1d(np.array([0, n - 1], dtype=np.int64), keep.astype(np.int64))
    if n_support < anchors.size:
        raise InputError(
            "n_support",
            f"at least {anchors.size} (both end points and every kept index)",
            n_support,
        )
    param, dist = fn(P, n_support)
    return _select(param, dist, anchors, n_support)


def downsample(P: Any, n_support: int, *, method: str = "sma", keep: Any = None) -> np.ndarray:
    """Indices of the support sampling points of ``P`` (§3.3).

    Parameters
    ----------
    P : array_like, shape (n, d)
        The path [m].
    n_support : int
        Number of support points, in ``[2, n]``.
    method : {"every", "sma", "fft"}
        See the module docstring.
    keep : array_like of int, optional
        Indices that must be support points (the constrained samples).

    Returns
    -------
    array of int64, shape (n_support,)
        Sorted, unique, containing ``0``, ``n − 1`` and every index in ``keep``.
    """
    P = as_points(P)
    n = P.shape[0]
    n_support = as_int(n_support, "n_support", lo=2, hi=n)
    DOWNSAMPLERS.get(method)
    if keep is None:
        keep_idx = np.zeros(0, dtype=np.int64)
    else:
        keep_arr = np.asarray(keep)
        if keep_arr.ndim > 1 or (keep_arr.size and not np.issubdtype(keep_arr.dtype, np.integer)):
            raise InputError("keep", "an integer array of shape (k,)", keep_arr.tolist())
        keep_idx = np.unique(keep_arr.astype(np.int64).ravel())
        bad = np.flatnonzero((keep_idx < 0) | (keep_idx >= n))
        if bad.size:
            raise InputError("keep", f"indices in [0, {n - 1}]", int(keep_idx[bad[0]]))
    # scale-invariant choice; normalised so that squared spacings cannot over/underflow
    e = scale_exponent(P)
    return support_indices(to_normalised(P, e, "P"), n_support, method, keep_idx)
