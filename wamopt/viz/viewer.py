"""The live meshcat viewer session and the static page of a result."""

from __future__ import annotations

import contextlib
import html
import io
import ipaddress
import os
import socket
import subprocess
import sys
import tempfile
import webbrowser
from pathlib import Path

import meshcat

from wamopt.errors import InputError, MeshcatServerError
from wamopt.io import write_text
from wamopt.outputs import mark_html
from wamopt.viz.loader import ResultData, load_result
from wamopt.viz.robot import display_robot
from wamopt.viz.scene import Scene, SceneOptions, build_scene, set_motion

__all__ = [
    "MeshcatServerError",
    "ViewerSession",
    "is_loopback",
    "static_html",
    "view",
    "write_static_html",
]


def is_loopback(host: str) -> bool:
    """Whether ``host`` (an IP address or a name of this machine) is reachable only from
    this machine; :class:`InputError` naming ``host`` if the name does not resolve."""
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        pass
    try:
        infos = socket.getaddrinfo(host, None, proto=socket.IPPROTO_TCP)
    except (socket.gaierror, UnicodeError):
        raise InputError("host", "an IP address or a host name of this machine", host) from None
    return all(ipaddress.ip_address(info[4][0].split("%")[0]).is_loopback for info in infos)


class ViewerSession:
    """A meshcat visualizer connected to a server (started here unless ``zmq_url`` is given).

    A server started here serves the web page on ``host`` only (default 127.0.0.1, this
    machine alone; see :func:`is_loopback`), keeps its ZeroMQ command socket on 127.0.0.1
    and ends when this process ends, however it ends (on Linux through ``PR_SET_PDEATHSIG``,
    which fires when the *thread* that started the server exits: start sessions from a
    thread that outlives them). Use as a context manager, or call :meth:`close`, to stop it
    earlier; a server reached through ``zmq_url`` is left running.
    """

    def __init__(self, zmq_url: str | None = None, *, host: str = "127.0.0.1") -> None:
        if zmq_url is not None and not zmq_url.startswith(("tcp://", "ipc://")):
            raise InputError("zmq_url", "a ZeroMQ URL such as tcp://127.0.0.1:6000", zmq_url)
        if not isinstance(host, str) or not host:
            raise InputError("host", "an IP address or a host name of this machine", host)
        try:
            with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints the URL itself
                if zmq_url is not None:
                    self._vis = _connect(zmq_url)
                else:
                    self._vis = _start_server(host)
        except (RuntimeError, OSError) as exc:
            raise MeshcatServerError(f"cannot start the meshcat server: {exc}") from None
        self.scene: Scene | None = None
        self.result: ResultData | None = None

    @property
    def visualizer(self) -> meshcat.Visualizer:
        return self._vis

    @property
    def url(self) -> str:
        """The viewer's web address (``http://127.0.0.1:<port>/static/`` by default)."""
        return self._vis.url()

    @property
    def owns_server(self) -> bool:
        """Whether this session started the server (and :meth:`close` stops it)."""
        return getattr(self._vis.window, "server_proc", None) is not None

    def show(
        self, source: str | os.PathLike[str] | ResultData, options: SceneOptions | None = None
    ) -> Scene:
        """Draw a result (directory, ``result.json`` or :class:`ResultData`), posed at its
        start, with its animation loaded (:func:`~wamopt.viz.scene.build_scene`)."""
        data = source if isinstance(source, ResultData) else load_result(source)
        self.scene = build_scene(self._vis, data, display_robot(data), options)
        self.result = data
        return self.scene

    def show_motion(self, motion: str) -> None:
        """Show the ``"optimized"`` motion, the ``"initial"`` one, or ``"both"``."""
        set_motion(self._vis, motion)  # type: ignore[arg-type]

    def static_html(self) -> str:
        """The current scene and animation as one self-contained HTML page."""
        return self._vis.static_html()

    def open(self) -> bool:
        """Open the viewer in the user's web browser; ``False`` if there is none (no display
        on Linux, or no browser registered): then open :attr:`url` yourself."""
        if sys.platform.startswith("linux") and not (
            os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
        ):
            return False
        try:
            return bool(webbrowser.open(self.url, new=2))
        except webbrowser.Error:
            return False

    def close(self) -> None:
        """Stop the meshcat server if this session started it; close the socket."""
        w = self._vis.window
        proc = getattr(w, "server_proc", None)
        with contextlib.suppress(Exception):
            w.zmq_socket.close(linger=0)
        if proc is not None and proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
        w.server_proc = None

    def __enter__(self) -> ViewerSession:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _start_server(host: str) -> meshcat.Visualizer:
    """Start :mod:`wamopt.viz._server` listening on ``host`` and connect to it."""
    from meshcat.visualizer import ViewerWindow

    args = ["-u", "-m", "wamopt.viz._server", "--host", host, "--parent", str(os.getpid())]
    with tempfile.TemporaryFile() as log:  # the server's messages until it listens
        proc = subprocess.Popen(
            [sys.executable, *args],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=log,
            start_new_session=True,  # a Ctrl-C for the parent (or a notebook cell) is not for it
        )
        try:
            urls = {}
            for line in proc.stdout:
                key, _, value = line.decode("utf-8", "replace").strip().partition("=")
                urls[key] = value
                if "web_url" in urls:
                    break
            if "zmq_url" not in urls or "web_url" not in urls:
                proc.wait(timeout=10)
                log.seek(0)
                lines = log.read().decode("utf-8", "replace").strip().splitlines()
                raise RuntimeError(lines[-1] if lines else f"exit status {proc.returncode}")
            window = ViewerWindow(zmq_url=urls["zmq_url"], start_server=False, server_args=[])
        except BaseException:
            proc.kill()
            proc.wait()
            raise
    proc.stdout.close()
    window.server_proc = proc
    window.web_url = urls["web_url"]
    return meshcat.Visualizer(window=window)


