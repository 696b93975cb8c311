"""`wamopt run ... --view` hands the finished result to the viewer (wired in wamopt.cli)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_run_with_view_serves_the_result_until_sigterm(tmp_path):
    out = tmp_path / "r"
    env = {**os.environ, "DISPLAY": ""}  # never try to open a browser window
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "wamopt.cli",
            "run",
            "scenarios/wam4_ball.toml",
            "--quiet",
            "--no-plot",
            "--out",
            str(out),
            "--set",
            "optimizer.max_iterations=3",
            "--view",
        ],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    url = None
    deadline = time.monotonic() + 120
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
        except subprocess.TimeoutExpired:  # pragma: no cover - reported as a failure below
            proc.kill()
            pytest.fail("the viewer did not stop on SIGTERM")
    assert url is not None and url.startswith("http://127.0.0.1:"), proc.stderr.read()
    assert (out / "result.json").is_file()
    assert "Traceback" not in proc.stderr.read()
