"""Benchmarks of the scenario runner and the upper-level optimiser.

Run: ``python3 benchmarks/bench_optimize.py`` (from the repository root). Prints medians and
writes the same text to ``results/bench_optimize.txt`` (atomically).

Target: the default scenario ``scenarios/wam4_ball.toml`` end to end in <= 2 s on
the 2-core machine. Reported: the in-process solve (``run_scenario``: setup, checks,
collision-free start, descent, final python-fcl check) with the share of each stage,
writing the results (JSON, CSV, PNG), and a cold ``wamopt run`` process (imports and numba
cache loading included). Then the exact analytic gradient against central finite
differences of the same objective, measured side by side (interleaved repeats), with their
relative difference. Every other shipped scenario's whole run, each time right after one of
``wam4_ball``, with the median of the pairs' ratios (target for the two box scenarios: <= 2x).

Then the constrained method (targets: each solve <= 150 ms, c_tau at or below the peer):
the E′ frontier on ``wam4_ball`` at five limits — c_τ, E′, the motion-quality figures and
the solve time (median of five, warm in process, the limits in turn in each round), next
to a general-purpose peer's frontier interpolated at the same E′ — for
the scenarios' curvature-continuous join (c2) and the paper's C1 join (with Scaling1, its
smoother variant), the five-limit sweep as one call of ``frontier`` (the free optimum once,
then each limit from the previous solution), a warm re-solve after the ball moves 1 cm
against a cold solve of the moved problem, and the paper's descent at the same limits.
"""

from __future__ import annotations

import itertools
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from wamopt.deformation import multires_vjp
from wamopt.io import write_text
from wamopt.optimize import (
    ConstrainedOptions,
    DescentOptions,
    collision_free_start,
    constrained_solve,
    finite_difference_gradient,
    frontier,
    gradient_descent,
    minimal_deviation_start,
    motion_quality,
    warm_resolve,
)
from wamopt.robot import Sphere
from wamopt.scenario import load_scenario, prepare, run_scenario, write_results

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "wam4_ball.toml"
TARGET_S = 2.0
LIMITS = (1e-4, 5e-4, 1e-3, 1.5e-3, 2e-3)
#: Drake KinematicTrajectoryOptimization, SNOPT, measured on this task (B-spline, 30 control
#: points, cost c_tau + lambda E', distance >= margin at all 200 samples):
#: (E' [m^2], c_tau, jerk_integral, ripple_index, max_deviation [m], solve time [s]).
PEER = (
    (1.4e-6, 24.02, 189, 2.35, 0.198, 12.1),
    (8.3e-5, 22.34, 138, 2.03, 0.219, 11.9),
    (4.03e-4, 20.76, 204, 2.64, 0.183, 11.6),
    (7.21e-4, 20.13, 157, 2.49, 0.169, 7.6),
    (1.11e-3, 19.91, 104, 1.99, 0.162, 4.9),
)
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
    lines += ["", *obstacle_scenarios(cfg), "", *other_scenarios(cfg), "", *constrained_frontier()]
    text = "\n".join(lines) + "\n"
    write_text(ROOT / "results" / "bench_optimize.txt", text)
    return text


def obstacle_scenarios(ball_cfg) -> list[str]:
    """The shipped scenarios with boxes against ``wam4_ball`` (``ball_cfg``), run alternately
    with it (:func:`_scenario_rows`)."""
    head = (
        "[obstacles beyond balls] in-process run_scenario, warm, each run alternately with "
        "wam4_ball (ratio: median of the pairs' ratios); target <= 2x"
    )
    return [head, *_scenario_rows(("wam4_table", "panda_shelf"), ball_cfg, target=True)]


def other_scenarios(ball_cfg) -> list[str]:
    """Every other shipped scenario, the same way (no target: for comparison)."""
    skip = {"wam4_ball", "wam4_table", "panda_shelf"}
    names = sorted(f.stem for f in (ROOT / "scenarios").glob("*.toml") if f.stem not in skip)
    head = (
        "[other shipped scenarios] in-process run_scenario, warm, each run alternately with "
        "wam4_ball"
    )
    return [head, *_scenario_rows(names, ball_cfg, target=False)]


