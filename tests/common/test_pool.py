"""The pool's handling of a worker that dies: the pool is rebuilt, the job that killed its worker
is convicted (its ``on_died`` value), and every other job keeps its own result."""

import multiprocessing
import os

import pytest

from lasertwin.common.pool import WorkerDied, run_pool


def _square_or_die(x, killer):
    if x == killer:
        os._exit(9)  # what a segfault in C code or the OOM killer looks like to the pool
    return x * x


def test_a_job_that_kills_its_worker_is_named_and_the_others_run():
    died = []
    done = []
    out = run_pool(_square_or_die, [(x, 3) for x in range(6)], 2, on_done=done.append,
                   on_died=lambda i: died.append(i) or "died")
    assert out == [0, 1, 4, "died", 16, 25]  # every other job's own result, in job order
    assert died == [3]  # convicted exactly once
    assert sorted(done, key=str) == sorted([0, 1, 4, 16, 25, "died"], key=str)  # on_done saw each once
    assert multiprocessing.active_children() == []  # no worker left behind


def test_without_on_died_the_death_is_an_error_naming_the_job():
    with pytest.raises(WorkerDied, match="job 1 died"):
        run_pool(_square_or_die, [(x, 1) for x in range(3)], 2)
    assert multiprocessing.active_children() == []


def _always_die(x):
    os._exit(9)


def test_every_job_killing_its_worker_ends_with_every_job_convicted():
    # two jobs in flight at each break: neither can be blamed until it runs alone
    out = run_pool(_always_die, [(0,), (1,), (2,)], 2, on_died=lambda i: f"died {i}")
    assert out == ["died 0", "died 1", "died 2"]
    assert multiprocessing.active_children() == []


def _square_when(x, wait_for, touch):
    """x * x, once the file ``wait_for`` exists (if given); then creates ``touch`` (if given)."""
    import time
    from pathlib import Path

    for _ in range(6000):  # a minute at most: the test fails rather than hangs
        if wait_for is None or Path(wait_for).exists():
            break
        time.sleep(0.01)
    else:
        return "never saw " + wait_for
    if touch is not None:
        Path(touch).touch()
    return x * x


def test_a_job_a_finished_job_adds_runs_beside_the_jobs_still_going(tmp_path):
    # job 1 can end only after the job that job 0 adds has run: so it ran while job 1 was going
    flag = str(tmp_path / "added ran")
    ends = []
    out = run_pool(_square_when, [(0, None, None), (1, flag, None)], 2, on_done=ends.append,
                   more=lambda v: [(10, None, flag)] if v == 0 else [])
    assert out == [0, 1, 100]  # the given jobs' results, then the added one's
    assert ends == [0, 100, 1]
    assert multiprocessing.active_children() == []


def test_an_added_job_goes_ahead_of_the_given_jobs_not_yet_begun(tmp_path):
    # job 1 holds a worker until job 0's added job has run; in a first-come queue that one would
    # wait for jobs 2..7 to end first
    flag = str(tmp_path / "added ran")
    ends = []
    given = [(0, None, None), (1, flag, None)] + [(x, None, None) for x in range(2, 8)]
    out = run_pool(_square_when, given, 2, on_done=ends.append, more=lambda v: [(10, None, flag)] if v == 0 else [])
    assert out == [x * x for x in range(8)] + [100]
    assert ends.index(100) < ends.index(25)
    assert multiprocessing.active_children() == []


def test_in_one_process_the_added_jobs_run_after_the_given_ones():
    ends = []
    out = run_pool(_square_when, [(0, None, None), (1, None, None)], 1, on_done=ends.append,
                   more=lambda v: [(v + 10, None, None)] if v in (0, 1) else [])
    assert out == [0, 1, 100, 121] and ends == [0, 1, 100, 121]


def test_a_job_added_by_a_job_whose_worker_died_runs_too():
    out = run_pool(_square_or_die, [(x, 2) for x in range(4)], 2, on_died=lambda i: "died",
                   more=lambda v: [(7, -1)] if v == "died" else [])
    assert out == [0, 1, "died", 9, 49]
    assert multiprocessing.active_children() == []
