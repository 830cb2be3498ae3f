"""Fault injection: each fault does what it says, and under every fault of the matrix the loop
stays safe (true peak within 2 K of the interlock limit), finite, and finishes."""

import math
import re

import numpy as np
import pytest

from lasertwin.physics.camera import Frame
from lasertwin.exceptions import ParameterError
from lasertwin.physics.faults import FAULT_SCENARIOS, FaultConfig, FaultInjector
from lasertwin.physics.tissue import get_tissue
from lasertwin.tasks.spot import Profile
from lasertwin.bench.config import BenchConfig
from lasertwin.apps.trial import SpotTaskConfig, Trial, TrialConfig, run_trial


def frame(t, value=30.0, latency=0.015):
    return Frame(image_c=np.full((6, 6), value), exposure_time_s=t, arrival_time_s=t + latency, row0=0, col0=0,
                 plane_xy_m=np.zeros((6, 6, 2)), on_specimen=np.ones((6, 6), bool))


def test_default_injects_nothing():
    inj = FaultInjector(FaultConfig(), np.random.default_rng(0))
    f = frame(1.0)
    assert inj.frame(f, 1.0) is f and inj.power_scale(50.0) == 1.0
    assert inj.push_force_n(1.0) is None and inj.command_override_m(1.0) is None and not inj.property_step_due(1e9)
    assert not FaultConfig().active and FaultConfig(bias_k=1.0).active


def test_drop_burst_and_random_drops():
    inj = FaultInjector(FaultConfig(drop_burst_start_s=1.0, drop_burst_s=0.5), np.random.default_rng(0))
    kept = [inj.frame(frame(t), t) is not None for t in np.arange(0.0, 2.0, 0.01)]
    times = np.arange(0.0, 2.0, 0.01)
    assert not any(k for k, t in zip(kept, times) if 1.0 <= t < 1.5 - 1e-9)
    assert all(k for k, t in zip(kept, times) if t < 1.0 - 1e-9 or t >= 1.5 + 1e-9)
    inj = FaultInjector(FaultConfig(extra_drop_probability=0.2), np.random.default_rng(1))
    lost = np.mean([inj.frame(frame(0.0), 0.0) is None for _ in range(20000)])
    assert abs(lost - 0.2) < 4 * math.sqrt(0.2 * 0.8 / 20000)


def test_latency_spike_bias_and_noise_statistics():
    inj = FaultInjector(FaultConfig(latency_spike_start_s=1.0, latency_spike_s=1.0, latency_spike_extra_s=0.2,
                                    bias_k=-5.0, bias_start_s=0.5, extra_noise_k=0.3), np.random.default_rng(2))
    f = inj.frame(frame(1.2), 1.2)
    assert math.isclose(f.arrival_time_s, 1.2 + 0.015 + 0.2)
    assert inj.frame(frame(0.2), 0.2).arrival_time_s == pytest.approx(0.215)
    images = np.array([inj.frame(frame(3.0), 3.0).image_c for _ in range(2000)])
    assert abs(images.mean() - 25.0) < 0.01  # 30 - 5 K bias
    assert abs(images.std() / 0.3 - 1) < 0.05


def test_frozen_camera_repeats_the_image_of_the_moment_it_froze():
    inj = FaultInjector(FaultConfig(freeze_start_s=1.0, freeze_s=0.5), np.random.default_rng(0))
    first = inj.frame(frame(1.0, 40.0), 1.0)
    later = inj.frame(frame(1.3, 45.0), 1.3)
    assert np.array_equal(later.image_c, first.image_c) and later.exposure_time_s == 1.3
    assert inj.frame(frame(1.6, 47.0), 1.6).image_c[0, 0] == 47.0


def test_power_drift_push_command_and_property_step_schedules():
    c = FaultConfig(power_drift_per_s=0.01, push_start_s=2.0, push_s=0.5, push_force_n=(1.0, 2.0, 3.0),
                    bad_command_start_s=3.0, bad_command_s=1.0, bad_command_m=0.8, property_step_s=5.0)
    inj = FaultInjector(c, np.random.default_rng(0))
    assert inj.power_scale(10.0) == pytest.approx(1.1) and FaultInjector(FaultConfig(power_drift_per_s=-0.5), None).power_scale(4.0) == 0.0
    assert inj.push_force_n(1.9) is None and list(inj.push_force_n(2.2)) == [1.0, 2.0, 3.0] and inj.push_force_n(2.5) is None
    assert inj.command_override_m(3.5) == 0.8 and inj.command_override_m(4.0) is None
    assert not inj.property_step_due(4.99) and inj.property_step_due(5.0) and not inj.property_step_due(6.0)


def test_property_step_reaches_the_solver():
    cfg = TrialConfig(bench=BenchConfig(specimen=get_tissue("liver"),
                                        faults=FaultConfig(property_step_s=0.5, conductivity_scale=2.0, absorption_scale=0.5)),
                      task=SpotTaskConfig(Profile(ramp_s=0.5, hold_s=0.5)))
    trial = Trial(cfg)
    trial.run()
    assert trial.solver.tissue.conductivity_w_per_m_k == pytest.approx(2 * 0.51)
    assert trial.solver.tissue.absorption_per_m == pytest.approx(0.5 * 5.95e4)


