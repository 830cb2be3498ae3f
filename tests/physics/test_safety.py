"""The interlock on its own (synthetic observations) and in the loop (faults that must trip it)."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from lasertwin.exceptions import ParameterError
from lasertwin.physics.faults import FaultConfig
from lasertwin.physics.safety import Interlock, SafetyConfig, hottest_pixel_c
from lasertwin.tasks.spot import Profile
from lasertwin.bench.config import BenchConfig
from lasertwin.apps.trial import SpotTaskConfig, TrialConfig, run_trial

SHORT = Profile(ramp_s=1.0, hold_s=1.5)


def frame(value):
    return SimpleNamespace(image_c=np.full((4, 4), value))


def test_over_temperature_trips_and_latches():
    lock = Interlock(SafetyConfig(max_temperature_c=60.0, prediction_horizon_s=0.0))
    assert lock.check(0.01, True, 59.9, 0.0) is None
    event = lock.check(0.02, True, 60.1, 0.0)
    assert event.reason == "over temperature" and event.time_s == 0.02
    assert lock.check(0.03, True, 20.0, 0.0) is None and lock.tripped  # latched


def test_prediction_trips_on_a_fast_rise_before_the_limit():
    lock = Interlock(SafetyConfig(max_temperature_c=60.0, prediction_horizon_s=0.05))
    # 59.0 degC rising at 40 K/s: 59 + 40 * 0.05 = 61 > 60
    for k, temp in enumerate([57.8, 58.2, 58.6, 59.0]):
        event = lock.check(0.01 * k, True, temp, 0.0)
    assert event is not None and event.reason == "over temperature" and event.value == 59.0
    # the study's 1.5 K/s ramp near the limit does not trip
    calm = Interlock(SafetyConfig(max_temperature_c=60.0, prediction_horizon_s=0.05))
    assert all(calm.check(0.01 * k, True, 59.0 + 0.015 * k, 0.0) is None for k in range(4))


def test_no_fresh_frame_within_the_timeout_trips():
    lock = Interlock(SafetyConfig(frame_timeout_s=0.1))
    for k in range(10):
        assert lock.check(0.01 * k, k == 0, None, 0.0) is None
    event = lock.check(0.11, False, None, 0.0)
    assert event.reason == "no fresh frame" and math.isclose(event.value, 0.11)


def test_a_repeated_image_is_not_fresh():
    lock = Interlock(SafetyConfig())
    assert lock.is_fresh(frame(30.0)) and not lock.is_fresh(frame(30.0)) and lock.is_fresh(frame(30.01))
    assert not lock.is_fresh(None)
    quiet = Interlock(SafetyConfig(), check_stale=False)  # a noise-free camera may repeat itself
    assert quiet.is_fresh(frame(30.0)) and quiet.is_fresh(frame(30.0))


def test_spot_off_target_and_nan_trip():
    assert Interlock(SafetyConfig(max_spot_offset_m=1e-3)).check(0.0, True, 40.0, 1.5e-3).reason == "spot off target"
    assert Interlock(SafetyConfig()).check(0.0, True, float("nan"), 0.0).reason == "over temperature"


def test_disabled_interlock_never_trips():
    lock = Interlock(SafetyConfig(enabled=False))
    assert lock.check(5.0, False, 500.0, 1.0) is None and lock.trip(5.0, "x", 1.0) is None


@pytest.mark.parametrize(
    "kwargs,name",
    [(dict(max_temperature_c=10.0), "max_temperature_c"), (dict(frame_timeout_s=0.0), "frame_timeout_s"),
     (dict(max_spot_offset_m=-1.0), "max_spot_offset_m"), (dict(enabled="yes"), "enabled"),
     (dict(prediction_horizon_s=float("nan")), "prediction_horizon_s"), (dict(watch="mean"), "watch")],
)
def test_bad_safety_config(kwargs, name):
    with pytest.raises(ParameterError, match=name):
        SafetyConfig(**kwargs)


def _scene(hot_at, hot_c=70.0, table_c=90.0):
    """A 12 x 12 frame at 40 degC, one pixel at ``hot_c`` and a table column at ``table_c``."""
    image = np.full((12, 12), 40.0)
    image[hot_at] = hot_c
    image[:, -1] = table_c
    on = np.ones((12, 12), bool)
    on[:, -1] = False
    return SimpleNamespace(image_c=image, on_specimen=on)


def test_hottest_pixel_is_anywhere_on_the_specimen_and_never_the_table():
    # a hot pixel in a corner, far from any fit stencil around the centre, is what it reads;
    # the table's column (hotter still) is not the specimen
    assert hottest_pixel_c(_scene((0, 0))) == 70.0
    assert hottest_pixel_c(_scene((11, 10), hot_c=41.5)) == 41.5
    cool = _scene((5, 5), hot_c=40.0)
    cool.on_specimen[:] = True  # the whole frame on the specimen: the table's column counts
    assert hottest_pixel_c(cool) == 90.0
    nan = _scene((3, 7), hot_c=float("nan"))
    assert math.isnan(hottest_pixel_c(nan))
    assert Interlock(SafetyConfig(watch="hottest")).check(0.0, True, hottest_pixel_c(nan), 0.0).reason == "over temperature"


def test_the_hottest_reading_has_the_spot_readings_horizon():
    # the same rule on either reading: a 1 K/s rise 0.2 K under the limit passes, 20 K/s trips early
    for watch in ("spot", "hottest"):
        slow = Interlock(SafetyConfig(watch=watch))
        fast = Interlock(SafetyConfig(watch=watch))
        trips = []
        for k in range(4):
            t = 0.01 * k
            assert slow.check(t, True, 59.77 + 1.0 * t, 0.0) is None
            trips.append(fast.check(t, True, 58.5 + 20.0 * t, 0.0))
        assert trips[:3] == [None] * 3 and trips[3].reason == "over temperature"  # 59.1 + 20 K/s x 50 ms


def test_the_region_bench_watches_the_hottest_pixel_and_the_spot_bench_its_fit():
    from lasertwin.apps.region.trial import REGION_BENCH

    assert REGION_BENCH.safety.watch == "hottest" and BenchConfig().safety.watch == "spot"
    assert REGION_BENCH.safety.prediction_horizon_s == BenchConfig().safety.prediction_horizon_s


# --- in the closed loop -------------------------------------------------------------------------


@pytest.fixture(scope="module")
def robot():
    from lasertwin.physics.robot import PandaTwin

    return PandaTwin()


@pytest.mark.parametrize(
    "faults,reason",
    [
        (FaultConfig(drop_burst_start_s=1.0, drop_burst_s=0.5), "no fresh frame"),
        (FaultConfig(freeze_start_s=1.0, freeze_s=1.0), "no fresh frame"),
        (FaultConfig(bad_command_start_s=1.0, bad_command_s=0.5, bad_command_m=2.0), "command outside workspace"),
        (FaultConfig(push_start_s=1.0, push_s=0.3, push_force_n=(30.0, 0.0, 0.0)), "spot off target"),
    ],
)
def test_faults_trip_the_interlock_and_the_laser_goes_off(robot, faults, reason):
    res = run_trial(TrialConfig(bench=BenchConfig(faults=faults), task=SpotTaskConfig(SHORT)), robot)
    assert res.status == "interlock" and res.interlock["reason"] == reason
    t_trip = res.interlock["time_s"]
    s = res.series
    after = s["time_s"] > t_trip
    assert 1.0 <= t_trip < 1.2
    # shutter closed from the next step on, and the fibre retracted toward the far end
    assert np.all(s["laser_on"][after] == 0) and np.all(s["i_delivered_w_per_m2"][after] == 0)
    assert np.all(s["d_f_command_m"][after] == robot.focus_range_m[1])
    assert np.all(np.isfinite(s["t_true_c"]))


def test_a_focused_command_inside_the_workspace_is_stopped_before_the_limit(robot):
    # d_f = 2 cm is reachable, so only the temperature can stop it: the true peak must stay within
    # 2 K of the limit (the goal), which the predicted trip achieves.
    cfg = TrialConfig(bench=BenchConfig(faults=FaultConfig(bad_command_start_s=1.0, bad_command_s=2.0, bad_command_m=0.02)),
                      task=SpotTaskConfig(Profile(ramp_s=1.0, hold_s=3.0)))
    res = run_trial(cfg, robot)
    assert res.interlock["reason"] == "over temperature"
    assert res.metrics["max_true_c"] <= cfg.bench.safety.max_temperature_c + 2.0


def test_no_fault_no_trip(robot):
    res = run_trial(TrialConfig(task=SpotTaskConfig(SHORT)), robot)
    assert res.status == "ok" and res.interlock is None and np.all(res.series["laser_on"] == 1)


# -- the rules one by one (lasertwin.physics.safety.interlock_check through Interlock.check) --

def _readings(interlock, temps, dt=0.01, t0=0.0):
    """Feed fresh readings one per ``dt``; returns the event (or None) after the last."""
    for i, y in enumerate(temps):
        interlock.check(t0 + i * dt, True, y, 0.0)
    return interlock.event


def test_over_temperature_extrapolates_the_rise_over_the_last_four_readings_by_the_horizon():
    cfg = SafetyConfig(max_temperature_c=60.0, prediction_horizon_s=0.05)
    # 100 K/s over three frame periods: 55 + 100 * 0.05 = 60.0 is at the limit, not past it
    assert _readings(Interlock(cfg), [52.0, 53.0, 54.0, 55.0]) is None
    # 120 K/s: 55 + 6 = 61 > 60 trips, with the reading (not the prediction) as the value
    event = _readings(Interlock(cfg), [51.4, 52.6, 53.8, 55.0])
    assert event is not None and event.reason == "over temperature" and event.value == 55.0
    # three readings are not enough for a rate
    assert _readings(Interlock(cfg), [40.0, 50.0, 59.0]) is None
    # the rate is over the last four: a rise that has stopped is forgotten
    assert _readings(Interlock(cfg), [50.0, 50.0, 50.0, 50.0, 58.0, 58.0, 58.0, 58.0]) is not None
    il = Interlock(cfg)
    assert _readings(il, [57.0, 57.5, 58.0, 58.0, 58.0, 58.0, 58.0]) is None
    # the first readings, without a rate, are held to the limit as they are
    assert _readings(Interlock(cfg), [60.01]).value == 60.01
    # no horizon: only the reading counts
    assert _readings(Interlock(SafetyConfig(prediction_horizon_s=0.0)), [40.0, 50.0, 55.0, 59.9]) is None


def test_the_frame_timeout_trips_strictly_after_it_with_the_time_since_the_last_fresh_frame():
    il = Interlock(SafetyConfig(frame_timeout_s=0.1))
    assert il.check(0.0, True, 30.0, 0.0) is None
    assert il.check(0.1, False, None, 0.0) is None  # exactly the timeout: not yet
    event = il.check(0.125, False, None, 0.0)
    assert event.reason == "no fresh frame" and event.value == pytest.approx(0.125)
    # a fresh frame restarts the clock
    il = Interlock(SafetyConfig(frame_timeout_s=0.1))
    il.check(0.0, True, 30.0, 0.0)
    il.check(0.09, True, 30.0, 0.0)
    assert il.check(0.18, False, None, 0.0) is None


def test_a_repeat_is_stale_only_when_the_stale_check_is_on():
    from lasertwin.physics.safety import repeats_image

    a = np.zeros((3, 3))
    assert repeats_image(True, True, a, a.copy())
    assert not repeats_image(False, True, a, a.copy())
    assert not repeats_image(True, False, a, a.copy())
    assert not repeats_image(True, True, a, np.zeros((3, 4)))  # another crop is another frame
    b = a.copy()
    b[1, 1] = 1e-12
    assert not repeats_image(True, True, a, b)
    il = Interlock(SafetyConfig(), check_stale=False)
    assert il.is_fresh(frame(1.0)) and il.is_fresh(frame(1.0))


def test_the_spot_offset_rule_is_inclusive_at_its_limit():
    cfg = SafetyConfig(max_spot_offset_m=1e-3)
    assert Interlock(cfg).check(0.0, True, 30.0, 1e-3) is None
    event = Interlock(cfg).check(0.0, True, 30.0, 1.5e-3)
    assert event.reason == "spot off target" and event.value == 1.5e-3


def test_the_prediction_keeps_using_the_last_four_readings_once_the_history_is_full():
    """After the 4th reading the history rolls: each new reading drops the oldest, and the rate of
    rise is always taken over the last 4.  Four flat readings then one step up predicts an
    over-temperature at once (the rate from the 2nd to the 5th reading), although the reading
    itself is far below the limit."""
    lock = Interlock(SafetyConfig(max_temperature_c=55.0, prediction_horizon_s=0.5))
    for k in range(1, 5):
        assert lock.check(0.01 * k, True, 50.0, 0.0) is None  # flat: rate 0, predicted 50 degC
    event = lock.check(0.05, True, 50.5, 0.0)  # rate 0.5 K / 30 ms: 50.5 + 16.7 K/s * 0.5 s = 58.8 degC
    assert event is not None and event.reason == "over temperature" and event.value == 50.5
    # the same step after a longer flat history: still judged on the last 4 readings alone
    lock = Interlock(SafetyConfig(max_temperature_c=55.0, prediction_horizon_s=0.5))
    for k in range(1, 9):
        assert lock.check(0.01 * k, True, 50.0, 0.0) is None
    assert lock.check(0.09, True, 50.5, 0.0) is not None
    # and a rise spread over more than 4 readings is judged on its last 4: slow enough, no trip
    lock = Interlock(SafetyConfig(max_temperature_c=55.0, prediction_horizon_s=0.5))
    for k in range(1, 12):
        assert lock.check(0.01 * k, True, 50.0 + 0.01 * k, 0.0) is None  # 1 K/s: 50.1 + 0.5 degC


def test_the_interlock_gives_its_python_laws_verdicts_tick_for_tick():
    """Interlock.check calls a compiled copy of interlock_check: the same history, the same
    trips at the same tick with the same value as the Python function, over random readings
    (missing ones, frame gaps, off-target spots and fast rises)."""
    from lasertwin.physics.safety import HISTORY_FRAMES, REASONS, interlock_check

    rng = np.random.default_rng(9)
    cfg = SafetyConfig(max_temperature_c=60.0, frame_timeout_s=0.05, prediction_horizon_s=0.05, max_spot_offset_m=1e-3)
    reasons = set()
    for trial in range(60):
        il = Interlock(cfg)
        history, n, last_fresh = np.zeros((HISTORY_FRAMES, 2)), 0, 0.0
        temp, drop = 40.0, float(rng.uniform(0.0, 0.7))  # some trials lose most frames
        for k in range(300):
            t = 0.01 * k
            fresh = bool(rng.random() > drop)
            temp += float(rng.normal(0.05, 0.4))
            reading = temp if fresh and rng.random() > 0.1 else None
            offset = float(abs(rng.normal(0.0, 3e-4)))
            code, value, n, last_fresh = interlock_check(cfg.enabled, cfg.max_temperature_c, cfg.frame_timeout_s,
                                                         cfg.prediction_horizon_s, cfg.max_spot_offset_m, history, n,
                                                         last_fresh, t, fresh, math.nan if reading is None else reading,
                                                         reading is not None, offset)
            event = il.check(t, fresh, reading, offset)
            np.testing.assert_array_equal(il.history, history)
            assert (il.history_n, il.last_fresh_s) == (n, last_fresh)
            if code:
                assert event is not None and (event.time_s, event.reason, event.value) == (t, REASONS[code - 1], value)
                reasons.add(event.reason)
                break
            assert event is None
    assert reasons == set(REASONS[:3])  # each of the law's own rules tripped at least once
