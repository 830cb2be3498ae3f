"""one_blas_thread: BLAS on one thread inside, the process's counts put back after; nested contexts
leave the counts to the outermost (the runner holds one over a trial, each tick opens another)."""

import threading

import pytest
from threadpoolctl import threadpool_info, threadpool_limits

from lasertwin.common.blas import one_blas_thread


def blas_threads():
    return [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]


def test_one_thread_inside_and_the_count_put_back_after():
    with threadpool_limits(limits=2, user_api="blas"):
        before = blas_threads()
        assert before and all(n == 2 for n in before)
        with one_blas_thread():
            assert all(n == 1 for n in blas_threads())
            with one_blas_thread():  # nested: still one, and the inner exit does not restore
                assert all(n == 1 for n in blas_threads())
            assert all(n == 1 for n in blas_threads())
        assert blas_threads() == before


def test_a_nested_context_leaves_the_count_alone_and_the_outermost_restores():
    # The inner contexts make no call into the libraries: a count set inside the outer one is
    # what an inner one sees, and survives it; the outer exit puts back the count from before it.
    with threadpool_limits(limits=2, user_api="blas"):
        with one_blas_thread():
            with threadpool_limits(limits=3, user_api="blas"):
                for _ in range(3):
                    with one_blas_thread():
                        assert all(n == 3 for n in blas_threads())
                    assert all(n == 3 for n in blas_threads())
        assert all(n == 2 for n in blas_threads())


def test_an_error_inside_nested_contexts_still_restores():
    with threadpool_limits(limits=2, user_api="blas"):
        with pytest.raises(ZeroDivisionError):
            with one_blas_thread(), one_blas_thread():
                1 / 0
        assert all(n == 2 for n in blas_threads())
        with one_blas_thread():  # the depth was unwound: a fresh context sets one again
            assert all(n == 1 for n in blas_threads())
        assert all(n == 2 for n in blas_threads())


def test_a_thread_closing_its_context_leaves_another_threads_open_one_at_one_thread():
    # BLAS's count is the process's: a thread closing its context while another's is open must
    # not hand the other a threaded BLAS; the last to close puts the count back.  (Here the main
    # thread closes last: OpenBLAS ignores a raise of its count asked from another thread.)
    seen = []

    def other():
        with one_blas_thread():
            seen.append(blas_threads())

    with threadpool_limits(limits=2, user_api="blas"):
        with one_blas_thread():
            t = threading.Thread(target=other)
            t.start()
            t.join(10)
            assert seen and all(n == 1 for n in seen[0])
            assert all(n == 1 for n in blas_threads())
        assert all(n == 2 for n in blas_threads())
