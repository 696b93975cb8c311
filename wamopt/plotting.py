"""Small matplotlib helpers shared by the result plots (runner, sweep reports).

Every 3-D panel wamopt draws has true proportions (a ball is round), a few readable ticks
per axis and labelled axes with units: :func:`equal_aspect_3d`.

A figure can be drawn in helper processes while this one still computes its data
(:class:`FigureProcess`): importing matplotlib and drawing are pure Python, so a thread
would only take turns with the work for the interpreter lock, while a process forked after
the command's own imports imports matplotlib on the second core, in parallel; meanwhile two
of them build what the figure shows before the data exists (its panels, labels, the scene:
:meth:`FigureProcess.prepare`), and once the data is there, each adds it and draws half of
the panels.
"""

from __future__ import annotations

import contextlib
import io
import os
import pickle
import signal
import struct
import sys
from collections.abc import Callable
from typing import Any

import numpy as np

from wamopt.outputs import signals_held

__all__ = ["FigureProcess", "equal_aspect_3d", "figure_png", "plot_sphere", "sphere_box"]

#: What a helper process imports before it is asked for a figure.
_MATPLOTLIB = ("matplotlib.figure", "matplotlib.backends.backend_agg", "mpl_toolkits.mplot3d")

#: zlib's fastest level: a third of the default's time for a 2 % larger file of plots.
_PNG_OPTIONS = {"compress_level": 1}  # imsave copies it


def figure_png(make: Callable[..., Any], *args: Any, dpi: int = 100) -> bytes:
    """The PNG file of the figure ``make(*args)`` (a :class:`matplotlib.figure.Figure`)."""
    buf = io.BytesIO()
    make(*args).savefig(buf, format="png", dpi=dpi, pil_kwargs=_PNG_OPTIONS)
    return buf.getvalue()


class FigureProcess:
    """One figure, drawn as PNG in helper processes (module docstring).

    Create it once this process has imported the modules of the figure's function (the
    helpers, forked, share them), optionally :meth:`prepare` the figure's data-independent
    part, then :meth:`submit` the function and its (picklable) arguments when the data is
    ready and take the file's bytes from :meth:`png`; :meth:`close` ends the helpers. They
    only compute bytes: every file is written by this process. Should they be missing (no
    ``fork``) or fail, :meth:`png` draws the figure here, later: the same picture (to
    rounding where two panels' pixels overlap). :meth:`here` makes one without helpers.
    """

    def __init__(self, *, helper: bool = True) -> None:
        self._pid = 0
        self._frame: tuple[Callable[..., Any], tuple] | None = None
        self._job: tuple[Callable[..., Any], tuple, int] | None = None
        self._unsent = b""  # of the messages to the helper
        self._send = self._receive = -1
        if not helper or not hasattr(os, "fork"):
            return
        job_r, self._send = os.pipe()
        self._receive, png_w = os.pipe()
        for stream in (sys.stdout, sys.stderr):  # nothing buffered is written twice
            with contextlib.suppress(OSError, ValueError):  # a closed pipe: the run's own
                stream.flush()
        pid = -1
        try:
            # a Ctrl-C or SIGTERM raised in one of fork's own hooks would be lost: held off
            with signals_held():
                pid = os.fork()
                if pid == 0:
                    # Ctrl-C reaches the whole process group: the command reports it, the
                    # helper ends when its pipes close
                    signal.signal(signal.SIGINT, signal.SIG_IGN)
                    signal.signal(signal.SIGTERM, signal.SIG_DFL)
        except BaseException as exc:  # no process, or the signal, delivered after the fork
            self._pid = max(pid, 0)
            os.close(job_r)
            os.close(png_w)
            self.close()
            if isinstance(exc, OSError):  # no helper: drawn here
                return
            raise
        if pid == 0:
            os.close(self._send)  # the parent's ends of the pipes
            os.close(self._receive)
            _serve(job_r, png_w)  # never returns
        self._pid = pid
        os.close(job_r)
        os.close(png_w)

    @classmethod
    def here(cls) -> FigureProcess:
        """One that draws in this process, when :meth:`png` is called."""
        return cls(helper=False)

    def prepare(self, frame: Callable[..., Any], *args: Any) -> None:
        """Have the helpers build the figure's data-independent part, ``frame(*args)`` (a
        :class:`matplotlib.figure.Figure`), while this process computes the data:
        :meth:`submit`'s function then gets it as its ``fig`` argument and only adds the
        data (a quarter of the drawing's time after the solve). Once, before :meth:`submit`;
        never waits for the helpers (what the pipe does not take yet goes with the job)."""
        self._frame = (frame, args)
        self._tell(("frame", self._frame), wait=False)

    def submit(self, make: Callable[..., Any], *args: Any, dpi: int = 100) -> None:
        """Start drawing ``make(*args)``, or ``make(*args, fig=frame)`` after :meth:`prepare`
        (the helper is asked once)."""
        self._job = (make, args, dpi)
        self._tell(("job", self._job), wait=True)  # blocks while the helper still imports
        if self._send >= 0:
            os.close(self._send)
            self._send = -1

    def _tell(self, message: tuple, *, wait: bool) -> None:
        """Send the helper one message, after the rest of the previous one; with ``wait``
        False only what the pipe takes now."""
        if self._send < 0:
            return
        sent = 0
        try:
            data = self._unsent + _framed(pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL))
            os.set_blocking(self._send, wait)
            view = memoryview(data)
            while sent < len(data):
                sent += os.write(self._send, view[sent:])
        except BlockingIOError:  # the pipe is full: the rest is sent with the next message
            pass
        except (OSError, pickle.PicklingError):  # a dead helper: drawn here instead
            os.close(self._send)
            self._send = -1
            return
        self._unsent = data[sent:]

    def png(self) -> bytes:
        """The submitted figure's PNG file."""
        if self._job is None:
            raise RuntimeError("no figure was submitted")
        if self._receive >= 0:
            fd, self._receive = self._receive, -1
            try:
                with os.fdopen(fd, "rb") as fh:
                    data = fh.read()
                # the pipe is closed: the helper is ending; its status says if data is whole
                try:
                    status = os.waitpid(self._pid, 0)[1]
                    ok = os.waitstatus_to_exitcode(status) == 0
                except ChildProcessError:  # reaped elsewhere (SIGCHLD ignored): unknown
                    ok = False
                self._pid = 0
            finally:
                self.close()
            if ok:
                return data
        make, args, dpi = self._job
        return figure_png(_figure, self._frame, make, args, dpi=dpi)

    def close(self) -> None:
        """End the helper (at once if it is still drawing) and reap it."""
        for fd in (self._send, self._receive):
            if fd >= 0:
                os.close(fd)
        self._send = self._receive = -1
        if self._pid > 0:
            pid, self._pid = self._pid, 0
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)  # it may be drawing still
            with contextlib.suppress(ChildProcessError):
                os.waitpid(pid, 0)

    def __enter__(self) -> FigureProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _framed(data: bytes) -> bytes:
    """One message to a helper: its length, then its bytes."""
    return struct.pack("<Q", len(data)) + data


