"""The output-safety rule (``wamopt.outputs``) of ``wamopt run``, ``demo``, ``sweep`` and
``view``: nothing wamopt did not write is deleted or replaced, unwritable outputs are refused
before any work, concurrent writers serialise, interrupts leave no partial result."""

from __future__ import annotations

import fcntl
import json
import multiprocessing as mp
import os
import signal
import stat
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from _scenarios import SMALL

from wamopt.cli import _raise_terminated
from wamopt.outputs import (
    DEMO,
    RUN,
    SWEEP,
    OutputError,
    check_output_dir,
    check_output_file,
    mark_html,
    mark_png,
    open_result_dir,
)

ROOT = Path(__file__).resolve().parents[1]

#: the three commands that take --out, with what they need besides it
COMMANDS = {
    "run": ["run", "SCENARIO"],
    "demo": ["demo"],
    "sweep": ["sweep", str(ROOT / "scenarios/sweeps/fig4_timing.toml")],
}


def _args(command: str, scenario: Path) -> list[str]:
    return [str(scenario) if a == "SCENARIO" else a for a in COMMANDS[command]]


def _cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "wamopt.cli", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=600,
    )


def _one_line_error(p: subprocess.CompletedProcess, code: int, *needles: str) -> None:
    assert p.returncode == code, p.stderr
    assert "Traceback" not in p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1, p.stderr
    for needle in needles:
        assert needle in lines[0], lines[0]


def _user_folder(tmp_path: Path) -> tuple[Path, dict[Path, str]]:
    d = tmp_path / "mydir"
    (d / "sub").mkdir(parents=True)
    files = {d / "sub" / "thesis.tex": "thesis\n", d / "notes.txt": "notes\n"}
    for f, text in files.items():
        f.write_text(text)
    return d, files


def _unchanged(files: dict[Path, str]) -> bool:
    return all(f.is_file() and f.read_text() == text for f, text in files.items())


@pytest.fixture(scope="module")
def scenario(tmp_path_factory) -> Path:
    f = tmp_path_factory.mktemp("scen") / "small.toml"
    f.write_text(SMALL)
    return f


@pytest.fixture(scope="module")
def small_run(scenario):
    from wamopt.scenario import load_scenario, run_scenario

    return run_scenario(load_scenario(scenario))


# --- refused before any work -----------------------------------------------------------------


@pytest.mark.parametrize("command", ["run", "demo", "sweep"])
def test_a_users_folder_is_refused_and_kept(tmp_path, scenario, command):
    d, files = _user_folder(tmp_path)
    args = _args(command, scenario)
    p = _cli(*args, "--out", str(d))
    _one_line_error(p, 2, "--out", "wamopt replaces only its own results")
    assert _unchanged(files) and sorted(x.name for x in d.iterdir()) == ["notes.txt", "sub"]


@pytest.mark.parametrize("command", ["run", "demo", "sweep"])
def test_an_existing_file_as_out_is_refused_and_kept(tmp_path, scenario, command):
    f = tmp_path / "thesis.tex"
    f.write_text("thesis\n")
    args = _args(command, scenario)
    p = _cli(*args, "--out", str(f))
    _one_line_error(p, 2, "--out", "existing file")
    assert f.read_text() == "thesis\n"


def test_out_dot_in_a_users_folder_is_refused(tmp_path, scenario):
    d, files = _user_folder(tmp_path)
    p = _cli("run", str(scenario), "--out", ".", cwd=d)
    _one_line_error(p, 2, "--out", "'.'")
    assert _unchanged(files)


@pytest.mark.parametrize("name", [".", "..", "a/b", "../x", ".hidden", "-rf", ""])
def test_unsafe_scenario_names_are_rejected(tmp_path, scenario, name):
    f = tmp_path / "s.toml"
    f.write_text(f"name = {json.dumps(name)}\n" + SMALL.split("\n", 2)[2])
    p = _cli("run", str(f), cwd=tmp_path)
    _one_line_error(p, 2, "name: expected a folder name")
    assert sorted(x.name for x in tmp_path.iterdir()) == ["s.toml"]