def _connect(zmq_url: str) -> meshcat.Visualizer:
    """Connect to a running meshcat server, failing after a timeout instead of hanging."""
    import zmq

    probe = zmq.Context.instance().socket(zmq.REQ)
    probe.setsockopt(zmq.LINGER, 0)
    probe.setsockopt(zmq.RCVTIMEO, 5000)
    try:
        probe.connect(zmq_url)
        probe.send(b"url")
        probe.recv()
    except zmq.ZMQError as exc:
        raise MeshcatServerError(
            f"no meshcat server answers at {zmq_url} ({exc}); start one with `meshcat-server`"
        ) from None
    finally:
        probe.close(linger=0)
    return meshcat.Visualizer(zmq_url=zmq_url)


def view(
    source: str | os.PathLike[str] | ResultData,
    *,
    zmq_url: str | None = None,
    open_browser: bool = False,
    options: SceneOptions | None = None,
    host: str = "127.0.0.1",
) -> ViewerSession:
    """Show a result in a live meshcat viewer and return the session (``session.url``);
    a server started for it listens on ``host`` (see :class:`ViewerSession`).

    The result is validated before any server is started, so bad input fails fast with a
    :class:`ResultFormatError`. Close the session to stop a server it started.
    """
    data = source if isinstance(source, ResultData) else load_result(source)
    robot = display_robot(data)
    session = ViewerSession(zmq_url, host=host)
    try:
        session.scene = build_scene(session.visualizer, data, robot, options)
        session.result = data
        if open_browser:
            session.open()
    except BaseException:
        session.close()
        raise
    return session


def static_html(
    source: str | os.PathLike[str] | ResultData, options: SceneOptions | None = None
) -> str:
    """The result's scene and animation as a self-contained HTML page (no server, no network
    needed to open it). A private loopback meshcat server is used to assemble it."""
    data = source if isinstance(source, ResultData) else load_result(source)
    robot = display_robot(data)
    with ViewerSession() as session:
        build_scene(session.visualizer, data, robot, options)
        page = session.static_html()
    title = html.escape(f"wamopt: {data.scenario}")
    return page.replace("<title>MeshCat</title>", f"<title>{title}</title>", 1)


def write_static_html(
    source: str | os.PathLike[str] | ResultData,
    file: str | os.PathLike[str],
    options: SceneOptions | None = None,
) -> Path:
    """Write :func:`static_html` of ``source`` to ``file`` atomically; returns the path. The
    page carries wamopt's generator tag, so a later write may replace it
    (:func:`wamopt.outputs.check_output_file`)."""
    return write_text(Path(file), mark_html(static_html(source, options)))
