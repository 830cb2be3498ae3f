"""The runner's own rules, on a scripted bench and task (the loop's protocol, no physics).

:func:`lasertwin.loop.runner.run` is the loop every front-end calls; the trial tests see it only
through the physics.  Here a bench whose truth is a script and a task that records what it is
given pin what the runner itself decides: one row per tick, each filled from that tick's truth;
the trial ends at the first tick whose true temperature (at the spot or anywhere on the surface)
is not below the validity limit, NaN included, keeping that row; progress every 100 ticks;
snapshots every round(period / dt) ticks; an interlock trip is the status unless the trial ran
away; the bench is released however the loop ends.  (Found as gaps by mutation testing,
docs/testing.md.)
"""

from __future__ import annotations

import math
import time
from types import SimpleNamespace

import numpy as np
import pytest

from lasertwin.exceptions import ParameterError
from lasertwin.loop.runner import TRUTH_COLUMNS, run
from lasertwin.bench.signals import TickTruth

DT = 0.01  # [s] the scripted bench's frame period


class ScriptedBench:
    """A bench whose tick k has true spot temperature ``spot_c[k]`` and surface maximum
    ``surface_c[k]`` [degC]; everything else in its truth is a known function of k."""

    def __init__(self, spot_c, surface_c=None, limit_c=100.0, event=None):
        self.spot_c = list(spot_c)
        self.surface_c = list(surface_c) if surface_c is not None else list(spot_c)
        self.frame_period_s = DT
        self.config = SimpleNamespace(validity_limit_c=limit_c)
        self.interlock = SimpleNamespace(event=event)
        self.timings_s = {"solver": 0.5}
        self.energy = object()
        self.snapshots_taken: list[tuple[int, bool]] = []
        self.commands: list = []
        self.released = False
        self.k = 0

    def reset(self, first):
        self.commands.append(first)
        return ("obs", 0)

    def step(self, command):
        k = self.k
        self.commands.append(command)
        self.last_truth = TickTruth(
            time_s=k * DT, t_true_c=self.spot_c[k], surface_max_c=self.surface_c[k], delivered_peak_w_per_m2=1e5 + k,
            delivered_power_w=2.0 + k, d_f_command_m=0.2 + k, d_f_actual_m=0.3 + k, spot_radius_m=0.004 + k,
            spot_offset_m=1e-5 * k, laser_on=k % 2 == 0, qpos=np.arange(7.0) + 10 * k, spot_centre_m=np.zeros(2),
        )
        self.k = k + 1
        return ("obs", k + 1)

    def snapshot(self, with_frame):
        self.snapshots_taken.append((self.k, with_frame))
        return ("snap", self.k)

    def release(self):
        self.released = True


class RecordingTask:
    """Logs what the runner hands it; its metrics are what ``finish`` was given."""

    columns = tuple(TRUTH_COLUMNS) + tuple(f"q{j}" for j in range(1, 8)) + ("a_T", "act_k", "after_time_s")

    def __init__(self, duration_s):
        self.duration_s = duration_s
        self.seen: list = []

    def start(self, bench, controller):
        return "first command"

    def act(self, k, obs, controller, series):
        self.seen.append((k, obs))
        series["act_k"][k] = k
        return ("command", k)

    def after_step(self, k, truth, bench, series):
        series["after_time_s"][k] = truth.time_s

    def finish(self, series, dt):
        return {"rows": float(len(series["act_k"])), "dt": dt}


class Controller:
    """Has ``update`` (never called by the runner itself) and a state the runner logs."""

    def __init__(self):
        self.calls = 0

    def update(self, *args):
        raise AssertionError("the runner never updates the controller; the task does")

    def state(self):
        self.calls += 1
        return {"a_T": 0.5 * self.calls, "not_a_column": 1.0}


