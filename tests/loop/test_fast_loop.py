"""The compiled fast loop (lasertwin.loop.compiled.ticks) against the Python loop of the same fast bench:
the same series to the bit, the same end state, and a clear refusal of what it cannot run."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from lasertwin.bench.config import BenchConfig
from lasertwin.physics.camera import CameraConfig
from lasertwin.physics.laser import LaserConfig
from lasertwin.physics.optics import GaussianBeam
from lasertwin.physics.robot import RobotConfig
from lasertwin.exceptions import ParameterError
from lasertwin.physics.faults import FaultConfig
from lasertwin.bench.fidelity import make_bench
from lasertwin.loop.compiled.run import support
from lasertwin.loop.runner import run
from lasertwin.physics.safety import SafetyConfig
from lasertwin.bench.signals import Command
from lasertwin.tasks.spot import Profile
from lasertwin.physics.tissue import get_tissue
from lasertwin.apps.trial import SpotTaskConfig, Trial, TrialConfig

SHORT = Profile(ramp_s=2.0, hold_s=2.0)


def _both(config: TrialConfig, bench_config: BenchConfig | None = None):
    """(Python-loop trial, compiled trial, their RunResults) of one config."""
    out = []
    for compiled in (False, True):
        trial = Trial(config)
        if bench_config is not None:
            trial.bench = make_bench(bench_config)
        out.append((trial, run(trial.bench, trial.task, trial.controller, compiled=compiled)))
    return out


def _assert_same(a, b):
    (ta, ra), (tb, rb) = a, b
    assert ra.series.keys() == rb.series.keys()
    for name in ra.series:
        np.testing.assert_array_equal(ra.series[name], rb.series[name], err_msg=name, strict=True)
    assert ra.status == rb.status
    assert ra.interlock == rb.interlock
    assert ra.metrics.keys() == rb.metrics.keys()
    for key in ra.metrics:
        assert ra.metrics[key] == rb.metrics[key] or (math.isnan(ra.metrics[key]) and math.isnan(rb.metrics[key])), key
    ea, eb = ra.energy, rb.energy
    assert ea.absorbed_j == eb.absorbed_j and ea.stored_j == eb.stored_j and ea.lost_j == eb.lost_j
    # the end state the compiled loop hands back
    assert ta.controller.state() == tb.controller.state()
    assert ta.bench.robot.focus_distance_m() == tb.bench.robot.focus_distance_m()
    assert ta.bench.time_s == tb.bench.time_s
    np.testing.assert_array_equal(ta.bench.surface_temperature_c(), tb.bench.surface_temperature_c())
    assert "compiled" in rb.timings_s and "compiled" not in ra.timings_s


@pytest.mark.parametrize("controller", ["adaptive", "pi", "fixed"])
def test_compiled_loop_is_bit_identical_for_each_built_in_controller(controller):
    _assert_same(*_both(TrialConfig(bench=BenchConfig(fidelity="fast", seed=3),
                                    task=SpotTaskConfig(SHORT),
                                    controller=controller)))


def test_compiled_loop_is_bit_identical_on_liver_with_power_drift_and_frequent_drops():
    cfg = TrialConfig(bench=BenchConfig(fidelity="fast", specimen=get_tissue("liver"), seed=11,
                                        camera=CameraConfig(drop_probability=0.2), faults=FaultConfig(power_drift_per_s=0.05)),
                      task=SpotTaskConfig(SHORT))
    _assert_same(*_both(cfg))


def test_compiled_loop_is_bit_identical_with_the_thermal_mechanisms_on():
    """kappa(T), the evaporative sink and the fluctuating air all on: the compiled loop takes the
    run, and gives the Python loop's numbers (and ledger, with its two new terms) to the bit."""
    from lasertwin.physics.air import AirConfig
    from lasertwin.physics.evaporation import EvaporationConfig

    bench = BenchConfig(fidelity="fast", seed=5, specimen=get_tissue("liver").with_(conductivity_per_k=0.0026),
                        evaporation=EvaporationConfig(enabled=True), air=AirConfig(h_rms_w_per_m2_k=2.0))
    cfg = TrialConfig(bench=bench, task=SpotTaskConfig(SHORT))
    a, b = _both(cfg)  # compiled=True raises when the compiled loop cannot take the run
    _assert_same(a, b)
    assert b[1].energy.lost_j["evaporation"] > 0.0 and "air" in b[1].energy.lost_j


