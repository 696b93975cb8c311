"""The ``wamopt`` command line and the atomic writers."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from wamopt.cli import main
from wamopt.io import write_atomic, write_json


def test_demo_writes_complete_results(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--n", "200"]) == 0
    text = capsys.readouterr().out
    assert "multires" in text and "E2" in text
    summary = json.loads((out / "summary.json").read_text())
    methods = summary["methods"]
    assert set(methods) == {"lte", "arap", "multires"}
    assert methods["multires"]["constraint_error_m"] < 1e-9
    assert methods["multires"]["E2"] < methods["lte"]["E2"]
    assert (out / "spatial_comparison.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    X = np.loadtxt(out / "path_multires.csv", delimiter=",", skiprows=1)
    assert X.shape == (200, 3)
    assert not list(out.glob("*.tmp")) and not list(out.glob(".*"))


def test_bad_arguments_exit_2_without_traceback():
    proc = subprocess.run(
        [sys.executable, "-m", "wamopt.cli", "demo", "--n", "abc"], capture_output=True, text=True
    )
    assert proc.returncode == 2
    assert "expected an integer" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_atomic_write_leaves_nothing_on_failure(tmp_path):
    target = tmp_path / "r.json"
    write_json(target, {"a": np.arange(3)})

    def boom(fh):
        fh.write("partial")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError):
        write_atomic(target, boom)
    assert json.loads(target.read_text()) == {"a": [0, 1, 2]}
    assert [p.name for p in tmp_path.iterdir()] == ["r.json"]
