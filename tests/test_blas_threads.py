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
