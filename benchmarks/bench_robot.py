"""Benchmarks of the robot layer: IK path tracking, distance checks, sensitivities.

Run: ``python3 benchmarks/bench_robot.py`` (from the repository root). Prints medians and
writes the same text to ``results/bench_robot.txt`` (atomically, :func:`wamopt.io.write_text`).

Targets: tracking n = 500 samples on the WAM4 in <= 20 ms; distance checks of a
500-sample joint trajectory against one sphere in <= 10 ms, and against 4 boxes in <= 10 ms.

``python3 benchmarks/bench_robot.py boxes`` runs only the box-obstacle case (printed, not
written to the results file).
"""

from __future__ import annotations

import os
import platform
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from wamopt.io import write_text
from wamopt.robot.collision import CollisionChecker, Sphere
from wamopt.robot.cost import joint_velocity_cost
from wamopt.robot.ik import track_path
from wamopt.robot.model import RobotModel
from wamopt.robot.obstacles import Box
from wamopt.robot.sensitivity import (
    joint_velocity_cost_path_gradient,
    path_sensitivity,
)

ROOT = Path(__file__).resolve().parents[1]
TRACK_TARGET_MS = 20.0
DIST_TARGET_MS = 10.0


def median_ms(fn: Callable[[], object], repeats: int, min_time: float = 0.2) -> float:
    """Median wall time of ``fn`` [ms] over ``repeats`` runs (more if they are very fast)."""
    fn()  # warm-up (numba compilation, caches)
    times = []
    t_end = time.perf_counter() + min_time
    while len(times) < repeats or time.perf_counter() < t_end:
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
        if len(times) >= 50 * repeats:
            break
    return 1e3 * statistics.median(times)


def sinusoid(robot: RobotModel, n: int) -> tuple[np.ndarray, np.ndarray]:
    t = np.linspace(0.0, 5.0, n)
    s = 2 * np.pi * t / 5.0
    c = robot.fk(robot.q_home)
    P = c + np.stack([0.05 * np.sin(2 * s), 0.15 * np.sin(s), 0.1 * (1 - np.cos(s))], axis=1)
    return P, t


def obstacles(k: int, seed: int = 0) -> list[Sphere]:
    rng = np.random.default_rng(seed)
    return [
        Sphere(rng.uniform([-0.6, -0.6, 0.2], [0.9, 0.6, 1.3]), rng.uniform(0.03, 0.1))
        for _ in range(k)
    ]


def boxes(k: int, seed: int = 0) -> list[Box]:
    """``k`` turned boxes (edges 5-30 cm) in the WAM4's workspace."""
    rng = np.random.default_rng(seed)
    return [
        Box(
            tuple(rng.uniform(0.05, 0.3, 3)),
            tuple(rng.uniform([-0.6, -0.6, 0.2], [0.9, 0.6, 1.3])),
            tuple(rng.uniform(-1.0, 1.0, 3)),
        )
        for _ in range(k)
    ]


def bench_boxes(out: Callable[[str], None], wam: RobotModel, Q: np.ndarray) -> None:
    """Distances of the WAM4's trajectory ``Q`` to box obstacles: the compiled backend (box
    faces, GJK; the default) and the fcl backend (coal per pair), which agree to ~1e-12 m."""
    out(f"[CollisionChecker.distances] wam4, {Q.shape[0]}-sample joint trajectory, boxes")
    for k in (1, 4, 16, 64):
        for backend in ("compiled", "fcl"):
            chk = CollisionChecker(wam, boxes(k), backend=backend)
            rep = chk.distances(Q)
            ms_k = median_ms(lambda chk=chk: chk.distances(Q), 10)
            queried = int(np.isfinite(rep.link_distance).sum())
            line = f"  boxes={k:3d}, backend={backend:8s}: {ms_k:9.3f} ms   ({queried} link-box"
            line += f" pairs with a distance, {1e3 * ms_k / max(queried, 1):5.2f} us/pair)"
            if k == 4 and backend == "compiled":
                verdict = "MET" if ms_k <= DIST_TARGET_MS else "MISSED"
                line += f"   target <= {DIST_TARGET_MS:.0f} ms: {verdict}"
            out(line)