def _send(fd: int, data: bytes) -> None:
    """Write one message (:func:`_framed`)."""
    view = memoryview(_framed(data))
    while view:
        view = view[os.write(fd, view) :]


def _receive(fh: io.BufferedReader) -> bytes | None:
    """Read one message (:func:`_framed`); None at the end of the stream."""
    head = fh.read(8)
    if len(head) < 8:
        return None
    (size,) = struct.unpack("<Q", head)
    data = fh.read(size)
    if len(data) < size:
        raise EOFError("a message cut short")
    return data


def _figure(frame: tuple[Callable[..., Any], tuple] | None, make: Callable[..., Any], args: tuple):
    """The figure of a :class:`FigureProcess`: ``make(*args)``, given its frame if any."""
    if frame is None:
        return make(*args)
    build, frame_args = frame
    return make(*args, fig=build(*frame_args))


def _serve(job_r: int, png_w: int) -> None:
    """The helper: import matplotlib, fork a second helper, and pass it every message of
    the parent (the frame, if any, then the job). Each builds the frame as soon as it comes,
    adds the job's data and draws the first half of the figure's axes, the second helper
    the rest (the parent waits for the drawing, so both cores draw); this one lays the
    second half over the first, writes the PNG's bytes (nothing on a failure), and both
    exit without running the parent's clean-up code."""
    code = 1
    try:
        import importlib

        for module in _MATPLOTLIB:
            importlib.import_module(module)
        half_job_r, half_job_w = os.pipe()
        half_px_r, half_px_w = os.pipe()
        half = os.fork()
        if half == 0:
            os.close(half_job_w)
            os.close(half_px_r)
            _serve_half(half_job_r, half_px_w)  # never returns
        os.close(half_job_r)
        os.close(half_px_w)
        with os.fdopen(job_r, "rb") as fh:
            bottom, job = _draw_half(fh, 0, forward=half_job_w)
        with os.fdopen(half_px_r, "rb") as fh:
            top = fh.read()
        whole = os.waitstatus_to_exitcode(os.waitpid(half, 0)[1]) == 0
        frame, (make, args, dpi) = job
        if whole and len(top) == bottom.nbytes:
            data = _png(_over(np.frombuffer(top, np.uint8).reshape(bottom.shape), bottom), dpi)
        else:
            data = figure_png(_figure, frame, make, args, dpi=dpi)
        with os.fdopen(png_w, "wb") as fh:
            fh.write(data)
        code = 0
    finally:  # on a failure, nothing was written: the parent draws the figure itself
        os._exit(code)


def _serve_half(job_r: int, px_w: int) -> None:
    """The second helper: the pixels of the second half of the figure's axes."""
    code = 1
    try:
        with os.fdopen(job_r, "rb") as fh:
            pixels = _draw_half(fh, 1)[0]
        with os.fdopen(px_w, "wb") as fh:
            fh.write(pixels.tobytes())
        code = 0
    finally:
        os._exit(code)


