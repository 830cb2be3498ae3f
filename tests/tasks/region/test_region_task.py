"""The region task on the shared bench: the planner's power reaches the tissue through the bench,
and an over-temperature fault trips the interlock and closes the shutter, as in the spot task."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from lasertwin.physics.faults import FaultConfig
from lasertwin.physics.optics import normal_reflectance
from lasertwin.control.region.planner import PlannerConfig
from lasertwin.tasks.region.geometry import Region
from lasertwin.apps.region.trial import REGION_BENCH, RegionConfig, RegionControllerConfig, RegionTaskConfig, RegionTrial, region_grid
from lasertwin.physics.tissue import get_tissue
from lasertwin.tasks.spot import Profile

REGION = Region.disc((0.0, 0.0), 2.5e-3)
# the default layout scaled to the smaller disc: one circle at 1.4 R under a spot of 2 R
PLANNER = PlannerConfig(ring_s=(1.4,), spot_radii_m=(5.0e-3,), interval_s=0.5, horizon_s=2.0,
                        outside_edges_m=(0.0, 1e-3, 2e-3, 3e-3), n_inside_bands=3, ripple_cycles=0.0)


def _config(**bench) -> RegionConfig:  # noqa: ANN003
    return RegionConfig(bench=replace(REGION_BENCH, specimen=get_tissue("gelatin"), grid=region_grid(REGION, 2e-3, cell_m=5e-4),
                                      **bench),
                        task=RegionTaskConfig(region=REGION, profile=Profile(target_c=40.0, ramp_s=1.0, hold_s=1.0),
                                              snapshot_period_s=0.0),
                        controller=RegionControllerConfig(planner=PLANNER))


@pytest.fixture(scope="module")
def tripped():
    # a +40 K calibration bias from 0.5 s makes the camera read ~60-80 degC at the region's centre
    cfg = _config(faults=FaultConfig(bias_k=40.0, bias_start_s=0.5))
    trial = RegionTrial(cfg)
    return trial, trial.run()


def test_over_temperature_fault_trips_the_interlock_and_closes_the_shutter(tripped) -> None:
    trial, res = tripped
    assert res.status == "interlock"
    assert res.interlock["reason"] == "over temperature"
    t_trip = res.interlock["time_s"]
    # the first biased frame (exposed at 0.50 s) reaches the loop one frame age later
    age = math.ceil(trial.config.bench.camera.latency_s / 0.01 - 1e-9) * 0.01
    assert t_trip == pytest.approx(0.5 + age, abs=1e-9)
    s = res.series
    after = s["time_s"] > t_trip + 0.01 + 1e-9
    assert after.any()
    assert np.all(s["laser_on"][after] == 0)
    assert np.all(s["delivered_power_w"][after] == 0.0)
    # dark after the trip: the absorbed energy stops growing, the ledger still closes
    led = res.energy
    assert abs(led.residual_j) < 1e-6 * led.absorbed_j
    # and the fibre is retracted to the far end of the range
    assert s["d_f_command_m"][-1] == pytest.approx(trial.robot.focus_range_m[1])


def test_planned_power_reaches_the_tissue_within_the_laser_limits(tripped) -> None:
    trial, res = tripped
    s = res.series
    on = (s["laser_on"] == 1) & np.isfinite(s["power_command_w"])
    # before the trip the laser's output slews from the beam's power toward each command at
    # the configured rate, and the tissue gets it times the Fresnel transmission (normal beam)
    cmd = s["power_command_w"][on]
    got = s["delivered_power_w"][on]
    t = 1.0 - normal_reflectance()
    step = trial.config.bench.laser.slew_w_per_s * 0.01
    p = trial.config.bench.beam.power_w
    expected = []
    for c in cmd:
        p = min(max(min(c, trial.config.bench.laser.max_power_w), p - step), p + step)
        expected.append(p)
    np.testing.assert_allclose(got, np.array(expected) * t, rtol=1e-9, atol=1e-12)
    assert np.all(got <= trial.config.bench.laser.max_power_w * t + 1e-9)
    assert res.metrics["replans"] >= 1
