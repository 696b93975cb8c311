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


def _numba_config_after_cli_settings(env_extra: dict[str, str]) -> list:
    """In a fresh interpreter: apply the command line's settings, then import numba."""
    import json
    import os
    import subprocess
    import sys

    code = (
        "import json, sys; from wamopt.jit import use_cli_compile_settings as u; "
        "applied = u(); import numba; c = numba.config; "
        "print(json.dumps([applied, int(c.OPT), c.LOOP_VECTORIZE, c.SLP_VECTORIZE, u()]))"
    )
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}
    env.update(env_extra)
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )
    return json.loads(out.stdout)


def test_cli_compile_settings_reach_numba_and_leave_a_users_own_alone():
    # applied before numba's import; a second call, after it, changes nothing
    assert _numba_config_after_cli_settings({}) == [True, 2, 0, 0, False]
    assert _numba_config_after_cli_settings({"NUMBA_OPT": "3"})[1] == 3


def test_background_kernels_have_the_argument_types_of_a_run(tmp_path):
    """The second process, and this one while it waits, compile exactly the specialisations
    a run uses (else the run compiles them again): the default method and join, on the
    small scenario."""
    import importlib

    from tests._scenarios import SMALL_WORLD
    from wamopt.jit import kernel_signature
    from wamopt.scenario import load_scenario, run_scenario
    from wamopt.scenario.runner import FIRST_RUN_BACKGROUND, FIRST_RUN_WHILE_WAITING

    f = tmp_path / "small.toml"
    f.write_text(SMALL_WORLD)
    run_scenario(load_scenario(f, []))
    for module, name, codes in (*FIRST_RUN_BACKGROUND, *FIRST_RUN_WHILE_WAITING):
        kernel = getattr(importlib.import_module(module), name)
        assert kernel_signature(codes) in kernel.signatures, name


def test_a_monitor_with_background_compiles_in_a_second_process(tmp_path, monkeypatch):
    """At the first compile the monitor starts the second process; await_background waits
    until it has written its kernels into the cache (here one small kernel)."""
    import numpy as np

    from wamopt import jit

    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))  # the second process's cache
    kernel = _kernel_pair()
    small = (("wamopt.deformation.geometry", "edge_lengths", "F2"),)
    with CompileMonitor(background=small) as mon:
        kernel(np.arange(3.0))  # a compile: the second process starts
        proc = jit._background
        assert proc is not None
        seconds = mon.seconds
        jit.await_background()
        assert proc.returncode == 0 and jit._background is None
        assert mon.seconds > seconds  # the wait counts as compile time
    assert list(tmp_path.rglob("geometry.edge_lengths-*.nbi"))
    jit.await_background()  # none running: returns at once


def test_a_second_process_still_running_ends_with_the_monitor(tmp_path, monkeypatch):
    import numpy as np

    from wamopt import jit
    from wamopt.scenario.runner import FIRST_RUN_BACKGROUND

    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    kernel = _kernel_pair()
    with CompileMonitor(background=FIRST_RUN_BACKGROUND):  # minutes of work: not waited for
        kernel(np.arange(3.0))
        proc = jit._background
    assert proc.poll() is not None and jit._background is None  # not left running


_CACHED_KERNELS = """
import numpy as np
from numba import njit


@njit(cache=True)
def doubled(x):
    out = np.empty_like(x)  # an allocation: the runtime (NRT) must be up
    for i in range(x.shape[0]):
        out[i] = 2.0 * x[i]
    return out


@njit(cache=True)
def tripled(x):
    return 3.0 * x
"""


def _cached_kernel_run(folder, code: str) -> list:
    import json
    import os
    import subprocess
    import sys
    from pathlib import Path

    path = os.pathsep.join([str(folder), str(Path(__file__).resolve().parents[1])])
    env = {**os.environ, "NUMBA_CACHE_DIR": str(folder / "cache"), "PYTHONPATH": path}
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )
    return json.loads(out.stdout)


def test_cli_cache_loading_loads_cached_kernels_and_still_compiles_the_rest(tmp_path):
    """With the command line's cache loading a cached kernel loads without numba's registry
    refresh (its lowering modules stay unimported) and runs; a kernel not in the cache then
    compiles as usual, and numba's LLVM-lock announcements are gone."""
    (tmp_path / "cached_kernels.py").write_text(_CACHED_KERNELS)
    fill = "import json, numpy as np, cached_kernels as k; k.doubled(np.ones(3)); print('[]')"
    assert _cached_kernel_run(tmp_path, fill) == []
    check = (
        "import json, sys, numpy as np, llvmlite.binding as ll, cached_kernels as k; "
        "from wamopt.jit import use_cli_cache_loading as u; applied = u(); "
        "a = k.doubled(np.arange(3.0)).tolist(); hit = sum(k.doubled.stats.cache_hits.values()); "
        "lazy = 'numba.np.arraymath' not in sys.modules; b = k.tripled(np.ones(2)).tolist(); "
        "print(json.dumps([applied, u(), a, hit, lazy, b, len(ll.ffi.lib._lock._cblist)]))"
    )
    assert _cached_kernel_run(tmp_path, check) == [True, True, [0, 2, 4], 1, True, [3, 3], 0]


def test_cli_cache_loading_parses_a_kernels_bitcode_only_when_something_needs_it(tmp_path):
    """Kernels loaded from the cache run without their LLVM bitcode parsed; a compile that
    links one into a new kernel parses that one (and the new kernel computes right), and a
    symbol lookup that misses parses the rest, whose symbols are then listed as numba
    lists them."""
    (tmp_path / "cached_kernels.py").write_text(_CACHED_KERNELS)
    fill = (
        "import numpy as np, cached_kernels as k; k.doubled(np.ones(3)); k.tripled(np.ones(2)); "
        "print('[]')"
    )
    assert _cached_kernel_run(tmp_path, fill) == []
    check = (
        "import json, numpy as np, llvmlite.binding as ll, cached_kernels as k\n"
        "from numba import njit\n"
        "from wamopt.jit import use_cli_cache_loading as u\n"
        "u()\n"
        "calls, real = [], ll.parse_bitcode\n"
        "ll.parse_bitcode = lambda b: calls.append(1) or real(b)\n"
        "a = k.doubled(np.arange(3.0)).tolist() + k.tripled(np.ones(2)).tolist()\n"
        "hits = [sum(f.stats.cache_hits.values()) for f in (k.doubled, k.tripled)]\n"
        "loaded = len(calls)\n"
        "quad = njit(lambda x: k.doubled(k.doubled(x)))\n"
        "b = quad(np.ones(2)).tolist()\n"
        "linked = len(calls)\n"
        "cres = k.tripled.overloads[k.tripled.signatures[0]]\n"
        "eng = cres.library._codegen._engine\n"
        "miss = eng.is_symbol_defined('no_such_symbol')\n"
        "listed = eng.is_symbol_defined(cres.fndesc.llvm_cpython_wrapper_name)\n"
        "print(json.dumps([a, hits, loaded, b, linked, miss, len(calls), listed]))\n"
    )
    a, hits, loaded, b, linked, miss, parsed, listed = _cached_kernel_run(tmp_path, check)
    assert a == [0, 2, 4, 3, 3] and hits == [1, 1] and loaded == 0  # cached, not parsed
    assert b == [4, 4] and linked == 1  # linking parsed doubled's bitcode, only that
    assert miss is False and parsed == 2 and listed  # the miss parsed tripled's