def _draw_half(
    messages: io.BufferedReader, half: int, *, forward: int = -1
) -> tuple[np.ndarray, tuple]:
    """RGBA pixels ``(h, w, 4)`` of the figure of a :class:`FigureProcess`'s messages with
    only its first (``half`` 0, with the figure's own artists and background) or second
    half of axes (1, on a transparent background), and ``(frame, job)``. Each message read
    is passed on to ``forward`` (closed at the job: a dead reader is not an error)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    frame = fig = None
    while True:
        data = _receive(messages)
        if data is None:
            raise EOFError("no job was submitted")
        if forward >= 0:
            try:
                _send(forward, data)
            except OSError:  # a dead second helper: this one draws it all
                os.close(forward)
                forward = -1
        kind, message = pickle.loads(data)
        if kind == "job":
            break
        frame = message
        with contextlib.suppress(Exception):  # else built with the job, and fails there
            fig = frame[0](*frame[1])
    if forward >= 0:
        os.close(forward)
    make, args, dpi = message
    fig = _figure(frame, make, args) if fig is None else make(*args, fig=fig)
    fig.set_dpi(dpi)
    first = fig.axes[: (len(fig.axes) + 1) // 2]
    for artist in fig.get_children():
        in_first = artist in first if artist in fig.axes else True
        artist.set_visible(in_first == (half == 0))
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba()), (frame, message)


def _over(top: np.ndarray, bottom: np.ndarray) -> np.ndarray:
    """The RGBA image ``top`` (straight alpha, as Agg draws) laid over the opaque ``bottom``."""
    alpha = top[..., 3]
    rows = np.flatnonzero(alpha.any(axis=1))  # the second half's axes: a band
    out = bottom.copy()
    if rows.size:
        band = slice(rows[0], rows[-1] + 1)
        a, t, o = alpha[band], top[band, :, :3], out[band, :, :3]
        # opaque pixels are copied (what the blend gives them), edges blended: a third of
        # the time of blending the whole band
        np.copyto(o, t, where=(a == 255)[..., None])
        edge = np.nonzero((a > 0) & (a < 255))
        w = a[edge][:, None].astype(np.uint16)
        x = t[edge] * w + o[edge] * (255 - w) + 128
        o[edge] = (x + (x >> 8)) >> 8  # x / 255, rounded, exactly
    return out


def _png(rgba: np.ndarray, dpi: int) -> bytes:
    """PNG file of RGBA pixels, written as ``savefig`` writes a figure."""
    from matplotlib.image import imsave

    buf = io.BytesIO()
    imsave(buf, rgba, format="png", dpi=dpi, pil_kwargs=_PNG_OPTIONS)
    return buf.getvalue()


def plot_sphere(ax: Any, center: Any, radius: float, *, alpha: float, resolution: int = 24) -> None:
    """Draw a translucent green obstacle sphere (centre [m], radius [m]) on a 3-D axis."""
    u, v = np.mgrid[0 : 2 * np.pi : resolution * 1j, 0 : np.pi : (resolution // 2) * 1j]
    c = np.asarray(center, dtype=float)
    ax.plot_surface(
        c[0] + radius * np.cos(u) * np.sin(v),
        c[1] + radius * np.sin(u) * np.sin(v),
        c[2] + radius * np.cos(v),
        color="green",
        alpha=alpha,
        linewidth=0,
    )


def sphere_box(center: Any, radius: float) -> np.ndarray:
    """The two opposite corners of a sphere's bounding box, ``array, shape (2, 3)`` [m]."""
    return np.asarray(center, dtype=float) + radius * np.array([[1.0, 1.0, 1.0], [-1, -1, -1]])


def equal_aspect_3d(ax: Any, points: np.ndarray, *, ticks: int = 4) -> None:
    """Give a 3-D axis true proportions around ``points`` (``array, shape (k, 3)`` [m]):
    equal data ranges per unit of box length, at most ``ticks`` ticks per axis (so that
    narrow spans do not print colliding labels) and the axes labelled in metres."""
    from matplotlib.ticker import MaxNLocator

    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    span = np.maximum(hi - lo, 0.05 * max(float((hi - lo).max()), 1e-3))  # no flat axis
    mid = (lo + hi) / 2
    ax.set_xlim(mid[0] - span[0] / 2, mid[0] + span[0] / 2)
    ax.set_ylim(mid[1] - span[1] / 2, mid[1] + span[1] / 2)
    ax.set_zlim(mid[2] - span[2] / 2, mid[2] + span[2] / 2)
    ax.set_box_aspect(tuple(span), zoom=0.85)
    for axis, name in ((ax.xaxis, "x"), (ax.yaxis, "y"), (ax.zaxis, "z")):
        axis.set_major_locator(MaxNLocator(ticks))
        axis.set_label_text(f"{name} [m]")
        axis.labelpad = 8
    ax.tick_params(labelsize=7, pad=1)