def test_unsafe_sweep_name_is_rejected(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text('name = ".."\nkind = "deformation"\n[grid]\nn = [100]\n')
    p = _cli("sweep", str(f), cwd=tmp_path)
    _one_line_error(p, 2, "name: expected a folder name")


@pytest.mark.parametrize("command", ["run", "demo", "sweep"])
def test_an_unwritable_place_is_refused_before_any_work(tmp_path, scenario, command):
    args = _args(command, scenario)  # /sys refuses new entries even to root, unlike chmod
    p = _cli(*args, "--out", "/sys/wamopt-test/out")
    _one_line_error(p, 2, "--out", "a place wamopt can write")
    assert "iter" not in p.stdout and "results written" not in p.stdout  # before any work


def test_a_path_below_a_file_is_refused(tmp_path, scenario):
    (tmp_path / "f").write_text("x")
    p = _cli("run", str(scenario), "--out", str(tmp_path / "f" / "out"))
    _one_line_error(p, 2, "--out", "is a file")


def test_read_only_folder_is_refused_when_not_root(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        if os.geteuid() == 0:  # root writes anyway: the probe must then accept it
            assert check_output_dir(ro / "out", RUN) == ro / "out"
        else:
            with pytest.raises(OutputError, match="a place wamopt can write"):
                check_output_dir(ro / "out", RUN)
        assert list(ro.iterdir()) == []  # the probe leaves nothing behind
    finally:
        ro.chmod(0o755)


def test_view_outputs_are_checked_before_loading(tmp_path, small_run):
    from wamopt.scenario import write_results

    res = write_results(small_run, tmp_path / "res", plot=False)
    folder = tmp_path / "page"
    folder.mkdir()
    _one_line_error(_cli("view", str(res), "--html", str(folder)), 2, "--html", "folder")
    foreign = tmp_path / "mine.html"
    foreign.write_text("<html>my page</html>")
    _one_line_error(_cli("view", str(res), "--html", str(foreign)), 2, "--html", "did not write")
    assert foreign.read_text() == "<html>my page</html>"
    shot = tmp_path / "photo.png"
    shot.write_bytes(b"\x89PNG\r\n\x1a\nnot mine")
    _one_line_error(_cli("view", str(res), "--screenshot", str(shot)), 2, "--screenshot")
    assert shot.read_bytes() == b"\x89PNG\r\n\x1a\nnot mine"
    _one_line_error(
        _cli("view", str(res), "--html", "/sys/wamopt.html"), 2, "a place wamopt can write"
    )
    # a page wamopt wrote may be written again
    page = tmp_path / "ours.html"
    assert _cli("view", str(res), "--html", str(page)).returncode == 0
    assert '<meta name="generator" content="wamopt">' in page.read_text()
    mtime = page.stat().st_mtime_ns
    assert _cli("view", str(res), "--html", str(page)).returncode == 0
    assert page.stat().st_mtime_ns != mtime and "wamopt" in page.read_text()


def test_png_mark_keeps_a_valid_png(tmp_path):
    import matplotlib
    from PIL import Image

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(1, 1))
    f = tmp_path / "a.png"
    fig.savefig(f, format="png")
    plt.close(fig)
    f.write_bytes(mark_png(f.read_bytes()))
    with Image.open(f) as im:
        im.load()
        assert im.info.get("Generator") == "wamopt" and im.size == (100, 100)
    assert check_output_file(f, argument="--screenshot") == f
    assert mark_html("<html><head><title>x</title></head></html>").startswith(
        '<html><head><meta name="generator" content="wamopt">'
    )


# --- what a rewrite touches ------------------------------------------------------------------


def test_rewrite_keeps_foreign_files_and_drops_stale_own_ones(tmp_path, small_run):
    from wamopt.scenario import write_results

    out = tmp_path / "out"
    write_results(small_run, out, plot=True)
    (out / "notes.txt").write_text("mine")
    (out / "sub").mkdir()
    write_results(small_run, out, plot=False)
    names = sorted(p.name for p in out.iterdir())
    assert "optimization.png" not in names  # an own file of the earlier result
    assert {"notes.txt", "sub", "result.json", "q_optimized.csv"} <= set(names)
    assert (out / "notes.txt").read_text() == "mine"


def test_files_get_the_users_umask(tmp_path, small_run):
    from wamopt.scenario import write_results

    for mask, file_mode, dir_mode in ((0o022, 0o644, 0o755), (0o027, 0o640, 0o750)):
        old = os.umask(mask)
        try:
            out = write_results(small_run, tmp_path / f"u{mask:o}", plot=False)
        finally:
            os.umask(old)
        assert stat.S_IMODE(out.stat().st_mode) == dir_mode
        for f in out.iterdir():
            assert stat.S_IMODE(f.stat().st_mode) == file_mode, f.name


def test_leftovers_of_a_killed_write_are_removed_by_the_next(tmp_path, small_run):
    from wamopt.scenario import write_results

    out = tmp_path / "out"
    out.mkdir()
    (out / ".result.json.k1ll3d.tmp").write_text("partial")
    (out / ".q_optimized.csv.abc_12.tmp").write_text("partial")
    legacy = tmp_path / ".out.x7yz.tmp"  # earlier versions staged whole sibling folders
    legacy.mkdir()
    (legacy / "result.json").write_text("{}")
    (tmp_path / ".out.old-123").mkdir()
    (tmp_path / ".other.tmp").write_text("not ours")  # another name: left alone
    write_results(small_run, out, plot=False)
    assert not [p for p in out.iterdir() if p.name.startswith(".")]
    assert sorted(p.name for p in tmp_path.iterdir()) == [".other.tmp", "out"]


def test_sigterm_while_staging_leaves_the_folder_as_it_was(tmp_path):
    out = tmp_path / "out"
    with open_result_dir(out, RUN) as w:
        w.write("result.json", lambda fh: fh.write('{"format": "wamopt-result/1", "v": 1}'))
    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        with pytest.raises(BaseException) as info, open_result_dir(out, RUN) as w:
            w.write("q_optimized.csv", lambda fh: fh.write("t,q\n"))
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(5)  # pragma: no cover - the signal interrupts this
    finally:
        signal.signal(signal.SIGTERM, previous)
    assert type(info.value).__name__ == "Terminated"
    assert sorted(p.name for p in out.iterdir()) == ["result.json"]
    assert json.loads((out / "result.json").read_text())["v"] == 1


def test_sweep_and_demo_folders_are_told_apart(tmp_path):
    out = tmp_path / "out"
    with open_result_dir(out, DEMO) as w:
        w.write("summary.json", lambda fh: fh.write('{"format": "wamopt-demo/1"}'))
    assert check_output_dir(out, DEMO) == out
    for other in (RUN, SWEEP):
        with pytest.raises(OutputError, match="holding a wamopt"):
            check_output_dir(out, other)


# --- concurrent writers ----------------------------------------------------------------------


def _write_many(run, out: str, k: int, repeats: int) -> None:
    from wamopt.scenario import write_results

    run.result["cost_final"] = float(k)
    run.result["path_optimized"] = np.asarray(run.result["path_optimized"]) * 0 + k
    for _ in range(repeats):
        write_results(run, out, plot=False)


def test_concurrent_writers_last_one_wins_whole(tmp_path, small_run):
    out = tmp_path / "out"
    ctx = mp.get_context("fork")
    procs = [
        ctx.Process(target=_write_many, args=(small_run, str(out), k, 25)) for k in range(1, 5)
    ]
    for p in procs:
        p.start()
    for p in procs:
        p.join(300)
    assert [p.exitcode for p in procs] == [0, 0, 0, 0]
    r = json.loads((out / "result.json").read_text())
    csv = np.loadtxt(out / "path_optimized.csv", delimiter=",", skiprows=1)
    assert np.all(csv[:, 1:] == r["cost_final"])  # the CSVs are the result.json's run's
    assert np.allclose(csv[:, 1:], r["path_optimized"])
    assert not [p for p in out.iterdir() if p.name.startswith(".")]
    assert not [p for p in tmp_path.iterdir() if p.name != "out"]


def test_a_writer_waits_for_a_half_committed_new_result(tmp_path):
    """Another writer's new result mid-commit (its files in place, its manifest not yet) is
    judged under the lock, once that writer is done: not refused as foreign files."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "path_optimized.csv").write_text("t,x,y,z\n")  # committed before the manifest
    fd = os.open(out, os.O_RDONLY | os.O_DIRECTORY)
    fcntl.flock(fd, fcntl.LOCK_EX)  # the other writer holds the folder
    outcome = []

    def second_writer():
        try:
            with open_result_dir(out, RUN) as w:
                w.write("result.json", lambda fh: fh.write('{"format": "wamopt-result/1"}'))
            outcome.append("written")
        except OutputError as exc:
            outcome.append(str(exc))

    t = threading.Thread(target=second_writer)
    t.start()
    time.sleep(0.3)
    assert outcome == []  # waiting for the lock, not refused
    (out / "result.json").write_text('{"format": "wamopt-result/1"}')  # the other's manifest
    os.close(fd)  # its commit ends
    t.join(10)
    assert outcome == ["written"]
    assert not (out / "path_optimized.csv").exists()  # a file this result lacks is removed


# --- interrupts ------------------------------------------------------------------------------


@pytest.mark.parametrize("when", ["setup", "descent"])
@pytest.mark.parametrize(
    ("sig", "code", "word"), [(signal.SIGINT, 130, "SIGINT"), (signal.SIGTERM, 143, "SIGTERM")]
)
def test_interrupting_a_run_prints_one_line(tmp_path, sig, code, word, when):
    """Ctrl-C or SIGTERM at any moment: one line, exit 130/143, no result folder."""
    out = tmp_path / "out"
    scen = str(ROOT / "scenarios/wam4_ball.toml")
    paper = ["--set", 'optimizer.method="paper"']  # a descent long enough to be interrupted
    proc = subprocess.Popen(
        [sys.executable, "-m", "wamopt.cli", "run", scen, "--out", str(out), *paper],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        for line in proc.stdout:  # the scenario line comes before setup, rows in the descent
            first = line.split()[:1]
            if (when == "setup" and first == ["scenario"]) or first == ["5"]:
                break
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert proc.returncode == code, err
    assert "Traceback" not in err and err.strip().splitlines() == [
        f"wamopt: {'interrupted' if code == 130 else 'terminated'} ({word}); "
        "no partial result was left"
    ]
    assert not out.exists() and list(tmp_path.iterdir()) == []
