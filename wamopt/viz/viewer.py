"""The live meshcat viewer session and the static page of a result."""

from __future__ import annotations

import contextlib
import html
import io
import os
import sys
import webbrowser
from pathlib import Path

import meshcat

from wamopt.errors import InputError, WamoptError
from wamopt.io import write_text
from wamopt.outputs import mark_html
from wamopt.viz.loader import ResultData, load_result
from wamopt.viz.robot import display_robot
from wamopt.viz.scene import Scene, SceneOptions, build_scene, set_motion

__all__ = ["MeshcatServerError", "ViewerSession", "static_html", "view", "write_static_html"]


class MeshcatServerError(WamoptError):
    """The meshcat server could not be started or reached."""


class ViewerSession:
    """A meshcat visualizer connected to a server (started here unless ``zmq_url`` is given).

    Use as a context manager, or call :meth:`close`, to stop a server this session started;
    a server reached through ``zmq_url`` is left running.
    """

    def __init__(self, zmq_url: str | None = None) -> None:
        if zmq_url is not None and not zmq_url.startswith(("tcp://", "ipc://")):
            raise InputError("zmq_url", "a ZeroMQ URL such as tcp://127.0.0.1:6000", zmq_url)
        try:
            with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints the URL itself
                if zmq_url is not None:
                    self._vis = _connect(zmq_url)
                else:
                    self._vis = meshcat.Visualizer()
        except (RuntimeError, OSError) as exc:
            raise MeshcatServerError(f"cannot start the meshcat server: {exc}") from None
        self.scene: Scene | None = None
        self.result: ResultData | None = None

    @property
    def visualizer(self) -> meshcat.Visualizer:
        return self._vis

    @property
    def url(self) -> str:
        """The viewer's web address (``http://127.0.0.1:<port>/static/``)."""
        return self._vis.url()

    @property
    def owns_server(self) -> bool:
        """Whether this session started the server (and :meth:`close` stops it)."""
        return getattr(self._vis.window, "server_proc", None) is not None

    def show(
        self, source: str | os.PathLike[str] | ResultData, options: SceneOptions | None = None
    ) -> Scene:
        """Draw a result (directory, ``result.json`` or :class:`ResultData`) and animate it."""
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
) -> ViewerSession:
    """Show a result in a live meshcat viewer and return the session (``session.url``).

    The result is validated before any server is started, so bad input fails fast with a
    :class:`ResultFormatError`. Close the session to stop a server it started.
    """
    data = source if isinstance(source, ResultData) else load_result(source)
    robot = display_robot(data)
    session = ViewerSession(zmq_url)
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
