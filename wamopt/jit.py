"""Numba kernel compilation, made visible: how long it takes and, on the command line, a
status line while it runs.

wamopt's kernels are compiled by numba on first use and cached on disk (``cache=True``), so
only a first run on a machine (or after an upgrade) compiles. Numba announces each compile
as a ``numba:compile`` event — a cache hit announces nothing — and :class:`CompileMonitor`
listens to those events: it counts the kernels compiled, sums the wall time spent compiling
(nested compiles of called kernels counted once), and optionally writes progress to a
stream, at least once a second while a compile is running, so that a first run is never
silent.

:func:`use_cli_compile_settings` makes those compiles cheaper in wamopt's own processes.
"""

from __future__ import annotations

import os
import sys
import threading
import time
from types import TracebackType
from typing import TextIO

__all__ = ["CLI_NUMBA_SETTINGS", "CompileMonitor", "use_cli_compile_settings"]

#: numba settings of the command line (environment variables, so that spawned sweep workers
#: inherit them): LLVM at -O2 without its loop and SLP vectorisers compiles the kernels in
#: about a fifth less time, and the kernels, small loops over 3-vectors, run as fast. The
#: results are bit for bit the same: numba compiles without fast-math, so no optimisation
#: level reorders a floating-point operation.
CLI_NUMBA_SETTINGS = {"NUMBA_OPT": "2", "NUMBA_LOOP_VECTORIZE": "0", "NUMBA_SLP_VECTORIZE": "0"}


def use_cli_compile_settings() -> bool:
    """Apply :data:`CLI_NUMBA_SETTINGS` where the environment does not set them already
    (a user's own ``NUMBA_OPT`` wins). numba reads them once, when it is imported: returns
    False, changing nothing, if it has been imported already."""
    if "numba" in sys.modules:
        return False
    for key, value in CLI_NUMBA_SETTINGS.items():
        os.environ.setdefault(key, value)
    return True


def _kernel(ev: object) -> tuple[str, bool]:
    """The compiled function's name, and whether it is one of wamopt's own kernels (numba
    also compiles its own overloads, ``ol_max.<locals>.impl`` and the like, on the way)."""
    data = getattr(ev, "data", None) or {}
    func = getattr(data.get("dispatcher"), "py_func", None)
    return getattr(func, "__qualname__", "?"), getattr(func, "__module__", "").startswith("wamopt")


class CompileMonitor:
    """Context manager that measures (and with ``stream``, reports) numba compilation.

    Parameters
    ----------
    stream : text stream or None
        Where to write progress (e.g. ``sys.stderr``); ``None`` measures silently.
    interval : float
        Longest time between two progress lines while compiling [s].

    Attributes
    ----------
    seconds : float
        Wall time spent compiling inside the block [s].
    kernels : int
        Number of wamopt kernels compiled (called kernels that compile with them included).
    """

    def __init__(self, stream: TextIO | None = None, *, interval: float = 0.5) -> None:
        self.stream = stream
        self.interval = interval
        self.seconds = 0.0
        self.kernels = 0
        self._depth = 0
        self._started = 0.0  # perf_counter of the outermost running compile
        self._first = 0.0  # perf_counter of the first compile
        self._stack: list[str] = []  # wamopt kernels being compiled, outermost first
        self._last_print = 0.0
        self._transient = False  # the last line written can be overwritten (terminal only)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._listener = None

    # numba's event listener interface
    def on_start(self, ev: object) -> None:
        with self._lock:
            now = time.perf_counter()
            if self._depth == 0:
                self._started = now
                if self.kernels == 0:
                    self._first = now
                    self._say("compiling numba kernels (first run only, cached afterwards) ...")
            self._depth += 1
            name, own = _kernel(ev)
            if own:
                self._stack.append(name)

    def on_end(self, ev: object) -> None:
        with self._lock:
            self._depth -= 1
            if _kernel(ev)[1] and self._stack:
                self._stack.pop()
                self.kernels += 1
            if self._depth == 0:
                self.seconds += time.perf_counter() - self._started

    def _say(self, text: str, *, transient: bool = False) -> None:
        """Write a line; on a terminal a transient line is overwritten by the next one."""
        if self.stream is None:
            return
        tty = self.stream.isatty()
        if tty and self._transient:
            self.stream.write("\r\033[K")  # clear the previous transient line
        self.stream.write(text if (tty and transient) else text + "\n")
        self.stream.flush()
        self._transient = tty and transient
        self._last_print = time.perf_counter()

    def _heartbeat(self) -> None:
        while not self._stop.wait(self.interval / 5):
            with self._lock:
                now = time.perf_counter()
                if self._depth > 0 and now - self._last_print >= self.interval:
                    now_at = f", now {self._stack[0]}" if self._stack else ""
                    self._say(
                        f"  ... {self.kernels} compiled, {now - self._first:.0f} s{now_at}",
                        transient=True,
                    )

    def __enter__(self) -> CompileMonitor:
        from numba.core import event

        monitor = self

        class _Listener(event.Listener):  # numba's interface; forwards to the monitor
            def on_start(self, ev):
                monitor.on_start(ev)

            def on_end(self, ev):
                monitor.on_end(ev)

        self._listener = _Listener()
        event.register("numba:compile", self._listener)
        if self.stream is not None:
            self._thread = threading.Thread(target=self._heartbeat, daemon=True)
            self._thread.start()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        from numba.core import event

        self._stop.set()
        if self._thread is not None:
            self._thread.join()
        event.unregister("numba:compile", self._listener)
        if self.kernels and exc_type is None:
            self._say(f"compiled {self.kernels} numba kernels in {self.seconds:.1f} s (cached now)")
        elif self._transient:
            self._say("")
