"""ABC-SMC machinery on a Gaussian whose ABC posterior is known in closed form; the twin's
calibration spec, its statistics and its errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lasertwin.apps.calibrate import PAPER_RMSE_K, CalibrationSpec, TwinModel, observed_statistics, parse_calibration, run_abc, series_statistics, weighted_quantile
from lasertwin.exceptions import ParameterError
from lasertwin.apps.calibrate.triallog import TrialLog, TrialLogError, write_trial_log

SIGMA, N_OBS, YBAR = 1.0, 25, 0.7
S = SIGMA / math.sqrt(N_OBS)  # SD of the sufficient statistic (the sample mean)


def gaussian_mean(params):
    # the sample mean of N_OBS draws of N(mu, SIGMA^2), seeded by the parameter (reproducible)
    rng = np.random.default_rng(int(abs(params["mu"]) * 1e12) % 2**32)
    return {"ybar": params["mu"] + S * rng.standard_normal()}


def test_abc_smc_recovers_the_closed_form_posterior_and_resumes(tmp_path):
    """Flat prior on mu, data ybar: the exact posterior is N(ybar, S^2).  ABC accepting
    |ybar_sim - ybar| <= eps samples that convolved with U(-eps, eps): mean ybar, variance
    S^2 + eps^2/3 (closed form at the final eps)."""
    db = tmp_path / "abc.db"
    first = run_abc(gaussian_mean, {"mu": (-3.0, 3.0)}, {"ybar": YBAR}, db, population=60, generations=2,
                    adaptive_distance=False, progress=False)
    assert first.generations == 2
    post = run_abc(gaussian_mean, {"mu": (-3.0, 3.0)}, {"ybar": YBAR}, db, population=60, generations=3,
                   adaptive_distance=False, progress=False)
    assert post.generations == 3 and post.simulations > first.simulations  # continued, not restarted
    assert post.epsilon < first.epsilon
    ess = 1.0 / np.sum(post.weights**2)
    expected_sd = math.sqrt(S**2 + post.epsilon**2 / 3.0)
    assert abs(post.mean()[0] - YBAR) < 3.0 * expected_sd / math.sqrt(ess)
    assert post.sd()[0] == pytest.approx(expected_sd, rel=0.25)  # ~2.5 SE of an SD at ESS ~50
    assert np.sum(post.weights) == pytest.approx(1.0)


def test_weighted_quantile():
    v = np.arange(1.0, 5.0)
    assert weighted_quantile(v, np.ones(4), 0.5) == pytest.approx(2.5)
    assert weighted_quantile(v, np.array([0.0, 0.0, 1.0, 0.0]), 0.3) == pytest.approx(3.0)


def test_series_statistics_are_window_means():
    t = np.arange(100) * 0.1  # 10 s
    temps = 20.0 + t
    stats = series_statistics([(t, temps, np.full(100, 0.25), temps - 1.0)], bins=5, duration_s=10.0)
    assert stats["T_00"] == pytest.approx(np.mean(temps[:20]))
    assert stats["T_04"] == pytest.approx(np.mean(temps[80:]))
    assert stats["d_02"] == pytest.approx(250.0)  # mm
    assert stats["rmse"] == pytest.approx(1.0)


def test_spec_defaults_to_the_paper_and_checks_its_input(tmp_path):
    spec = CalibrationSpec(tissues=("gelatin", "liver"), unknowns=("laser_power",))
    obs, duration, _ = observed_statistics(spec)
    assert obs == {"gelatin_rmse_mean": PAPER_RMSE_K["gelatin"][0], "gelatin_rmse_sd": PAPER_RMSE_K["gelatin"][1],
                   "liver_rmse_mean": 1.95, "liver_rmse_sd": 0.09} and duration is None
    with pytest.raises(ParameterError, match="per-tissue"):
        CalibrationSpec(tissues=("gelatin", "liver"), unknowns=("absorption",))
    with pytest.raises(ParameterError, match="unknown"):
        parse_calibration({"calibrate": {"unknowns": ["power"]}})
    with pytest.raises(ParameterError, match=r"\[target\] bin"):
        parse_calibration({"target": {"bin": 3}})
    with pytest.raises(ParameterError, match="files"):
        parse_calibration({"target": {"kind": "logs", "files": ["none*.csv"]}}, root=tmp_path)


def test_logs_target_reads_the_logs_and_checks_the_profile(tmp_path):
    t = np.arange(0.0, 3.0, 0.01)
    write_trial_log(tmp_path / "a.csv", TrialLog(t, 21.0 + t, np.full(t.size, 0.25), None))
    data = {"calibrate": {"unknowns": ["laser_power"]}, "target": {"kind": "logs", "files": ["*.csv"], "bins": 3},
            "base": {"profile.ramp_s": 1.0, "profile.hold_s": 2.0}}
    spec = parse_calibration(data, root=tmp_path)
    obs, duration, with_r = observed_statistics(spec)
    assert duration == pytest.approx(2.99) and not with_r and set(obs) == {"T_00", "T_01", "T_02", "d_00", "d_01", "d_02"}
    data["base"]["profile.hold_s"] = 1.0
    with pytest.raises(ParameterError, match="profile"):
        observed_statistics(parse_calibration(data, root=tmp_path))
    (tmp_path / "a.csv").write_text("time_s,t_peak_c,d_f_m\n0,20,0.3\n0.1,x,0.3\n")
    data["base"]["profile.hold_s"] = 2.0
    with pytest.raises(TrialLogError, match="line 3, column t_peak_c"):
        observed_statistics(parse_calibration(data, root=tmp_path))


def test_twin_model_maps_prior_coordinates_to_values():
    spec = CalibrationSpec(unknowns=("laser_power", "surface_h"))
    model = TwinModel(spec)
    assert spec.bounds()["surface_h"] == pytest.approx((1.0, math.log10(500.0)))
    assert model.values({"laser_power": 0.9, "surface_h": 2.0}) == pytest.approx({"laser_power": 0.9, "surface_h": 100.0})


def test_a_resumed_run_reproduces_the_uninterrupted_one_exactly(tmp_path):
    """One worker: 3 generations in one go, and 2 then a resume to 3, give the same particles,
    weights, epsilon and number of model runs (each generation seeded from (seed, t) and run
    from the history on disk)."""
    kw = dict(population=30, adaptive_distance=True, progress=False, seed=5)
    whole = run_abc(gaussian_mean, {"mu": (-3.0, 3.0)}, {"ybar": YBAR}, tmp_path / "a.db", generations=3, **kw)
    run_abc(gaussian_mean, {"mu": (-3.0, 3.0)}, {"ybar": YBAR}, tmp_path / "b.db", generations=2, **kw)
    resumed = run_abc(gaussian_mean, {"mu": (-3.0, 3.0)}, {"ybar": YBAR}, tmp_path / "b.db", generations=3, **kw)
    assert resumed.generations == whole.generations == 3
    np.testing.assert_array_equal(resumed.samples, whole.samples)
    np.testing.assert_array_equal(resumed.weights, whole.weights)
    assert (resumed.epsilon, resumed.simulations) == (whole.epsilon, whole.simulations)
    other = run_abc(gaussian_mean, {"mu": (-3.0, 3.0)}, {"ybar": YBAR}, tmp_path / "c.db", generations=3,
                    **{**kw, "seed": 6})
    assert not np.array_equal(other.samples, whole.samples)  # the seed matters: the equality above is not vacuous


@pytest.mark.parametrize("content", [b"not a database at all\n" * 50, b"SQLite format 3\x00" + b"\xff" * 4000])
def test_a_corrupt_history_is_refused_not_restarted(tmp_path, content):
    from lasertwin.exceptions import OutputError

    db = tmp_path / "abc.db"
    db.write_bytes(content)
    with pytest.raises(OutputError, match="not a readable pyabc history"):
        run_abc(gaussian_mean, {"mu": (-3.0, 3.0)}, {"ybar": YBAR}, db, population=10, generations=1, progress=False)
    assert db.read_bytes() == content  # left as it was


def test_marginal_unknowns_are_drawn_from_their_priors_per_run_and_leave_the_specimens_alone(monkeypatch):
    """A marginal unknown is integrated out, not calibrated: every model run draws it afresh from its
    prior, as a pure function of the particle (a rerun gives the same draw), and the specimens and
    camera seeds stay those of the same particle without it."""
    import lasertwin.apps.calibrate.spec as spec_mod

    seen = []

    class _Result:
        def __init__(self, cfg):
            seen.append((cfg.bench.beam.power_w, cfg.bench.seed, cfg.bench.specimen.conductivity_w_per_m_k))
            self.metrics = {"rmse_measured_k": cfg.bench.beam.power_w}

    monkeypatch.setattr(spec_mod, "_run_trial", _Result)
    plain = TwinModel(CalibrationSpec(unknowns=("gain_scale",), tissues=("gelatin",), trials=3, fidelity="fast"))
    marg = TwinModel(CalibrationSpec(unknowns=("gain_scale",), marginal=("laser_power",), tissues=("gelatin",), trials=3,
                                     fidelity="fast"))
    powers = []
    for g in (0.5, 1.0, 2.0, 3.0):
        seen.clear()
        plain({"gain_scale": g})
        base = list(seen)
        seen.clear()
        out = marg({"gain_scale": g})
        assert [s[1:] for s in seen] == [b[1:] for b in base]  # same specimens and camera seeds
        assert len({s[0] for s in seen}) == 1  # one rig per run: its three trials share the draw
        assert 0.7 <= seen[0][0] <= 1.05 and out["gelatin_rmse_mean"] == pytest.approx(seen[0][0])
        powers.append(seen[0][0])
        seen.clear()
        marg({"gain_scale": g})
        assert seen[0][0] == powers[-1]  # a pure function of the particle
    assert len(set(powers)) == 4  # a fresh draw per particle
    assert {b[0] for b in base} == {0.88}  # without it the rig's nominal power


def test_marginal_unknowns_are_checked():
    with pytest.raises(ParameterError, match="marginal"):
        CalibrationSpec(unknowns=("gain_scale", "laser_power"), marginal=("laser_power",))
    with pytest.raises(ParameterError, match="unknown"):
        CalibrationSpec(unknowns=("gain_scale",), marginal=("no_such_thing",))
    a = CalibrationSpec(unknowns=("gain_scale",))
    b = CalibrationSpec(unknowns=("gain_scale",), marginal=("laser_power",))
    assert a.fingerprint != b.fingerprint