def test_compiled_loop_without_noise_or_latency_is_bit_identical():
    # no noise: the interlock's stale check is off; no latency: a frame arrives on its own tick
    cfg = TrialConfig(bench=BenchConfig(fidelity="fast", camera=CameraConfig(netd_k=0.0, latency_s=0.0, quantisation_k=0.0)),
                      task=SpotTaskConfig(SHORT))
    _assert_same(*_both(cfg))


def test_compiled_loop_trips_the_interlock_at_the_same_tick_for_the_same_reason():
    # 30 degC: the ramp passes it within the first seconds -> over temperature
    cfg = TrialConfig(bench=BenchConfig(fidelity="fast", safety=SafetyConfig(max_temperature_c=30.0)),
                      task=SpotTaskConfig(SHORT))
    a, b = _both(cfg)
    _assert_same(a, b)
    assert b[1].status == "interlock" and b[1].interlock["reason"] == "over temperature"
    assert b[0].bench.interlock.tripped and not b[0].bench.laser_on
    # after the trip the fibre is retracted to the far end of the range, laser off
    s = b[1].series
    off = s["laser_on"] == 0.0
    assert off.any() and np.all(s["i_delivered_w_per_m2"][off] == 0.0)
    assert s["d_f_command_m"][-1] == b[0].bench.robot.focus_range_m[1]


def test_compiled_loop_trips_on_a_silent_camera():
    # (almost) every frame dropped: no fresh frame for 0.1 s -> the interlock's timeout
    cfg = TrialConfig(bench=BenchConfig(fidelity="fast", camera=CameraConfig(drop_probability=0.999999)),
                      task=SpotTaskConfig(SHORT))
    a, b = _both(cfg)
    _assert_same(a, b)
    assert b[1].interlock["reason"] == "no fresh frame"
    assert b[1].interlock["time_s"] == pytest.approx(0.11, abs=1e-9)  # first tick past 0.1 s


def test_compiled_loop_ends_a_runaway_at_the_same_tick():
    cfg = TrialConfig(bench=BenchConfig(fidelity="fast"), task=SpotTaskConfig(SHORT))
    a, b = _both(cfg, replace(cfg.bench, validity_limit_c=35.0))
    _assert_same(a, b)
    assert b[1].status == "runaway"
    t_true = b[1].series["t_true_c"]
    assert t_true.size < 400  # ended before the profile's 4 s
    assert np.all(t_true[:-1] < 35.0)  # and not before the limit was passed (centre or hottest ring)


def test_progress_is_reported_every_simulated_second_as_by_the_python_loop():
    seen = {False: [], True: []}
    for compiled in (False, True):
        trial = Trial(TrialConfig(bench=BenchConfig(fidelity="fast"), task=SpotTaskConfig(SHORT)))
        run(trial.bench, trial.task, trial.controller, compiled=compiled, progress=seen[compiled].append)
    assert seen[True] == seen[False] == [k / 4.0 for k in range(4)]


def test_runner_refuses_compiled_for_what_it_cannot_run():
    trial = Trial(TrialConfig(bench=BenchConfig(fidelity="fast"), task=SpotTaskConfig(SHORT)))
    faulty = Trial(TrialConfig(bench=BenchConfig(fidelity="fast", faults=FaultConfig(extra_noise_k=0.1)),
                               task=SpotTaskConfig(SHORT)))
    with pytest.raises(ParameterError, match="faults other than power drift"):
        run(faulty.bench, faulty.task, faulty.controller, compiled=True)
    with pytest.raises(ParameterError, match="compiled"):
        run(trial.bench, trial.task, trial.controller, compiled="yes")
    # the default (None) falls back to the Python loop with the same reasons
    result = run(faulty.bench, faulty.task, faulty.controller)
    assert "compiled" not in result.timings_s and result.status == "ok"


