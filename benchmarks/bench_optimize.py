"""Benchmarks of the scenario runner and the upper-level optimiser.

Run: ``python3 benchmarks/bench_optimize.py`` (from the repository root). Prints medians and
writes the same text to ``results/bench_optimize.txt`` (atomically).

Target (issue 4): the default scenario ``scenarios/wam4_ball.toml`` end to end in <= 2 s on
the 2-core machine. Reported: the in-process solve (``run_scenario``: setup, checks,
collision-free start, descent, final python-fcl check) with the share of each stage,
writing the results (JSON, CSV, PNG), and a cold ``wamopt run`` process (imports and numba
cache loading included). Then the exact analytic gradient against central finite
differences of the same objective, measured side by side (interleaved repeats), with their
relative difference.
"""

from __future__ import annotations

import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from wamopt.deformation import multires_vjp  # noqa: E402
from wamopt.io import write_text  # noqa: E402
from wamopt.optimize import collision_free_start, finite_difference_gradient  # noqa: E402
from wamopt.scenario import load_scenario, prepare, run_scenario, write_results  # noqa: E402

SCENARIO = ROOT / "scenarios" / "wam4_ball.toml"
TARGET_S = 2.0
STAGES = ("setup_s", "checks_s", "initialisation_s", "optimisation_s", "final_check_s")


def main() -> str:
    lines = [
        "wamopt optimiser benchmarks (medians of repeated runs)",
        f"python {platform.python_version()}, numpy {np.__version__}, {platform.machine()}, "
        f"{os.cpu_count()} cpus, {time.strftime('%Y-%m-%d %H:%M:%S', time.gmtime())} UTC",
        "",
    ]
    cfg = load_scenario(SCENARIO)
    run_scenario(cfg)  # warm-up: numba caches, Pinocchio, FCL
    totals, stages, writes = [], {k: [] for k in STAGES}, []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(5):
            t0 = time.perf_counter()
            run = run_scenario(cfg)
            totals.append(time.perf_counter() - t0)
            for s in STAGES:
                stages[s].append(run.result["timing"][s])
            t0 = time.perf_counter()
            write_results(run, Path(tmp) / f"r{k}")
            writes.append(time.perf_counter() - t0)
        colds = []
        for k in range(3):
            t0 = time.perf_counter()
            subprocess.run(
                [sys.executable, "-m", "wamopt.cli", "run", str(SCENARIO), "--quiet",
                 "--out", str(Path(tmp) / f"c{k}")],
                check=True, capture_output=True, cwd=ROOT,
            )  # fmt: skip
            colds.append(time.perf_counter() - t0)
    r = run.result
    med = statistics.median(totals)
    lines += [
        f"[wamopt run {SCENARIO.relative_to(ROOT)}] n = {len(r['times'])} samples, "
        f"{len(r['support_indices'])} support points, {r['iterations']} iterations, "
        f"{r['evaluations']} lower-level evaluations",
        f"  c_tau {r['cost_initial']:.3f} (collision-free start) -> {r['cost_final']:.3f}, "
        f"E' {r['e_prime']:.3g} <= {r['e_prime_limit']:g}, min distance "
        f"{r['min_distance']:.4f} m (margin {r['safety_margin']} m)",
        f"  solve (in process, warm): {med:.3f} s   target <= {TARGET_S:g} s: "
        + ("MET" if med <= TARGET_S else "MISSED"),
    ]
    for s in STAGES:
        m = statistics.median(stages[s])
        lines.append(f"    {s[:-2]:<15} {m:8.3f} s  {100 * m / med:5.1f} %")
    per_eval = statistics.median(stages["optimisation_s"]) / max(r["evaluations"], 1)
    lines += [
        f"    ({1e3 * per_eval:.2f} ms per lower-level evaluation in the descent)",
        f"  writing results (JSON, CSV, PNG): {statistics.median(writes):.3f} s",
        f"  cold process `wamopt run` incl. imports, numba cache loading and writing: "
        f"{statistics.median(colds):.3f} s",
        "",
    ]

    # --- exact gradient vs finite differences, side by side -------------------------------
    problem = prepare(cfg).problem
    start, _ = collision_free_start(problem, clearance=cfg.optimizer.init_clearance)
    Y = start.Y
    t_exact, t_fd = [], []
    for _ in range(5):
        t0 = time.perf_counter()
        ev = problem.evaluate(Y, gradient=True)
        t_exact.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        fd = finite_difference_gradient(problem, Y, 1e-6)
        t_fd.append(time.perf_counter() - t0)
    g = ev.grad
    cos = float(np.sum(g * fd) / np.linalg.norm(g) / np.linalg.norm(fd))
    rel = float(np.linalg.norm(g - fd) / np.linalg.norm(fd))
    gX = np.ones_like(ev.X)
    t_vjp = []
    for _ in range(20):
        t0 = time.perf_counter()
        multires_vjp(problem.plan, Y, gX)
        t_vjp.append(time.perf_counter() - t0)
    me, mf, mv = statistics.median(t_exact), statistics.median(t_fd), statistics.median(t_vjp)
    n_free = int(problem.free.sum())
    lines += [
        f"[gradient of c_tau + penalty w.r.t. the {n_free} free support points] at the "
        "collision-free start",
        f"  exact (lower level + adjoint):  {1e3 * me:8.2f} ms"
        f"   (of which the deformation's Jacobian-transpose product {1e3 * mv:.2f} ms)",
        f"  central finite differences:     {1e3 * mf:8.2f} ms   ({6 * n_free} evaluations)",
        f"  speed-up: {mf / me:.0f}x   |g - g_FD| / |g_FD| = {rel:.1e}   cosine = {cos:.8f}",
    ]
    text = "\n".join(lines) + "\n"
    write_text(ROOT / "results" / "bench_optimize.txt", text)
    return text


if __name__ == "__main__":
    print(main(), end="")
