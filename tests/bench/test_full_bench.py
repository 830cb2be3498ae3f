"""The bench stepped by hand is the runner's trial; its edges reject what they must."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lasertwin.bench.config import BenchConfig, LaserConfig
from lasertwin.bench.full import Bench
from lasertwin.bench.fidelity import make_bench
from lasertwin.exceptions import ParameterError
from lasertwin.physics.faults import FaultConfig
from lasertwin.physics.robot import PandaTwin
from lasertwin.physics.safety import SafetyConfig
from lasertwin.loop.runner import run
from lasertwin.bench.signals import Command
from lasertwin.tasks.spot import Profile
from lasertwin.apps.trial import SpotTaskConfig, TrialConfig


@pytest.fixture(scope="module")
def robot() -> PandaTwin:
    return PandaTwin()


SHORT = Profile(ramp_s=0.6, hold_s=0.4)


def test_stepping_a_bench_by_hand_gives_the_runners_series(robot):
    cfg = TrialConfig(bench=BenchConfig(seed=5), task=SpotTaskConfig(SHORT))
    by_runner = run(make_bench(cfg.bench, robot), cfg.make_task(), cfg.make_controller())

    # the same loop, written out by hand against the public API
    bench = Bench(cfg.bench, robot)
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
    cfg = TrialConfig(bench=BenchConfig(seed=2), task=SpotTaskConfig(Profile(ramp_s=0.3, hold_s=0.2)))
    live = run(make_bench(cfg.bench, robot), cfg.make_task(), cfg.make_controller(), snapshot_period_s=0.1)
    light = run(make_bench(cfg.bench, robot), cfg.make_task(), cfg.make_controller(), snapshot_period_s=0.1,
                snapshot_frames=False)
    bench = Bench(cfg.bench, robot)
    bench.reset(Command(float(light.series["d_f_command_m"][0])))
    assert len(live.snapshots) == len(light.snapshots) == 5
    for a, b in zip(live.snapshots, light.snapshots):
        assert b.frame is None and a.time_s == b.time_s
        np.testing.assert_array_equal(a.surface_c, b.surface_c)
        later = bench.picture_frame(b.time_s, b.surface_c)
        np.testing.assert_array_equal(a.frame.image_c, later.image_c)


def test_a_surface_past_the_validity_limit_ends_the_trial_as_runaway(robot):
    # 60 degC as the limit, interlock off: the spot passes it within the first second
    cfg = TrialConfig(bench=BenchConfig(safety=SafetyConfig(enabled=False), validity_limit_c=60.0),
                      task=SpotTaskConfig(Profile(target_c=90.0, ramp_s=0.5, hold_s=1.0)))
    out = run(Bench(cfg.bench, robot), cfg.make_task(), cfg.make_controller())
    assert out.status == "runaway" and out.metrics["runaway"] == 1.0
    t_true = out.series["t_true_c"]
    assert t_true.size < int(round(1.5 / 0.01))  # ended early
    assert not t_true[-1] < 60.0 or not np.nanmax(t_true[:-1]) >= 60.0  # the last row is the first past it


def test_the_shutter_closes_on_a_trip_and_no_light_reaches_the_tissue_after(robot):
    cfg = TrialConfig(bench=BenchConfig(faults=FaultConfig(bad_command_start_s=0.3, bad_command_s=0.2, bad_command_m=2.0)),
                      task=SpotTaskConfig(Profile(ramp_s=0.5, hold_s=0.5)))
    out = run(make_bench(cfg.bench, robot), cfg.make_task(), cfg.make_controller())
    assert out.status == "interlock" and out.interlock["reason"] == "command outside workspace"
    t = np.arange(out.series["laser_on"].size) * 0.01
    off = t >= out.interlock["time_s"] - 1e-9
    assert np.all(out.series["laser_on"][off] == 0.0) and np.all(out.series["laser_on"][~off] == 1.0)
    assert np.all(out.series["i_delivered_w_per_m2"][off] == 0.0)
    assert out.interlock["value"] == 2.0  # the d_f that was asked for [m]
    # retracted to the far end of the reach
    assert out.series["d_f_command_m"][-1] == pytest.approx(robot.focus_range_m[1], abs=0)


def test_bench_edges_reject_bad_input_and_leave_state_as_it_was(robot):
    cfg = TrialConfig(task=SpotTaskConfig(SHORT))
    bench = Bench(cfg.bench, robot)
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
        from lasertwin.physics.optics import GaussianBeam

        BenchConfig(beam=GaussianBeam(power_w=40.0))


# ------------------------------------------------- edges found by mutation testing (docs/testing.md)
def test_bench_config_ranges_name_the_value_and_unit():
    from types import SimpleNamespace

    from lasertwin.physics.robot import RobotConfig

    cases = [
        (LaserConfig, dict(slew_w_per_s=0.0), r"^slew_w_per_s=0\.0 is invalid: allowed a rate > 0 \[W/s\] \(inf: no limit\)$"),
        (LaserConfig, dict(slew_w_per_s=True), r"^slew_w_per_s=True is invalid"),
        (BenchConfig, dict(seed=-1), r"^seed=-1 is invalid: allowed an integer >= 0$"),
        (BenchConfig, dict(seed=1.0), r"^seed=1\.0 is invalid: allowed an integer >= 0$"),
        (BenchConfig, dict(aim_xy_m=(0.0, math.nan)), r"^aim_xy_m=.* is invalid: allowed finite values \[m\]$"),
        (BenchConfig, dict(validity_limit_c=29.99), r"^validity_limit_c=29\.99 is invalid: allowed \[30, 1000\] \[degC\]$"),
        (BenchConfig, dict(validity_limit_c=1000.01), r"^validity_limit_c=1000\.01 is invalid"),
        (BenchConfig, dict(moving_beam=1), r"^moving_beam=1 is invalid: allowed True or False$"),
        (BenchConfig, dict(fidelity="medium"), r"^fidelity='medium' is invalid: allowed one of 'full', 'fast'$"),
    ]
    for cls, kwargs, message in cases:
        with pytest.raises(ParameterError, match=message):
            cls(**kwargs)
    ok = BenchConfig(seed=np.int64(3), aim_xy_m=[0.001, -0.002], validity_limit_c=30.0, moving_beam=True)
    assert ok.aim_xy_m == (0.001, -0.002) and type(ok.aim_xy_m[0]) is float
    assert BenchConfig(validity_limit_c=1000.0).validity_limit_c == 1000.0
    assert LaserConfig(slew_w_per_s=math.inf).slew_w_per_s == math.inf
    other = SimpleNamespace(config=RobotConfig(max_speed_m_per_s=0.2))
    with pytest.raises(ParameterError, match=r"^robot=.* is invalid: allowed a PandaTwin built for config\.robot$"):
        Bench(BenchConfig(), other)


def test_power_commands_slew_at_the_lasers_rate_and_timings_only_grow(robot):
    # a 40 W/s source (0.4 W per 10 ms tick) asked for 0 W for 2 ticks, then for 0.25 W above the
    # beam's power for 4: down 0.8 W, then up to the new power in 3 ticks, which it then holds
    from lasertwin.physics.optics import WATER_REFRACTIVE_INDEX, normal_reflectance

    cfg = TrialConfig(task=SpotTaskConfig(SHORT)).bench
    cfg = BenchConfig(**{**cfg.__dict__, "laser": LaserConfig(max_power_w=30.0, slew_w_per_s=40.0)})
    bench = Bench(cfg, robot)
    p0 = cfg.beam.power_w
    bench.reset(Command(0.25))
    into_tissue = 1.0 - normal_reflectance(WATER_REFRACTIVE_INDEX)  # the fibre is held vertical (test_invariants)
    expected, p = [], p0
    before = dict(bench.timings_s)
    for k in range(6):
        want = 0.0 if k < 2 else p0 + 0.25
        p = min(max(want, p - 0.4), p + 0.4)
        expected.append(p)
        bench.step(Command(0.25, power_w=want))
        assert bench.last_truth.delivered_power_w == pytest.approx(p * into_tissue, rel=1e-7)
        now = dict(bench.timings_s)
        assert all(now[part] >= before[part] >= 0.0 for part in ("camera", "robot", "optics", "solver"))
        before = now
    assert expected[1] == pytest.approx(p0 - 0.8) and expected[-1] == pytest.approx(p0 + 0.25)
    assert expected[-2] == pytest.approx(p0 + 0.25)  # reached, and held


def test_a_snapshot_is_the_pose_and_footprint_of_the_last_tick(robot):
    cfg = TrialConfig(task=SpotTaskConfig(SHORT)).bench
    bench = Bench(cfg, robot)
    bench.reset(Command(0.25))
    for _ in range(3):
        bench.step(Command(0.2))
    snap = bench.snapshot(with_frame=False)
    truth = bench.last_truth
    pos, rot = robot.fibre_tip_pose()
    assert snap.time_s == pytest.approx(0.03, abs=1e-12) and snap.frame is None
    np.testing.assert_array_equal(snap.tip_position_m, pos)
    np.testing.assert_array_equal(snap.tip_rotation, rot)
    np.testing.assert_array_equal(snap.qpos, truth.qpos)
    np.testing.assert_array_equal(snap.spot_centre_m, truth.spot_centre_m)
    assert snap.spot_radius_m == truth.spot_radius_m
    np.testing.assert_array_equal(snap.surface_c, bench.surface_temperature_c())
    # the depth section runs through the aim point: its top layer is the surface row there (two
    # evaluations of the same modal field), heated from above, so warmer than the block's bottom
    g = bench.solver.grid
    i = int(np.argmin(np.abs(g.x_centres_m - bench.aim_xy_m[0])))
    j = int(np.argmin(np.abs(g.y_centres_m - bench.aim_xy_m[1])))
    assert snap.section_c.shape[0] == snap.surface_c.shape[0] and snap.section_c.shape[1] > 1
    np.testing.assert_allclose(snap.section_c[:, 0], snap.surface_c[:, j], rtol=0, atol=1e-9)
    assert snap.section_c[i, 0] > snap.section_c[i, -1] + 0.1


def test_the_observed_d_f_is_the_mujoco_pose_lagging_the_reference_during_a_move(robot):
    from dataclasses import replace

    from lasertwin.bench.fast.arm import SERVO_LAG_S

    bench = Bench(BenchConfig(safety=replace(BenchConfig().safety, enabled=False)), robot=robot)
    bench.reset(Command(0.1))
    rows = []
    for _ in range(60):
        obs = bench.step(Command(0.4))
        rows.append((obs.d_f_m, bench.last_truth, robot.focus_reference_m))
    for obs_d, truth, _ in rows:
        assert obs_d == truth.d_f_actual_m
    cruise = rows[30:55]
    assert all(abs(t.d_f_command_m - t.d_f_actual_m) > 0.02 for _, t, _ in cruise)
    behind = np.median([ref - t.d_f_actual_m for _, t, ref in cruise])
    # the MuJoCo servos trail by about the lag the kinematic arm was identified with
    assert behind == pytest.approx(SERVO_LAG_S * 0.3, rel=0.3)


def test_the_full_bench_hands_the_arm_a_d_f_step_its_command_latency_later():
    """The MuJoCo arm's target moves 3 ticks after the command for a 30 ms command path, and the
    laser's noise scales the delivered power by its own stream's draws."""
    from lasertwin.physics.laser import LaserConfig, PowerNoise
    from lasertwin.physics.robot import RobotConfig

    cfg = BenchConfig(robot=RobotConfig(command_latency_s=0.03), laser=LaserConfig(power_noise_fraction=0.05),
                      safety=SafetyConfig(enabled=False))
    bench = Bench(cfg)
    bench.reset(Command(d_f_m=0.30))
    noise = PowerNoise(cfg.laser, bench.frame_period_s, np.random.default_rng([cfg.seed, 3]))
    targets, scales = [], []
    p0 = None
    for k in range(8):
        bench.step(Command(d_f_m=0.30 if k < 2 else 0.31))
        targets.append(bench.robot.focus_target_m)
        scales.append(noise.step())
        p0 = bench.last_truth.delivered_power_w / scales[-1] if p0 is None else p0
        assert bench.last_truth.delivered_power_w == pytest.approx(p0 * scales[-1], rel=1e-3)  # d_f barely moves
    assert targets.index(0.31) == 2 + 3

