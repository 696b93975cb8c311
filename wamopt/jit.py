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
On a machine with a second core, a first run also compiles in parallel: at the first
compile it sees, a monitor given ``background`` kernels (ones a run needs late) starts a
second process that compiles them into numba's cache while this process compiles the
others; :func:`await_background` (called before those kernels' first use) waits for it, so
that they load from the cache instead of compiling twice, and meanwhile compiles the
monitor's ``while_waiting`` kernels (ones needed after).
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from types import TracebackType
from typing import TextIO

__all__ = [
    "CLI_NUMBA_SETTINGS",
    "CompileMonitor",
    "KernelSpec",
    "await_background",
    "kernel_signature",
    "use_cli_cache_loading",
    "use_cli_compile_settings",
]

#: A kernel to compile: (module, name, argument types), each code an array of float64 (F),
#: int64 (I) or bool (B) with its dimensions, C-contiguous or, with a trailing A, of any
#: layout, or a scalar bool (b), int64 (i) or float64 (f) — the types the caller passes.
KernelSpec = tuple[str, str, str]

_background: subprocess.Popen | None = None  # the second process, while it may run
_while_waiting: Sequence[KernelSpec] = ()  # this process's work while it waits for it


def kernel_signature(codes: str) -> tuple:
    """numba argument types from the codes of a :data:`KernelSpec`."""
    from numba import types

    dtype = {"F": types.float64, "I": types.int64, "B": types.boolean}
    scalar = {"b": types.boolean, "i": types.int64, "f": types.float64}
    return tuple(
        scalar[c]
        if c in scalar
        else types.Array(dtype[c[0]], int(c[1:].rstrip("A")), "A" if c.endswith("A") else "C")
        for c in codes.split()
    )


def _compile(kernels: Sequence[KernelSpec] | Sequence[str]) -> Iterator[None]:
    """Compile (or load from numba's cache) the kernels ``(module, name, codes)`` or
    ``"module:name:codes"``, one by one: a generator, to stop between two."""
    import importlib

    for spec in kernels:
        module, name, codes = spec.split(":") if isinstance(spec, str) else spec
        getattr(importlib.import_module(module), name).compile(kernel_signature(codes))
        yield


def _start_background(kernels: Sequence[KernelSpec], while_waiting: Sequence[KernelSpec]) -> None:
    """Start the second process (once) on ``kernels``; it runs this module as a script."""
    global _background, _while_waiting
    if _background is not None:
        return
    _while_waiting = while_waiting
    root = str(Path(__file__).resolve().parents[1])  # this source tree: the same cache
    path = os.environ.get("PYTHONPATH")
    env = {**os.environ, "PYTHONPATH": root + (os.pathsep + path if path else "")}
    try:
        _background = subprocess.Popen(
            [sys.executable, "-m", "wamopt.jit", *(":".join(k) for k in kernels)],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            env=env,
        )
    except OSError:  # no second process: this one compiles everything, as without it
        _background = None


def _stop_background() -> None:
    """End a second process still running (the command ended before it was needed)."""
    global _background
    proc, _background = _background, None
    if proc is not None and proc.poll() is None:
        proc.terminate()  # numba writes cache files atomically: nothing half-written stays
        proc.wait()


def await_background(timeout: float = 600.0) -> None:
    """Wait until the second process (if any) has compiled its kernels, compiling the
    monitor's ``while_waiting`` kernels meanwhile; the wait counts as compile time of the
    :class:`CompileMonitor`. Without one running, returns at once. After ``timeout``
    seconds [s], or if it failed, this process compiles them itself when it needs them."""
    global _background, _while_waiting
    proc = _background
    if proc is None:
        return
    if proc.poll() is None:
        from numba.core import event
        from numba.core.errors import NumbaError

        try:  # useful work while the other one runs; a test pins these types to a run's
            for _ in _compile(_while_waiting):
                if proc.poll() is not None:
                    break
        except NumbaError:  # an optimisation only: the run compiles what it needs itself
            pass
        with event.trigger_event("numba:compile", data={"dispatcher": None}):
            try:
                proc.wait(timeout)
            except subprocess.TimeoutExpired:
                _stop_background()
    _background = None
    _while_waiting = ()


def _compile_background_kernels(specs: list[str]) -> None:
    """The second process: compile the kernels ``module:name:codes`` into numba's cache.
    Not niced: the first process waits for it at the end of its own compiles. Without the
    cyclic garbage collector, as the command's own process (:mod:`wamopt.cli`): its passes
    over a compile's garbage cost more than the memory, freed when this process ends."""
    import gc

    gc.disable()
    for _ in _compile(specs):
        pass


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


def use_cli_cache_loading() -> bool:
    """Load cached kernels without numba's registry refresh (the command line's processes,
    once numba is imported; idempotent). Before each cache lookup numba refreshes its
    target context: it imports and installs every typing and lowering registry it has, a
    sixth of a warm run's time, though a kernel loaded from the cache needs only the
    runtime (NRT) of it. A compile still refreshes first (numba's compiler does), so a cache
    miss compiles as before. Returns False, changing nothing, on a numba whose cache lacks
    the methods this relies on.

    numba also announces every call into LLVM as a pair of ``numba:llvm_lock`` events,
    which only its compile statistics read; its own loading of the kernels calls into LLVM
    ten thousand times (listing each cached module's symbols; this loading, below, only
    where a module is parsed), so those announcements go too.

    And a cached kernel is machine code plus its LLVM bitcode, which numba parses at once so
    that a later compile could link the kernel into another one and to list its symbols: a
    third of the loading's time, for kernels that only run. This process parses a kernel's
    bitcode when something asks for it (:func:`_parse_bitcode_on_demand`)."""
    import llvmlite.binding as ll
    from numba.core import caching
    from numba.core.runtime import rtsys

    cache = caching.Cache
    if getattr(cache.load_overload, "_wamopt_no_refresh", False):
        return True
    if not all(hasattr(cache, a) for a in ("_load_overload", "_guard_against_spurious_io_errors")):
        return False
    _parse_bitcode_on_demand()
    lock = getattr(getattr(ll.ffi, "lib", None), "_lock", None)
    for acquire, release in list(getattr(lock, "_cblist", ())):
        if getattr(acquire, "__module__", "") == "numba.core.base":
            ll.ffi.unregister_lock_callback(acquire, release)

    def load_overload(self: caching.Cache, sig: object, target_context: object) -> object:
        rtsys.initialize(target_context)  # what a loaded kernel calls into
        with self._guard_against_spurious_io_errors():
            return self._load_overload(sig, target_context)
        return None  # (an I/O error was swallowed: compiled instead)

    load_overload._wamopt_no_refresh = True  # type: ignore[attr-defined]
    cache.load_overload = load_overload  # type: ignore[method-assign]
    return True


def _parse_bitcode_on_demand() -> bool:
    """Load cached kernels (numba's "object" kind: machine code and the bitcode of the module
    to link) without parsing the bitcode; it is parsed, and its symbols listed as numba does,
    the first time another compile links the kernel (``_get_module_for_linking``) or a
    symbol lookup misses (``JitEngine.is_symbol_defined``). The kernel's own entry points
    come from the machine code's loaded symbols. Idempotent; False, changing nothing, on a
    numba without these internals."""
    import weakref

    import llvmlite.binding as ll
    from numba.core import codegen as cg

    lib_cls, engine_cls = cg.JITCodeLibrary, cg.JitEngine
    unserialize = getattr(cg.CPUCodeLibrary, "_unserialize", None)
    if getattr(unserialize, "_wamopt_on_demand", False):
        return True
    needed = (
        "enable_object_caching",
        "_set_compiled_object",
        "_finalize_final_module",
        "_get_module_for_linking",
        "get_pointer_to_function",
        "_ensure_finalized",
    )
    if unserialize is None or not all(hasattr(lib_cls, a) for a in needed):
        return False
    if not all(hasattr(engine_cls, a) for a in ("is_symbol_defined", "_load_defined_symbols")):
        return False
    original = unserialize.__func__
    unparsed: weakref.WeakSet = weakref.WeakSet()  # the loaded libraries not yet parsed

    def parse(lib: object) -> None:
        bitcode = getattr(lib, "_wamopt_bitcode", None)
        if bitcode is not None:  # what numba's own loading does, now
            lib._wamopt_bitcode = None
            lib._shared_module = ll.parse_bitcode(bitcode)
            lib._codegen._engine._load_defined_symbols(lib._shared_module)
            unparsed.discard(lib)

    def _unserialize(cls: type, codegen: object, state: tuple) -> object:
        name, kind, data = state
        if kind != "object":
            return original(cls, codegen, state)
        object_code, bitcode = data
        lib = codegen.create_library(name)
        lib.enable_object_caching()
        lib._set_compiled_object(object_code)
        lib._wamopt_bitcode = bitcode
        lib._finalize_final_module()
        unparsed.add(lib)
        return lib

    link = lib_cls._get_module_for_linking

    def _get_module_for_linking(self: object) -> object:
        parse(self)
        return link(self)

    pointer = lib_cls.get_pointer_to_function

    def get_pointer_to_function(self: object, name: str) -> int:
        if getattr(self, "_wamopt_bitcode", None) is None:
            return pointer(self, name)
        self._ensure_finalized()
        return self._codegen._engine.get_function_address(name)  # 0 if not defined

    defined = engine_cls.is_symbol_defined

    def is_symbol_defined(self: object, name: str) -> bool:
        if not defined(self, name):  # perhaps in a library loaded but not yet parsed
            for lib in list(unparsed):
                parse(lib)
        return defined(self, name)

    _unserialize._wamopt_on_demand = True  # type: ignore[attr-defined]
    cg.CPUCodeLibrary._unserialize = classmethod(_unserialize)  # type: ignore[method-assign]
    lib_cls._get_module_for_linking = _get_module_for_linking  # type: ignore[method-assign]
    lib_cls.get_pointer_to_function = get_pointer_to_function  # type: ignore[method-assign]
    engine_cls.is_symbol_defined = is_symbol_defined  # type: ignore[method-assign]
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
    background : sequence of KernelSpec
        At the first compile, start a second process that compiles these kernels (module
        docstring); it is ended, if still running, when the block ends. Empty: none.
    while_waiting : sequence of KernelSpec
        The kernels this process compiles while :func:`await_background` waits for it.

    Attributes
    ----------
    seconds : float
        Wall time spent compiling inside the block [s].
    kernels : int
        Number of wamopt kernels compiled (called kernels that compile with them included).
    """

    def __init__(
        self,
        stream: TextIO | None = None,
        *,
        interval: float = 0.4,
        background: Sequence[KernelSpec] = (),
        while_waiting: Sequence[KernelSpec] = (),
    ) -> None:
        self.stream = stream
        self.interval = interval
        self.background = tuple(background)
        self.while_waiting = tuple(while_waiting)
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
                if self.kernels == 0 and self._first == 0.0:
                    self._first = now
                    self._say("compiling numba kernels (first run only, cached afterwards) ...")
                    if self.background:
                        _start_background(self.background, self.while_waiting)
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
        while not self._stop.wait(self.interval / 4):
            with self._lock:
                now = time.perf_counter()
                if self._depth > 0 and now - self._last_print >= self.interval:
                    now_at = f", now {self._stack[0]}" if self._stack else ""
                    if not self._stack and _background is not None:
                        now_at = ", now the second process's"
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
        if self.background:
            _stop_background()
        event.unregister("numba:compile", self._listener)
        if self.kernels and exc_type is None:
            self._say(f"compiled {self.kernels} numba kernels in {self.seconds:.1f} s (cached now)")
        elif self._transient:
            self._say("")


if __name__ == "__main__":
    _compile_background_kernels(sys.argv[1:])
    # The kernels are in numba's cache now. End without the interpreter's teardown: after a
    # large compile it takes seconds (freeing numba's and LLVM's objects one by one), and the
    # first process waits for this one's exit.
    os._exit(0)