def _scenario_rows(names, ball_cfg, *, target: bool) -> list[str]:
    """The whole run_scenario of each scenario after a warm-up, 5 times, each time right
    after one of ``wam4_ball`` (``ball_cfg``): medians, and the median of the 5 ratios, which
    this machine's swings in speed (up to 2x within a minute) move far less than a ratio of
    medians taken minutes apart; with ``target``, whether that ratio is at most 2."""
    lines = [
        f"  {'scenario':<14} {'obstacles':>9} {'solve_s':>8} {'ball_s':>7} {'ratio':>6} "
        f"{'init_s':>7} {'optim_s':>7} {'iters':>5} {'evals':>5}" + ("  target" if target else "")
    ]
    for name in names:
        cfg = load_scenario(ROOT / "scenarios" / f"{name}.toml")
        run_scenario(cfg)  # warm-up: this scenario's kernels (boxes, GJK)
        totals, balls, init, optim = [], [], [], []
        for _ in range(5):
            t0 = time.perf_counter()
            run_scenario(ball_cfg)
            balls.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            run = run_scenario(cfg)
            totals.append(time.perf_counter() - t0)
            init.append(run.result["timing"]["initialisation_s"])
            optim.append(run.result["timing"]["optimisation_s"])
        ratio = statistics.median(t / b for t, b in zip(totals, balls, strict=True))
        r = run.result
        verdict = ("  MET" if ratio <= 2 else "  MISSED") if target else ""
        lines.append(
            f"  {name:<14} {len(r['obstacles']):>9} {statistics.median(totals):8.3f} "
            f"{statistics.median(balls):7.3f} {ratio:6.2f} {statistics.median(init):7.3f} "
            f"{statistics.median(optim):7.3f} {r['iterations']:5d} {r['evaluations']:5d}{verdict}"
        )
    return lines


def _peer_c_tau(e_prime: float) -> float:
    """The peer's c_tau interpolated at ``e_prime`` (its end values outside its range)."""
    return float(np.interp(e_prime, [p[0] for p in PEER], [p[1] for p in PEER]))


