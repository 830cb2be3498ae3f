"""A rig file to a study (lasertwin.apps.study.rig): the shipped rigs, the mapping of every key,
the refusals, and the rig mechanisms the handpiece rig uses, on both levels."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from lasertwin.apps import cli
from lasertwin.apps.study import PAPER_RIG, StudyConfig, load_rig, parse_rig, plan_trials
from lasertwin.apps.study.rig import SECTIONS, camera_distance_for_footprint
from lasertwin.apps.trial import TrialConfig, run_trial
from lasertwin.bench.config import BenchConfig
from lasertwin.bench.fidelity import make_bench
from lasertwin.bench.signals import Command
from lasertwin.common.serial import to_dict
from lasertwin.exceptions import ParameterError
from lasertwin.tasks.spot import Profile

HANDPIECE = Path(__file__).resolve().parents[2] / "examples" / "rigs" / "handpiece.toml"
SHORT = {"target_c": 25.0, "ramp_s": 2.0, "hold_s": 1.0}  # a gentle short trial (a 1 s ramp to 50 degC trips the interlock)


def _at(obj, path):
    for part in path.split("."):
        obj = getattr(obj, part)
    return obj


#: What the calibration on gelatin set in the paper's rig (docs/calibration.md): every other value
#: of the file is the package's default.
CALIBRATED = (
    "bench.beam.power_w", "bench.beam.waist_m", "bench.beam.m_squared", "bench.laser.power_noise_fraction",
    "bench.laser.power_noise_time_s", "bench.laser.power_wander_fraction", "bench.laser.power_wander_time_s",
    "bench.robot.max_speed_m_per_s", "bench.robot.max_accel_m_per_s2", "bench.robot.command_latency_s",
    "bench.robot.command_jitter_s", "bench.robot.start_focus_distance_m", "bench.camera.latency_s", "bench.camera.netd_k",
    "bench.camera.emissivity_setting", "bench.camera.detector_time_constant_s", "bench.evaporation.enabled",
    "bench.evaporation.convective_h_w_per_m2_k", "bench.evaporation.relative_humidity", "bench.boundary",
    "bench.air.h_rms_w_per_m2_k", "bench.air.time_scale_s", "controller.adaptive.gains",
)


def test_paper_rig_is_the_default_study_with_the_calibrated_values():
    from lasertwin.apps.unknowns import config_value
    from lasertwin.common.serial import with_overrides

    rig = load_rig()
    default = TrialConfig()
    assert replace(rig.study, rig=None, template=default) == StudyConfig()
    assert rig.template != default and rig.template.bench.evaporation.enabled
    # the calibrated fields put back to the package's defaults give the package's default trial
    restored = with_overrides(rig.template, {p: config_value(default, p) for p in CALIBRATED if p != "bench.boundary"})
    assert replace(restored, bench=replace(restored.bench, boundary=None)) == default
    # evaporation on means the top face's plain convection, as the analogy's
    assert rig.template.bench.boundary.top.h_w_per_m2_k == rig.template.bench.evaporation.convective_h_w_per_m2_k
    assert rig.sha256 == hashlib.sha256(PAPER_RIG.read_bytes()).hexdigest()
    assert rig.path == "lasertwin/apps/study/rigs/paper.toml" and rig.study.rig == (rig.path, rig.sha256)


def test_the_nominal_rig_is_the_package_default_and_the_default_rig_differs_from_it_only_where_marked():
    """The calibration starts from the nominal rig, which holds the twin's defaults; the default
    rig is it with the calibrated (or marginalised) values written in, each line marked."""
    from lasertwin.apps.study import PAPER_NOMINAL_RIG

    nominal = load_rig(PAPER_NOMINAL_RIG)
    assert nominal.template == TrialConfig()
    assert replace(nominal.study, rig=None) == StudyConfig()
    old = [line for line in PAPER_NOMINAL_RIG.read_text().splitlines() if not line.startswith("#")]
    new = [line for line in PAPER_RIG.read_text().splitlines() if not line.startswith("#")]
    added = [line for line in new if line not in old]
    assert added and all("calibrat" in line or "marginalis" in line or "evaporat" in line or not line.strip()
                         or line.startswith("[") for line in added), added


def test_paper_rig_keys_carry_their_unit_and_a_source():
    for line in PAPER_RIG.read_text().splitlines():
        if "=" in line and not line.lstrip().startswith("#"):
            key = line.split("=")[0].strip().strip('"').split(".")[-1]
            assert "#" in line, f"{key}: no comment citing its source"
            if key not in ("delivery", "window", "peak_estimator", "tissues", "trials", "seed", "law", "initial",
                           "gains", "lower", "upper", "enabled", "m_squared", "relative_humidity", "emissivity_setting",
                           "power_noise_fraction", "power_wander_fraction"):
                assert key.split("_")[-1] in ("w", "m", "s", "k", "c", "hz", "rad", "m2", "s2") or key.endswith(
                    ("_per_s", "_per_m2", "_per_m2_k", "_per_m2_k_s", "_probability")), key


@pytest.mark.parametrize("section", [s for s in SECTIONS if SECTIONS[s]])
def test_every_field_of_a_section_is_set_by_its_name(section):
    """Each field of each config a section maps onto lands on that field (a value other than
    its default where one is easy to make, so a key that went elsewhere would show)."""
    from lasertwin.apps.study.rig import _DERIVED

    base = TrialConfig()
    seen = set(_DERIVED.get(section, ())) | {"sha256"}  # the study's own keys; a plug-in's hash is computed
    if section == "bench":
        seen |= {"specimen", "seed"}  # each trial draws them (refused: test_bad_values_...)
    for target in SECTIONS[section]:
        obj = _at(base, target)
        for f in dataclasses.fields(obj):
            if f.name in seen or not f.init:
                continue
            seen.add(f.name)
            value = getattr(obj, f.name)
            if value is None or dataclasses.is_dataclass(value) or isinstance(value, (str, bool)):
                continue
            new = value
            if isinstance(value, float) and 0.0 < value < 1e3 and math.isfinite(value):
                new = value * (1.0 + 1e-6)
            try:
                rig = parse_rig({section: {f.name: to_dict(new)}})
            except ParameterError:  # a value some cross-check refuses: the default then
                new = value
                rig = parse_rig({section: {f.name: to_dict(new)}})
            assert _at(rig.template, f"{target}.{f.name}") == new, (section, f.name)


def test_a_sub_table_changes_only_what_it_names():
    rig = parse_rig({"controller": {"adaptive": {"dead_zone_k": 0.2}}, "bench": {"safety": {"max_temperature_c": 70.0}}})
    assert rig.template.controller.adaptive == replace(TrialConfig().controller.adaptive, dead_zone_k=0.2)
    assert rig.template.bench.safety.max_temperature_c == 70.0
    assert rig.template.bench.safety == replace(BenchConfig().safety, max_temperature_c=70.0)


@pytest.mark.parametrize("data, name, allowed", [
    ({"laser": {"power": 1.0}}, "laser.power", "power_w"),
    ({"camera": {"netd": 0.03}}, "camera.netd", "netd_k"),
    ({"robot": {"reach_m": 0.6}}, "robot.reach_m", "specimen_centre_m"),
    ({"specimens": {"temperature_c": 15.0}}, "specimens.temperature_c", "initial_temperature_c"),
    ({"controller": {"pi": {"kp": 1.0}}}, "controller.pi.kp", "kp_w_per_m2_k"),
    ({"optics": {}}, "optics", "[laser]"),
])
def test_unknown_keys_are_refused_naming_the_key_and_the_known_ones(data, name, allowed):
    with pytest.raises(ParameterError) as err:
        parse_rig(data)
    assert err.value.name == name and allowed in err.value.allowed


@pytest.mark.parametrize("data, name", [
    ({"laser": {"power_w": -1.0}}, "laser.power_w"),
    ({"laser": {"power_w": 40.0}}, "laser.power_w"),  # above the source's 30 W
    ({"laser": {"delivery": "handpiece"}}, "laser.focal_distance_m"),  # a handpiece needs a focus
    ({"laser": {"delivery": "free"}}, "laser.delivery"),
    ({"camera": {"frame_rate_hz": 60.0}}, "camera.frame_rate_hz"),
    ({"camera": {"window": "640x120", "frame_rate_hz": 100.0}}, "camera.frame_rate_hz"),
    ({"camera": {"footprint_px_per_cm": 0.0}}, "camera.footprint_px_per_cm"),
    ({"camera": {"distance_m": 0.3, "footprint_px_per_cm": 50.0}}, "camera.footprint_px_per_cm"),
    ({"camera": {"peak_estimator": "mean"}}, "camera.peak_estimator"),
    ({"robot": {"specimen_centre_m": [0.5, 0.0, -0.9]}}, "robot.specimen_centre_m"),
    ({"robot": {"start_focus_distance_m": 0.001}}, "robot.start_focus_distance_m"),
    ({"specimens": {"initial_temperature_c": [20.0, 13.0]}}, "specimens.initial_temperature_c"),
    ({"specimens": {"conductivity_w_per_m_k": -1.0}}, "specimens.conductivity_w_per_m_k"),
    ({"specimens": {"tissues": ["skin"]}}, "specimens.tissues"),
    ({"specimens": {"trials": 0}}, "specimens.trials"),
    ({"bench": {"seed": 3}}, "bench.seed"),  # each trial's camera seed comes from the study's
    ({"bench": {"specimen": {"emissivity": 0.9}}}, "bench.specimen"),  # [specimens] sets these
    ({"profile": {"ramp_s": -3.0}}, "profile.ramp_s"),
    ({"controller": {"law": "nope"}}, "controller.law"),
    ({"controller": {"adaptive": {"gains": [1.0, 2.0]}}}, "controller.adaptive.gains"),
])
def test_bad_values_are_refused_naming_section_and_key(data, name):
    with pytest.raises(ParameterError) as err:
        parse_rig(data)
    assert err.value.name == name, str(err.value)


def test_a_rig_file_must_be_a_small_regular_file(tmp_path):
    with pytest.raises(ParameterError, match="directory"):
        load_rig(tmp_path)
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    with pytest.raises(ParameterError, match="not a regular file"):
        load_rig(fifo)
    big = tmp_path / "big.toml"
    big.write_text("# " + "x" * (1 << 20) + "\n")
    with pytest.raises(ParameterError, match="bytes"):
        load_rig(big)
    bad = tmp_path / "bad.toml"
    bad.write_text("[laser\n")
    with pytest.raises(ParameterError, match="TOML"):
        load_rig(bad)


def test_the_handpiece_rig_differs_in_every_section():
    rig = load_rig(HANDPIECE)
    t, paper = rig.template, TrialConfig()
    assert rig.path == str(HANDPIECE) and rig.sha256 == hashlib.sha256(HANDPIECE.read_bytes()).hexdigest()
    assert t.bench.beam.focal_distance_m == 0.1 and t.bench.beam.waist_m == 0.2e-3 and t.bench.beam.power_w == 1.0
    assert t.bench.robot.layout.specimen_centre_m[2] < paper.bench.robot.layout.specimen_centre_m[2]
    assert t.bench.robot.start_focus_distance_m == 0.4
    cam = t.bench.camera
    assert cam.peak_estimator == "hottest"
    d = t.bench.robot.layout.camera_distance_m  # 60 px per cm across the image at the spot
    assert 0.01 / (cam.pixel_pitch_m * d / cam.focal_length_m) == pytest.approx(60.0, rel=1e-12)
    assert rig.study.initial_temperature_range_c == (13.0, 20.0)
    assert t.task.profile == Profile(target_c=50.0, ramp_s=30.0, hold_s=60.0)
    assert rig.study.controller == "pi" and t.controller.pi.initial_w_per_m2 == 0.0


def test_footprint_to_distance_is_the_pinhole_lens():
    # 0.35 m with the 25 degree lens: 17 um x 0.35 / 24.6 mm = 0.242 mm per pixel = 41.3 px/cm
    assert camera_distance_for_footprint(0.01 / (17e-6 * 0.35 / 24.6e-3), 24.6e-3, 17e-6) == pytest.approx(0.35)


def _short(rig, fidelity, tissue="liver"):
    study = rig.study_config(fidelity=fidelity, trials=1, tissues=(tissue,))
    cfg = plan_trials(study)[0].config
    return replace(cfg, task=replace(cfg.task, profile=replace(cfg.task.profile, **SHORT)))


def test_the_handpiece_rig_runs_on_the_fast_level_and_its_loops_agree():
    cfg = _short(load_rig(HANDPIECE), "fast")
    compiled, python = run_trial(cfg, compiled=True), run_trial(cfg, compiled=False)
    assert compiled.status == python.status == "ok"
    # with the evaporation and the air's exchange on, the compiled loop's inlined correction kernel
    # may round its last bit differently from the Python level's call of it (a few 1e-15 K):
    # the same numbers to round-off, not bit for bit (tests/loop holds bit identity per mechanism)
    for key in compiled.series:
        np.testing.assert_allclose(compiled.series[key], python.series[key], rtol=1e-12, atol=1e-12, err_msg=key)
    # d_f is measured from the focal point: the tip waits at 0.4 m, i.e. 0.3 m beyond the focus
    assert compiled.series["d_f_actual_m"][0] == pytest.approx(0.3, abs=2e-4)
    assert 13.0 <= cfg.bench.specimen.initial_temperature_c <= 20.0


@pytest.mark.slow
def test_the_handpiece_rig_runs_on_the_full_level():
    res = run_trial(_short(load_rig(HANDPIECE), "full"))
    assert res.status == "ok"
    assert res.series["d_f_actual_m"][0] == pytest.approx(0.3, abs=2e-4)


def test_reach_follows_the_specimen_placement():
    from lasertwin.bench.fast.arm import focus_range_m
    from lasertwin.physics.layout import Layout
    from lasertwin.physics.robot import RobotConfig

    lo0, hi0 = focus_range_m(RobotConfig())
    x, y, z = Layout().specimen_centre_m
    lower = RobotConfig(layout=Layout(specimen_centre_m=(x, y, z - 0.1)))
    lo1, hi1 = focus_range_m(lower)
    assert lo1 == lo0 and hi1 - hi0 == pytest.approx(0.1, abs=0.004)  # the sweep's 2 mm steps
    bench = make_bench(BenchConfig(robot=lower, fidelity="fast"))
    assert bench.robot.focus_range_m == (lo1, hi1) and bench.focus.range_m == (lo1, hi1)


@pytest.mark.parametrize("fidelity", ["fast", "full"])
def test_the_start_pose_is_honoured(fidelity):
    from lasertwin.physics.robot import RobotConfig

    default = make_bench(BenchConfig(fidelity=fidelity))
    default.reset(Command(0.2))
    assert default.robot.focus_distance_m() == pytest.approx(0.2, abs=1e-4)  # today: the first command
    bench = make_bench(BenchConfig(robot=RobotConfig(start_focus_distance_m=0.35), fidelity=fidelity))
    obs = bench.reset(Command(0.2))
    assert obs.d_f_m == pytest.approx(0.35, abs=1e-4)
    for _ in range(30):  # then it moves to the task's command
        obs = bench.step(Command(0.2))
    assert obs.d_f_m < 0.35 - 0.02


@pytest.mark.parametrize("fidelity", ["fast", "full"])
def test_the_hottest_pixel_estimator_reads_the_hottest_pixel(fidelity):
    from lasertwin.physics.camera import CameraConfig, hottest_pixel

    bench = make_bench(BenchConfig(camera=CameraConfig(peak_estimator="hottest"), fidelity=fidelity))
    bench.reset(Command(0.1))
    fresh = []
    for _ in range(20):
        obs = bench.step(Command(0.1))
        if obs.fresh:
            fresh.append(obs)
    assert fresh and all(o.peak_c == float(o.frame.image_c.max()) for o in fresh)
    frame = fresh[-1].frame
    planted = frame.image_c.copy()
    planted[3, 5] = planted.max() + 7.0  # one hot pixel away from the spot
    hot = dataclasses.replace(frame, image_c=planted)
    assert hottest_pixel(hot) == planted[3, 5]


def test_refrigerated_draws_lie_in_range_are_seeded_and_change_nothing_else():
    study = StudyConfig(trials=20, initial_temperature_range_c=(13.0, 20.0), seed=3)
    temps = [s.config.bench.specimen.initial_temperature_c for s in plan_trials(study)]
    assert all(13.0 <= t <= 20.0 for t in temps) and np.std(temps) > 1.0  # spread over the range
    assert temps == [s.config.bench.specimen.initial_temperature_c for s in plan_trials(study)]
    assert temps != [s.config.bench.specimen.initial_temperature_c for s in plan_trials(replace(study, seed=4))]
    plain = plan_trials(replace(study, initial_temperature_range_c=None))
    for a, b in zip(plan_trials(study), plain):
        assert replace(a.config.bench.specimen, initial_temperature_c=0.0) == replace(b.config.bench.specimen, initial_temperature_c=0.0)
        assert a.config.bench.seed == b.config.bench.seed
    fixed = plan_trials(StudyConfig(trials=2, specimen_fields=(("initial_temperature_c", 4.0),)))
    assert {s.config.bench.specimen.initial_temperature_c for s in fixed} == {4.0}


def test_study_cli_takes_a_rig_and_its_options_override_it(tmp_path, capsys):
    rig = tmp_path / "short.toml"
    rig.write_text(HANDPIECE.read_text().replace("ramp_s = 30.0", "ramp_s = 2.0").replace("hold_s = 60.0", "hold_s = 1.0")
                   .replace("target_c = 50.0", "target_c = 25.0"))
    out = tmp_path / "out"
    assert cli.main(["study", "--rig", str(rig), "--fidelity", "fast", "--tissue", "gelatin", "--trials", "1",
                     "--out", str(out), "--no-progress", "--record", "none"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["study"]["rig"] == {"path": str(rig), "sha256": hashlib.sha256(rig.read_bytes()).hexdigest()}
    assert summary["study"]["controller"] == "pi" and summary["study"]["trials"] == 1 and summary["study"]["seed"] == 1
    assert summary["study"]["initial_temperature_range_c"] == [13.0, 20.0]
    # a trial of a rig reruns from its metadata alone (the layout, start pose and estimator are in it)
    from lasertwin.apps.study import rerun_trial

    again = rerun_trial(out / "trials" / "gelatin_0.json")
    assert again.metrics["rmse_measured_k"] == summary["tissues"]["gelatin"]["trials"][0]["rmse_measured_k"]
    # the same rig into the same folder resumes: study.json records the same study
    assert cli.main(["study", "--rig", str(rig), "--fidelity", "fast", "--tissue", "gelatin", "--trials", "1",
                     "--out", str(out), "--no-progress", "--record", "none"]) == 0
    assert json.loads((out / "summary.json").read_text())["resumed_trials"] == 1
    with pytest.raises(ParameterError, match="laser.power"):
        rig.write_text("[laser]\npower = 1.0\n")
        cli._study(cli.build_parser().parse_args(["study", "--rig", str(rig), "--out", str(tmp_path / "o2")]))
