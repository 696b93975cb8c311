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


def _scheduler(tmp: Path) -> tuple[subprocess.Popen, str]:
    """A ``dask scheduler`` on 127.0.0.1 (its own session) and its address."""
    sched_file = tmp / "scheduler.json"
    sched_file.unlink(missing_ok=True)
    proc = subprocess.Popen(
        [DASK, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
         "--scheduler-file", str(sched_file)],
        cwd=tmp, start_new_session=True, stdout=subprocess.DEVNULL,
        stderr=open(tmp / "scheduler.log", "a"),  # noqa: SIM115
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 60
        while True:
            try:  # the scheduler writes the file in place: it may be read half-written
                address = json.loads(sched_file.read_text())["address"]
                break
            except (OSError, ValueError, KeyError):
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.1)
    except BaseException:
        _stop(proc)
        raise
    assert address.startswith("tcp://127.0.0.1:")
    return proc, address


def _worker(tmp: Path, address: str) -> subprocess.Popen:
    """A one-thread ``dask worker`` of ``address`` on 127.0.0.1 (its own session), joined."""
    proc = subprocess.Popen(
        [DASK, "worker", address, "--host", "127.0.0.1", "--nthreads", "1", "--no-nanny",
         "--no-dashboard", "--name", "w0"],
        cwd=tmp, start_new_session=True, stdout=subprocess.DEVNULL,
        stderr=open(tmp / "worker.log", "a"),  # noqa: SIM115
    )  # fmt: skip
    try:
        from distributed import Client

        with Client(address, timeout=30) as client:
            client.wait_for_workers(1, timeout=60)
    except BaseException:
        _stop(proc)
        raise
    return proc


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """``(address, worker_pid)`` of a one-worker cluster on 127.0.0.1."""
    tmp = tmp_path_factory.mktemp("dask")
    procs = []
    try:
        sched, address = _scheduler(tmp)
        procs.append(sched)
        worker = _worker(tmp, address)
        procs.append(worker)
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


TWELVE_POINTS = """
name = "twelve"
kind = "deformation"
[fixed]
method = "arap"
n = 5000
inner = 3
[grid]
angle_deg = [10, 20, 30, 40, 50, 60, 70, 80, 90, 100, 110, 120]
"""


def test_a_lost_scheduler_stops_the_sweep_and_resume_runs_the_points_not_run(tmp_path, capsys):
    sweep = tmp_path / "twelve.toml"
    sweep.write_text(TWELVE_POINTS)
    out = tmp_path / "out"
    procs = []
    try:
        sched, address = _scheduler(tmp_path)
        procs += [sched, _worker(tmp_path, address)]
        run = subprocess.Popen(
            [sys.executable, "-m", "wamopt.cli", "sweep", str(sweep), "--out", str(out),
             "--scheduler", address, "--quiet"],
            start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        procs.append(run)
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and run.poll() is None:
            if len(list((out / "records").glob("*.json"))) >= 4:
                break
            time.sleep(0.05)
        os.killpg(sched.pid, signal.SIGKILL)
        stderr = run.communicate(timeout=120)[1]
        n = len(load_records(out))
        assert 4 <= n < 12, "the scheduler died mid-way"
        assert run.returncode == 1, stderr
        lost = f"scheduler lost after {n} of 12 points; rerun with --resume"
        assert stderr == f"wamopt: error: {lost}\n"  # one line, no distributed traceback
        assert len(list((out / "records").glob("*.json"))) == n  # no record for the rest
        assert all(r["status"] == "ok" for r in load_records(out).values())
        for proc in procs:
            _stop(proc)
        sched, address = _scheduler(tmp_path)  # a new cluster
        procs += [sched, _worker(tmp_path, address)]
        capsys.readouterr()
        argv = ["sweep", str(sweep), "--out", str(out), "--scheduler", address, "--quiet"]
        assert main([*argv, "--resume"]) == 0
        assert f"{12 - n} run, {n} already recorded, 0 failed" in capsys.readouterr().out
    finally:
        for proc in reversed(procs):
            _stop(proc)
    records = load_records(out)
    assert len(records) == 12 and all(r["status"] == "ok" for r in records.values())


def test_a_scheduler_without_workers_stops_the_sweep_after_the_timeout(tmp_path):
    sweep = tmp_path / "two.toml"
    sweep.write_text('kind = "deformation"\n[fixed]\ninner = 1\n[grid]\nn = [40, 60]\n')
    out = tmp_path / "out"
    sched, address = _scheduler(tmp_path)
    try:
        done = subprocess.run(
            [sys.executable, "-m", "wamopt.cli", "sweep", str(sweep), "--out", str(out),
             "--scheduler", address, "--scheduler-timeout", "2", "--quiet"],
            capture_output=True, text=True, timeout=120,  # instead of waiting forever
        )  # fmt: skip
    finally:
        _stop(sched)
    assert done.returncode == 1
    assert done.stderr == (
        f"wamopt: error: no Dask worker on {address} for 2 s after 0 of 2 points; "
        "rerun with --resume\n"
    )
    assert load_records(out) == {}


@pytest.mark.parametrize("bad", ["0", "-1", "nan"])
def test_a_scheduler_timeout_must_be_positive(tmp_path, capsys, bad):
    sweep = tmp_path / "one.toml"
    sweep.write_text('kind = "deformation"\n[grid]\nn = [40]\n')
    argv = ["sweep", str(sweep), "--out", str(tmp_path / "o"), "--scheduler", "tcp://127.0.0.1:9"]
    assert main([*argv, "--scheduler-timeout", bad]) == 2
    err = capsys.readouterr().err
    assert err.startswith("wamopt: error: --scheduler-timeout: expected a number of seconds > 0")
    assert not (tmp_path / "o").exists()