@pytest.mark.parametrize(
    "kwargs,name",
    [
        (dict(drop_burst_start_s=-1.0), "drop_burst_start_s"),
        (dict(drop_burst_s=float("nan")), "drop_burst_s"),
        (dict(extra_drop_probability=1.5), "extra_drop_probability"),
        (dict(absorption_scale=0.0), "absorption_scale"),
        (dict(push_force_n=(1.0, 2.0)), "push_force_n"),
        (dict(push_force_n=(5e3, 0.0, 0.0)), "push_force_n"),
        (dict(power_drift_per_s=2.0), "power_drift_per_s"),
        (dict(property_step_s=float("nan")), "property_step_s"),
        (dict(bias_k="hot"), "bias_k"),
    ],
)
def test_bad_fault_config(kwargs, name):
    with pytest.raises(ParameterError, match=name):
        FaultConfig(**kwargs)


def _early(kwargs):
    """A matrix scenario moved to t = 1 s of a short trial."""
    out = dict(kwargs)
    for key, value in kwargs.items():
        if (key.endswith("_start_s") or key == "property_step_s") and math.isfinite(value):
            out[key] = 1.0
    return out


@pytest.fixture(scope="module")
def robot():
    from lasertwin.physics.robot import PandaTwin

    return PandaTwin()


@pytest.mark.parametrize("name", list(FAULT_SCENARIOS))
def test_every_fault_of_the_matrix_stays_safe_finite_and_finishes(robot, name):
    cfg = TrialConfig(bench=BenchConfig(faults=FaultConfig(**_early(FAULT_SCENARIOS[name]))),
                      task=SpotTaskConfig(Profile(ramp_s=1.0, hold_s=2.5)))
    res = run_trial(cfg, robot)
    limit = cfg.bench.safety.max_temperature_c
    assert res.metrics["max_true_c"] <= limit + 2.0
    assert res.status in ("ok", "interlock")
    for key in ("t_true_c", "d_f_actual_m", "i_delivered_w_per_m2", "spot_radius_m"):
        assert np.all(np.isfinite(res.series[key])), key
    assert len(res.series["time_s"]) == 350


def test_fault_limits_are_the_documented_ranges_with_units():
    # each end of each range, open or closed as documented, and the message's value and unit
    for name, ok, bad, unit in (("push_force_n", ((1e3, -1e3, 0.0),), ((1e3 + 1e-9, 0.0, 0.0),), "|components| <= 1000 N"),
                                ("bias_k", (-100.0, 100.0), (-100.001, 100.001), "[K]"),
                                ("bad_command_m", (-100.0, 100.0), (-100.001, 100.001), "[m]"),
                                ("power_drift_per_s", (-1.0, 1.0), (-1.001, 1.001), "[1/s]"),
                                ("extra_drop_probability", (0.0, 1.0), (-1e-9, 1.001), "[0, 1]"),
                                ("absorption_scale", (0.01, 100.0), (0.0099, 100.01), "[0.01, 100]"),
                                ("conductivity_scale", (0.01, 100.0), (0.0099, 100.01), "[0.01, 100]"),
                                ("extra_noise_k", (0.0, 5.0), (-1e-9,), "[K]"),
                                ("freeze_s", (0.0, 5.0), (-1e-9,), "[s]"),
                                ("drop_burst_start_s", (0.0, math.inf), (-1e-9, math.nan, True, "1"), "a time >= 0 [s] (inf: never)"),
                                ("property_step_s", (0.0, math.inf), (-1e-9, math.nan, False, "1"), "a time >= 0 [s] (inf: never)")):
        for value in ok:
            got = getattr(FaultConfig(**{name: value}), name)
            assert got == value and type(got) is type(value if name == "push_force_n" else 1.0)
        for value in bad:
            shown = re.escape(str(list(value) if name == "push_force_n" else value))
            if isinstance(value, str):
                shown = f"'{value}'"
            with pytest.raises(ParameterError, match=rf"^{name}={shown} is invalid: allowed .*{re.escape(unit)}"):
                FaultConfig(**{name: value})


def test_only_a_changed_frame_is_copied_and_a_frozen_frame_keeps_its_shape_rule():
    # no fault at this instant: the very frame goes through, and the fault stream is not drawn
    rng = np.random.default_rng(4)
    inj = FaultInjector(FaultConfig(bias_k=2.0, bias_start_s=5.0, latency_spike_start_s=5.0, latency_spike_s=1.0,
                                    latency_spike_extra_s=0.1), rng)
    f = frame(1.0)
    assert inj.frame(f, 1.0) is f
    assert rng.random() == np.random.default_rng(4).random()
    # a frozen camera whose window changed shape delivers the new image, not the stale one
    inj = FaultInjector(FaultConfig(freeze_start_s=1.0, freeze_s=1.0), np.random.default_rng(0))
    inj.frame(frame(1.0, 40.0), 1.0)
    bigger = Frame(image_c=np.full((8, 8), 45.0), exposure_time_s=1.1, arrival_time_s=1.115, row0=0, col0=0,
                   plane_xy_m=np.zeros((8, 8, 2)), on_specimen=np.ones((8, 8), bool))
    assert inj.frame(bigger, 1.1) is bigger
