"""Worker pools that stop: an interrupt never waits on a worker, even one cut off mid-result."""

from __future__ import annotations

import subprocess
import sys
import textwrap

CHILD = textwrap.dedent("""
    import os, struct, time
    from lasertwin.common.processes import stop_pool, worker_pool

    pool = worker_pool(2)
    assert pool.submit(abs, -3).result(timeout=60) == 3  # workers and the manager thread are up
    # what a worker killed while sending its result leaves in the pipe: a header announcing
    # 1000 bytes and only 10 of them; the manager thread now waits in recv() for the rest
    os.write(pool._result_queue._writer.fileno(), struct.pack("!i", 1000) + b"x" * 10)
    time.sleep(0.5)
    t0 = time.monotonic()
    stop_pool(pool, finished=False)
    print(f"stopped in {time.monotonic() - t0:.1f} s")
""")


def test_an_interrupted_pool_stops_though_a_result_was_cut_off_in_the_pipe():
    # in a child process: a pool that hangs would hang this one at exit too
    try:
        out = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True, timeout=90)
    except subprocess.TimeoutExpired as err:  # the child is killed by run() on the timeout
        raise AssertionError(f"stop_pool hung on a half-sent result: {err}") from None
    assert out.returncode == 0, out.stderr[-2000:]
    seconds = float(out.stdout.split()[2])
    assert seconds < 10.0, out.stdout  # the workers' terminate and join, not a trial's length
