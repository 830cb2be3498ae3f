"""Configs to plain data and back: exact round trips through JSON, dotted overrides."""

import json

import numpy as np
import pytest

from lasertwin.physics.bioheat import Boundary, Face, Grid
from lasertwin.common.serial import from_dict, to_dict, with_overrides
from lasertwin.control.builtin import AdaptiveConfig
from lasertwin.exceptions import ParameterError
from lasertwin.physics.faults import FaultConfig
from lasertwin.apps.study import StudyConfig, plan_trials
from lasertwin.apps.trial import TrialConfig


def roundtrip(obj):
    return from_dict(type(obj), json.loads(json.dumps(to_dict(obj))))


def test_every_planned_trial_config_survives_json():
    for spec in plan_trials(StudyConfig(seed=4)):
        assert roundtrip(spec.config) == spec.config


def test_nested_configs_with_infinities_tuples_and_grids():
    cfg = TrialConfig(
        adaptive=AdaptiveConfig(gains=(1e-3, 2e-2, 3e-3)),
        faults=FaultConfig(push_start_s=2.0, push_s=0.1, push_force_n=(1.0, 2.0, 3.0)),
        boundary=Boundary(top=Face("convective", h_w_per_m2_k=50.0)),
        grid=Grid.graded(core_half_width_m=1e-3),
    )
    back = roundtrip(cfg)
    assert back.faults == cfg.faults and back.faults.drop_burst_start_s == float("inf")
    assert back.adaptive.gains == (1e-3, 2e-2, 3e-3) and back.boundary == cfg.boundary
    np.testing.assert_array_equal(back.grid.z_edges_m, cfg.grid.z_edges_m)


def test_overrides_change_only_what_they_name():
    cfg = with_overrides(TrialConfig(), {"beam.power_w": 1.5, "specimen.emissivity": 0.9, "adaptive.gains": [0, 0, 1e-3]})
    assert cfg.beam.power_w == 1.5 and cfg.specimen.emissivity == 0.9 and cfg.adaptive.gains == (0.0, 0.0, 1e-3)
    assert cfg.camera == TrialConfig().camera
    with pytest.raises(ParameterError, match="adaptive.gains"):
        with_overrides(TrialConfig(), {"adaptive.gains": [1.0, 2.0]})
    with pytest.raises(ParameterError, match="seed"):
        with_overrides(TrialConfig(), {"seed": 1.5})
