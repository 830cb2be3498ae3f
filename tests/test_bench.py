"""The bench stepped by hand is the runner's trial; its edges reject what they must."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lasertwin.bench import Bench, BenchConfig, LaserConfig
from lasertwin.fidelity import make_bench
from lasertwin.exceptions import ParameterError
from lasertwin.faults import FaultConfig
from lasertwin.robot import PandaTwin
from lasertwin.runner import run
from lasertwin.signals import Command
from lasertwin.tasks import Profile
from lasertwin.twin import TrialConfig


@pytest.fixture(scope="module")
def robot() -> PandaTwin:
    return PandaTwin()


SHORT = Profile(ramp_s=0.6, hold_s=0.4)


def test_stepping_a_bench_by_hand_gives_the_runners_series(robot):
    cfg = TrialConfig(profile=SHORT, seed=5)
    by_runner = run(make_bench(cfg.bench_config(), robot), cfg.make_task(), cfg.make_controller())

    # the same loop, written out by hand against the public API
    bench = Bench(cfg.bench_config(), robot)
    task, controller = cfg.make_task(), cfg.make_controller()
    n = int(round(SHORT.duration_s / bench.frame_period_s))
    series = {c: np.full(n, np.nan) for c in task.columns}
    obs = bench.reset(task.start(bench, controller))
    assert obs.time_s == 0.0 and obs.laser_on
    for k in range(n):
        command = task.act(k, obs, controller, series)
        obs = bench.step(command)
        truth = bench.last_truth
        series["t_true_c"][k] = truth.t_true_c
        series["d_f_actual_m"][k] = truth.d_f_actual_m
        assert truth.time_s == pytest.approx(k * bench.frame_period_s, abs=1e-12)
        assert obs.time_s == pytest.approx((k + 1) * bench.frame_period_s, abs=1e-12)
    for col in ("t_measured_c", "reference_measured_c", "laplacian_k_per_m2", "frame_age_s", "i_request_w_per_m2",
                "t_true_c", "d_f_actual_m"):
        np.testing.assert_array_equal(series[col], by_runner.series[col], err_msg=col)


def test_light_snapshots_render_the_frames_a_live_recorder_gets(robot):
    cfg = TrialConfig(profile=Profile(ramp_s=0.3, hold_s=0.2), seed=2)
    live = run(make_bench(cfg.bench_config(), robot), cfg.make_task(), cfg.make_controller(), snapshot_period_s=0.1)
    light = run(make_bench(cfg.bench_config(), robot), cfg.make_task(), cfg.make_controller(), snapshot_period_s=0.1,
                snapshot_frames=False)
    bench = Bench(cfg.bench_config(), robot)
    bench.reset(Command(float(light.series["d_f_command_m"][0])))
    assert len(live.snapshots) == len(light.snapshots) == 5
    for a, b in zip(live.snapshots, light.snapshots):
        assert b.frame is None and a.time_s == b.time_s
        np.testing.assert_array_equal(a.surface_c, b.surface_c)
        later = bench.picture_frame(b.time_s, b.surface_c)
        np.testing.assert_array_equal(a.frame.image_c, later.image_c)


def test_a_surface_past_the_validity_limit_ends_the_trial_as_runaway(robot):
    # 60 degC as the limit, interlock off: the spot passes it within the first second
    cfg = TrialConfig(profile=Profile(target_c=90.0, ramp_s=0.5, hold_s=1.0), safety=TrialConfig().safety.__class__(enabled=False))
    bench_cfg = BenchConfig(**{**cfg.bench_config().__dict__, "validity_limit_c": 60.0})
    out = run(Bench(bench_cfg, robot), cfg.make_task(), cfg.make_controller())
    assert out.status == "runaway" and out.metrics["runaway"] == 1.0
    t_true = out.series["t_true_c"]
    assert t_true.size < int(round(1.5 / 0.01))  # ended early
    assert not t_true[-1] < 60.0 or not np.nanmax(t_true[:-1]) >= 60.0  # the last row is the first past it


def test_the_shutter_closes_on_a_trip_and_no_light_reaches_the_tissue_after(robot):
    cfg = TrialConfig(profile=Profile(ramp_s=0.5, hold_s=0.5),
                      faults=FaultConfig(bad_command_start_s=0.3, bad_command_s=0.2, bad_command_m=2.0))
    out = run(make_bench(cfg.bench_config(), robot), cfg.make_task(), cfg.make_controller())
    assert out.status == "interlock" and out.interlock["reason"] == "command outside workspace"
    t = np.arange(out.series["laser_on"].size) * 0.01
    off = t >= out.interlock["time_s"] - 1e-9
    assert np.all(out.series["laser_on"][off] == 0.0) and np.all(out.series["laser_on"][~off] == 1.0)
    assert np.all(out.series["i_delivered_w_per_m2"][off] == 0.0)
    # retracted to the far end of the reach
    assert out.series["d_f_command_m"][-1] == pytest.approx(robot.focus_range_m[1], abs=0)


def test_bench_edges_reject_bad_input_and_leave_state_as_it_was(robot):
    cfg = TrialConfig(profile=SHORT)
    bench = Bench(cfg.bench_config(), robot)
    with pytest.raises(ParameterError, match="not reset"):
        bench.step(Command(0.3))
    obs = bench.reset(Command(0.3))
    with pytest.raises(ParameterError, match="command"):
        bench.step(0.3)
    assert bench.time_s == obs.time_s == 0.0
    for bad in (math.nan, math.inf, "0.3", None):
        with pytest.raises(ParameterError, match="d_f_m"):
            Command(bad)
    with pytest.raises(ParameterError, match="power_w"):
        Command(0.3, power_w=-1.0)
    with pytest.raises(ParameterError, match="fidelity"):
        BenchConfig(fidelity="medium")
    with pytest.raises(ParameterError, match="max_power_w"):
        LaserConfig(max_power_w=0.0)
    with pytest.raises(ParameterError, match="beam.power_w"):
        from lasertwin.optics import GaussianBeam

        BenchConfig(beam=GaussianBeam(power_w=40.0))
