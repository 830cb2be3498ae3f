"""The closed loop: wiring, energy, determinism and the paper's initial values on gelatin."""

import math
from dataclasses import replace

import numpy as np
import pytest

from lasertwin.exceptions import ParameterError
from lasertwin.physics.optics import GaussianBeam
from lasertwin.physics.tissue import get_tissue
from lasertwin.physics.optics.focus import FocusMap
from lasertwin.tasks.spot import Profile
from lasertwin.apps.trial import SpotTaskConfig, Trial, TrialConfig, run_trial
from lasertwin.bench.config import BenchConfig


@pytest.fixture(scope="module")
def robot():
    from lasertwin.physics.robot import PandaTwin

    return PandaTwin()


SHORT = Profile(target_c=50.0, ramp_s=2.0, hold_s=1.0)


def test_profile_ramps_then_holds():
    p = Profile(target_c=50.0, ramp_s=20.0, hold_s=70.0)
    assert p.duration_s == 90.0
    assert p.reference_c(0.0, 21.0) == 21.0
    assert math.isclose(p.reference_c(10.0, 21.0), 35.5)
    assert p.reference_c(20.0, 21.0) == 50.0 and p.reference_c(80.0, 21.0) == 50.0
    with pytest.raises(ParameterError, match="hold_s"):
        Profile(hold_s=0.0)


def test_focus_map_inverts_eq2_and_saturates():
    beam = GaussianBeam()
    fmap = FocusMap(beam, (0.01, 0.5))
    for d in (0.02, 0.1, 0.3):
        got, side = fmap.distance_m(beam.peak_intensity_w_per_m2(d))
        assert side == 0 and math.isclose(got, d, rel_tol=1e-9)
    assert fmap.distance_m(1e12) == (0.01, 1)
    assert fmap.distance_m(1.0) == (0.5, -1)
    assert fmap.distance_m(float("nan"))[1] == -1  # NaN never reaches the robot


def test_trial_config_rejects_bad_input():
    with pytest.raises(ParameterError, match="controller"):
        TrialConfig(controller="bang-bang")
    with pytest.raises(ParameterError, match="seed"):
        TrialConfig(bench=BenchConfig(seed=-1))
    with pytest.raises(ParameterError, match="task"):
        TrialConfig(task=Profile())
    with pytest.raises(ParameterError, match="bench"):
        TrialConfig(bench=get_tissue("gelatin"))


def test_trial_config_is_bench_task_and_controller():
    cfg = TrialConfig(controller="pi")
    assert cfg.controller.spec == "pi" and cfg.bench == BenchConfig() and cfg.task == SpotTaskConfig()
    task = cfg.make_task()
    assert task.profile == Profile() and task.initial_c == cfg.bench.specimen.initial_temperature_c


def test_paper_initial_values_on_gelatin_give_a_sensible_first_second(robot):
    cfg = TrialConfig(bench=BenchConfig(specimen=get_tissue("gelatin")), task=SpotTaskConfig(Profile(ramp_s=20.0, hold_s=70.0)))
    trial = Trial(cfg, robot)
    trial.task.duration_s = 1.0  # the paper's profile, run for its first second only
    res = trial.run()
    s = res.series
    first = s["time_s"] <= 1.0
    t_true = s["t_true_c"][first]
    assert np.all(np.isfinite(t_true))
    # The first second against the semi-infinite body under the delivered peak irradiance I(t) (the
    # series' own record of the light, per tick): surface rise D[I](t) = sum_j I_j 2 (sqrt(t - t_j)
    # - sqrt(t - t_j - dt)) / sqrt(pi kappa c_v) (Duhamel).  The spot (radius > 5 mm) is far wider
    # than the 1 mm diffusion length, so this is the centre's rise but for two losses, each bounded:
    # the top face's convection, at most h max(rise) D[1](t), and the absorption below the surface,
    # which lowers the surface by at most I / (mu_a kappa).  The solver's grid adds < 1 %.
    sp = cfg.bench.specimen
    kappa, cv = sp.conductivity_w_per_m_k, sp.heat_capacity_j_per_m3_k
    dt = 0.01
    t, irr = s["time_s"][first], s["i_delivered_w_per_m2"][first]
    rise = t_true - sp.initial_temperature_c
    lag = t[:, None] - t[None, :]  # t_n - t_j
    kernel = 2.0 * (np.sqrt(np.clip(lag, 0.0, None)) - np.sqrt(np.clip(lag - dt, 0.0, None))) / math.sqrt(math.pi * kappa * cv)
    duhamel = kernel @ irr
    d_one = 2.0 * np.sqrt(t / (math.pi * kappa * cv))
    from lasertwin.physics.bioheat import EFFECTIVE_SURFACE_H_W_PER_M2_K as h

    assert np.all(rise <= 1.01 * duhamel + 1e-9)
    lower = 0.99 * duhamel - h * rise.max() * d_one - irr.max() / (sp.absorption_per_m * kappa)
    assert np.all(rise >= lower)
    assert res.status == "ok"


def test_absorbed_energy_matches_delivered_power(robot):
    cfg = TrialConfig(task=SpotTaskConfig(SHORT))
    trial = Trial(cfg, robot)
    trial.run()
    # what the solver absorbed equals what the footprints delivered into the block (1 - exp(-mu_a D))
    ledger = trial.solver.energy
    assert ledger.absorbed_j > 0
    stored = trial.solver.stored_energy_j
    lost = sum(ledger.lost_j.values())
    assert math.isclose(stored, ledger.absorbed_j - lost, rel_tol=1e-9, abs_tol=1e-9)


