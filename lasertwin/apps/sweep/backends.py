"""Where trials run: in this process, a local process pool, or Ray."""

from __future__ import annotations

import itertools
import logging
import math
from concurrent.futures.process import BrokenProcessPool
import socket
import time
from typing import Any, Callable, Iterable, Iterator

from lasertwin.common import validate as check
from lasertwin.exceptions import LaserTwinError, ParameterError
from .plan import SweepTrial
from lasertwin.common.processes import stop_pool, worker_pool
from .table import METRIC_COLUMNS

__all__ = [
    "BACKENDS", "CONNECT_TIMEOUT_S", "Outcomes", "RUNNERS", "execute", "choose_backend", "ray_available", "import_ray",
    "parse_address", "check_address",
]

BACKENDS = ("auto", "ray", "process", "serial")


_ROBOT: Any = None


def _robot_for(config: Any) -> Any:
    """One Panda per worker process (building MuJoCo and Pinocchio models costs more than the
    reset each trial does); none for a fidelity without the Panda."""
    global _ROBOT
    bench = config.bench
    if bench.fidelity != "full":
        return None
    from lasertwin.physics.robot import PandaTwin

    if _ROBOT is None or _ROBOT.config != bench.robot:
        _ROBOT = PandaTwin(bench.robot)
    return _ROBOT


def execute(trial: SweepTrial) -> dict[str, Any]:
    """Run one trial in a worker; never raises (an exception becomes status "error")."""
    from lasertwin.apps.trial import TRIAL_TIMEOUT_S, run_trial

    t0 = time.perf_counter()
    out: dict[str, Any] = {m: math.nan for m in METRIC_COLUMNS}
    try:
        result = run_trial(trial.config, _robot_for(trial.config), wall_limit_s=TRIAL_TIMEOUT_S)
        out.update({m: float(result.metrics.get(m, math.nan)) for m in METRIC_COLUMNS})
        event = getattr(result, "interlock", None)
        out.update(status=result.status, error="", loop_time_s=float(result.wall_time_s),
                   interlock=f"{event['reason']} at {event['time_s']:.2f} s" if event else "")
        if result.failure is not None:  # its controller failed or its watchdog fired: an error row
            out.update(status="error", error=f"{result.status}: {result.failure['detail']}")
    except Exception as err:  # noqa: BLE001 - a failing trial is a result, the sweep goes on
        out.update(status="error", error=f"{type(err).__name__}: {err}", loop_time_s=math.nan, interlock="")
    out["wall_time_s"] = time.perf_counter() - t0
    out["host"] = socket.gethostname()
    return out


def _error_outcome(err: BaseException) -> dict[str, Any]:
    out: dict[str, Any] = {m: math.nan for m in METRIC_COLUMNS}
    out.update(status="error", error=f"{type(err).__name__}: {err}", loop_time_s=math.nan, wall_time_s=math.nan,
               host="", interlock="")
    return out


Outcomes = Iterator[tuple[SweepTrial, dict[str, Any]]]


def _run_serial(trials: Iterable[SweepTrial], workers: int, address: str | None) -> Outcomes:
    for trial in trials:
        yield trial, execute(trial)


def _run_process(trials: Iterable[SweepTrial], workers: int, address: str | None) -> Outcomes:
    """A pool of ``workers`` processes that die with this one (:mod:`.processes`); about two
    trials per worker in flight."""
    from concurrent.futures import FIRST_COMPLETED, wait

    from lasertwin.apps.trial import warm_up

    pending = iter(trials)
    first = list(itertools.islice(pending, 1))
    if first:
        warm_up(first[0].config.bench.fidelity)  # before the workers fork, so that they share it
    pending = itertools.chain(first, pending)
    pool = worker_pool(max(1, workers))
    running: dict[Any, SweepTrial] = {}
    finished = False
    try:
        for trial in itertools.islice(pending, 2 * workers):
            running[pool.submit(execute, trial)] = trial
        while running:
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            broken = [running.pop(fut) for fut in done if isinstance(fut.exception(), BrokenProcessPool)]
            for fut in done:
                if fut not in running:
                    continue
                trial = running.pop(fut)
                try:
                    outcome = fut.result()
                except Exception as err:  # noqa: BLE001 - an exception that execute() let through
                    outcome = _error_outcome(err)
                for nxt in itertools.islice(pending, 0 if broken else 1):  # a broken pool takes no more
                    running[pool.submit(execute, nxt)] = nxt
                yield trial, outcome
            if broken:
                # A worker died and took the pool with it: each trial in flight runs again alone,
                # so the one that kills its worker is named and the others keep their results;
                # then a new pool takes the rest.
                suspects = broken + list(running.values())
                running.clear()
                stop_pool(pool, False)
                for trial in suspects:
                    yield trial, _alone(trial)
                pool = worker_pool(max(1, workers))
                for trial in itertools.islice(pending, 2 * workers):
                    running[pool.submit(execute, trial)] = trial
        finished = True
    finally:
        # Interrupted, failed or stopped early: the trials in flight are lost anyway (they rerun
        # next time), so the workers are terminated, not waited for.
        stop_pool(pool, finished)


