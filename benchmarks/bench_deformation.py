"""Deformation benchmark: the data of the paper's Fig. 4, plus the real-time Deformer case.

Times ``lte``, ``multires`` (one shot, default options) and ``arap`` (10 iterations) on the
helix spatial-comparison problem for n = 10² … 10⁶, interleaving the methods within every
repeat so that machine noise hits all of them alike, and prints medians and the speed-up of
multires over ARAP. Then ``Deformer.deform`` at n = 300, a breakdown of where one-shot
multires spends its time at n = 10⁴, and the two reconstruction joins (c1, c2). Output is
also written (atomically) to ``results/bench_deformation.txt``.

Run: ``python benchmarks/bench_deformation.py [--quick]``.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from wamopt import Deformer, arap, lte, multires, similarity
from wamopt.deformation import downsample, multires_jacobian, multires_vjp
from wamopt.deformation.deformer import _multires_plan
from wamopt.io import write_text

ROOT = Path(__file__).resolve().parents[1]
TARGETS_MS = {1_000: 1.0, 10_000: 3.0, 100_000: 30.0}


def problem(n: int):
    t = np.linspace(0.0, 6 * np.pi, n)
    P = np.c_[np.cos(t), np.sin(t), 0.3 * t]
    Q = Rotation.from_rotvec([np.pi / 3, 0.0, 0.0]).as_matrix()
    idx = np.array([0, 1, n - 2, n - 1])
    pos = P[idx].copy()
    pos[2:] = (P[[n - 2, n - 1]] - P[n // 2]) @ Q.T + P[n // 2]
    return P, idx, pos


def timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def interleaved(fns: dict, budget_s: float, max_repeats: int) -> dict:
    """Median seconds per function, repeats interleaved across the functions."""
    for fn in fns.values():
        fn()  # warm-up (JIT compilation, caches)
    samples = {k: [] for k in fns}
    start = time.perf_counter()
    for r in range(max_repeats):
        for k, fn in fns.items():
            samples[k].append(timed(fn))
        if r >= 2 and time.perf_counter() - start > budget_s:
            break
    return {k: statistics.median(v) for k, v in samples.items()}


_MEM_PROBE = """
import sys
import numpy as np
sys.path.insert(0, {here!r})
from bench_deformation import problem
from wamopt import arap, lte, multires

def status(key):
    for line in open("/proc/self/status"):
        if line.startswith(key):
            return int(line.split()[1]) * 1024

fn = {{"lte": lte, "multires": multires, "arap": arap}}[{method!r}]
fn(*problem(1000))  # compile before measuring
P, idx, pos = problem({n})
with open("/proc/self/clear_refs", "w") as fh:
    fh.write("5")  # reset the peak-RSS counter (VmHWM) to the current RSS