def test_trials_are_deterministic_and_snapshots_do_not_change_them(robot):
    cfg = TrialConfig(bench=BenchConfig(seed=5), task=SpotTaskConfig(SHORT))
    a = run_trial(cfg, robot)
    b = run_trial(cfg, robot, snapshot_period_s=0.5)
    for key in ("t_measured_c", "t_true_c", "d_f_actual_m", "a_r"):
        np.testing.assert_array_equal(a.series[key], b.series[key])
    assert len(b.snapshots) == 6 and not a.snapshots
    c = run_trial(replace(cfg, bench=replace(cfg.bench, seed=6)), robot)
    assert not np.array_equal(a.series["t_measured_c"], c.series["t_measured_c"], equal_nan=True)


def test_the_robot_follows_the_controller(robot):
    res = run_trial(TrialConfig(task=SpotTaskConfig(Profile(ramp_s=3.0, hold_s=2.0))), robot)
    s = res.series
    # d_f actual lags the command by the Cartesian limits, never leaves the robot's range
    lo, hi = robot.focus_range_m
    assert np.all(s["d_f_actual_m"] >= lo - 1e-3) and np.all(s["d_f_actual_m"] <= hi + 1e-3)
    assert np.nanmax(np.abs(np.diff(s["d_f_actual_m"]))) <= 0.3 * 0.01 * 1.05  # 0.3 m/s over 10 ms
    # the delivered intensity is the beam's at the actual distance, less the Fresnel reflectance
    # (normal incidence: the fibre is held vertical, the tilt's O(theta^2) change of R is < 1e-7)
    from lasertwin.physics.optics import normal_reflectance

    beam = res.config.bench.beam
    expected = beam.peak_intensity_w_per_m2(s["d_f_actual_m"]) * (1.0 - normal_reflectance())
    np.testing.assert_allclose(s["i_delivered_w_per_m2"], expected, rtol=1e-7)


def test_metrics_from_a_known_series():
    from lasertwin.apps.trial import trial_metrics

    p = Profile(target_c=50.0, ramp_s=1.0, hold_s=2.0)
    t = np.arange(0.0, 3.0, 0.01)
    r = p.reference_c(t, 20.0)
    true = r + np.where(t < 2.0, 2.0, 0.5)  # 2 K hot until t = 2 s, then 0.5 K: settles at 1 s into the hold
    meas = true - 0.25
    s = {"time_s": t, "reference_c": r, "reference_measured_c": r, "t_true_c": true, "t_measured_c": meas,
         "d_f_actual_m": np.linspace(0.2, 0.3, t.size)}
    m = trial_metrics(s, p)
    assert math.isclose(m["settling_time_s"], 1.0, abs_tol=1e-9)
    assert math.isclose(m["overshoot_k"], 2.0) and math.isclose(m["max_true_c"], 52.0)
    frac_hot = np.mean(t < 2.0)
    assert math.isclose(m["rmse_true_k"], math.sqrt(frac_hot * 4.0 + (1 - frac_hot) * 0.25), rel_tol=1e-12)
    assert math.isclose(m["rmse_measured_k"], math.sqrt(frac_hot * 1.75**2 + (1 - frac_hot) * 0.25**2), rel_tol=1e-12)
    assert (m["d_f_min_m"], m["d_f_max_m"]) == (0.2, 0.3)
    never = dict(s, t_true_c=r + 3.0)
    assert math.isnan(trial_metrics(never, p)["settling_time_s"])


def test_focus_map_inline_eq2_is_the_beams_eq2():
    # the loop's inline Eq. 2 must give the beam's distance_for_peak_intensity bit for bit
    beam = GaussianBeam()
    fmap = FocusMap(beam, (0.01, 0.5))
    lo, hi = fmap.limits.low_w_per_m2, fmap.limits.high_w_per_m2
    for value in np.geomspace(lo, hi, 97).tolist() + [lo, hi]:
        d, side = fmap.distance_m(value)
        assert side == 0
        assert d == float(np.clip(beam.distance_for_peak_intensity(value).distance_m, 0.01, 0.5))
    assert fmap.distance_m(2.0 * hi) == (0.01, 1)
    assert fmap.distance_m(0.5 * lo) == (0.5, -1)


def test_a_long_trial_on_a_thin_specimen_feels_the_table_under_it():
    """The default boundary holds the bottom face at the specimen's initial temperature (the
    table): on a 3 mm specimen a 60 s trial loses a large share of its absorbed energy through it,
    and with the bottom insulated that share stays in the block and the surface runs hotter for
    the same commands.  (An insulated default would pass every trial on the study's 20 mm blocks,
    whose bottom the heat barely reaches in 90 s.)"""
    from lasertwin.physics.bioheat import Boundary, Face, Grid

    thin = Grid.graded(size_m=(0.04, 0.04, 3e-3))
    profile = Profile(ramp_s=10.0, hold_s=50.0)
    # the same fixed-intensity commands on both, so only the bottom face differs
    base = TrialConfig(bench=BenchConfig(fidelity="fast", grid=thin), task=SpotTaskConfig(profile), controller="fixed")
    table = run_trial(base)
    insulated = run_trial(replace(base, bench=replace(base.bench, boundary=Boundary(bottom=Face.insulated()))))
    assert table.status == insulated.status == "ok"
    e, e_ins = table.energy, insulated.energy
    assert e.lost_j["bottom"] > 0.2 * e.absorbed_j  # the table takes a large share (about 30 %)
    assert abs(e_ins.lost_j["bottom"]) < 1e-9 * e_ins.absorbed_j
    assert e.absorbed_j == pytest.approx(e_ins.absorbed_j, rel=1e-9)  # same light in
    # held heat shows at the surface: the insulated block ends hotter
    assert insulated.series["t_true_c"][-1] > table.series["t_true_c"][-1] + 1.0
