"""Configs to plain data and back: exact round trips through JSON, dotted overrides, and the
old flat layouts of TrialConfig and RegionConfig (their LEGACY_PATHS)."""

import dataclasses
import json

import numpy as np
import pytest

from lasertwin.physics.bioheat import Boundary, Face, Grid
from lasertwin.bench.config import BenchConfig
from lasertwin.common.serial import (canonical_path, dataclass_of, from_dict, legacy_paths, to_dict, type_hints,
                                     upgrade_layout, with_overrides)
from lasertwin.control.builtin import AdaptiveConfig
from lasertwin.control.config import ControllerConfig
from lasertwin.exceptions import ParameterError
from lasertwin.physics.faults import FaultConfig
from lasertwin.apps.region.trial import RegionConfig
from lasertwin.apps.study import StudyConfig, plan_trials
from lasertwin.apps.trial import LEGACY_PATHS, SpotTaskConfig, TrialConfig
from lasertwin.tasks.spot import Profile


def roundtrip(obj):
    return from_dict(type(obj), json.loads(json.dumps(to_dict(obj))))


def test_every_planned_trial_config_survives_json():
    for spec in plan_trials(StudyConfig(seed=4)):
        assert roundtrip(spec.config) == spec.config


def test_nested_configs_with_infinities_tuples_and_grids():
    cfg = TrialConfig(
        bench=BenchConfig(faults=FaultConfig(push_start_s=2.0, push_s=0.1, push_force_n=(1.0, 2.0, 3.0)),
                          boundary=Boundary(top=Face("convective", h_w_per_m2_k=50.0)),
                          grid=Grid.graded(core_half_width_m=1e-3)),
        controller=ControllerConfig(adaptive=AdaptiveConfig(gains=(1e-3, 2e-2, 3e-3))),
    )
    back = roundtrip(cfg)
    assert back.bench.faults == cfg.bench.faults and back.bench.faults.drop_burst_start_s == float("inf")
    assert back.controller.adaptive.gains == (1e-3, 2e-2, 3e-3) and back.bench.boundary == cfg.bench.boundary
    np.testing.assert_array_equal(back.bench.grid.z_edges_m, cfg.bench.grid.z_edges_m)


def test_overrides_change_only_what_they_name():
    cfg = with_overrides(TrialConfig(), {"bench.beam.power_w": 1.5, "bench.specimen.emissivity": 0.9,
                                         "controller.adaptive.gains": [0, 0, 1e-3]})
    assert cfg.bench.beam.power_w == 1.5 and cfg.bench.specimen.emissivity == 0.9
    assert cfg.controller.adaptive.gains == (0.0, 0.0, 1e-3)
    assert cfg.bench.camera == TrialConfig().bench.camera
    with pytest.raises(ParameterError):
        with_overrides(TrialConfig(), {"controller.adaptive.gains": [1.0, 2.0]})
    with pytest.raises(ParameterError):
        with_overrides(TrialConfig(), {"bench.seed": 1.5})


# ------------------------------------------------------------------------------- old layouts
def _leaf_paths(cls, prefix=""):
    """Every dotted path into ``cls`` (sections and leaves)."""
    out = []
    for f in dataclasses.fields(cls):
        path = prefix + f.name
        out.append(path)
        sub = dataclass_of(type_hints(cls)[f.name])
        if sub is not None:
            out += _leaf_paths(sub, path + ".")
    return out


def _resolves(cls, path):
    """True if dotted ``path`` names a field of ``cls`` today."""
    for part in path.split("."):
        if cls is None or part not in {f.name for f in dataclasses.fields(cls)}:
            return False
        cls = dataclass_of(type_hints(cls)[part])
    return True


@pytest.mark.parametrize("cls", [TrialConfig, RegionConfig])
def test_every_old_path_maps_to_a_field_that_exists(cls):
    table = legacy_paths(cls)
    assert table and len(set(table.values())) == len(table)
    names = {f.name for f in dataclasses.fields(cls)}
    for old, new in table.items():
        assert _resolves(cls, new), f"{cls.__name__}: {old} -> {new} names no field"
        assert canonical_path(cls, old) == new
        # an old name that is a field today was a plain value then, and names a section now
        if old in names:
            assert dataclass_of(type_hints(cls)[old]) is not None
    # today's paths are never rewritten
    for path in _leaf_paths(cls):
        assert canonical_path(cls, path, plain=dataclass_of(_hint(cls, path)) is None) == path


def _hint(cls, path):
    *head, last = path.split(".")
    for part in head:
        cls = dataclass_of(type_hints(cls)[part])
    return type_hints(cls)[last]


def test_the_old_trial_fields_are_all_mapped():
    # the flat TrialConfig's fields, as its metadata recorded them (tests/golden/legacy_study)
    from pathlib import Path

    meta = json.loads((Path(__file__).resolve().parents[1] / "golden" / "legacy_study" / "trials" / "liver_0.json")
                      .read_text())
    assert set(meta["config"]) == set(LEGACY_PATHS)


