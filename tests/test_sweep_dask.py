"""Sweeps on a real Dask cluster: a ``dask scheduler`` and a ``dask worker`` process on
loopback (127.0.0.1 only), killed at the end of the module."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from wamopt.cli import main
from wamopt.sweep import load_records

DASK = shutil.which("dask") or str(Path(sys.executable).with_name("dask"))


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=15)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """``(address, worker_pid)`` of a one-worker cluster on 127.0.0.1."""
    tmp = tmp_path_factory.mktemp("dask")
    sched_file = tmp / "scheduler.json"
    common = {"cwd": tmp, "start_new_session": True, "stdout": subprocess.DEVNULL}
    procs = []
    try:
        procs.append(
            subprocess.Popen(
                [DASK, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                 "--scheduler-file", str(sched_file)],
                stderr=open(tmp / "scheduler.log", "w"),  # noqa: SIM115
                **common,
            )
        )  # fmt: skip
        deadline = time.monotonic() + 60
        while not sched_file.is_file() and time.monotonic() < deadline:
            time.sleep(0.1)
        address = json.loads(sched_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        worker = subprocess.Popen(
            [DASK, "worker", address, "--host", "127.0.0.1", "--nthreads", "1", "--no-nanny",
             "--no-dashboard", "--name", "w0"],
            stderr=open(tmp / "worker.log", "w"),  # noqa: SIM115
            **common,
        )  # fmt: skip
        procs.append(worker)
        from distributed import Client

        with Client(address, timeout=30) as client:
            client.wait_for_workers(1, timeout=60)
        yield address, worker.pid
    finally:
        for proc in reversed(procs):
            _stop(proc)
    assert all(p.poll() is not None for p in procs)


def test_sweep_runs_on_the_dask_worker_and_resumes(cluster, tmp_path, capsys):
    address, worker_pid = cluster
    sweep = tmp_path / "d.toml"
    sweep.write_text(
        'name = "on_dask"\nkind = "deformation"\n[fixed]\ninner = 1\n'
        '[grid]\nmethod = ["lte", "multires"]\nn = [40, 60]\n'
    )
    out = tmp_path / "out"
    argv = ["sweep", str(sweep), "--out", str(out), "--scheduler", address, "--quiet"]
    assert main(argv) == 0
    records = load_records(out)
    assert len(records) == 4
    assert {r["pid"] for r in records.values()} == {worker_pid}  # ran in the worker process
    assert all(r["status"] == "ok" for r in records.values())
    victim = next(iter(records))
    (out / "records" / f"{victim}.json").unlink()
    capsys.readouterr()
    assert main([*argv, "--resume"]) == 0
    assert "1 run, 3 already recorded" in capsys.readouterr().out
    again = load_records(out)
    assert set(again) == set(records) and again[victim]["pid"] == worker_pid
    assert (out / "report.html").is_file()
