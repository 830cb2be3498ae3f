"""Whether a trial can run in the compiled loop, and running it there.

:func:`support` says why a (bench, task, controller) cannot go through :func:`run_compiled` ("" if
it can; then :func:`lasertwin.loop.runner.run` steps the Python loop, which runs everything);
:func:`run_compiled` packs the trial (:mod:`.pack`), runs :func:`.ticks.run_ticks` in chunks
(progress, snapshots and live series between them) and unpacks its end state.
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Any

import numpy as np

from lasertwin.bench.fast.bench import FastBench
from lasertwin.common.blas import one_blas_thread
from lasertwin.common import validate as check
from lasertwin.exceptions import ParameterError, UnreachableError
from lasertwin.tasks.spot import SpotTask
from . import pack as packing
from .ticks import run_ticks

__all__ = ["support", "run_compiled"]


def support(bench: Any, task: Any, controller: Any) -> str:
    """Why the run cannot go through :func:`run_compiled` from here ("" if it can)."""
    if type(bench) is not FastBench:
        return f"the {type(bench).__name__} has no compiled loop (the fast level has)"
    tick = bench.tick_state()
    if not tick["ready"] or tick["ticks"] != 0:
        return "the bench is not freshly reset"
    if type(task) is not SpotTask:
        return f"the task is a {type(task).__name__}, not the spot task"
    if type(controller) not in packing.CONTROLLER_LAWS:
        return f"the controller is a {type(controller).__name__} (a plug-in; built-ins: adaptive, pi, fixed)"
    if replace(bench.config.faults, power_drift_per_s=0.0).active:
        return "faults other than power drift are injected"
    if bench.camera.kernel_args() is None:
        return "the camera has no blur (its numpy path)"
    if bench.frame_period_s != bench.robot.config.ik_period_s or not bench.robot.ticks_whole:
        return "the camera's frame period is not the arm's IK period"
    if bench.interlock.tripped:
        return "the interlock has tripped"
    if bench.interlock.config.watch != "spot":
        return f"the interlock watches {bench.interlock.config.watch!r}, not the spot's T_peak"
    lat = bench.camera.config.latency_s
    if any(f.arrival_time_s != f.exposure_time_s + lat for f in tick["pending"]):
        return "a queued frame is late"
    return ""


def run_compiled(bench: Any, task: SpotTask, controller: Any, n_ticks: int, progress: Any = None, every: int = 0,
                 at_tick: Any = None) -> tuple[dict[str, np.ndarray], str]:
    """Run ``n_ticks`` ticks of ``task`` under ``controller`` on ``bench`` in the compiled loop
    (the numbers of the Python loop, bit for bit): returns (series, "ok" or "runaway"; a
    runaway's series end at its tick).  Afterwards the bench, the arm, the solver, the interlock
    and the controller hold the end state (snapshot() and energy work); stepping on needs a reset.

    Args:
        progress: called with the fraction done after every 100th tick, as by the runner.
        every, at_tick: ``at_tick(k, series)`` before each tick k that is a multiple of
            ``every`` (> 0), with the bench at tick k's start (for its snapshot) and the series
            filled up to row k (the runner's snapshots and live series).

    Raises:
        ParameterError: :func:`support` says no (the state is then unchanged), or a non-finite
            scene reached the camera.
        UnreachableError: an unreachable d_f command under ``on_unreachable="raise"``.
    """
    why = support(bench, task, controller)
    if why:
        raise ParameterError("compiled", True, f"a run the compiled loop can represent ({why})")
    n = check.integer("n_ticks", n_ticks, 1)
    every = check.integer("every", every, 0, "an integer >= 0 (0: no calls)")
    with one_blas_thread():
        return _run(bench, task, controller, n, progress, every, at_tick)


def _run(bench: Any, task: SpotTask, controller: Any, n: int, progress: Any, every: int,
         at_tick: Any) -> tuple[dict[str, np.ndarray], str]:
    c0 = time.perf_counter()
    packed = packing.pack(bench, task, controller, n)
    out = np.full((len(task.columns), n), np.nan)
    full = {c: out[i] for i, c in enumerate(task.columns)}
    dt = bench.frame_period_s
    k, stop = 0, 0
    while k < n and stop == 0:
        if every and at_tick is not None and k % every == 0:
            packing.sync(bench, packed, k)
            at_tick(k, full)
        k1 = min(n, (k // 100 + 1) * 100, (k // every + 1) * every if every else n)
        stop, k_end = run_ticks(k, k1, packed.params, packed.state, packed.cols, out, *packed.arrays)
        if progress is not None:
            for j in range(-(-k // 100) * 100, (k_end + 1 if stop else k1), 100):
                progress(j * dt / task.duration_s)
        k = k_end if stop == 0 else k_end + 1
    packing.unpack(bench, task, controller, packed, out, k)
    bench.timings_s["compiled"] = time.perf_counter() - c0
    if stop == 2:
        raise ParameterError("surface_c", "array with non-finite values in view", "finite values [degC]")
    if stop == 3:
        lo, hi = bench.robot.focus_range_m
        d = float(packed.state[0]["unreachable_m"])
        raise UnreachableError(f"d_f={d:g} m is outside the reachable range [{lo:g}, {hi:g}] m")
    series = {c: out[i, :k] for i, c in enumerate(task.columns)}
    return series, "runaway" if stop == 1 else "ok"
