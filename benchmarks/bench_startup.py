"""Start-up benchmarks: what a new user waits for.

Run: ``python3 benchmarks/bench_startup.py [--quick]`` (from the repository root). Prints
medians and writes the same text to ``results/bench_startup.txt`` (atomically).

Measured, each as its own process, as a user would start it:

* the **first** ``wamopt run scenarios/wam4_ball.toml`` on an empty kernel cache
  (``NUMBA_CACHE_DIR`` pointed at a fresh folder): wall time, and the longest time with no
  output (the first run compiles the numba kernels);
* the **warm** ``wamopt run`` process, end to end, on that now filled cache; these runs,
  like the first, have no Python bytecode cache of wamopt's modules (removed at the start,
  ``PYTHONDONTWRITEBYTECODE=1``: as in the sandbox these numbers were first taken in), so
  they compile wamopt's sources each time — and, for comparison, the same runs with the
  bytecode cache a user's first run (or a pip install) writes;
* ``wamopt --help`` and ``python -c "import wamopt"``;
* a 12-point sweep of ``wam4_ball`` (``optimizer.e_prime_limit``) with ``--workers 1`` and
  with the default number of workers, interleaved.

Targets (2-core machine): first run <= 20 s and never more than 1 s silent; warm run
<= 1.2 s; ``--help`` and ``import wamopt`` <= 0.3 s; the default sweep no slower than
``--workers 1``.

Wall times depend on what else the machine runs: the file records the load average before
and after, and the CPU time [s] of the runs (the process and the processes it waited for,
e.g. the first run's second compile process), which load changes less. The speed of the
(virtual) machine itself varies too — by 30 % within an hour on the sandbox these numbers
are taken in — so the file also records a fixed pure-Python reference workload before and
after (:func:`reference_seconds`), to compare numbers taken at different times.
"""

from __future__ import annotations

import argparse
import os
import platform
import pty
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from wamopt.io import write_text

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "wam4_ball.toml"
WAMOPT = [sys.executable, "-m", "wamopt.cli"]


def timed_process(
    cmd: list[str], env: dict[str, str], cwd: Path
) -> tuple[float, float, int, float]:
    """Run ``cmd`` on a pseudo-terminal, as in a user's terminal (wamopt prints its compile
    status only there); return (wall seconds, longest gap without output [s], exit code,
    CPU seconds of the process and of the processes it waited for)."""
    master, slave = pty.openpty()
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=slave, stderr=slave, env=env, cwd=cwd)
    os.close(slave)
    last, gap = t0, 0.0
    while True:
        try:
            chunk = os.read(master, 65536)
        except OSError:  # EIO: the child closed the terminal
            break
        if not chunk:
            break
        now = time.perf_counter()
        gap, last = max(gap, now - last), now
    os.close(master)
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = code = os.waitstatus_to_exitcode(status)
    end = time.perf_counter()
    return end - t0, max(gap, end - last), code, usage.ru_utime + usage.ru_stime


def _remove_bytecode() -> None:
    """Remove the Python bytecode cache of wamopt's modules (numba's cache files stay)."""
    for pyc in (ROOT / "wamopt").rglob("__pycache__/*.pyc"):
        pyc.unlink(missing_ok=True)


def median_time(cmd: list[str], env: dict[str, str], cwd: Path, repeats: int) -> float:
    return statistics.median(timed_process(cmd, env, cwd)[0] for _ in range(repeats))


def sweep_file(folder: Path, points: int) -> Path:
    limits = ", ".join(f"{0.0015 + 0.0001 * k:.4f}" for k in range(points))
    f = folder / "startup_sweep.toml"
    f.write_text(
        f'name = "startup"\nkind = "scenario"\nbase = "{SCENARIO}"\n'
        f'[grid]\n"optimizer.e_prime_limit" = [{limits}]\n'
    )
    return f


