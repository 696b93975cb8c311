"""Running sweeps: one atomic record per point, failures recorded, resume after SIGKILL, the
local process pool and the ``wamopt sweep`` command line."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from wamopt.cli import main
from wamopt.errors import InputError
from wamopt.sweep import SweepStateError, load_records, parse_sweep, run_sweep
from wamopt.sweep.engine import default_workers

ROOT = Path(__file__).resolve().parents[1]
BASE = str(ROOT / "scenarios" / "wam4_ball.toml")


def _deformation_spec(**grid):
    return parse_sweep(
        {"kind": "deformation", "fixed": {"inner": 1}, "grid": grid or {"n": [40, 60]}},
        name="tiny",
    )


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def test_records_hold_parameters_results_and_are_named_by_point_id(tmp_path):
    spec = _deformation_spec(method=["lte", "multires"], n=[40, 80])
    seen = []
    res = run_sweep(spec, tmp_path, workers=1, progress=False, on_record=seen.append)
    assert (res.total, res.ran, res.skipped, res.failed) == (4, 4, 0, 0)
    records = load_records(tmp_path)
    assert set(records) == {p.id for p in spec.points}
    assert len(seen) == 4
    for p in spec.points:
        rec = records[p.id]
        assert rec["params"] == p.params and rec["status"] == "ok" and rec["error"] is None
        r = rec["result"]
        assert r["time_median_s"] > 0
        assert r["constraint_error_m"] < 1e-9  # hard constraints are met
        assert all(r[m] >= 0 for m in ("E1", "E2", "E3", "E4"))
        assert ("n_support" in r) == (p.params["method"] == "multires")
    doc = json.loads((tmp_path / "sweep.json").read_text())
    assert [q["id"] for q in doc["points"]] == [p.id for p in spec.points]
    assert not list((tmp_path / "records").glob(".*"))  # no temporary files left


def test_a_failed_point_is_recorded_and_the_sweep_goes_on(tmp_path):
    sweep = _write(
        tmp_path / "s.toml",
        f'kind = "scenario"\nbase = "{BASE}"\n[fixed]\n"optimizer.max_iterations" = 2\n'
        '"optimizer.method" = "paper"\n'
        '[grid]\n"optimizer.e_prime_limit" = [1e-6, 0.01]\n',
    )
    out = tmp_path / "out"
    assert main(["sweep", str(sweep), "--out", str(out), "--workers", "2", "--quiet"]) == 0
    records = sorted(load_records(out).values(), key=lambda r: r["index"])
    assert [r["status"] for r in records] == ["failed", "ok"]
    assert records[0]["error"]["type"] == "InfeasibleError"
    assert records[0]["error"]["reason"] == "e_prime_limit"
    ok = records[1]["result"]
    assert ok["e_prime"] <= 0.01 and ok["collision_free"] is True
    assert ok["iterations"] <= 2
    assert "path_optimized" not in ok  # summaries only, unless store_paths
    assert all(r["pid"] != os.getpid() for r in records)  # ran in the process pool


def test_by_default_this_process_shares_the_points_with_the_pool(tmp_path, monkeypatch):
    """Default workers: this process runs points while the pool workers start (a spawned
    worker needs seconds of imports first), so its first point starts at once; each point
    runs once, on this process or a pool worker."""
    monkeypatch.setattr(os, "cpu_count", lambda: 2)
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1}, raising=False)
    monkeypatch.setattr(os, "getloadavg", lambda: (0.0, 0.0, 0.0))  # the second core idle
    spec = _deformation_spec(n=[40, 50, 60, 70, 80, 90])
    seen = []
    res = run_sweep(spec, tmp_path, progress=False, report=False, on_record=seen.append)
    assert (res.total, res.ran, res.failed) == (6, 6, 0)
    assert seen[0]["pid"] == os.getpid()
    assert sorted(r["id"] for r in seen) == sorted(p.id for p in spec.points)
    assert len({r["pid"] for r in seen}) <= 2  # at most this process and one worker


@pytest.mark.parametrize(
    ("cores", "load", "points", "max_workers", "expected"),
    [
        (2, 0.0, 12, None, 2),  # idle: this process and one pool worker
        (2, 0.4, 12, None, 2),
        (2, 0.6, 12, None, 1),  # the second core mostly busy: in process
        (2, 3.5, 12, None, 1),
        (8, 2.0, 12, None, 6),  # 8 cores - this process - 2 busy: 5 workers
        (8, 0.0, 3, None, 3),  # no more processes than points
        (8, 0.0, 12, 2, 2),  # the sweep's max_workers
        (1, 0.0, 12, None, 1),
    ],
)
def test_default_workers_use_idle_cores_only(
    monkeypatch, cores, load, points, max_workers, expected
):
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: set(range(cores)), raising=False)
    monkeypatch.setattr(os, "cpu_count", lambda: cores)
    monkeypatch.setattr(os, "getloadavg", lambda: (load, load, load))
    assert default_workers(points, max_workers) == expected


def test_existing_records_need_resume_and_resume_runs_only_missing_points(tmp_path):
    spec = _deformation_spec(n=[40, 50, 60])
    run_sweep(spec, tmp_path, workers=1, progress=False, report=False)
    with pytest.raises(SweepStateError, match="3 records"):
        run_sweep(spec, tmp_path, workers=1, progress=False)
    victim = spec.points[1]
    (tmp_path / "records" / f"{victim.id}.json").unlink()
    before = {k: v["finished_at"] + str(v["seconds"]) for k, v in load_records(tmp_path).items()}
    ran = []
    res = run_sweep(spec, tmp_path, resume=True, workers=1, progress=False, on_record=ran.append)
    assert (res.ran, res.skipped) == (1, 2)
    assert [r["id"] for r in ran] == [victim.id]
    after = load_records(tmp_path)
    assert set(after) == {p.id for p in spec.points}
    assert all(after[k]["finished_at"] + str(after[k]["seconds"]) == v for k, v in before.items())


def test_retry_failed_reruns_exactly_the_failed_points(tmp_path):
    spec = parse_sweep(
        {"kind": "deformation", "fixed": {"method": "multires", "n": 40, "inner": 1},
         "grid": {"n_support": [8, 100, 12]}},
        name="tiny",
    )  # fmt: skip
    res = run_sweep(spec, tmp_path, workers=1, progress=False, report=False)
    assert res.failed == 1
    bad = next(p for p in spec.points if p.params["n_support"] == 100)
    before = {k: (tmp_path / "records" / f"{k}.json").read_bytes() for k in load_records(tmp_path)}
    res = run_sweep(spec, tmp_path, resume=True, workers=1, progress=False, report=False)
    assert (res.ran, res.skipped, res.failed) == (0, 3, 1)  # plain resume: nothing to do
    ran = []
    res = run_sweep(spec, tmp_path, resume=True, retry_failed=True, workers=1, progress=False,
                    report=False, on_record=ran.append)  # fmt: skip
    assert (res.ran, res.skipped, res.failed) == (1, 2, 1)
    assert [r["id"] for r in ran] == [bad.id]
    for k, data in before.items():
        now = (tmp_path / "records" / f"{k}.json").read_bytes()
        assert (now == data) == (k != bad.id)  # only the failed record was replaced
    with pytest.raises(InputError, match="--retry-failed"):
        run_sweep(spec, tmp_path, retry_failed=True, workers=1, progress=False)


def test_resume_refuses_the_folder_of_another_sweep(tmp_path):
    run_sweep(_deformation_spec(), tmp_path, workers=1, progress=False, report=False)
    other = parse_sweep({"kind": "deformation", "grid": {"n": [40]}}, name="other")
    with pytest.raises(SweepStateError, match="tiny"):
        run_sweep(other, tmp_path, resume=True, workers=1, progress=False)


SLOW_SWEEP = """
name = "slow"
kind = "deformation"
[fixed]
method = "arap"
n = 20000
inner = 12
[grid]
angle_deg = [10, 20, 30, 40, 50, 60, 70, 80]
"""


def test_a_sweep_killed_by_sigkill_resumes_to_exactly_one_record_per_point(tmp_path):
    sweep = _write(tmp_path / "slow.toml", SLOW_SWEEP)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "wamopt.cli", "sweep", str(sweep), "--out", str(out)]
    proc = subprocess.Popen(
        [*cmd, "--workers", "2", "--quiet"],
        cwd=ROOT,
        start_new_session=True,  # its own process group: the pool workers die with it
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    records_dir = out / "records"
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None:
            if records_dir.is_dir() and len(list(records_dir.glob("*.json"))) >= 2:
                break
            time.sleep(0.02)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL, proc.stderr.read().decode()
    before = {f.name: f.read_bytes() for f in records_dir.glob("*.json")}
    assert 2 <= len(before) < 8, "killed mid-way"
    done = subprocess.run(
        [*cmd, "--resume", "--workers", "1", "--quiet"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert done.returncode == 0, done.stderr
    assert f"{8 - len(before)} run, {len(before)} already recorded" in done.stdout
    doc = json.loads((out / "sweep.json").read_text())
    files = sorted(f.name for f in records_dir.iterdir())
    assert files == sorted(f"{p['id']}.json" for p in doc["points"])  # no temp files either
    for name, content in before.items():  # records from before the kill were not redone
        assert (records_dir / name).read_bytes() == content
    angles = sorted(r["params"]["angle_deg"] for r in load_records(out).values())
    assert angles == [10, 20, 30, 40, 50, 60, 70, 80]


def _cli_error(capsys, argv) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("wamopt: error: ") and "\n" not in err and "Traceback" not in err
    return err


def test_cli_bad_sweep_files_exit_2_with_one_line(tmp_path, capsys):
    unknown = _write(
        tmp_path / "u.toml",
        f'kind = "scenario"\nbase = "{BASE}"\n[grid]\n"optimizer.e_prime_limt" = [0.1]\n',
    )
    err = _cli_error(capsys, ["sweep", str(unknown), "--out", str(tmp_path / "o")])
    assert "optimizer.e_prime_limt" in err and "did you mean" in err
    empty = _write(tmp_path / "e.toml", 'kind = "deformation"\n[grid]\nn = []\n')
    assert "empty grid" in _cli_error(capsys, ["sweep", str(empty)])
    assert "not found" in _cli_error(capsys, ["sweep", str(tmp_path / "missing.toml")])
    assert not (tmp_path / "o").exists()  # nothing ran


def test_cli_unreachable_scheduler_exits_2(tmp_path, capsys):
    ok = _write(tmp_path / "ok.toml", 'kind = "deformation"\n[grid]\nn = [40]\n')
    argv = ["sweep", str(ok), "--out", str(tmp_path / "o"), "--scheduler", "tcp://127.0.0.1:9"]
    err = _cli_error(capsys, [*argv, "--scheduler-timeout", "1"])
    assert "--scheduler" in err and "tcp://127.0.0.1:9" in err
    assert not (tmp_path / "o" / "records").exists()


def test_cli_existing_records_without_resume_exit_2(tmp_path, capsys):
    ok = _write(
        tmp_path / "ok.toml", 'kind = "deformation"\n[fixed]\ninner = 1\n[grid]\nn = [40]\n'
    )
    out = str(tmp_path / "o")
    assert main(["sweep", str(ok), "--out", out, "--workers", "1", "--quiet"]) == 0
    capsys.readouterr()
    assert "--resume" in _cli_error(capsys, ["sweep", str(ok), "--out", out, "--quiet"])
    assert main(["sweep", str(ok), "--out", out, "--resume", "--quiet"]) == 0
    assert "0 run, 1 already recorded" in capsys.readouterr().out


def test_cli_progress_bar_counts_points_and_failures(tmp_path):
    sweep = _write(
        tmp_path / "p.toml",
        'kind = "deformation"\n[fixed]\ninner = 1\nn = 40\n[grid]\nn_support = [8, 100]\n',
    )
    done = subprocess.run(
        [sys.executable, "-m", "wamopt.cli", "sweep", str(sweep), "--out", str(tmp_path / "o"),
         "--workers", "1"],
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "2/2" in done.stderr and "failed=1" in done.stderr  # the tqdm bar
    assert "Traceback" not in done.stderr
    assert "2 points, 2 run, 0 already recorded, 1 failed" in done.stdout
    failed = [r for r in load_records(tmp_path / "o").values() if r["status"] == "failed"]
    assert len(failed) == 1 and failed[0]["params"]["n_support"] == 100
    assert "n_support" in failed[0]["error"]["message"]


FIVE_POINTS = (
    'name = "five"\nkind = "deformation"\n[fixed]\ninner = 1\n[grid]\nn = [40, 50, 60, 70, 80]\n'
)


def test_resume_sets_damaged_records_aside_and_reruns_their_points(tmp_path):
    sweep = _write(tmp_path / "five.toml", FIVE_POINTS)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "wamopt.cli", "sweep", str(sweep), "--out", str(out), "--quiet"]
    assert subprocess.run([*cmd, "--workers", "1"], cwd=ROOT, timeout=180).returncode == 0
    records_dir = out / "records"
    files = sorted(records_dir.glob("*.json"))
    assert len(files) == 5
    good = files[4].read_bytes()
    without_id = json.loads(files[1].read_text())
    del without_id["id"]
    damage = {
        files[0].name: b"\xff\xfe\x00 not utf-8",
        files[1].name: json.dumps(without_id).encode(),
        files[2].name: files[2].read_bytes()[:40],  # truncated
    }
    for name, data in damage.items():
        (records_dir / name).write_bytes(data)
    files[3].unlink()
    os.mkfifo(files[3])  # opening it for reading would block forever
    done = subprocess.run(
        [*cmd, "--resume", "--workers", "1"], cwd=ROOT, capture_output=True, text=True, timeout=180
    )
    assert done.returncode == 0, done.stderr
    assert "4 run, 1 already recorded, 0 failed" in done.stdout
    warnings = done.stderr.strip().splitlines()
    assert len(warnings) == 4 and "Traceback" not in done.stderr
    for f in files[:4]:
        assert sum(f.name in w and "damaged record" in w for w in warnings) == 1
    records = load_records(out)
    assert set(records) == {f.stem for f in files}
    assert all(r["status"] == "ok" for r in records.values())
    assert files[4].read_bytes() == good  # the intact record was not redone
    aside = {f.name.split(".bad-")[0]: f for f in records_dir.glob("*.bad-*")}
    assert set(aside) == {f.name for f in files[:4]}
    for name, data in damage.items():
        assert aside[name].read_bytes() == data  # kept, byte for byte
    assert aside[files[3].name].is_fifo()
    again = subprocess.run([*cmd, "--resume"], cwd=ROOT, capture_output=True, text=True,
                           timeout=180)  # fmt: skip
    assert again.returncode == 0 and "0 run, 5 already recorded" in again.stdout
    assert again.stderr == ""  # the files set aside are not records


def _contents(folder: Path) -> dict[Path, bytes | None]:
    """Every file under ``folder`` and its bytes (``None`` for a FIFO, which is not read)."""
    return {f: None if f.is_fifo() else f.read_bytes() for f in folder.rglob("*") if not f.is_dir()}


@pytest.mark.parametrize("damage", ["truncated", "not_utf8", "a_list", "fifo"])
def test_resume_with_a_damaged_sweep_json_exits_2_and_changes_nothing(tmp_path, capsys, damage):
    sweep = _write(tmp_path / "five.toml", FIVE_POINTS.replace("60, 70, 80", "60"))
    out = tmp_path / "out"
    argv = ["sweep", str(sweep), "--out", str(out), "--workers", "1", "--quiet"]
    assert main(argv) == 0
    doc = out / "sweep.json"
    text = doc.read_bytes()
    if damage == "fifo":
        doc.unlink()
        os.mkfifo(doc)
    else:
        doc.write_bytes({"truncated": text[: len(text) // 2], "not_utf8": b"\xff\xfe{}",
                         "a_list": b"[1, 2]"}[damage])  # fmt: skip
    (out / "records" / ".left.json.tmp").write_text("{")  # of a write a kill interrupted
    before = _contents(out)
    capsys.readouterr()
    err = _cli_error(capsys, [*argv, "--resume"])
    assert str(doc) in err and "wamopt-sweep/1" in err
    assert _contents(out) == before  # nothing deleted, renamed or rewritten


def _children(pid: int) -> dict[int, str]:
    """The live child processes of ``pid`` (from /proc) and their command lines."""
    found = {}
    for stat_file in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat_file.read_text().rsplit(")", 1)[1].split()
            cmdline = (stat_file.parent / "cmdline").read_bytes().replace(b"\0", b" ").decode()
        except (OSError, IndexError):
            continue  # exited meanwhile
        if int(fields[1]) == pid and fields[0] != "Z":
            found[int(stat_file.parent.name)] = cmdline
    return found


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM, signal.SIGINT])
def test_killing_a_local_sweep_leaves_no_pool_process_behind(tmp_path, sig):
    sweep = _write(tmp_path / "slow.toml", SLOW_SWEEP)
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "wamopt.cli", "sweep", str(sweep), "--out", str(out),
         "--workers", "2", "--quiet"],
        cwd=ROOT, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None:
            kids = _children(proc.pid)
            if sum("spawn_main" in c for c in kids.values()) == 2:
                break  # both pool workers run (the resource tracker is a child too)
            time.sleep(0.1)
        assert sum("spawn_main" in c for c in kids.values()) == 2, kids
        time.sleep(2)  # the workers are inside their first points
        kids = _children(proc.pid)
        os.kill(proc.pid, sig)  # the sweep process only, as `kill` or a supervisor would
        proc.wait(timeout=60)
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and any(_alive(k) for k in kids):
            time.sleep(0.1)
        assert not [kids[k] for k in kids if _alive(k)]
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)  # whatever is left of its session
        proc.wait(timeout=30)
    err = proc.stderr.read().decode()
    if sig == signal.SIGTERM:
        assert proc.returncode == 128 + signal.SIGTERM and "Traceback" not in err, err
    assert not list((out / "records").glob(".*.tmp"))
