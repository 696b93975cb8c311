"""``wamopt.jit.CompileMonitor``: numba compiles are timed and reported, cache hits are not."""

from __future__ import annotations

import io
import time

import numba

from wamopt.jit import CompileMonitor


def _kernel_pair():
    def inner(x):
        return x * 2.0

    def outer(x):
        s = 0.0
        for v in x:
            s += inner_jit(v)
        return s

    for f in (inner, outer):
        f.__module__ = "wamopt._test_kernels"  # counted as wamopt's own
    inner_jit = numba.njit(inner)
    outer.__globals__["inner_jit"] = inner_jit
    return numba.njit(outer)


def test_a_compile_is_timed_and_reported():
    import numpy as np

    kernel = _kernel_pair()
    out = io.StringIO()
    t0 = time.perf_counter()
    with CompileMonitor(out, interval=0.05) as jit:
        assert kernel(np.arange(3.0)) == 6.0
    wall = time.perf_counter() - t0
    assert jit.kernels == 2  # outer and the inner kernel it compiles on the way
    assert 0.0 < jit.seconds <= wall  # nested compiles counted once
    text = out.getvalue()
    assert text.startswith("compiling numba kernels (first run only")
    assert text.rstrip().splitlines()[-1].startswith("compiled 2 numba kernels in ")


def test_nothing_compiled_nothing_said():
    import numpy as np

    kernel = _kernel_pair()
    kernel(np.arange(3.0))  # compiled before the block
    out = io.StringIO()
    with CompileMonitor(out) as jit:
        kernel(np.arange(4.0))
    assert (jit.kernels, jit.seconds, out.getvalue()) == (0, 0.0, "")
