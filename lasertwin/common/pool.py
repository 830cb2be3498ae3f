"""Run independent jobs over worker processes that never outlive the caller.

:func:`run_pool` is the one map of the study, the fault matrix and the region studies: the
workers come from :func:`lasertwin.common.processes.worker_pool` (they die with this process,
ignore Ctrl-C, which only the caller acts on), results come back in job order, ``on_done`` sees
each as it finishes (so finished work can be written at once), and an interrupt or an error
terminates the workers instead of waiting for them.
"""

from __future__ import annotations

from typing import Any, Callable

__all__ = ["run_pool"]


def run_pool(func: Callable[..., Any], jobs: list[tuple], workers: int,
             on_done: Callable[[Any], None] | None = None) -> list[Any]:
    """``func(*job)`` for each job over ``workers`` processes (in this process for one worker or
    one job), returned in job order; ``on_done(value)`` is called as each finishes."""
    out: dict[int, Any] = {}
    if workers == 1 or len(jobs) <= 1:
        for i, job in enumerate(jobs):
            out[i] = func(*job)
            if on_done is not None:
                on_done(out[i])
        return [out[i] for i in range(len(jobs))]
    from concurrent.futures import as_completed

    from .processes import stop_pool, worker_pool

    pool = worker_pool(min(workers, len(jobs)))
    finished = False
    try:
        futures = {pool.submit(func, *job): i for i, job in enumerate(jobs)}
        for fut in as_completed(futures):
            out[futures[fut]] = fut.result()
            if on_done is not None:
                on_done(out[futures[fut]])
        finished = True
    finally:
        stop_pool(pool, finished)
    return [out[i] for i in range(len(jobs))]
