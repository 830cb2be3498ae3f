"""Run independent jobs over worker processes that never outlive the caller.

:func:`run_pool` is the one map of the study, the fault matrix and the region studies: the
workers come from :func:`lasertwin.common.processes.worker_pool` (they die with this process,
ignore Ctrl-C, which only the caller acts on), results come back in job order, ``on_done`` sees
each as it finishes (so finished work can be written at once), and an interrupt or an error
terminates the workers instead of waiting for them.

A worker that dies (killed, crashed in C code, ``os._exit``) breaks a ``ProcessPoolExecutor``
and every job in it.  :func:`run_pool` then rebuilds the pool and runs the jobs not yet done
again.  Each job says when it starts (:func:`lasertwin.common.processes.tracked`), so the jobs
in flight at the break are known: if one job alone was in flight it killed its worker; if
several were, each is run again, and one that is in flight at a second break is run alone in a
pool of its own, where a third break convicts it.  A convicted job's result is
``on_died(index)`` (without ``on_died``: :class:`WorkerDied`), and the other jobs all run.

``more(value)`` (optional) gives the jobs a finished one makes possible (the study's recording
of a tissue's median trial, once the tissue's trials are done): they join the queue at once, so
they run beside the jobs still going instead of after them all, and are jobs like any other
(their results come after the given jobs', in the order they were added).
"""

from __future__ import annotations

from typing import Any, Callable

__all__ = ["run_pool", "WorkerDied"]


class WorkerDied(RuntimeError):
    """The worker process running job ``index`` died (and no ``on_died`` was given)."""

    def __init__(self, index: int) -> None:
        self.index = index
        super().__init__(f"the worker process running job {index} died (killed, crashed or exited)")

    def __reduce__(self) -> tuple:
        return (type(self), (self.index,))


def run_pool(func: Callable[..., Any], jobs: list[tuple], workers: int,
             on_done: Callable[[Any], None] | None = None,
             on_died: Callable[[int], Any] | None = None,
             more: Callable[[Any], list[tuple]] | None = None) -> list[Any]:
    """``func(*job)`` for each job over ``workers`` processes (in this process for one worker or
    one job), returned in job order; ``on_done(value)`` is called as each finishes;
    ``on_died(index)``: the value of a job whose worker died; ``more(value)``: further jobs a
    finished one makes possible, queued at once (module docstring)."""
    out: dict[int, Any] = {}
    jobs = list(jobs)

    def finish(i: int, value: Any) -> list[int]:
        """Keep job ``i``'s value; the indices of the jobs it adds."""
        out[i] = value
        if on_done is not None:
            on_done(value)
        added = list(more(value)) if more is not None else []
        jobs.extend(added)
        return list(range(len(jobs) - len(added), len(jobs)))

    if workers == 1 or (len(jobs) <= 1 and more is None):
        i = 0
        while i < len(jobs):
            finish(i, func(*jobs[i]))
            i += 1
        return [out[i] for i in range(len(jobs))]

    strikes: dict[int, int] = {}
    while len(out) < len(jobs):
        todo = [i for i in range(len(jobs)) if i not in out]
        alone = [i for i in todo if strikes.get(i, 0) >= 2]
        batch = alone[:1] or todo  # a suspect of two breaks runs alone in a pool of its own
        suspects = _map(func, jobs, batch, min(workers, len(batch)), finish)
        if len(suspects) == 1:  # it alone was in flight: it killed its worker
            finish(suspects[0], _died(suspects[0], on_died))
        for i in suspects if len(suspects) > 1 else ():
            strikes[i] = strikes.get(i, 0) + 1
    return [out[i] for i in range(len(jobs))]


def _died(index: int, on_died: Callable[[int], Any] | None) -> Any:
    if on_died is None:
        raise WorkerDied(index)
    return on_died(index)


def _map(func: Callable[..., Any], jobs: list[tuple], indices: list[int], workers: int,
         finish: Callable[[int, Any], list[int]]) -> list[int]:
    """Run ``jobs[indices]`` over a new pool of ``workers``; ``finish(i, value)`` as each ends
    (the jobs it adds to ``jobs`` run in the same pool, next: ahead of the given ones not yet
    begun, so that what a finished job made possible runs beside those still going; only one job
    a worker plus one waits in the executor, the rest here).  Returns the jobs in flight when a
    worker died ([] if none died)."""
    from collections import deque
    from concurrent.futures import FIRST_COMPLETED, wait
    from concurrent.futures.process import BrokenProcessPool

    from .processes import pool_context, stop_pool, tracked, worker_pool

    started = pool_context().SimpleQueue()  # type: ignore[attr-defined]
    pool = worker_pool(workers, started)
    finished = broken = False
    done: set[int] = set()
    waiting = deque(indices)
    submitted: list[int] = []
    pending: dict[Any, int] = {}
    try:
        while (waiting or pending) and not broken:
            while waiting and len(pending) <= workers:  # each worker busy, one job queued behind
                i = waiting.popleft()
                submitted.append(i)
                pending[pool.submit(tracked, i, func, jobs[i])] = i
            ended, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in ended:
                i = pending.pop(fut)
                try:
                    value = fut.result()
                except BrokenProcessPool:
                    broken = True
                    break
                done.add(i)
                waiting.extendleft(reversed(finish(i, value)))
        finished = not broken
    finally:
        stop_pool(pool, finished)
    if not broken:
        return []
    begun = set()
    while not started.empty():
        begun.add(started.get())
    started.close()
    # a job that never said it started (its message lost with the worker) is a suspect too
    return sorted(begun - done) or [i for i in submitted if i not in done]
