"""Sweep figures: the paper's figures from aggregated sweep rows, and their registry.

Each figure function takes the rows of :func:`wamopt.sweep.report.aggregate` (one per
distinct parameter set: ``params``, ``n``, ``result``) and writes one PNG.

``downsampling`` (Fig. 1)  E2 and the support points' spacing (coefficient of variation)
                           over the number of support points, per downsampling method
                           ("every" q-th point versus the low-pass "sma"/"fft" choice).
``scaling`` (Fig. 3)       E1–E4 of the scaling variants (none / Scaling1 =
                           "reconstruction" / Scaling2 = "both"), normalised per measure.
``timing`` (Fig. 4)        median time over n (log–log) per method, and the speed-up of
                           multires over ARAP and over LTE.
``spatial`` (Fig. 5)       E1–E4 per method as bars normalised per measure (and the paths
                           when stored).
``tradeoff`` (Fig. 6)      optimised paths for each E′ limit, their summed absolute joint
                           velocity over time, and c_τ against E′.
``auto``                   every numeric result against the first varying parameter.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from wamopt.io import write_atomic
from wamopt.plotting import equal_aspect_3d
from wamopt.robot.obstacles import obstacle_points, plot_obstacle

__all__ = ["FIGURES", "MEASURES", "speedups"]

#: The similarity measures of §3.2 (E2 = Eq. (8)), in the order the figures show them.
MEASURES = ("E1", "E2", "E3", "E4")
DPI = 80


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> None:
    write_atomic(path, lambda fh: fig.savefig(fh, format="png", dpi=DPI), binary=True)
    _plt().close(fig)


def _series(rows: list[dict], by: str, x: str) -> dict[Any, list[tuple[Any, dict]]]:
    """Rows split by parameter ``by`` and sorted by parameter ``x``."""
    out: dict[Any, list[tuple[Any, dict]]] = defaultdict(list)
    for r in rows:
        out[r["params"].get(by)].append((r["params"].get(x), r["result"]))
    for v in out.values():
        v.sort(key=lambda t: (t[0] is None, t[0]))
    return out


def _normalised_bars(ax, labels: list[str], results: list[dict]) -> None:
    """E1–E4 as grouped bars, each measure divided by its largest value over ``labels``."""
    width = 0.8 / max(len(labels), 1)
    for i, (label, res) in enumerate(zip(labels, results, strict=True)):
        vals = []
        for m in MEASURES:
            top = max(abs(r[m]) for r in results) or 1.0
            vals.append(res[m] / top)
        ax.bar(
            np.arange(len(MEASURES)) + (i - (len(labels) - 1) / 2) * width, vals, width, label=label
        )
    ax.set_xticks(range(len(MEASURES)), MEASURES)
    ax.set_ylabel("measure / largest of the variants")
    ax.legend(fontsize=8)


def _fig_downsampling(rows: list[dict], path: Path) -> None:
    plt = _plt()
    with_noise = any("support_noise_m" in (r.get("result") or {}) for r in rows)
    fig, axes = plt.subplots(1, 3 if with_noise else 2, figsize=(13 if with_noise else 9, 3.6))
    a1, a2 = axes[0], axes[1]
    for method, s in _series(rows, "downsample", "n_support").items():
        xs = [r["n_support"] for _, r in s]
        label = {
            "every": "every q-th point",
            "sma": "low-pass (moving average)",
            "fft": "low-pass (FFT)",
        }.get(method, str(method))
        a1.semilogy(xs, [r["E2"] for _, r in s], "o-", label=label)
        a2.plot(xs, [r["support_spacing_cv"] for _, r in s], "o-", label=label)
        if with_noise:
            axes[2].plot(
                xs, [1e3 * r.get("support_noise_m", np.nan) for _, r in s], "o-", label=label
            )
    a1.set_xlabel("support points m")
    a1.set_ylabel("E2 (Eq. 8)")
    a1.set_title("similarity after deformation")
    a2.set_xlabel("support points m")
    a2.set_ylabel("std / mean of coarse edge lengths")
    a2.set_title("evenness of the support points")
    if with_noise:
        axes[2].set_xlabel("support points m")
        axes[2].set_ylabel("mean distance to the clean path [mm]")
        axes[2].set_title("noise picked up by the support points")
    a1.legend(fontsize=8)
    fig.suptitle("Fig. 1: downsampling")
    fig.tight_layout()
    _save(fig, path)


def _fig_scaling(rows: list[dict], path: Path) -> None:
    plt = _plt()
    names = {"none": "none", "reconstruction": "Scaling1", "both": "Scaling2"}
    groups = _series(rows, "iterations", "scaling")  # one panel per adaption iteration count
    fig, axes = plt.subplots(1, len(groups), figsize=(5 * len(groups), 3.6), squeeze=False)
    for ax, (iterations, s) in zip(
        axes[0], sorted(groups.items(), key=lambda t: str(t[0])), strict=True
    ):
        s = sorted(s, key=lambda t: list(names).index(t[0] or "none"))
        _normalised_bars(ax, [names.get(k or "none", "?") for k, _ in s], [r for _, r in s])
        ax.set_title(
            "adaption iterations: " + ("default" if iterations is None else str(iterations)),
            fontsize=10,
        )
    fig.suptitle("Fig. 3: effect of scaling")
    fig.tight_layout()
    _save(fig, path)


def _fig_timing(rows: list[dict], path: Path) -> None:
    plt = _plt()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 3.6))
    series = _series(rows, "method", "n")
    for method, s in series.items():
        a1.loglog([n for n, _ in s], [1e3 * r["time_median_s"] for _, r in s], "o-", label=method)
    a1.set_xlabel("samples n")
    a1.set_ylabel("median time [ms]")
    a1.set_title("processing time")
    a1.legend(fontsize=8)
    for speed in speedups(rows):
        a2.semilogx(speed["n"], speed["ratio"], "o-", label=speed["label"])
    a2.axhline(1.0, color="0.6", lw=0.8)
    a2.set_xlabel("samples n")
    a2.set_ylabel("time ratio")
    a2.set_title("speed-up of multires")
    a2.legend(fontsize=8)
    fig.suptitle("Fig. 4: processing time")
    fig.tight_layout()
    _save(fig, path)


def speedups(rows: list[dict]) -> list[dict[str, Any]]:
    """Time ratios other method / multires at each n where both ran."""
    series = _series(rows, "method", "n")
    mr = {n: r["time_median_s"] for n, r in series.get("multires", [])}
    out = []
    for other in ("arap", "lte"):
        pairs = [(n, r["time_median_s"] / mr[n]) for n, r in series.get(other, []) if n in mr]
        if pairs:
            out.append(
                {
                    "label": f"time {other} / multires",
                    "n": [p[0] for p in pairs],
                    "ratio": [p[1] for p in pairs],
                }
            )
    return out


def _fig_spatial(rows: list[dict], path: Path) -> None:
    plt = _plt()
    with_paths = [r for r in rows if "path" in r["result"]]
    fig = plt.figure(figsize=(10 if with_paths else 6, 3.8))
    ax = fig.add_subplot(1, 2 if with_paths else 1, 1)
    _normalised_bars(ax, [str(r["params"]["method"]) for r in rows], [r["result"] for r in rows])
    ax.set_title("similarity measures")
    if with_paths:
        from wamopt.problems import spatial_comparison_problem

        p0 = with_paths[0]["params"]
        P, _, pos = spatial_comparison_problem(int(p0["n"]), float(p0["angle_deg"]))
        a3 = fig.add_subplot(1, 2, 2, projection="3d")
        a3.plot(*P.T, color="0.6", lw=1.2, label="original")
        for r in with_paths:
            a3.plot(*np.asarray(r["result"]["path"]).T, lw=1.0, label=r["params"]["method"])
        a3.scatter(*pos.T, color="k", marker="x", s=30, label="constraints")
        equal_aspect_3d(a3, np.vstack([P, *(np.asarray(r["result"]["path"]) for r in with_paths)]))
        a3.legend(fontsize=7, loc="upper left")
    fig.suptitle("Fig. 5: spatial comparison (helix, four constraints)")
    fig.tight_layout()
    _save(fig, path)


def _within(P: np.ndarray, ob: dict, reach: float) -> bool:
    """Whether obstacle ``ob`` (a ``result.json`` entry) comes within ``reach`` [m] of the
    path ``P (n, 3)``: a ball's surface, or the vertices of another shape's surface."""
    if ob.get("shape", "sphere") == "sphere":
        d = np.linalg.norm(P - np.asarray(ob["center"]), axis=1).min()
        return bool(d <= ob["radius"] + reach)
    return bool(np.linalg.norm(P[:, None] - obstacle_points(ob)[None], axis=2).min() <= reach)


def _fig_tradeoff(rows: list[dict], path: Path) -> None:
    plt = _plt()
    rows = sorted(rows, key=lambda r: r["result"]["e_prime_limit"])
    fig = plt.figure(figsize=(14, 4.6))
    a1 = fig.add_subplot(1, 3, 1, projection="3d")
    a2 = fig.add_subplot(1, 3, 2)
    a3 = fig.add_subplot(1, 3, 3)
    stored = [r for r in rows if "path_optimized" in r["result"]]
    if stored:
        r0 = stored[0]["result"]
        a1.plot(*np.asarray(r0["path_initial"]).T, "k--", lw=1.2, label="demonstrated")
        t = np.asarray(r0["times"])
        a2.plot(t, r0["qdot_abs_sum_demonstrated"], "k--", lw=1.0, label="demonstrated")
        P0 = np.asarray(r0["path_initial"])
        spheres = [  # out of reach: drawing it would only shrink the paths
            ob for ob in r0["obstacles"] if _within(P0, ob, 0.5)
        ]
        for ob in spheres:
            plot_obstacle(a1, ob, alpha=0.3, resolution=20)
    for r in stored:
        res = r["result"]
        label = f"E' ≤ {res['e_prime_limit']:g}"
        a1.plot(*np.asarray(res["path_optimized"]).T, lw=1.2, label=label)
        a2.plot(res["times"], res["qdot_abs_sum_optimized"], lw=1.0, label=label)
    drawn = [np.asarray(r["result"]["path_optimized"]) for r in stored]
    if stored:
        drawn.append(P0)
        drawn += [obstacle_points(ob) for ob in spheres]
        equal_aspect_3d(a1, np.vstack(drawn))
    a1.set_title("end-effector paths (colours: middle)")
    a2.set_xlabel("t [s]")
    a2.set_ylabel("summed |joint velocity| [rad/s]")
    a2.set_title("joint motion")
    a2.legend(fontsize=7)
    a3.plot(
        [r["result"]["e_prime"] for r in rows],
        [r["result"]["cost_final"] for r in rows],
        "o-",
        label="optimised",
    )
    a3.plot(
        [r["result"]["e_prime_initial"] for r in rows[:1]],
        [r["result"]["cost_initial"] for r in rows[:1]],
        "s",
        color="C1",
        label="start",
    )
    a3.ticklabel_format(axis="x", style="sci", scilimits=(-2, 2))
    a3.set_xlabel("E' reached [m²]")
    a3.set_ylabel("c_τ (Eq. 19)")
    a3.set_title("trade-off")
    a3.legend(fontsize=8)
    fig.suptitle("Fig. 6: optimised WAM4 paths for several E′ limits")
    fig.tight_layout()
    _save(fig, path)


def _fig_auto(rows: list[dict], path: Path, varying: list[str]) -> None:
    plt = _plt()
    x = next(
        (k for k in varying if all(isinstance(r["params"].get(k), int | float) for r in rows)), None
    )
    numeric = [
        k
        for k, v in rows[0]["result"].items()
        if isinstance(v, int | float) and not isinstance(v, bool)
    ][:6]
    fig, axes = plt.subplots(1, max(len(numeric), 1), figsize=(3 * max(len(numeric), 1), 3))
    axes = np.atleast_1d(axes)
    xs = [r["params"].get(x) for r in rows] if x else list(range(len(rows)))
    for ax, k in zip(axes, numeric, strict=False):
        ax.plot(xs, [r["result"].get(k) for r in rows], "o-")
        ax.set_xlabel(x or "point")
        ax.set_title(k, fontsize=9)
    fig.tight_layout()
    _save(fig, path)


#: Figure name → (title, function(rows, path)).
FIGURES: dict[str, tuple[str, Callable[..., None]]] = {
    "downsampling": ("Fig. 1 – downsampling: every q-th point versus low-pass", _fig_downsampling),
    "scaling": ("Fig. 3 – effect of scaling (none / Scaling1 / Scaling2)", _fig_scaling),
    "timing": ("Fig. 4 – processing time over n (log–log) and speed-up", _fig_timing),
    "spatial": ("Fig. 5 – spatial comparison on the helix, E1–E4 normalised", _fig_spatial),
    "tradeoff": (
        "Fig. 6 – optimised WAM4 paths, joint motion and the c_τ–E′ trade-off",
        _fig_tradeoff,
    ),
    "auto": ("results against the varying parameter", _fig_auto),
}