def _alone(trial: SweepTrial) -> dict[str, Any]:
    """Run ``trial`` in a pool of one worker of its own; an error outcome naming the death if
    its worker dies."""
    pool = worker_pool(1)
    finished = False
    try:
        outcome = pool.submit(execute, trial).result()
        finished = True
    except BrokenProcessPool:
        outcome = _error_outcome(RuntimeError("the worker process running it died (killed, crashed or exited)"))
        outcome["error"] = "died: the worker process running it died (killed, crashed or exited)"
    finally:
        stop_pool(pool, finished)
    return outcome


def import_ray():
    try:
        import ray
    except ImportError:
        raise LaserTwinError("backend 'ray' needs Ray: pip install 'lasertwin[ray]'") from None
    return ray


def _run_ray(trials: Iterable[SweepTrial], workers: int, address: str | None) -> Outcomes:
    # the level the command line set on Ray's logger (WARNING unless --verbose); Ray's own INFO else
    level = logging.getLogger("ray").level or logging.INFO
    ray = import_ray()
    started = False
    if not ray.is_initialized():
        try:
            if address:
                ray.init(address=address, logging_level=level)
            else:
                # "local": a new instance on this machine, even if a cluster started with
                # `ray start` is running here (address=None would join that one).
                ray.init(address="local", num_cpus=workers, include_dashboard=False, logging_level=level)
        except (ConnectionError, RuntimeError, ValueError, ImportError, TimeoutError) as err:
            raise LaserTwinError(f"cannot start or reach Ray (address {address or 'local'}): {err}") from err
        started = True
    try:
        # max_retries: Ray retries a task only when its worker process dies; exceptions of the
        # trial itself are caught inside execute.
        remote = ray.remote(num_cpus=1, max_retries=2)(execute)
        window = 2 * max(workers, int(ray.cluster_resources().get("CPU", workers)))
        pending = iter(trials)
        running: dict[Any, SweepTrial] = {}
        for trial in itertools.islice(pending, window):
            running[remote.remote(trial)] = trial
        try:
            while running:
                done, _ = ray.wait(list(running), num_returns=1)
                for ref in done:
                    trial = running.pop(ref)
                    try:
                        outcome = ray.get(ref)
                    except Exception as err:  # noqa: BLE001 - RayTaskError, WorkerCrashedError, ...
                        outcome = _error_outcome(err)
                    for nxt in itertools.islice(pending, 1):
                        running[remote.remote(nxt)] = nxt
                    yield trial, outcome
        finally:
            for ref in running:
                ray.cancel(ref, force=True)
    finally:
        if started:
            ray.shutdown()


def ray_available() -> bool:
    import importlib.util

    return importlib.util.find_spec("ray") is not None


#: How long :func:`check_address` waits for a Ray head to accept a connection [s].
CONNECT_TIMEOUT_S = 5.0
_ADDRESS_FORM = "auto, HOST:PORT (a cluster's GCS, e.g. head:6379) or ray://HOST:PORT (Ray Client, e.g. head:10001)"


def parse_address(address: str) -> tuple[str, int] | None:
    """(host, port) of a Ray ``address`` ("host:port" or "ray://host:port"), None for "auto";
    ParameterError if it is neither."""
    if address == "auto":
        return None
    rest = address[len("ray://"):] if address.startswith("ray://") else address
    host, sep, port = rest.rpartition(":")
    host = host[1:-1] if host.startswith("[") and host.endswith("]") else host  # [ipv6]
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536 or "/" in host or " " in host:
        raise ParameterError("address", address, _ADDRESS_FORM)
    return host, int(port)


def check_address(address: str, timeout_s: float = CONNECT_TIMEOUT_S) -> None:
    """Fail fast, in one line, if nothing accepts TCP connections at the Ray ``address``
    (instead of Ray's own retries, which can take minutes)."""
    target = parse_address(address)
    if target is None:
        return
    try:
        socket.create_connection(target, timeout=timeout_s).close()
    except OSError as err:
        reason = "timed out" if isinstance(err, TimeoutError) else (err.strerror or str(err))
        raise LaserTwinError(f"cannot reach Ray at {address} ({reason} within {timeout_s:g} s): is the cluster "
                             "up and the address right?") from None


def choose_backend(backend: str, address: str | None) -> str:
    check.choice("backend", backend, BACKENDS)
    if address and backend not in ("auto", "ray"):
        raise ParameterError("address", address, "only with backend 'ray' (or 'auto')")
    if address:
        parse_address(address)
    if backend == "auto":
        return "ray" if (address or ray_available()) else "process"
    return backend


RUNNERS: dict[str, Callable[[Iterable[SweepTrial], int, str | None], Outcomes]] = {
    "serial": _run_serial, "process": _run_process, "ray": _run_ray,
}


