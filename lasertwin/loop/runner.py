"""The one loop: a bench stepped under a task and a controller, one camera frame per tick.

    obs = bench.reset(task.start(bench, controller))
    for k in range(n):
        command = task.act(k, obs, controller, series)   # measure, decide, log
        obs = bench.step(command)                        # physics, one frame
        ... log bench.last_truth, the controller's state; task.after_step(...)

Everything else — the study, sweeps, the fault matrix, the Gymnasium environments, the CLI — calls
:func:`run` (or steps a bench by hand the same way).  A trial ends at the task's duration, or
early when a true surface temperature passes the bench's ``validity_limit_c`` (status
``"runaway"``: the model has no boiling, ablation or charring, so its numbers would no longer
describe tissue); ``"interlock"`` when the safety layer gated the laser off; ``"failed"`` when
the controller raised or returned something other than a finite real number at a tick (the task
checks that, :func:`lasertwin.tasks.protocol.checked_request`); ``"timeout"`` when the trial ran
past its wall-clock limit (``wall_limit_s``, :func:`lasertwin.common.watchdog.watchdog`); else
``"ok"``.  A failed or timed-out trial keeps the rows of the ticks it finished, and
:attr:`RunResult.failure` says why it ended.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from lasertwin.bench.signals import runaway
from lasertwin.common import validate as check
from lasertwin.common.blas import one_blas_thread
from lasertwin.common.watchdog import watchdog
from lasertwin.exceptions import ControllerFailure, ParameterError, TrialTimeout
from .compiled import run as compiled_loop

__all__ = ["STATUSES", "TRUTH_COLUMNS", "RunResult", "run", "finish_metrics"]

#: How a trial ended.
STATUSES = ("ok", "interlock", "runaway", "failed", "timeout")

#: Series columns the runner fills from :class:`lasertwin.bench.signals.TickTruth`, where a task has them.
TRUTH_COLUMNS = {
    "t_true_c": "t_true_c",
    "i_delivered_w_per_m2": "delivered_peak_w_per_m2",
    "delivered_power_w": "delivered_power_w",
    "d_f_command_m": "d_f_command_m",
    "d_f_actual_m": "d_f_actual_m",
    "spot_radius_m": "spot_radius_m",
    "spot_offset_m": "spot_offset_m",
    "laser_on": "laser_on",
}


@dataclass
class RunResult:
    """What :func:`run` gives back.

    Attributes:
        series: one row per tick, the task's columns (SI units).
        metrics: the task's metrics, plus ``runaway`` (1.0 if the validity limit ended it).
        status: one of :data:`STATUSES`.
        interlock: the trip (time_s, reason, value) if the interlock fired, else None.
        energy: the solver's energy ledger at the end (:class:`lasertwin.physics.bioheat.EnergyLedger`).
        wall_time_s: wall time of the loop [s].
        timings_s: CPU time per part of the loop [s].
        snapshots: the snapshots kept (``keep_snapshots``).
        failure: why a "failed" or "timeout" trial ended (reason "controller" or "timeout",
            tick, time_s, detail), else None.
    """

    series: dict[str, np.ndarray]
    metrics: dict[str, float]
    status: str
    interlock: dict[str, Any] | None
    energy: Any
    wall_time_s: float
    timings_s: dict[str, float]
    snapshots: list[Any] = field(default_factory=list)
    failure: dict[str, Any] | None = None


def run(
    bench: Any,
    task: Any,
    controller: Any,
    *,
    progress: Callable[[float], None] | None = None,
    snapshot_period_s: float | None = None,
    on_snapshot: Callable[[Any], Any] | None = None,
    keep_snapshots: bool = True,
    snapshot_frames: bool = True,
    on_series: Callable[[dict[str, np.ndarray], int], Any] | None = None,
    compiled: bool | None = None,
    wall_limit_s: float | None = None,
) -> RunResult:
    """Run ``task`` on ``bench`` with ``controller`` to the task's end (or to a runaway).

    Args:
        bench: a :class:`lasertwin.bench.full.Bench` (or the fast bench), not yet reset.
        task: a :class:`lasertwin.tasks.protocol.Task`.
        controller: what the task's ``controller_type`` says; the task checks it (the runner only
            logs its ``state()``, if it has one).
        progress: called with the fraction done, every second of simulated time.
        snapshot_period_s: take a :meth:`Bench.snapshot` this often [s] (None: none).
        on_snapshot: called with each snapshot as it is taken (e.g. a live Rerun recorder).
        keep_snapshots: keep them in the result (a 90 s trial at 10 Hz holds ~1 GB of full
            camera frames: stream them with ``on_snapshot`` and pass False instead).
        snapshot_frames: render the pictures' full camera frame into each snapshot (False: light
            snapshots, whose frames :meth:`Bench.picture_frame` can render later).
        compiled: run the ticks in the bench's compiled loop (the fast level's
            :func:`lasertwin.loop.compiled.run.run_compiled`: the same numbers, tens of times cheaper).
            None (default): when the bench has one and it can represent the run (a built-in
            controller, the spot task; :func:`lasertwin.loop.compiled.run.support` says why not); True:
            require it (ParameterError naming the reason if it cannot); False: the Python loop.
        wall_limit_s: end the trial with status "timeout" once it has run this long in wall-clock
            time [s] (None, the default: no limit).
    """
    dt = bench.frame_period_s
    snap_every = 0
    if snapshot_period_s is not None:
        period = check.positive("snapshot_period_s", snapshot_period_s, "s")
        snap_every = max(1, int(round(period / dt)))
    n = int(round(task.duration_s / dt))
    s = {c: np.full(n, np.nan) for c in task.columns}
    truth_cols = [(s[c], attr) for c, attr in TRUTH_COLUMNS.items() if c in s]
    q_cols = [s[c] for c in (f"q{j + 1}" for j in range(7)) if c in s]
    limit = bench.config.validity_limit_c
    state = getattr(controller, "state", None)
    snapshots: list[Any] = []
    control_s = 0.0
    status = "ok"
    if compiled is not None and not isinstance(compiled, bool):
        raise ParameterError("compiled", compiled, "None, True or False")
    if wall_limit_s is not None:
        check.positive("wall_limit_s", wall_limit_s, "s")
    failure: dict[str, Any] | None = None
    obs = bench.reset(task.start(bench, controller))
    why = "compiled=False" if compiled is False else compiled_loop.support(bench, task, controller)
    if compiled and why:
        raise ParameterError("compiled", True, f"a run the bench's compiled loop can represent ({why})")

    def at_tick(k: int, series: dict[str, np.ndarray]) -> None:  # the snapshots, before tick k
        snap = bench.snapshot(snapshot_frames)
        if on_snapshot is not None:
            on_snapshot(snap)
        if keep_snapshots:
            snapshots.append(snap)
        if on_series is not None:
            on_series(series, k)

    wall0 = time.perf_counter()
    k = 0
    try:
        # BLAS held to one thread over the loop, as each tick holds it (Bench.step): the ticks'
        # own contexts then cost nothing
        with watchdog(wall_limit_s) as dog, one_blas_thread():
            if not why:
                s, status = compiled_loop.run_compiled(bench, task, controller, n, progress, snap_every, at_tick)
            for k in range(n if why else 0):
                if snap_every and k % snap_every == 0:
                    at_tick(k, s)
                c0 = time.perf_counter()
                command = task.act(k, obs, controller, s)
                control_s += time.perf_counter() - c0
                obs = bench.step(command)
                truth = bench.last_truth
                for col, attr in truth_cols:
                    col[k] = getattr(truth, attr)
                for col, value in zip(q_cols, truth.qpos.tolist()):
                    col[k] = value
                if state is not None:
                    for key, value in state().items():
                        if key in s:
                            s[key][k] = value
                task.after_step(k, truth, bench, s)
                if progress is not None and k % 100 == 0:
                    progress(k * dt / task.duration_s)
                if runaway(truth.t_true_c, truth.surface_max_c, limit):
                    status = "runaway"
                    s = {c: v[: k + 1] for c, v in s.items()}
                    break
                dog.check()
    except ControllerFailure as err:  # at tick k: the rows before it are kept
        status, s = "failed", {c: v[:k] for c, v in s.items()}
        failure = {"reason": "controller", "tick": err.tick, "time_s": err.time_s, "detail": str(err)}
    except TrialTimeout as err:
        kept = k if why else 0  # the compiled loop's rows are not known when it is stopped
        status, s = "timeout", {c: v[:kept] for c, v in s.items()}
        failure = {"reason": "timeout", "tick": kept, "time_s": kept * dt, "detail": str(err)}
    finally:
        bench.release()
    wall = time.perf_counter() - wall0
    metrics = finish_metrics(task, s, dt)
    metrics["runaway"] = float(status == "runaway")
    event = bench.interlock.event.as_dict() if bench.interlock.event is not None else None
    if event is not None and status == "ok":
        status = "interlock"
    timings = dict(bench.timings_s)
    timings["control"] = control_s
    return RunResult(s, metrics, status, event, bench.energy, wall, timings, snapshots, failure)



def finish_metrics(task: Any, series: dict[str, np.ndarray], dt: float) -> dict[str, float]:
    """``task.finish(series, dt)``; for a trial that ended before its first row (its controller
    failed at once, its worker died), the task's metrics all NaN."""
    if len(next(iter(series.values()), ())) > 0:
        return task.finish(series, dt)
    with warnings.catch_warnings():  # the metrics of one row of NaN: only their names are wanted
        warnings.simplefilter("ignore")
        names = task.finish({c: np.full(1, np.nan) for c in series}, dt)
    return {k: math.nan for k in names}