def test_one_row_per_tick_from_that_ticks_truth():
    n = 40
    bench, task, controller = ScriptedBench([30.0] * n), RecordingTask(n * DT), Controller()
    out = run(bench, task, controller)
    s = out.series
    k = np.arange(n)
    assert out.status == "ok" and out.interlock is None and out.metrics == {"rows": n, "dt": DT, "runaway": 0.0}
    assert all(len(v) == n for v in s.values())
    # the task acted at each tick on the observation the previous step returned (reset's for k = 0)
    assert task.seen == [(j, ("obs", j)) for j in range(n)]
    assert bench.commands == ["first command"] + [("command", j) for j in range(n)]
    np.testing.assert_array_equal(s["act_k"], k)
    np.testing.assert_array_equal(s["after_time_s"], k * DT)
    np.testing.assert_array_equal(s["delivered_power_w"], 2.0 + k)
    np.testing.assert_array_equal(s["d_f_command_m"], 0.2 + k)
    np.testing.assert_array_equal(s["d_f_actual_m"], 0.3 + k)
    np.testing.assert_array_equal(s["i_delivered_w_per_m2"], 1e5 + k)
    np.testing.assert_array_equal(s["spot_offset_m"], 1e-5 * k)
    np.testing.assert_array_equal(s["laser_on"], (k % 2 == 0).astype(float))
    for j in range(7):
        np.testing.assert_array_equal(s[f"q{j + 1}"], j + 10.0 * k)
    np.testing.assert_array_equal(s["a_T"], 0.5 * (k + 1))  # the controller's state, once per tick
    assert "not_a_column" not in s
    assert bench.released and out.energy is bench.energy and out.snapshots == []
    # the timings: the bench's parts (copied, not shared) and the task's share of the loop's wall time
    assert out.timings_s["solver"] == 0.5 and "control" not in bench.timings_s
    assert 0.0 <= out.timings_s["control"] <= out.wall_time_s


def test_wall_time_is_the_loops():
    t0 = time.perf_counter()
    out = run(ScriptedBench([30.0] * 5), RecordingTask(5 * DT), Controller())
    assert 0.0 <= out.wall_time_s <= time.perf_counter() - t0


def test_a_controller_without_state_is_fine():
    class Bare:
        def update(self, *args):
            return 0.0

    out = run(ScriptedBench([30.0] * 5), RecordingTask(5 * DT), Bare())
    assert out.status == "ok" and np.isnan(out.series["a_T"]).all()


@pytest.mark.parametrize(
    "spot,surface,rows",
    [
        # the spot reaches the limit at tick 5 (at the limit is past it: only below is valid)
        ([30.0] * 5 + [100.0] + [30.0] * 4, None, 6),
        # the spot stays cool, the surface elsewhere passes the limit at tick 7
        ([30.0] * 10, [30.0] * 7 + [100.5] + [30.0] * 2, 8),
        # a NaN anywhere ends it too
        ([30.0] * 3 + [math.nan] + [30.0] * 6, None, 4),
        ([30.0] * 10, [30.0] * 2 + [math.nan] + [30.0] * 7, 3),
    ],
)
def test_a_trial_ends_at_the_first_tick_not_below_the_validity_limit(spot, surface, rows):
    bench = ScriptedBench(spot, surface, limit_c=100.0)
    out = run(bench, RecordingTask(10 * DT), Controller())
    assert out.status == "runaway" and out.metrics["runaway"] == 1.0 and out.metrics["rows"] == rows
    assert all(len(v) == rows for v in out.series.values())  # that tick's row is kept, none after
    assert bench.k == rows and bench.released


def test_an_interlock_trip_is_the_status_unless_the_trial_ran_away():
    event = SimpleNamespace(as_dict=lambda: {"time_s": 0.02, "reason": "over temperature", "value": 61.0})
    out = run(ScriptedBench([30.0] * 5, event=event), RecordingTask(5 * DT), Controller())
    assert out.status == "interlock" and out.interlock == event.as_dict() and out.metrics["runaway"] == 0.0
    out = run(ScriptedBench([30.0, 150.0, 30.0], event=event), RecordingTask(3 * DT), Controller())
    assert out.status == "runaway" and out.interlock == event.as_dict()


def test_progress_every_hundred_ticks():
    seen = []
    run(ScriptedBench([30.0] * 250), RecordingTask(2.5), Controller(), progress=seen.append)
    assert seen == pytest.approx([0.0, 0.4, 0.8], abs=1e-12)


