"""The deformation demo: the paper's spatial comparison (Fig. 5) on a helix.

A helix-shaped sinusoidal path is deformed by four positional constraints that rotate its
far half (both end pairs fixed, the far pair turned by 60°). The demo runs plain LTE, ARAP
(10 iterations) and the multiresolution method, prints E1–E4 and the run times, and writes
``summary.json``, the three paths as CSV and a plot into the output folder.
"""

from __future__ import annotations

import time
from functools import partial
from pathlib import Path
from typing import IO, Any

import numpy as np

from wamopt.deformation import Deformer, arap, lte, similarity
from wamopt.deformation.geometry import turning_angles
from wamopt.io import write_csv_to, write_json_to
from wamopt.outputs import DEMO, check_output_dir, open_result_dir
from wamopt.problems import spatial_comparison_problem

__all__ = ["DEMO_FORMAT", "run_demo"]

#: Layout version of the demo's ``summary.json`` (marks the folder as a demo result).
DEMO_FORMAT = "wamopt-demo/1"


def _best_time(fn, repeats: int = 7) -> tuple[Any, float]:
    out = fn()  # warm-up: JIT compilation on the first call
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return out, float(np.median(times))


def _plot(
    fh: IO[bytes],
    P: np.ndarray,
    results: dict[str, np.ndarray],
    pos: np.ndarray,
    support: np.ndarray,
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(7, 5.5))
    ax = fig.add_subplot(projection="3d")
    ax.plot(*P.T, color="0.6", lw=1.5, label="original")
    colors = {"lte": "tab:red", "arap": "tab:blue", "multires": "tab:green"}
    for name, X in results.items():
        ax.plot(*X.T, color=colors[name], lw=1.2, label=name)
    ax.scatter(*results["multires"][support].T, color="tab:green", s=10, label="support points")
    ax.scatter(*pos.T, color="k", marker="x", s=40, label="constraints")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title("Spatial comparison (paper Fig. 5): far half rotated by 60°")
    fig.tight_layout()
    fig.savefig(fh, format="png", dpi=110)
    plt.close(fig)


def run_demo(out: str | Path = "runs/demo", n: int = 500, plot: bool = True) -> dict:
    """Run the demo, write its files into ``out`` and return the summary. ``out`` is checked
    before any work (:func:`wamopt.outputs.check_output_dir`: new, empty or a demo result)."""
    out = check_output_dir(out, DEMO)
    P, idx, pos = spatial_comparison_problem(n)
    deformer = Deformer(P, idx)
    results, times = {}, {}
    results["lte"], times["lte"] = _best_time(lambda: lte(P, idx, pos))
    results["arap"], times["arap"] = _best_time(lambda: arap(P, idx, pos, iterations=10))
    results["multires"], times["multires"] = _best_time(lambda: Deformer(P, idx).deform(pos))
    _, times["multires (reused Deformer)"] = _best_time(lambda: deformer.deform(pos))
    length = float(np.linalg.norm(np.diff(P, axis=0), axis=1).sum())
    summary: dict[str, Any] = {
        "format": DEMO_FORMAT,
        "problem": "helix, 3 turns, far half rotated 60 deg by 4 positional constraints",
        "n": n,
        "path_length_m": length,
        "support_indices": deformer.support_indices,
        "original_max_turning_rad": float(turning_angles(P).max()),
        "methods": {},
        "time_ms": {k: 1e3 * v for k, v in times.items()},
    }
    for name, X in results.items():
        summary["methods"][name] = {
            **{m: similarity(P, X, m) for m in ("E1", "E2", "E3", "E4")},
            "constraint_error_m": float(np.abs(X[idx] - pos).max()),
        }
    with open_result_dir(out, DEMO) as w:
        for name, X in {**results, "original": P}.items():
            w.write(f"path_{name}.csv", partial(write_csv_to, array=X, header=["x", "y", "z"]))
        if plot:
            w.write(
                "spatial_comparison.png",
                partial(_plot, P=P, results=results, pos=pos, support=deformer.support_indices),
                binary=True,
            )
        w.write("summary.json", partial(write_json_to, data=summary))
    return summary


def format_summary(summary: dict) -> str:
    """A short table of the summary for the terminal."""
    rows = [
        f"spatial comparison, n = {summary['n']} (path length {summary['path_length_m']:.2f} m)",
        f"{'method':<10} {'E1':>10} {'E2':>10} {'E3':>10} {'E4':>10} {'max |c err| [m]':>16}",
    ]
    for name, m in summary["methods"].items():
        rows.append(
            f"{name:<10} {m['E1']:>10.3e} {m['E2']:>10.3e} {m['E3']:>10.3e} {m['E4']:>10.3e} "
            f"{m['constraint_error_m']:>16.1e}"
        )
    rows.append("time [ms]: " + ", ".join(f"{k} {v:.3f}" for k, v in summary["time_ms"].items()))
    return "\n".join(rows)
