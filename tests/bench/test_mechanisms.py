"""The ablation registry (lasertwin.bench.mechanisms): every entry names fields that exist, switches
its mechanism off (the defaults), and undoes a config that has it on; the thermal mechanisms'
plain data, both levels' ledger with the exchange, and what the fluctuating air does to a hold."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from lasertwin.apps.trial import SpotTaskConfig, TrialConfig, run_trial
from lasertwin.bench.config import BenchConfig
from lasertwin.bench.fidelity import make_bench
from lasertwin.bench.mechanisms import MECHANISMS
from lasertwin.bench.signals import Command
from lasertwin.common.serial import from_dict, to_dict, with_overrides
from lasertwin.exceptions import ParameterError
from lasertwin.physics.air import AirConfig
from lasertwin.physics.camera import CameraConfig
from lasertwin.physics.evaporation import EvaporationConfig
from lasertwin.physics.tissue import get_tissue
from lasertwin.tasks.spot import Profile

ON = {
    "laser_noise": {"laser.power_noise_fraction": 0.03, "laser.power_wander_fraction": 0.03},
    "beam_m_squared": {"beam.m_squared": 1.5},
    "detector_lag": {"camera.detector_time_constant_s": 0.010},
    "command_delay": {"robot.command_latency_s": 0.020, "robot.command_jitter_s": 0.010},
    "evaporation": {"evaporation.enabled": True},
    "air_fluctuation": {"air.h_rms_w_per_m2_k": 2.0},
    "conductivity_temperature": {"specimen.conductivity_per_k": 0.0026},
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


ALL_ON = BenchConfig(specimen=get_tissue("liver").with_(conductivity_per_k=0.0026), evaporation=EvaporationConfig(enabled=True),
                     air=AirConfig(h_rms_w_per_m2_k=2.0))


def test_mechanisms_off_leave_the_plain_data_as_before_and_on_round_trip():
    d = to_dict(BenchConfig())
    assert "evaporation" not in d and "air" not in d
    assert "conductivity_per_k" not in d["specimen"] and "wet_fraction" not in d["specimen"]
    assert from_dict(BenchConfig, to_dict(ALL_ON)) == ALL_ON
    assert to_dict(ALL_ON)["evaporation"]["enabled"] is True


def test_bench_config_refuses_a_wrong_type():
    with pytest.raises(ParameterError, match="evaporation"):
        BenchConfig(evaporation=True)
    with pytest.raises(ParameterError, match="air"):
        BenchConfig(air=2.0)


@pytest.mark.parametrize("fidelity", ["full", "fast"])
def test_both_levels_report_the_exchange_in_the_ledger(fidelity):
    bench = make_bench(replace(ALL_ON, fidelity=fidelity))
    bench.reset(Command(d_f_m=0.2))
    for _ in range(20):
        bench.step(Command(d_f_m=0.2))
    e = bench.energy
    assert e.lost_j["evaporation"] > 0.0 and "air" in e.lost_j
    assert abs(e.residual_j) < 1e-9 * e.absorbed_j
    assert bench.air is not None and bench.air.value(0) != 0.0


def test_a_mean_zero_air_fluctuation_raises_the_holds_sd_not_its_mean():
    """Fast level, adaptive control, a noiseless camera (so the hold's own SD is 0.02 K): a
    draught of 10 W/(m^2 K) RMS (tau 1 s) raises the hold's SD about five-fold (0.02 -> 0.11 K)
    and moves its mean by 0.08 K, less than 0.3 % of the 29 K rise (the sample mean of dh over
    the 35 s hold is itself random, sigma sqrt(2 tau / T) = 2.4 W/(m^2 K))."""
    stats = []
    for rms in (0.0, 10.0):
        b = BenchConfig(fidelity="fast", seed=1, air=AirConfig(h_rms_w_per_m2_k=rms),
                        camera=CameraConfig(netd_k=0.0, quantisation_k=0.0))
        r = run_trial(TrialConfig(bench=b, task=SpotTaskConfig(Profile(ramp_s=5.0, hold_s=40.0))))
        hold = r.series["time_s"] > 10.0
        t = r.series["t_true_c"][hold]
        stats.append((float(t.mean()), float(t.std())))
    (mean_off, sd_off), (mean_on, sd_on) = stats
    assert sd_on > 3.0 * sd_off
    assert abs(mean_on - mean_off) < 0.2
    assert np.isfinite(mean_on)
