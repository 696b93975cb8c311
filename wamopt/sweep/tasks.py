"""Point functions: what one sweep point runs. Top-level and picklable (process pool, Dask).

:func:`run_point` never raises for a failing point: it returns a record with
``status = "failed"`` and the error, so a sweep goes on past bad points.

* ``"scenario"`` points run :func:`wamopt.scenario.run_scenario` on the base scenario with
  the point's overrides and keep a summary (costs, E′, distances, iterations, times); with
  ``store_paths`` also the optimised path (n, 3) [m], the times (n,) [s] and the summed
  absolute joint velocity (n,) [rad/s] of the demonstrated, start and optimised motions.
* ``"deformation"`` points deform the helix spatial-comparison problem
  (:func:`wamopt.problems.spatial_comparison_problem`) with one method and record the median
  time of ``inner`` calls (after a warm-up call), E1–E4, the constraint error and, for
  multires, the support points' spacing; with ``store_paths`` the deformed path.
"""

from __future__ import annotations

import os
import platform
import socket
import statistics
import time
import traceback
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["run_point", "time_calls"]

#: Significant digits of stored arrays (compact records).
DIGITS = 6


def _compact(a: Any) -> list:
    """An array as nested lists rounded to :data:`DIGITS` significant digits."""
    x = np.asarray(a, dtype=np.float64)
    return (
        [float(f"{v:.{DIGITS}g}") for v in x.ravel()]
        if x.ndim == 1
        else [_compact(row) for row in x]
    )


def time_calls(fn, inner: int) -> tuple[Any, list[float]]:
    """Call ``fn`` once to warm up (JIT compilation, caches), then ``inner`` times; the last
    output and the timed durations [s]."""
    out = fn()
    times = []
    for _ in range(inner):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return out, times


def _deformation(params: dict[str, Any], store_paths: bool) -> dict[str, Any]:
    from wamopt.deformation import Deformer, similarity
    from wamopt.problems import spatial_comparison_problem
    from wamopt.sweep.spec import deformation_options

    method = params["method"]
    n, angle, noise = int(params["n"]), float(params["angle_deg"]), float(params["noise"])
    P, idx, pos = spatial_comparison_problem(n, angle, noise)
    opts = deformation_options(params)
    # what wamopt.lte/arap/multires(P, idx, pos, **opts) run, for any registered method
    X, times = time_calls(
        lambda: Deformer(P, idx, method=method, **opts).deform(pos), int(params["inner"])
    )
    out: dict[str, Any] = {
        "time_median_s": statistics.median(times),
        "time_min_s": min(times),
        **{m: similarity(P, X, m) for m in ("E1", "E2", "E3", "E4")},
        "constraint_error_m": float(np.abs(X[idx] - pos).max()),
    }
    if method == "multires":
        S = np.asarray(Deformer(P, idx, method="multires", **opts).support_indices)
        e = np.linalg.norm(np.diff(P[S], axis=0), axis=1)
        out["n_support"] = int(S.size)
        out["support_spacing_cv"] = float(e.std() / e.mean())
        # §3.3's point: on a noisy demonstration the low-pass choice keeps the support
        # points close to the underlying smooth curve.
        clean = spatial_comparison_problem(n, angle)[0]
        out["support_noise_m"] = float(np.linalg.norm(P[S] - clean[S], axis=1).mean())
        if store_paths:
            out["support_indices"] = [int(s) for s in S]
    if store_paths:
        out["path"] = _compact(X)
    return out


def _scenario(params: dict[str, Any], context: dict[str, Any], store_paths: bool) -> dict:
    from wamopt.robot import summed_abs_joint_velocity
    from wamopt.scenario import run_scenario
    from wamopt.sweep.spec import scenario_config

    cfg = scenario_config(
        context["base_data"], params, Path(context["base_dir"]), context["base_name"]
    )
    run = run_scenario(cfg)
    r = run.result
    keys = (
        "cost_demonstrated",
        "cost_initial",
        "cost_final",
        "penalty_final",
        "e_prime",
        "e_prime_initial",
        "e_prime_limit",
        "min_distance",
        "collision_free",
        "iterations",
        "evaluations",
        "stop_reason",
        "tracking_error_max",
    )
    out: dict[str, Any] = {k: r[k] for k in keys}
    out["time_total_s"] = r["timing"]["total_s"]
    out["time_optimisation_s"] = r["timing"]["optimisation_s"]
    if store_paths:
        t = np.asarray(r["times"])
        out["times"] = _compact(t)
        out["path_initial"] = _compact(r["path_initial"])
        out["path_optimized"] = _compact(r["path_optimized"])
        out["obstacles"] = [{**o, "center": _compact(o["center"])} for o in r["obstacles"]]
        for name, q in (
            ("demonstrated", run.q_initial),
            ("start", run.q_start),
            ("optimized", run.q_optimized),
        ):
            out[f"qdot_abs_sum_{name}"] = _compact(summed_abs_joint_velocity(q, t))
    return out


def run_point(
    kind: str, params: dict[str, Any], context: dict[str, Any] | None = None
) -> dict[str, Any]:
    """Run one point and return its record body.

    Parameters
    ----------
    kind : {"scenario", "deformation"}
    params : dict
        The point's parameters (see :mod:`wamopt.sweep.spec`).
    context : dict
        ``store_paths`` (bool); for scenario points ``base_data`` (the decoded base
        scenario), ``base_dir`` and ``base_name``.

    Returns
    -------
    dict
        ``status`` (``"ok"`` or ``"failed"``), ``result`` (dict or ``None``), ``error``
        (``None`` or ``{"type", "message", "reason", "traceback"}``), ``seconds`` (wall
        time of the point [s]), ``host`` and ``pid`` of the worker.
    """
    context = context or {}
    store = bool(context.get("store_paths", False))
    t0 = time.perf_counter()
    result = error = None
    try:
        if kind == "deformation":
            result = _deformation(params, store)
        elif kind == "scenario":
            result = _scenario(params, context, store)
        else:
            raise ValueError(f"unknown point kind {kind!r}")
    except Exception as exc:  # a failed point is recorded, the sweep goes on
        error = {
            "type": type(exc).__name__,
            "message": str(exc),
            "reason": getattr(exc, "reason", None),
            "traceback": traceback.format_exc(limit=8),
        }
    return {
        "status": "ok" if error is None else "failed",
        "result": result,
        "error": error,
        "seconds": time.perf_counter() - t0,
        "host": socket.gethostname() or platform.node(),
        "pid": os.getpid(),
    }