before = status("VmRSS:")
X = fn(P, idx, pos)
print(status("VmHWM:") - before)
"""


def peak_memory_bytes(method: str, n: int) -> int:
    """Peak resident-memory growth [B] of one call, measured in a fresh interpreter (Linux:
    the peak counter is reset right before the call, so import/JIT peaks do not mask it)."""
    import subprocess

    code = _MEM_PROBE.format(here=str(Path(__file__).parent), method=method, n=n)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return int(out.stdout.strip())


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="n up to 10^5, short budgets")
    args = ap.parse_args()
    sizes = [100, 300, 1_000, 3_000, 10_000, 30_000, 100_000, 300_000, 1_000_000]
    if args.quick:
        sizes = [100, 1_000, 10_000, 100_000]
    lines = [
        f"wamopt deformation benchmark — {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())} — "
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"python {platform.python_version()}",
        "problem: 3-turn helix, far half rotated 60° by 4 constraints; medians of interleaved "
        "repeats",
        "",
        f"{'n':>9} {'lte [ms]':>10} {'multires [ms]':>14} {'arap10 [ms]':>12} "
        f"{'arap/multires':>14} {'target':>8}",
    ]
    print("\n".join(lines), flush=True)
    for n in sizes:
        P, idx, pos = problem(n)
        fns = {
            "lte": lambda P=P, idx=idx, pos=pos: lte(P, idx, pos),
            "multires": lambda P=P, idx=idx, pos=pos: multires(P, idx, pos),
            "arap": lambda P=P, idx=idx, pos=pos: arap(P, idx, pos, iterations=10),
        }
        med = interleaved(fns, budget_s=3.0 if n <= 100_000 else 10.0, max_repeats=51)
        target = TARGETS_MS.get(n)
        tgt = (
            ""
            if target is None
            else (f"≤{target:g} " + ("ok" if 1e3 * med["multires"] <= target else "MISS"))
        )
        row = (
            f"{n:>9} {1e3 * med['lte']:>10.3f} {1e3 * med['multires']:>14.3f} "
            f"{1e3 * med['arap']:>12.2f} {med['arap'] / med['multires']:>13.1f}x {tgt:>8}"
        )
        lines.append(row)
        print(row, flush=True)

    # Real-time case: a reused Deformer, n = 300.
    P, idx, pos = problem(300)
    d = Deformer(P, idx)
    rng = np.random.default_rng(0)
    moves = [pos + rng.normal(scale=0.01, size=pos.shape) for _ in range(16)]
    k = iter(range(10**9))
    med = interleaved(
        {
            "deform": lambda: d.deform(moves[next(k) % 16]),
            "one-shot": lambda: multires(P, idx, pos),
        },
        budget_s=2.0,
        max_repeats=2001,
    )
    lines += [
        "",
        f"Deformer.deform, n = 300: {1e3 * med['deform']:.3f} ms (target ≤ 0.25 ms: "
        f"{'ok' if med['deform'] <= 2.5e-4 else 'MISS'}); one-shot multires "
        f"{1e3 * med['one-shot']:.3f} ms",
    ]
    print(lines[-1], flush=True)

    # Where the time goes, n = 10⁴ (one-shot = validation + plan + adaption + reconstruction).
    P, idx, pos = problem(10_000)
    d = Deformer(P, idx)
    plan = d.plan
    from wamopt.deformation.deformer import MultiresOptions

    opts = MultiresOptions()
    med = interleaved(
        {
            "plan (downsampling, Laplacians, segment τ)": lambda: _multires_plan(P, idx, opts),
            "adaption (coarse ARAP, m support points)": lambda: plan.adapt(pos),
            "reconstruction (all n samples)": lambda: plan.deform(pos),
        },
        budget_s=2.0,
        max_repeats=201,
    )
    adapt_s = med["adaption (coarse ARAP, m support points)"]
    med["reconstruction (all n samples)"] -= adapt_s  # deform = adapt + reconstruct
    lines += ["", f"where one-shot multires spends its time at n = 10^4 (m = {plan.S.size}):"]
    lines += [f"  {k:<45} {1e3 * v:8.3f} ms" for k, v in med.items()]
    print("\n".join(lines[-4:]), flush=True)

    # The reconstruction joins (§3.5): the paper's C¹ segments against the one-solve c2 join,
    # a reused Deformer and the exact gradient at the optimiser's size (n = 200, m = 20).
    lines += ["", "join (§3.5): Deformer.deform [ms], helix E2; gradient at n = 200, m = 20 [ms]:"]
    for n in (1_000, 10_000):
        P, idx, pos = problem(n)
        ds = {j: Deformer(P, idx, join=j) for j in ("c1", "c2")}
        med = interleaved(
            {j: (lambda d=d, pos=pos: d.deform(pos)) for j, d in ds.items()},
            budget_s=2.0,
            max_repeats=501,
        )
        e2 = {j: similarity(P, d.deform(pos), "E2") for j, d in ds.items()}
        lines.append(
            f"  n = {n:>6}: "
            + "  ".join(f"{j} {1e3 * med[j]:7.3f} ms (E2 {e2[j]:.3e})" for j in ds)
        )
    t = np.linspace(0.0, 2 * np.pi, 200)
    P = np.c_[0.55 + 0 * t, 0.7 * t / (2 * np.pi) - 0.35, 0.45 + 0.1 * np.sin(t)]
    S = downsample(P, 20, method="sma")
    Y = P[S] + np.random.default_rng(0).normal(scale=0.01, size=(S.size, 3))
    gX = np.random.default_rng(1).normal(size=P.shape)
    fns = {}
    for j in ("c1", "c2"):
        plan = Deformer(P, S, n_support=S.size, join=j).plan
        fns[f"{j} jacobian"] = lambda plan=plan: multires_jacobian(plan, Y)
        fns[f"{j} vjp"] = lambda plan=plan: multires_vjp(plan, Y, gX)
    med = interleaved(fns, budget_s=2.0, max_repeats=501)
    lines.append("  " + "  ".join(f"{k} {1e3 * v:.3f}" for k, v in med.items()))
    print("\n".join(lines[-4:]), flush=True)

    # Memory: peak RSS growth of one call; linear in n means constant bytes per sample.
    mem_sizes = [100_000, 1_000_000] if not args.quick else [100_000, 300_000]
    lines += ["", "peak memory growth of one call [bytes per sample] (fresh process each):"]
    for method in ("lte", "multires", "arap"):
        per = [peak_memory_bytes(method, n) / n for n in mem_sizes]
        lines.append(
            f"  {method:<9}"
            + "".join(f"  n = {n:>9,}: {b:6.0f} B" for n, b in zip(mem_sizes, per, strict=True))
        )
    print("\n".join(lines[-4:]), flush=True)

    out = (
        ROOT
        / "results"
        / ("bench_deformation_quick.txt" if args.quick else "bench_deformation.txt")
    )
    out.parent.mkdir(parents=True, exist_ok=True)
    write_text(out, "\n".join(lines) + "\n")
    print(f"\nwritten to {out.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