def main() -> str:
    lines: list[str] = []

    def out(s: str = "") -> None:
        print(s, flush=True)
        lines.append(s)

    out("wamopt robot-layer benchmarks (medians of repeated runs)")
    out(f"python {platform.python_version()}, numpy {np.__version__}, {platform.machine()}, "
        f"{os.cpu_count()} cpus, {time.strftime('%Y-%m-%d %H:%M:%S %Z')}")  # fmt: skip
    out()

    wam = RobotModel.wam4()
    arms = [wam, RobotModel.from_example_robot_data("panda"),
            RobotModel.from_example_robot_data("ur5")]  # fmt: skip

    # --- tracking -----------------------------------------------------------------------
    out("[track_path] position-only damped IK, sinusoidal path in front of the arm")
    P, t = sinusoid(wam, 500)
    res = track_path(wam, P, t)
    assert res.success, res.failures[:3]
    ms = median_ms(lambda: track_path(wam, P, t), 30)
    verdict = "MET" if ms <= TRACK_TARGET_MS else "MISSED"
    out(f"  wam4  n=500: {ms:8.3f} ms   target <= {TRACK_TARGET_MS:.0f} ms: {verdict}   "
        f"(max error {res.max_error:.1e} m, median {np.median(res.iterations):.0f} "
        f"iterations/sample)")  # fmt: skip
    for robot in arms[1:]:
        Pr, tr = sinusoid(robot, 500)
        r = track_path(robot, Pr, tr)
        ms_r = median_ms(lambda robot=robot, Pr=Pr, tr=tr: track_path(robot, Pr, tr), 30)
        out(f"  {robot.name:5s} n=500: {ms_r:8.3f} ms   (dof {robot.dof}, "
            f"max error {r.max_error:.1e} m, success {r.success})")  # fmt: skip
    R = np.stack([wam.fk_pose(q)[:3, :3] for q in res.q])
    ms6 = median_ms(lambda: track_path(wam, P, t, orientations=R), 20)
    out(f"  wam4  n=500, 6-D pose tracking: {ms6:8.3f} ms")
    out("  growth with n (wam4):")
    for n in (100, 500, 2000, 10000):
        Pn, tn = sinusoid(wam, n)
        ms_n = median_ms(lambda Pn=Pn, tn=tn: track_path(wam, Pn, tn), 10)
        out(f"    n={n:6d}: {ms_n:9.3f} ms   ({1e3 * ms_n / n:6.2f} us/sample)")
    out()

    # --- distances ---------------------------------------------------------------------------
    out("[CollisionChecker.distances] wam4, 500-sample joint trajectory")
    Q = res.q
    one = [Sphere((0.45, 0.25, 0.55), 0.08)]
    for backend in ("closed_form", "fcl"):
        chk = CollisionChecker(wam, one, backend=backend)
        rep = chk.distances(Q)
        ms_d = median_ms(lambda chk=chk: chk.distances(Q), 20)
        verdict = "MET" if ms_d <= DIST_TARGET_MS else "MISSED"
        d_min = rep.min_distance.min()
        out(f"  1 sphere, backend={backend:11s}: {ms_d:9.3f} ms   target <= "
            f"{DIST_TARGET_MS:.0f} ms: {verdict}   (min distance {d_min:.3f} m)")  # fmt: skip
    pen = [Sphere(wam.fk(Q[250]) - np.array([0.0, 0.0, 0.1]), 0.08)]
    chk = CollisionChecker(wam, pen, backend="fcl")
    n_pen = int((chk.distances(Q).distance < 0).sum())
    ms_p = median_ms(lambda: chk.distances(Q), 10)
    out(
        f"  1 sphere in contact at {n_pen} samples, backend=fcl: {ms_p:9.3f} ms "
        "(contact depth from FCL's collision query)"
    )
    out("  growth with the number of obstacles (n=500):")
    for k in (1, 4, 16, 64):
        obs = obstacles(k)
        for backend in ("closed_form", "fcl"):
            chk = CollisionChecker(wam, obs, backend=backend)
            ms_k = median_ms(lambda chk=chk: chk.distances(Q), 10)
            out(f"    obstacles={k:3d}, backend={backend:11s}: {ms_k:9.3f} ms")
    bench_boxes(out, wam, Q)
    out("  growth with n (1 sphere, closed_form):")
    chk = CollisionChecker(wam, one, backend="closed_form")
    for n in (100, 500, 2000, 10000):
        Pn, tn = sinusoid(wam, n)
        Qn = track_path(wam, Pn, tn).q
        ms_n = median_ms(lambda Qn=Qn: chk.distances(Qn), 10)
        out(f"    n={n:6d}: {ms_n:9.3f} ms   ({1e3 * ms_n / n:6.2f} us/sample)")
    out()

    # --- sensitivities --------------------------------------------------------------------------
    out("[sensitivity] wam4, exact path->joint sensitivity and dc_tau/dpath")
    for n in (100, 500, 2000):
        Pn, tn = sinusoid(wam, n)
        rn = track_path(wam, Pn, tn)
        ms_s = median_ms(lambda rn=rn: path_sensitivity(wam, rn), 10)
        ms_g = median_ms(lambda rn=rn: joint_velocity_cost_path_gradient(wam, rn), 10)
        ms_c = median_ms(lambda rn=rn, tn=tn: joint_velocity_cost(rn.q, tn), 10)
        out(f"  n={n:5d}: sensitivity {ms_s:8.3f} ms, cost {ms_c:7.3f} ms, "
            f"cost + gradient {ms_g:8.3f} ms")  # fmt: skip
    out()
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    if sys.argv[1:] == ["boxes"]:
        wam4 = RobotModel.wam4()
        P500, t500 = sinusoid(wam4, 500)
        bench_boxes(print, wam4, track_path(wam4, P500, t500).q)
    else:
        text = main()
        write_text(ROOT / "results" / "bench_robot.txt", text)
