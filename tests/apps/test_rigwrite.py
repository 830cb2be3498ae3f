"""A rig file with values replaced (lasertwin.apps.study.rigwrite)."""

import tomllib

import pytest

from lasertwin.apps.study import PAPER_NOMINAL_RIG, parse_rig
from lasertwin.apps.study.rigwrite import rig_key, set_rig_values
from lasertwin.apps.unknowns import config_value
from lasertwin.exceptions import ParameterError

VALUES = {"bench.beam.power_w": 0.75, "bench.laser.power_noise_fraction": 0.05, "bench.robot.max_speed_m_per_s": 0.41,
          "bench.robot.start_focus_distance_m": 0.25, "bench.camera.latency_s": 0.02,
          "controller.adaptive.gains": (0.001, 0.01, 0.001), "bench.evaporation.enabled": True,
          "bench.boundary.top.h_w_per_m2_k": 15.0}


def test_each_value_lands_where_the_parser_reads_it_and_the_rest_is_kept():
    text = PAPER_NOMINAL_RIG.read_text()
    out = set_rig_values(text, VALUES, {k: "calibrated" for k in VALUES})
    rig = parse_rig(tomllib.loads(out))
    for path, want in VALUES.items():
        assert config_value(rig.template, path) == want
    before = parse_rig(tomllib.loads(text)).template
    assert config_value(rig.template, "bench.beam.waist_m") == config_value(before, "bench.beam.waist_m")
    assert config_value(rig.template, "bench.camera.netd_k") == config_value(before, "bench.camera.netd_k")
    kept = [line for line in text.splitlines() if line not in out.splitlines()]
    # only the lines of the values set (and the note that start_focus_distance_m was left out) changed
    assert len(kept) == 5 and any("left out" in line for line in kept)
    assert out.count("# calibrated") == len(VALUES)
    assert set_rig_values(out, VALUES, {k: "calibrated" for k in VALUES}) == out  # rewriting in place is idempotent


def test_keys_by_section():
    assert rig_key("bench.beam.power_w") == ("laser", "power_w")
    assert rig_key("bench.laser.power_noise_time_s") == ("laser", "power_noise_time_s")
    assert rig_key("bench.robot.command_latency_s") == ("robot", "command_latency_s")
    assert rig_key("controller.adaptive.gains") == ("controller.adaptive", "gains")
    assert rig_key("bench.air.time_scale_s") == ("bench", '"air.time_scale_s"')
    with pytest.raises(ParameterError, match="path"):
        rig_key("task.profile.ramp_s")


def test_a_value_the_rig_refuses_is_refused():
    with pytest.raises(ParameterError):
        set_rig_values(PAPER_NOMINAL_RIG.read_text(), {"bench.beam.power_w": -1.0})