@pytest.mark.parametrize("period_s,ticks", [(0.03, [0, 3, 6, 9]), (0.004, list(range(10))), (0.5, [0])])
def test_snapshots_every_round_period_over_dt_ticks(period_s, ticks):
    streamed = []
    bench = ScriptedBench([30.0] * 10)
    out = run(bench, RecordingTask(10 * DT), Controller(), snapshot_period_s=period_s, on_snapshot=streamed.append,
              snapshot_frames=False)
    assert bench.snapshots_taken == [(k, False) for k in ticks]  # taken before tick k's step, light
    assert out.snapshots == streamed == [("snap", k) for k in ticks]
    bench = ScriptedBench([30.0] * 10)
    out = run(bench, RecordingTask(10 * DT), Controller(), snapshot_period_s=period_s, keep_snapshots=False,
              on_snapshot=streamed.append)
    assert out.snapshots == [] and bench.snapshots_taken == [(k, True) for k in ticks]


def test_bad_snapshot_period_and_a_failing_task_release_the_bench():
    with pytest.raises(ParameterError, match=r"^snapshot_period_s=0 is invalid: allowed a finite number > 0 \[s\]"):
        run(ScriptedBench([30.0] * 5), RecordingTask(5 * DT), Controller(), snapshot_period_s=0)

    class Failing(RecordingTask):
        def act(self, k, obs, controller, series):
            if k == 2:
                raise RuntimeError("task failed")
            return super().act(k, obs, controller, series)

    bench = ScriptedBench([30.0] * 5)
    with pytest.raises(RuntimeError, match="task failed"):
        run(bench, Failing(5 * DT), Controller())
    assert bench.released


class FailingTask(RecordingTask):
    """Its controller fails (ControllerFailure, what the task's check raises) at tick ``at``, or
    the tick hangs (sleeps ``hang_s``)."""

    def __init__(self, duration_s, at, hang_s=0.0):
        super().__init__(duration_s)
        self.at, self.hang_s = at, hang_s

    def act(self, k, obs, controller, series):
        from lasertwin.exceptions import ControllerFailure

        if k == self.at:
            if self.hang_s:
                time.sleep(self.hang_s)
            else:
                raise ControllerFailure(k, k * DT, "returned nan (float), not a finite real number")
        return super().act(k, obs, controller, series)


def test_a_controller_failure_ends_the_trial_as_failed_keeping_the_rows_before():
    n, at = 40, 7
    bench = ScriptedBench([30.0] * n)
    out = run(bench, FailingTask(n * DT, at), Controller())
    assert out.status == "failed" and bench.released
    assert all(len(v) == at for v in out.series.values())  # ticks 0..6 finished; tick 7 did not
    np.testing.assert_array_equal(out.series["act_k"], np.arange(at))
    assert out.metrics["rows"] == at  # the metrics of the rows kept
    assert out.failure == {"reason": "controller", "tick": at, "time_s": at * DT,
                           "detail": "the controller failed at tick 7 (t = 0.07 s): returned nan (float), not a finite real number"}


def test_a_stuck_tick_ends_the_trial_as_timeout_at_its_wall_limit():
    n, at = 40, 3
    bench = ScriptedBench([30.0] * n)
    t0 = time.perf_counter()
    out = run(bench, FailingTask(n * DT, at, hang_s=60.0), Controller(), wall_limit_s=0.5)
    assert time.perf_counter() - t0 < 10.0  # cut at the limit, not at the sleep's end
    assert out.status == "timeout" and bench.released and all(len(v) == at for v in out.series.values())
    assert out.failure["reason"] == "timeout" and "0.5 s" in out.failure["detail"]


def test_a_trial_under_its_wall_limit_is_unchanged():
    n = 40
    plain = run(ScriptedBench([30.0] * n), RecordingTask(n * DT), Controller())
    limited = run(ScriptedBench([30.0] * n), RecordingTask(n * DT), Controller(), wall_limit_s=600.0)
    assert limited.status == plain.status == "ok" and limited.failure is None
    for c in plain.series:
        np.testing.assert_array_equal(limited.series[c], plain.series[c])
    with pytest.raises(ParameterError, match="wall_limit_s"):
        run(ScriptedBench([30.0] * n), RecordingTask(n * DT), Controller(), wall_limit_s=0.0)
