"""Where the live viewer's meshcat server listens, and that it ends with its parent.

The listening sockets are read from the kernel (``/proc/net/tcp``, ``/proc/net/tcp6`` and
the server's ``/proc/PID/fd``), not from what the server says. Only loopback addresses are
ever bound here.
"""

from __future__ import annotations

import ipaddress
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from _example_result import write_example_result
from _viewer_run import run_and_view

from wamopt.cli import main as view_main
from wamopt.errors import InputError
from wamopt.viz import ViewerSession
from wamopt.viz.cli import check_host
from wamopt.viz.viewer import is_loopback

pytestmark = pytest.mark.skipif(
    not Path("/proc/net/tcp").exists(), reason="reads listening sockets from Linux's /proc"
)

ROOT = Path(__file__).resolve().parents[1]


def _hex_address(text: str) -> str:
    """An address of /proc/net/tcp{,6} (little-endian 32-bit words in hex) as text."""
    raw = bytes.fromhex(text)
    words = b"".join(raw[i : i + 4][::-1] for i in range(0, len(raw), 4))
    return str(ipaddress.ip_address(words))


def listening(pid: int) -> set[tuple[str, int]]:
    """``(address, port)`` of every TCP socket process ``pid`` listens on."""
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    out = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        if not Path(table).exists():
            continue
        for line in Path(table).read_text().splitlines()[1:]:
            fields = line.split()
            if fields[3] == "0A" and fields[9] in inodes:  # 0A: TCP_LISTEN
                addr, port = fields[1].split(":")
                out.add((_hex_address(addr), int(port, 16)))
    return out


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def children(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            ppid = int(stat.read_text().rsplit(")", 1)[1].split()[1])
        except (OSError, IndexError, ValueError):
            continue
        if ppid == pid:
            out.append(int(stat.parent.name))
    return out


def web_port(url: str) -> int:
    return int(url.rsplit(":", 1)[1].split("/", 1)[0])


def test_server_listens_on_loopback_only_by_default():
    with ViewerSession() as session:
        sockets = listening(session.visualizer.window.server_proc.pid)
        url = session.url
    assert url.startswith("http://127.0.0.1:")
    assert ("127.0.0.1", web_port(url)) in sockets, sockets
    assert {addr for addr, _ in sockets} == {"127.0.0.1"}, sockets  # no 0.0.0.0, no ::


def test_host_binds_the_web_server_there_and_commands_stay_on_127_0_0_1():
    with ViewerSession(host="127.0.0.2") as session:
        sockets = listening(session.visualizer.window.server_proc.pid)
        url = session.url
    assert url.startswith("http://127.0.0.2:")
    port = web_port(url)
    assert ("127.0.0.2", port) in sockets, sockets
    others = {addr for addr, p in sockets if p != port}
    assert others == {"127.0.0.1"}, sockets  # the ZeroMQ command socket


def test_cli_view_host_option(tmp_path, capsys):
    res = write_example_result(tmp_path / "r", n=30)
    args = ["view", str(res), "--no-open", "--host", "127.0.0.2", "--serve-for", "0"]
    assert view_main(args) == 0
    captured = capsys.readouterr()
    assert "meshcat viewer: http://127.0.0.2:" in captured.out
    assert "warning" not in captured.err


@pytest.mark.parametrize("host", ["127.0.0.1", "127.0.0.2", "::1", "localhost"])
def test_loopback_hosts_give_no_warning(host, capsys):
    assert is_loopback(host)
    check_host(host)
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize("host", ["0.0.0.0", "::", "192.0.2.7"])
def test_shared_hosts_give_one_warning_line(host, capsys):
    assert not is_loopback(host)
    check_host(host)
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("wamopt: warning:") and host in err[0], err


def test_unknown_host_name_is_an_input_error_naming_host(tmp_path, capsys):
    with pytest.raises(InputError, match=r"^--host: "):
        check_host("no-such-host.invalid")
    res = write_example_result(tmp_path / "r", n=30)
    assert view_main(["view", str(res), "--no-open", "--host", "no-such-host.invalid"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("wamopt: error: --host:"), err


def test_server_ends_when_wamopt_view_is_killed(tmp_path):
    res = write_example_result(tmp_path / "r", n=30)
    proc = subprocess.Popen(
        [sys.executable, "-m", "wamopt.cli", "view", str(res), "--no-open"],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
        env={**os.environ, "DISPLAY": ""},
    )
    servers: list[int] = []
    try:
        line = proc.stdout.readline()  # the URL is printed once the server listens
        assert line.startswith("meshcat viewer: "), line
        servers = children(proc.pid)
        assert servers and all(alive(pid) for pid in servers)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
        deadline = time.monotonic() + 15
        while any(alive(pid) for pid in servers) and time.monotonic() < deadline:
            time.sleep(0.1)
        left = [pid for pid in servers if alive(pid)]
        assert not left, f"meshcat server {left} outlived its parent"
    finally:
        if proc.poll() is None:
            proc.kill()
        for pid in servers:  # never leave a server behind, even when the test fails
            if alive(pid):
                os.kill(pid, signal.SIGKILL)
        proc.stdout.close()


def test_server_ends_when_its_parent_exits_without_closing():
    """A script that opens a session and exits (no close, no atexit): no server is left."""
    code = (
        "import os, sys\n"
        "from wamopt.viz import ViewerSession\n"
        "s = ViewerSession()\n"
        "print(s.visualizer.window.server_proc.pid, flush=True)\n"
        "os._exit(0)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True
    )
    pid = int(out.stdout.strip())
    deadline = time.monotonic() + 15
    while alive(pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    if alive(pid):
        os.kill(pid, signal.SIGKILL)
        pytest.fail("the meshcat server outlived its parent")


def test_port_is_free_again_after_the_parent_is_killed():
    """The killed viewer's web port can be bound again (nothing keeps listening on it)."""
    code = (
        "import os, signal\n"
        "from wamopt.viz import ViewerSession\n"
        "s = ViewerSession()\n"
        "print(s.url, s.visualizer.window.server_proc.pid, flush=True)\n"
        "os.kill(os.getpid(), signal.SIGKILL)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    url, pid = out.stdout.split()
    port = web_port(url)
    deadline = time.monotonic() + 15
    try:
        while True:
            sock = socket.socket()
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                sock.bind(("127.0.0.1", port))
                break
            except OSError:
                if time.monotonic() > deadline:
                    pytest.fail(f"port {port} is still taken after its viewer was killed")
                time.sleep(0.1)
            finally:
                sock.close()
    finally:
        if alive(int(pid)):  # never leave a server behind, even when the test fails
            os.kill(int(pid), signal.SIGKILL)


def _run_cli(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "wamopt.cli", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
        env={**os.environ, "DISPLAY": ""},
    )


@pytest.mark.parametrize(
    "extra", [("--view", "--host", "no-such-host.invalid"), ("--host", "127.0.0.2")]
)
def test_run_host_is_checked_before_the_work(tmp_path, extra):
    """A bad ``--host`` (or one without ``--view``) ends `wamopt run` before it optimises."""
    out = _run_cli("run", "scenarios/wam4_ball.toml", "--out", str(tmp_path / "r"), *extra)
    assert out.returncode == 2, out.stderr
    err = out.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("wamopt: error: --host:"), err
    assert not (tmp_path / "r").exists()


def test_run_view_serves_on_the_given_host(tmp_path):
    url, err = run_and_view(tmp_path / "r", "--host", "127.0.0.2")
    assert url is not None and url.startswith("http://127.0.0.2:"), err
    assert "warning" not in err and "Traceback" not in err
