"""The ablation registry (lasertwin.bench.mechanisms): every entry names fields that exist, switches
its mechanism off (the defaults), and undoes a config that has it on."""

from __future__ import annotations

from lasertwin.bench.config import BenchConfig
from lasertwin.bench.mechanisms import MECHANISMS
from lasertwin.common.serial import with_overrides

ON = {
    "laser_noise": {"laser.power_noise_fraction": 0.03, "laser.power_wander_fraction": 0.03},
    "beam_m_squared": {"beam.m_squared": 1.5},
    "detector_lag": {"camera.detector_time_constant_s": 0.010},
    "command_delay": {"robot.command_latency_s": 0.020, "robot.command_jitter_s": 0.010},
}


def test_each_entry_is_the_default_and_switches_its_mechanism_off():
    assert set(MECHANISMS) == set(ON)
    default = BenchConfig()
    for name, off in MECHANISMS.items():
        assert with_overrides(default, off) == default, name  # off by default
        on = with_overrides(default, ON[name])
        assert on != default
        assert with_overrides(on, off) == default, name


def test_switching_one_off_leaves_the_others_on():
    all_on = with_overrides(BenchConfig(), {k: v for d in ON.values() for k, v in d.items()})
    lag_off = with_overrides(all_on, MECHANISMS["detector_lag"])
    assert lag_off.camera.detector_time_constant_s == 0.0
    assert lag_off.beam.m_squared == 1.5 and lag_off.robot.command_latency_s == 0.02
    assert lag_off.laser.power_noise_fraction == 0.03
