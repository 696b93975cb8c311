"""wamopt._blas: one BLAS thread inside the block, the previous limits after it."""

from __future__ import annotations

import threading

import numpy as np
import scipy.optimize  # noqa: F401 - loads scipy's own OpenBLAS, which must be limited too
from threadpoolctl import threadpool_info

from wamopt._blas import single_blas_thread, with_single_blas_thread


def blas_threads() -> list[int]:
    return [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]


def test_one_thread_inside_and_the_previous_limits_after():
    before = blas_threads()
    assert before  # numpy's BLAS at least
    with single_blas_thread():
        assert blas_threads() == [1] * len(before)
        np.ones((64, 64)) @ np.ones((64, 64))
    assert blas_threads() == before


def test_nested_blocks_restore_only_at_the_outermost_exit():
    before = blas_threads()
    with single_blas_thread():
        with single_blas_thread():
            pass
        assert blas_threads() == [1] * len(before)  # the inner exit kept the limit
    assert blas_threads() == before


def test_blocks_in_two_threads_keep_the_limit_until_both_left():
    before = blas_threads()
    entered, release = threading.Event(), threading.Event()

    def other():
        with single_blas_thread():
            entered.set()
            release.wait(10)

    t = threading.Thread(target=other)
    t.start()
    entered.wait(10)
    with single_blas_thread():
        pass
    assert blas_threads() == [1] * len(before)  # the other thread's block is still open
    release.set()
    t.join(10)
    assert blas_threads() == before


def test_decorator_keeps_the_function():
    @with_single_blas_thread
    def f(x, *, y):
        """doc"""
        return x + y, blas_threads()

    value, inside = f(1, y=2)
    assert value == 3 and set(inside) == {1}
    assert f.__name__ == "f" and f.__doc__ == "doc"


def test_cli_thread_settings_start_openblas_with_one_thread_and_leave_a_users_own_alone():
    import json
    import os
    import subprocess
    import sys

    code = (
        "import json; from wamopt._blas import use_cli_thread_settings as u; applied = u(); "
        "import numpy, scipy.optimize; from threadpoolctl import threadpool_info; "
        "print(json.dumps([applied, sorted({i['num_threads'] for i in threadpool_info() "
        "if i['user_api'] == 'blas'}), u()]))"
    )

    def run(**extra: str) -> list:
        env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"} | extra
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                             text=True, check=True)  # fmt: skip
        return json.loads(out.stdout)

    assert run() == [True, [1], False]  # before numpy's import; a second call changes nothing
    assert run(OPENBLAS_NUM_THREADS="2")[1] == [2]