def test_a_plug_in_controller_runs_on_the_python_loop():
    class Shadow:  # not a built-in type: its law is unknown to the compiled loop
        def __init__(self, inner):
            self.inner = inner

        def reset(self):
            self.inner.reset()

        def update(self, measurement, limits):
            return self.inner.update(measurement, limits)

        def state(self):
            return self.inner.state()

    trial = Trial(TrialConfig(bench=BenchConfig(fidelity="fast"), task=SpotTaskConfig(SHORT)))
    reference = run(trial.bench, trial.task, trial.controller, compiled=True)
    trial = Trial(TrialConfig(bench=BenchConfig(fidelity="fast"), task=SpotTaskConfig(SHORT)))
    assert "reset" in support(trial.bench, trial.task, trial.controller)  # not reset yet
    trial.bench.reset(Command(0.3))
    why = support(trial.bench, trial.task, Shadow(trial.controller))
    assert "Shadow" in why
    trial = Trial(TrialConfig(bench=BenchConfig(fidelity="fast"), task=SpotTaskConfig(SHORT)))
    shadowed = run(trial.bench, trial.task, Shadow(trial.controller))
    assert "compiled" not in shadowed.timings_s
    np.testing.assert_array_equal(shadowed.series["t_measured_c"], reference.series["t_measured_c"])


def test_an_interlock_on_the_hottest_pixel_runs_on_the_python_loop_and_changes_no_control():
    from lasertwin.physics.safety import SafetyConfig

    hottest = BenchConfig(fidelity="fast", safety=SafetyConfig(watch="hottest"))
    trial = Trial(TrialConfig(bench=hottest, task=SpotTaskConfig(SHORT)))
    trial.bench.reset(Command(0.3))
    assert "hottest" in support(trial.bench, trial.task, trial.controller)
    trial = Trial(TrialConfig(bench=hottest, task=SpotTaskConfig(SHORT)))
    watched = run(trial.bench, trial.task, trial.controller)
    spot = Trial(TrialConfig(bench=BenchConfig(fidelity="fast"), task=SpotTaskConfig(SHORT)))
    reference = run(spot.bench, spot.task, spot.controller, compiled=True)
    assert "compiled" not in watched.timings_s and watched.interlock is None
    for name in ("t_measured_c", "t_true_c", "d_f_actual_m"):  # the interlock reads, it never steers
        np.testing.assert_array_equal(watched.series[name], reference.series[name])


def test_after_a_compiled_run_the_bench_needs_a_reset_and_snapshots_still_work():
    a, b = _both(TrialConfig(bench=BenchConfig(fidelity="fast"), task=SpotTaskConfig(SHORT)))
    bench = b[0].bench
    with pytest.raises(ParameterError, match="reset"):
        bench.step(Command(0.3))
    sa, sb = a[0].bench.snapshot(with_frame=False), bench.snapshot(with_frame=False)
    np.testing.assert_array_equal(sa.surface_c, sb.surface_c)
    np.testing.assert_array_equal(sa.section_c, sb.section_c)
    np.testing.assert_array_equal(sa.tip_position_m, sb.tip_position_m)
    assert sa.spot_radius_m == sb.spot_radius_m and sa.time_s == sb.time_s
    for name in bench.last_truth.__dataclass_fields__:  # the last tick's truth, every field (arrays by value)
        mine, python = getattr(bench.last_truth, name), getattr(a[0].bench.last_truth, name)
        assert np.array_equal(mine, python, equal_nan=True), name
    # and a reset makes it steppable again, from scratch
    bench.reset(Command(0.3))
    bench.step(Command(0.3))
    assert bench.time_s == pytest.approx(0.01)