def reference_seconds(repeats: int = 3) -> float:
    """Median wall time [s] of a fixed pure-Python workload (a 10⁷-step integer loop): how
    fast this machine runs the interpreter right now."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        total = 0
        for i in range(10_000_000):
            total += i
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main(quick: bool = False) -> str:
    repeats = 1 if quick else 3
    lines = [
        "wamopt start-up benchmarks (each a fresh process; medians)",
        f"python {platform.python_version()}, {platform.machine()}, {os.cpu_count()} cpus, "
        f"{time.strftime('%Y-%m-%d %H:%M:%S', time.gmtime())} UTC, load average before "
        f"{os.getloadavg()[0]:.2f}, reference workload {reference_seconds():.2f} s",
        "",
    ]
    with tempfile.TemporaryDirectory(prefix="wamopt-startup-") as tmp:
        tmp = Path(tmp)
        env = {
            **os.environ,
            "NUMBA_CACHE_DIR": str(tmp / "numba-cache"),
            "PYTHONUNBUFFERED": "1",
            "PYTHONDONTWRITEBYTECODE": "1",
        }
        _remove_bytecode()
        run = [*WAMOPT, "run", str(SCENARIO), "--out"]
        wall, gap, code, cpu = timed_process([*run, str(tmp / "first")], env, ROOT)
        lines += [
            f"first run, empty kernel cache      {wall:7.2f} s   (longest silence {gap:.2f} s, "
            f"exit {code}, CPU {cpu:.1f} s; target <= 20 s, <= 1 s silent)",
        ]
        warm = [timed_process([*run, str(tmp / f"warm{k}")], env, ROOT) for k in range(repeats)]
        lines.append(
            f"warm run process                   {statistics.median(w[0] for w in warm):7.2f} s"
            f"   (CPU {statistics.median(w[3] for w in warm):.2f} s; target <= 1.2 s)"
        )
        cached = {k: v for k, v in env.items() if k != "PYTHONDONTWRITEBYTECODE"}
        timed_process([*run, str(tmp / "pyc")], cached, ROOT)  # writes the bytecode cache
        warm = [timed_process([*run, str(tmp / f"pyc{k}")], cached, ROOT) for k in range(repeats)]
        _remove_bytecode()
        lines.append(
            f"  the same, bytecode cached        {statistics.median(w[0] for w in warm):7.2f} s"
            f"   (CPU {statistics.median(w[3] for w in warm):.2f} s)"
        )
        t_help = median_time([*WAMOPT, "--help"], env, ROOT, 5)
        lines.append(f"wamopt --help                      {t_help:7.3f} s   (target <= 0.3 s)")
        t_import = median_time([sys.executable, "-c", "import wamopt"], env, ROOT, 5)
        lines.append(f"import wamopt                      {t_import:7.3f} s   (target <= 0.3 s)")

        sweep = sweep_file(tmp, 12)
        one, default = [], []
        for k in range(repeats):  # interleaved
            for label, extra, bucket in (("1", ["--workers", "1"], one), ("d", [], default)):
                out = tmp / f"sweep-{label}{k}"
                wall, _, code, _ = timed_process(
                    [*WAMOPT, "sweep", str(sweep), "--out", str(out), "--quiet", *extra], env, ROOT
                )
                bucket.append(wall if code == 0 else float("nan"))
                shutil.rmtree(out, ignore_errors=True)
        t1, td = statistics.median(one), statistics.median(default)
        lines.append(
            f"12-point sweep, --workers 1         {t1:7.2f} s\n"
            f"12-point sweep, default workers     {td:7.2f} s   (ratio {td / t1:.2f}; "
            "target <= 1)"
        )
    lines.append(
        f"load average after                 {os.getloadavg()[0]:7.2f}, reference workload "
        f"{reference_seconds():.2f} s"
    )
    text = "\n".join(lines) + "\n"
    print(text, end="")
    if not quick:
        write_text(ROOT / "results" / "bench_startup.txt", text)
    return text


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one repeat, no results file")
    main(ap.parse_args().quick)
