"""A catalogue of bad input across the public surface (configs, API arguments, CLI flags): each
must raise a typed error (ParameterError, a ValueError) whose message names the parameter, the
value and the allowed range, and leave no state changed.  Property-based tests (hypothesis)
cover the optics and solver inputs."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from lasertwin.physics import camera, optics, safety, tissue
from lasertwin.control import builtin as control
from lasertwin.apps import study, trial as twin
from lasertwin.physics.bioheat import BioheatSolver, Face, Grid
from lasertwin.apps.cli import main
from lasertwin.apps.region.trial import RegionConfig
from lasertwin.bench.config import BenchConfig
from lasertwin.control.config import ControllerConfig
from lasertwin.common.serial import from_dict, with_overrides
from lasertwin.exceptions import LaserTwinError, ParameterError
from lasertwin.physics.faults import FaultConfig
from lasertwin.physics.layout import TissuePlane, default_tissue_plane
from lasertwin.physics.robot import RobotConfig

NAN, INF = float("nan"), float("inf")
GEL = tissue.get_tissue("gelatin")
BEAM = optics.GaussianBeam()
DOWN = np.diag([1.0, -1.0, -1.0])  # beam axis (z column) pointing down
TIP = np.array([0.5, 0.0, 0.3])

CASES = [
    # tissue
    ("tissue name", lambda: tissue.get_tissue("kidney"), "tissue"),
    ("specimen rng", lambda: tissue.sample_specimen("liver", 3), "rng"),
    ("conductivity 0", lambda: GEL.with_(conductivity_w_per_m_k=0.0), "conductivity_w_per_m_k"),
    ("heat capacity NaN", lambda: GEL.with_(heat_capacity_j_per_m3_k=NAN), "heat_capacity_j_per_m3_k"),
    ("absorption inf", lambda: GEL.with_(absorption_per_m=INF), "absorption_per_m"),
    ("emissivity > 1", lambda: GEL.with_(emissivity=1.5), "emissivity"),
    # optics
    ("beam power", lambda: optics.GaussianBeam(power_w=-1.0), "power_w"),
    ("beam waist NaN", lambda: optics.GaussianBeam(waist_m=NAN), "waist_m"),
    ("beam wavelength 0", lambda: optics.GaussianBeam(wavelength_m=0.0), "wavelength_m"),
    ("Eq. 2 request 0", lambda: BEAM.distance_for_peak_intensity(0.0), "peak_intensity"),
    ("Eq. 2 request NaN", lambda: BEAM.distance_for_peak_intensity(NAN), "peak_intensity"),
    ("radius at NaN", lambda: BEAM.radius_m(NAN), "axial_distance_m"),
    ("footprint beam pointing up", lambda: optics.footprint(BEAM, TIP, np.eye(3), default_tissue_plane()), "tip_rotation"),
    ("footprint tip below plane", lambda: optics.footprint(BEAM, np.array([0.5, 0.0, 0.0]), DOWN, default_tissue_plane()), "tip"),
    ("footprint bad rotation", lambda: optics.footprint(BEAM, TIP, np.ones((3, 3)), default_tissue_plane()), "tip_rotation"),
    ("plane bad rotation", lambda: TissuePlane(np.zeros(3), 2 * np.eye(3)), "rotation"),
    # solver
    ("grid non-increasing edges", lambda: Grid(np.array([0.0, -1.0]), np.array([0.0, 1.0]), np.array([0.0, 1.0])), "x_edges_m"),
    ("grid uniform shape", lambda: Grid.uniform((0.01, 0.01, 0.01), (0, 4, 4)), "shape[0]"),
    ("grid too coarse for mu_a", lambda: BioheatSolver(GEL, Grid.uniform((0.01, 0.01, 0.01), (5, 5, 5))), "z_edges_m"),
    ("face kind", lambda: Face("radiating"), "kind"),
    ("face h negative", lambda: Face("convective", h_w_per_m2_k=-5.0), "h_w_per_m2_k"),
    # camera
    ("camera window", lambda: camera.CameraConfig(window="320x240"), "window"),
    ("camera NETD", lambda: camera.CameraConfig(netd_k=-0.01), "netd_k"),
    ("camera drops 1.0", lambda: camera.CameraConfig(drop_probability=1.0), "drop_probability"),
    ("camera ROI", lambda: camera.CameraConfig(roi_size_px=4), "roi_size_px"),
    ("camera latency", lambda: camera.CameraConfig(latency_s=5.0), "latency_s"),
    ("sample outside grid", lambda: camera.sample_surface(np.array([0.0, 1.0]), np.array([0.0, 1.0]), np.zeros((2, 2)), np.array([5.0, 0.0])), "points_xy_m"),
    # robot
    ("robot speed above Franka", lambda: RobotConfig(max_speed_m_per_s=5.0), "max_speed_m_per_s"),
    ("robot accel 0", lambda: RobotConfig(max_accel_m_per_s2=0.0), "max_accel_m_per_s2"),
    ("robot timestep", lambda: RobotConfig(timestep_s=0.5), "timestep_s"),
    ("robot target off specimen", lambda: RobotConfig(target_xy_m=(2.0, 0.0)), "target_xy_m"),
    ("robot unreachable mode", lambda: RobotConfig(on_unreachable="ignore"), "on_unreachable"),
    # control
    ("adaptive gains", lambda: control.AdaptiveConfig(gains=(1.0, -1.0, 0.0)), "gains"),
    ("adaptive initial outside bounds", lambda: control.AdaptiveConfig(initial=(5.0, -0.288, 1.0)), "initial"),
    ("PI gain", lambda: control.PIConfig(ki_w_per_m2_k_s=NAN), "ki_w_per_m2_k_s"),
    ("limits inverted", lambda: control.IntensityLimits(10.0, 1.0), "high_w_per_m2"),
    # trial, study, faults, safety
    ("profile target", lambda: twin.Profile(target_c=150.0), "target_c"),
    ("profile ramp", lambda: twin.Profile(ramp_s=-1.0), "ramp_s"),
    ("trial controller", lambda: twin.TrialConfig(controller="bang"), "controller"),
    ("trial fixed intensity", lambda: ControllerConfig(fixed_intensity_w_per_m2=0.0), "fixed_intensity_w_per_m2"),
    ("trial bench", lambda: twin.TrialConfig(bench=RobotConfig()), "bench"),
    ("region bench not moving", lambda: RegionConfig(bench=BenchConfig()), "moving_beam"),
    ("study trials", lambda: study.StudyConfig(trials=0), "trials"),
    ("study record mode", lambda: study.run_study(study.StudyConfig(trials=1, tissues=("bone",)), None, record="some"), "record"),
    ("fault probability", lambda: FaultConfig(extra_drop_probability=-0.1), "extra_drop_probability"),
    ("safety limit", lambda: safety.SafetyConfig(max_temperature_c=5.0), "max_temperature_c"),
    # configs from plain data
    ("config unknown key", lambda: from_dict(twin.TrialConfig, {"controler": "pi"}), "controler"),
    ("config nested bad value", lambda: from_dict(twin.TrialConfig, {"beam": {"power_w": "lots"}}), "beam.power_w"),
    ("override unknown path", lambda: with_overrides(twin.TrialConfig(), {"beam.colour": 1}), "beam.colour"),
    ("override bad value", lambda: with_overrides(twin.TrialConfig(), {"camera.netd_k": -1.0}), "camera.netd_k"),
    ("override unknown new path", lambda: with_overrides(twin.TrialConfig(), {"bench.beam.colour": 1}), "bench.beam.colour"),
    ("override bad new value", lambda: with_overrides(twin.TrialConfig(), {"bench.camera.netd_k": -1.0}), "bench.camera.netd_k"),
]


@pytest.mark.parametrize("label,call,name", CASES, ids=[c[0] for c in CASES])
def test_bad_input_raises_a_typed_error_naming_the_parameter(label, call, name):
    with pytest.raises(ValueError) as err:
        call()
    assert isinstance(err.value, LaserTwinError)  # typed: ParameterError (or a subclass of it)
    msg = str(err.value)
    assert name in msg, msg
    assert "allowed" in msg, msg


def test_the_catalogue_is_large_enough():
    assert len(CASES) >= 40


@pytest.mark.parametrize(
    "argv,name",
    [
        (["study", "--trials", "0"], "trials"),
        (["study", "--seed", "-1"], "seed"),
        (["run", "--snapshot-rate", "0", "--save", "x.rrd"], "snapshot_rate"),
    ],
)
def test_cli_reports_bad_values_naming_the_flag(argv, name, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 3  # an input error (docs/cli.md); 2 is argparse's usage error
    err = capsys.readouterr().err
    assert name in err and "allowed" in err
    assert not list(tmp_path.iterdir())  # nothing half-written


@pytest.mark.parametrize("argv,flag", [(["study", "--tissue", "kidney"], "--tissue"), (["bench", "nothing"], "name")])
def test_cli_rejects_unknown_choices(argv, flag, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2 and flag in capsys.readouterr().err


def test_cli_rejects_an_unknown_controller_before_any_trial(capsys, tmp_path, monkeypatch):
    # --controller takes a plug-in spec: refused when parsed (usage, 2) or when checked (input, 3)
    monkeypatch.chdir(tmp_path)
    try:
        code = main(["study", "--controller", "mpc"])
    except SystemExit as stop:
        code = stop.code
    assert code in (2, 3)
    err = capsys.readouterr().err
    assert "controller='mpc'" in err and len(err.strip().splitlines()) == 1
    assert not list(tmp_path.iterdir())


def test_a_rejected_solver_step_leaves_the_state_as_it_was():
    solver = BioheatSolver(GEL)
    g = solver.grid
    q = optics.gaussian_cell_average(g.x_edges_m, g.y_edges_m, (0.0, 0.0), 3e-3, 0.5)
    solver.step(0.01, q)
    before = (solver.time_s, solver.surface_temperature_c().copy(), solver.energy.absorbed_j)
    bad = q.copy()
    bad[3, 3] = NAN
    for args in ((0.01, bad), (-0.01, q), (0.01, q[:-1]), (0.01, -q)):
        with pytest.raises(ParameterError):
            solver.step(*args)
    assert solver.time_s == before[0] and solver.energy.absorbed_j == before[2]
    np.testing.assert_array_equal(solver.surface_temperature_c(), before[1])


# --- property-based -------------------------------------------------------------------------------

positive = st.floats(min_value=1e-3, max_value=1e3, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(power=st.floats(0.05, 30.0), waist=st.floats(50e-6, 2e-3), d=st.floats(0.0, 2.0))
def test_eq2_inverts_w_of_d_for_any_beam(power, waist, d):
    beam = optics.GaussianBeam(power_w=power, waist_m=waist)
    i = beam.peak_intensity_w_per_m2(d)
    assert math.isclose(i, 2 * power / (math.pi * beam.radius_m(d) ** 2), rel_tol=1e-12)
    back = beam.distance_for_peak_intensity(i)
    if d > 1e-3 * beam.rayleigh_range_m:
        assert math.isclose(back.distance_m, d, rel_tol=1e-7, abs_tol=1e-12)
    assert not back.saturated or i >= beam.focus_peak_intensity_w_per_m2 * (1 - 1e-12)


@settings(max_examples=60, deadline=None)
@given(x=st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.just(-1.0), st.just(0.0)))
def test_eq2_never_returns_nan(x):
    try:
        out = BEAM.distance_for_peak_intensity(x)
    except ParameterError as err:
        assert "peak_intensity" in str(err)
    else:
        assert math.isfinite(out.distance_m) and out.distance_m >= 0


@settings(max_examples=40, deadline=None)
@given(tilt=st.floats(0.0, 0.9), az=st.floats(0.0, 2 * math.pi), height=st.floats(0.05, 0.5))
def test_footprint_is_finite_and_non_negative_for_any_downward_pose(tilt, az, height):
    axis = np.array([math.sin(tilt) * math.cos(az), math.sin(tilt) * math.sin(az), -math.cos(tilt)])
    x = np.cross([0.0, 1.0, 0.0], axis)
    if np.linalg.norm(x) < 1e-9:
        x = np.array([1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    rot = np.column_stack([x, np.cross(axis, x), axis])
    plane = default_tissue_plane()
    tip = plane.origin_m + np.array([0.0, 0.0, height])
    fp = optics.footprint(BEAM, tip, rot, plane)
    assert math.isfinite(fp.peak_irradiance_w_per_m2) and fp.transmitted_power_w <= BEAM.power_w
    xs = np.linspace(-0.04, 0.04, 33)
    q = fp.cell_average_w_per_m2(xs, xs)
    assert np.all(np.isfinite(q)) and np.all(q >= 0)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(dt=st.floats(1e-4, 10.0), power=st.floats(0.0, 5.0), radius=st.floats(2e-4, 2e-2))
def test_solver_steps_stay_finite_and_conserve_energy(dt, power, radius):
    solver = BioheatSolver(GEL, Grid.graded(core_half_width_m=1e-3, max_lateral_cell_m=8e-3, max_depth_cell_m=5e-3))
    g = solver.grid
    q = optics.gaussian_cell_average(g.x_edges_m, g.y_edges_m, (0.0, 0.0), radius, power)
    for _ in range(3):
        solver.step(dt, q)
    surf = solver.surface_temperature_c()
    assert np.all(np.isfinite(surf)) and surf.min() >= GEL.initial_temperature_c - 1e-9
    e = solver.energy
    assert abs(e.residual_j) <= 1e-9 * max(1.0, e.absorbed_j)


@settings(max_examples=40, deadline=None)
@given(value=st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-5, 5)))
def test_solver_rejects_every_bad_dt(value):
    solver = BioheatSolver(GEL, Grid.graded(core_half_width_m=1e-3, max_lateral_cell_m=8e-3, max_depth_cell_m=5e-3))
    zero = np.zeros(solver.grid.shape[:2])
    if isinstance(value, float) and math.isfinite(value) and value > 0:
        solver.step(value, zero)
    elif isinstance(value, int) and value > 0:
        solver.step(value, zero)
    else:
        with pytest.raises(ParameterError, match="dt_s"):
            solver.step(value, zero)
        assert solver.time_s == 0.0


# ---------------------------------------------------------------------------------------- seeds
def test_a_seed_is_an_integer_at_least_zero():
    from lasertwin.common import validate as check

    assert check.seed("seed", 0) == 0 and type(check.seed("seed", np.int64(7))) is int
    for bad in (-1, True, 1.5, "3", None):
        with pytest.raises(ParameterError, match=r"^seed=.* is invalid: allowed an integer >= 0$"):
            check.seed("seed", bad)


def _sweep_spec(seed):
    from lasertwin.apps.sweep import SweepSpec

    return SweepSpec(name="s", seed=seed)


def _sensitivity_spec(seed):
    from lasertwin.apps.sensitivity import SensitivitySpec

    return SensitivitySpec(seed=seed)


def _calibration_spec(seed):
    from lasertwin.apps.calibrate import CalibrationSpec

    return CalibrationSpec(seed=seed)


def _region_config(seed):
    from dataclasses import replace

    from lasertwin.apps.region.trial import REGION_BENCH, RegionConfig

    return RegionConfig(bench=replace(REGION_BENCH, seed=seed))


@pytest.mark.parametrize("make,name", [
    (lambda s: twin.TrialConfig(bench=BenchConfig(seed=s)), "seed"),
    (lambda s: study.StudyConfig(seed=s), "seed"),
    (_region_config, "seed"),
    (_sweep_spec, "[sweep] seed"),
    (_sensitivity_spec, "[sensitivity] seed"),
    (_calibration_spec, "[calibrate] seed"),
    (lambda s: __import__("lasertwin.apps.specimens", fromlist=["x"]).plan_specimens(("gelatin",), 1, s, twin.TrialConfig()), "seed"),
])
def test_every_seed_is_checked_alike(make, name):
    for bad in (-1, True):
        with pytest.raises(ParameterError) as err:
            make(bad)
        assert err.value.name == name and err.value.allowed == "an integer >= 0"