def _median_time(fn, repeats: int = 5):
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def constrained_frontier() -> list[str]:
    lines = [
        "[constrained method, wam4_ball] min c_tau s.t. E' <= limit and the margin; targets: "
        "c_tau <= peer at the same E', non-increasing; <= 150 ms per solve; sweep <= 1 s; "
        "warm re-solve after the ball moves 1 cm <= 30 ms",
        "  peer: Drake KinematicTrajectoryOptimization, SNOPT, measured on this task "
        "(E' -> c_tau): "
        + ", ".join(f"{p[0]:.3g} -> {p[1]}" for p in PEER)
        + f"; jerk {min(p[2] for p in PEER)}-{max(p[2] for p in PEER)}, ripple "
        f"{min(p[3] for p in PEER)}-{max(p[3] for p in PEER)}, 4.9-12.1 s per solve",
    ]
    head = (
        f"  {'limit':>7} {'c_tau':>8} {'peer':>7} {'E_prime':>9} {'jerk':>7} {'peak_acc':>8} "
        f"{'ripple':>6} {'turn_deg':>8} {'max_dev':>7} {'iters':>5} {'time_s':>7}"
    )
    for join, scaling in (("c2", "none"), ("c1", "reconstruction")):
        cfg = load_scenario(
            SCENARIO,
            [
                'optimizer.method="constrained"',
                f'deformation.join="{join}"',
                f'deformation.scaling="{scaling}"',
            ],
        )
        problem = prepare(cfg).problem
        minimal_deviation_start(problem)  # warm-up (numba caches)
        t_start, start = _median_time(lambda pb=problem: minimal_deviation_start(pb))
        q = motion_quality(start.tracking.q, start.X, problem.P, problem.times)
        lines += [
            "",
            f"  deformation.join = {join!r}, scaling = {scaling!r}: minimal-deviation start E' "
            f"{start.e_prime:.3g}, c_tau {start.c_tau:.3f}, max deviation "
            f"{q['max_deviation']:.4f} m, {t_start:.3f} s",
            "  each limit from the start (cold):",
            head,
        ]
        costs, times = [], []
        # the limits in turn, five rounds: a slow minute of the machine hits them alike
        seconds = {eps: [] for eps in LIMITS}
        solved = {}
        for _ in range(5):
            for eps in LIMITS:
                t0 = time.perf_counter()
                solved[eps] = constrained_solve(
                    problem, start, ConstrainedOptions(e_prime_limit=eps)
                )
                seconds[eps].append(time.perf_counter() - t0)
        for eps in LIMITS:
            dt, res = statistics.median(seconds[eps]), solved[eps]
            ev = res.evaluation
            costs.append(ev.c_tau)
            times.append(dt)
            q = motion_quality(ev.tracking.q, ev.X, problem.P, problem.times)
            lines.append(
                f"  {eps:7.1e} {ev.c_tau:8.3f} {_peer_c_tau(ev.e_prime):7.2f} "
                f"{ev.e_prime:9.3e} {q['jerk_integral']:7.0f} "
                f"{q['peak_joint_acceleration']:8.3f} {q['ripple_index']:6.2f} "
                f"{q['max_turning_deg']:8.2f} {q['max_deviation']:7.4f} {res.iterations:5d} "
                f"{dt:7.3f}"
            )
        mono = all(a >= b * (1 - 1e-6) for a, b in itertools.pairwise(costs))
        lines.append(
            f"  c_tau non-increasing in the limit: {mono}; the five cold solves take "
            f"{sum(times):.3f} s together (start once: +{t_start:.3f} s)"
        )

        def sweep(pb=problem, start=start):
            return frontier(pb, start, LIMITS, ConstrainedOptions())

        dt, runs = _median_time(sweep)
        mono = all(
            a.evaluation.c_tau >= b.evaluation.c_tau * (1 - 1e-6)
            for a, b in itertools.pairwise(runs)
        )
        lines.append(
            f"  the five limits as one sweep (frontier(): the free optimum once, then each limit "
            f"from the previous solution): {dt:.3f} s   target <= 1 s: "
            + ("MET" if dt <= 1.0 else "MISSED")
            + ", c_tau "
            + ", ".join(f"{r.evaluation.c_tau:.3f}" for r in runs)
            + f" (iterations {', '.join(str(r.iterations) for r in runs)}; non-increasing: {mono})"
        )

        # warm re-solve after the ball moves 1 cm (along y), from the solution at 1e-3
        o = ConstrainedOptions(e_prime_limit=1e-3)
        first = constrained_solve(problem, start, o).evaluation
        ball = problem.obstacles[0]
        moved = problem.with_obstacles(
            [Sphere((ball.center[0], ball.center[1] + 0.01, ball.center[2]), ball.radius)]
        )

        def warm(pb=moved, first=first, o=o):
            # the old solution breaks the margin to the moved ball: SLSQP restores it
            return warm_resolve(pb, first, o)

        def cold(pb=moved, o=o):
            return constrained_solve(pb, minimal_deviation_start(pb, o), o)

        tw, rw = _median_time(warm)
        tc, rc = _median_time(cold)
        lines.append(
            f"  ball moved 1 cm, limit 1e-3: warm re-solve {1e3 * tw:.1f} ms "
            f"({rw.iterations} iterations, c_tau {rw.evaluation.c_tau:.3f}) vs cold "
            f"{1e3 * tc:.1f} ms (start + solve, c_tau {rc.evaluation.c_tau:.3f})"
        )

    # the paper's descent at the same limits (repulsion start, breaking criterion, C1 join)
    cfg = load_scenario(SCENARIO, ['deformation.join="c1"'])
    problem = prepare(cfg).problem
    o = cfg.optimizer
    start, _ = collision_free_start(problem, clearance=o.init_clearance, rounds=o.init_rounds)
    lines += ["", f"  paper method (start E' {start.e_prime:.3g}, c_tau {start.c_tau:.3f}):", head]
    for eps in LIMITS:
        if start.e_prime > eps:
            lines.append(f"  {eps:7.1e}  no result (exit 1): the start's E' exceeds the limit")
            continue
        opts = DescentOptions(e_prime_limit=eps, max_iterations=o.max_iterations)
        t0 = time.perf_counter()
        res = gradient_descent(problem, start, opts)
        dt = time.perf_counter() - t0
        ev = res.evaluation
        q = motion_quality(ev.tracking.q, ev.X, problem.P, problem.times)
        lines.append(
            f"  {eps:7.1e} {ev.c_tau:8.3f} {_peer_c_tau(ev.e_prime):7.2f} {ev.e_prime:9.3e} "
            f"{q['jerk_integral']:7.0f} {q['peak_joint_acceleration']:8.3f} "
            f"{q['ripple_index']:6.2f} {q['max_turning_deg']:8.2f} {q['max_deviation']:7.4f} "
            f"{res.iterations:5d} {dt:7.3f}"
        )
    return lines


if __name__ == "__main__":
    print(main(), end="")