def test_old_paths_below_an_old_name_map_below_its_new_place():
    assert canonical_path(TrialConfig, "beam.power_w") == "bench.beam.power_w"
    assert canonical_path(TrialConfig, "boundary.top.h_w_per_m2_k") == "bench.boundary.top.h_w_per_m2_k"
    assert canonical_path(TrialConfig, "adaptive.gains") == "controller.adaptive.gains"
    assert canonical_path(TrialConfig, "controller") == "controller.spec"
    assert canonical_path(TrialConfig, "controller.pi.kp_w_per_m2_k") == "controller.pi.kp_w_per_m2_k"
    assert canonical_path(TrialConfig, "controller", plain=False) == "controller"
    assert canonical_path(StudyConfig, "template.profile.ramp_s") == "template.task.profile.ramp_s"
    assert canonical_path(RegionConfig, "control.law") == "controller.ring.law"
    assert canonical_path(RegionConfig, "margin_m") == "task.margin_m"


def test_old_and_new_overrides_give_the_same_config():
    old = {"beam.power_w": 1.2, "specimen.emissivity": 0.9, "adaptive.gains": [1e-3, 1e-2, 1e-3],
           "camera.netd_k": 0.05, "profile.ramp_s": 4.0, "controller": "pi", "pi.kp_w_per_m2_k": 900.0,
           "fixed_intensity_w_per_m2": 1e4, "seed": 3, "fidelity": "fast", "boundary.top.h_w_per_m2_k": 80.0,
           "faults.bias_k": 0.5, "robot.max_speed_m_per_s": 0.2, "safety.max_temperature_c": 70.0,
           "controller_params": [["ki_w_per_m2_k_s", 7000.0]]}
    new = {canonical_path(TrialConfig, k): v for k, v in old.items()}
    assert new["bench.beam.power_w"] == 1.2 and new["controller.spec"] == "pi"
    a, b = with_overrides(TrialConfig(), old), with_overrides(TrialConfig(), new)
    assert a == b and a.bench.boundary.top.h_w_per_m2_k == 80.0 and a.controller.params == (("ki_w_per_m2_k_s", 7000.0),)
    assert a.bench.fidelity == "fast" and a.task.profile.ramp_s == 4.0 and a.controller.spec == "pi"


def _flat(cfg: TrialConfig) -> dict:
    """``cfg`` as the old, flat TrialConfig's to_dict wrote it."""
    d = to_dict(cfg)
    out = {}
    for old, new in LEGACY_PATHS.items():
        node = d
        for part in new.split("."):
            node = node[part]
        out[old] = node
    return out


def test_an_old_metadata_dict_loads_to_the_same_config_as_the_new_one():
    for spec in plan_trials(StudyConfig(tissues=("bone",), trials=2, seed=2, controller="pi")):
        cfg = spec.config
        old = json.loads(json.dumps(_flat(cfg)))
        assert "specimen" in old and "bench" not in old
        assert from_dict(TrialConfig, old) == cfg == from_dict(TrialConfig, json.loads(json.dumps(to_dict(cfg))))
    # an old template inside a study loads too
    study = StudyConfig(template=TrialConfig(task=SpotTaskConfig(Profile(ramp_s=3.0))))
    data = to_dict(study)
    data["template"] = _flat(study.template)
    assert from_dict(StudyConfig, json.loads(json.dumps(data))) == study


def test_an_old_region_table_loads_to_the_same_config():
    cfg = with_overrides(RegionConfig(), {"task.margin_m": 1e-3, "controller.method": "ring", "controller.ring.law": "pi",
                                          "bench.seed": 7})
    old = {"margin_m": 1e-3, "method": "ring", "control": {"law": "pi"}, "seed": 7}
    assert from_dict(RegionConfig, old) == cfg
    assert with_overrides(RegionConfig(), {"margin_m": 1e-3, "method": "ring", "control.law": "pi", "seed": 7}) == cfg


def test_unknown_and_doubled_paths_raise_naming_them():
    with pytest.raises(ParameterError, match="beam.colour"):
        with_overrides(TrialConfig(), {"beam.colour": 1})
    with pytest.raises(ParameterError, match="bench.beam.colour"):
        with_overrides(TrialConfig(), {"bench.beam.colour": 1})
    with pytest.raises(ParameterError, match="beams"):
        with_overrides(TrialConfig(), {"beams.power_w": 1})
    with pytest.raises(ParameterError, match="colour"):
        from_dict(TrialConfig, {"beam": {"colour": 1}})
    with pytest.raises(ParameterError, match="controler"):
        from_dict(TrialConfig, {"controler": "pi"})
    with pytest.raises(ParameterError, match="beam"):  # one field given in both layouts
        from_dict(TrialConfig, {"beam": {"power_w": 1.0}, "bench": {"beam": {"power_w": 1.1}}})
    with pytest.raises(ParameterError, match="beam.power_w"):
        from_dict(TrialConfig, {"beam": {"power_w": "lots"}})
    # an upgraded table keeps today's keys and moves the old ones
    up = upgrade_layout(TrialConfig, {"bench": {"seed": 1}, "beam": {"power_w": 1.0}, "controller": "pi"})
    assert up == {"bench": {"seed": 1, "beam": {"power_w": 1.0}}, "controller": {"spec": "pi"}}
