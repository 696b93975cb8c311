"""Test helper: ``wamopt run … --view`` as a user starts it, stopped by SIGTERM once it serves."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def run_and_view(out: Path, *extra: str, timeout: float = 120.0) -> tuple[str | None, str]:
    """Run a 3-iteration ``wam4_ball`` into ``out`` with ``--view`` (and ``extra``), read the
    viewer URL it prints, then SIGTERM it; returns (URL or None, everything on stderr)."""
    proc = subprocess.Popen(
        [
            *(sys.executable, "-m", "wamopt.cli", "run", "scenarios/wam4_ball.toml", "--quiet"),
            *("--no-plot", "--out", str(out), "--set", "optimizer.max_iterations=3", "--view"),
            *extra,
        ],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "DISPLAY": ""},  # never try to open a browser window
    )
    url = None
    deadline = time.monotonic() + timeout
    try:
        for line in proc.stdout:
            if line.startswith("meshcat viewer: "):
                url = line.split(": ", 1)[1].strip()
                break
            if time.monotonic() > deadline:
                break
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:  # pragma: no cover - reported as a failure
            proc.kill()
            pytest.fail("the viewer did not stop on SIGTERM")
    err = proc.stderr.read()
    proc.stdout.close()
    proc.stderr.close()
    return url, err