def test_snapshots_and_live_series_match_the_python_loop():
    taken = {False: [], True: []}
    streamed = {False: [], True: []}
    for compiled in (False, True):
        trial = Trial(TrialConfig(bench=BenchConfig(fidelity="fast", seed=5), task=SpotTaskConfig(SHORT)))
        result = run(trial.bench, trial.task, trial.controller, compiled=compiled, snapshot_period_s=0.7,
                     on_snapshot=taken[compiled].append, keep_snapshots=True,
                     on_series=lambda series, k, c=compiled: streamed[c].append((k, series["t_measured_c"][:k].copy())))
        assert ("compiled" in result.timings_s) == compiled
        assert [sn.time_s for sn in result.snapshots] == [sn.time_s for sn in taken[compiled]]
    # 4 s at 0.7 s (70 ticks): snapshots before ticks 0, 70, ..., 350
    assert [round(sn.time_s, 9) for sn in taken[True]] == [round(0.7 * j, 9) for j in range(6)]
    for a, b in zip(taken[False], taken[True], strict=True):
        assert a.time_s == b.time_s and a.spot_radius_m == b.spot_radius_m
        np.testing.assert_array_equal(a.surface_c, b.surface_c)
        np.testing.assert_array_equal(a.section_c, b.section_c)
        np.testing.assert_array_equal(a.tip_position_m, b.tip_position_m)
        np.testing.assert_array_equal(a.frame.image_c, b.frame.image_c)
    assert [k for k, _ in streamed[True]] == [k for k, _ in streamed[False]] == [70 * j for j in range(6)]
    for (_, a), (_, b) in zip(streamed[False], streamed[True]):
        np.testing.assert_array_equal(a, b)


# -- the signal path's mechanisms (laser noise, M^2, the detector's lag, the command path's delay) --

SIGNAL_MECHANISMS = {
    "laser_noise": dict(laser=LaserConfig(power_noise_fraction=0.05, power_noise_time_s=0.2, power_wander_fraction=0.03,
                                          power_wander_time_s=5.0)),
    "m_squared": dict(beam=GaussianBeam(m_squared=1.5)),
    "detector_lag": dict(camera=CameraConfig(detector_time_constant_s=0.010, drop_probability=0.1)),
    "command_delay": dict(robot=RobotConfig(command_latency_s=0.02, command_jitter_s=0.015)),
}


@pytest.mark.parametrize("name", sorted(SIGNAL_MECHANISMS))
def test_a_mechanism_on_runs_compiled_and_bit_identical(name):
    bench = BenchConfig(fidelity="fast", seed=5, **SIGNAL_MECHANISMS[name])
    cfg = TrialConfig(bench=bench, task=SpotTaskConfig(SHORT))
    _assert_same(*_both(cfg))  # which requires the second run to have gone through the compiled loop


def test_all_mechanisms_together_on_bone_are_bit_identical():
    kwargs = {k: v for m in SIGNAL_MECHANISMS.values() for k, v in m.items()}
    cfg = TrialConfig(bench=BenchConfig(fidelity="fast", seed=9, specimen=get_tissue("bone"), **kwargs),
                      task=SpotTaskConfig(SHORT))
    _assert_same(*_both(cfg))


def test_the_mechanisms_change_the_run():
    """Each mechanism on moves the measured series (it is wired in, not ignored)."""
    base = _both(TrialConfig(bench=BenchConfig(fidelity="fast", seed=5), task=SpotTaskConfig(SHORT)))[1][1]
    for name, kwargs in SIGNAL_MECHANISMS.items():
        on = _both(TrialConfig(bench=BenchConfig(fidelity="fast", seed=5, **kwargs), task=SpotTaskConfig(SHORT)))[1][1]
        assert not np.array_equal(on.series["t_true_c"], base.series["t_true_c"]), name
