"""The error structure of a spot trial (lasertwin.tasks.errors), on series with known answers."""

import math

import numpy as np
import pytest

from lasertwin.tasks.errors import ERROR_KEYS, dominant_frequency_hz, error_structure, summarise_structure

DT = 0.01


def _series(ramp_s=10.0, hold_s=20.0, amp_k=0.5, freq_hz=2.0, bump_k=4.0, drop_every=0, latency_ticks=0):
    t = np.arange(0.0, ramp_s + hold_s, DT)
    t_exp = t - latency_ticks * DT
    r = np.where(t_exp < ramp_s, 20.0 + 30.0 * t_exp / ramp_s, 50.0)
    err = np.where(t_exp < ramp_s, bump_k * np.exp(-((t_exp - 1.0) / 0.3) ** 2), amp_k * np.sin(2 * np.pi * freq_hz * t_exp))
    meas = r + err
    age = np.full_like(t, latency_ticks * DT)
    if drop_every:
        lost = np.arange(t.size) % drop_every == 0
        meas[lost] = np.nan
        age[lost] = np.nan
    d = np.where(t < ramp_s, 0.3, 0.2 + 1e-3 * (np.arange(t.size) % 2))  # a 1 mm two-tick chatter in the hold
    return {"time_s": t, "t_measured_c": meas, "reference_measured_c": r, "frame_age_s": age, "d_f_command_m": d}, err, t_exp


def test_hold_rmse_sd_and_frequency_of_a_sine():
    s, err, t_exp = _series()
    e = error_structure(s, 10.0)
    assert set(e) == set(ERROR_KEYS)
    # a sine of amplitude A over whole cycles: RMS = SD = A / sqrt(2)
    assert e["rmse_hold_k"] == pytest.approx(0.5 / math.sqrt(2), rel=1e-3)
    assert e["hold_sd_k"] == pytest.approx(0.5 / math.sqrt(2), rel=2e-3)
    assert e["hold_frequency_hz"] == pytest.approx(2.0, abs=1.0 / 20.0)  # one bin of a 20 s record


def test_ramp_rmse_overshoot_and_early_share():
    s, err, t_exp = _series()
    e = error_structure(s, 10.0)
    ramp = t_exp < 10.0
    assert e["rmse_ramp_k"] == pytest.approx(math.sqrt(np.mean(err[ramp] ** 2)), rel=1e-12)
    assert e["initial_overshoot_k"] == pytest.approx(4.0, rel=1e-3)  # the bump's peak
    early = np.sum(err[t_exp < 5.0] ** 2) / np.sum(err ** 2)
    assert e["early_error_share"] == pytest.approx(early, rel=1e-12)
    assert 0.0 < e["early_error_share"] < 1.0


def test_a_trial_that_stays_below_r_has_no_initial_overshoot():
    s, _, _ = _series(bump_k=-3.0)
    assert error_structure(s, 10.0)["initial_overshoot_k"] == 0.0


def test_chatter_is_the_rms_frame_to_frame_step_in_the_hold():
    s, _, _ = _series()
    # the command alternates by 1 mm every tick in the hold; the ramp's constant command adds nothing
    assert error_structure(s, 10.0)["d_f_chatter_m"] == pytest.approx(1e-3, rel=1e-9)


def test_lost_frames_and_latency_are_read_at_the_exposure_time():
    s, err, t_exp = _series(drop_every=7, latency_ticks=2)
    e = error_structure(s, 10.0)
    assert e["hold_frequency_hz"] == pytest.approx(2.0, abs=0.05)
    assert e["rmse_hold_k"] == pytest.approx(0.5 / math.sqrt(2), rel=5e-3)
    # the split uses the exposure time: with 2 ticks of latency the last 2 ramp frames arrive in the hold
    assert e["initial_overshoot_k"] == pytest.approx(4.0, rel=1e-3)


def test_too_short_a_hold_gives_nan_not_a_number_from_noise():
    s, _, _ = _series(hold_s=0.1)
    e = error_structure(s, 10.0)
    assert math.isnan(e["hold_sd_k"]) and math.isnan(e["hold_frequency_hz"])
    assert math.isfinite(e["rmse_hold_k"])


def test_dominant_frequency_finds_the_larger_of_two_tones():
    t = np.arange(0.0, 30.0, DT)
    x = 0.2 * np.sin(2 * np.pi * 0.5 * t) + 1.0 * np.sin(2 * np.pi * 7.0 * t)
    assert dominant_frequency_hz(t, x) == pytest.approx(7.0, abs=1 / 30)
    assert math.isnan(dominant_frequency_hz(t, np.zeros_like(t)))


def test_summarise_structure_means_and_sds_leave_nans_out():
    trials = [dict.fromkeys(ERROR_KEYS, 1.0), dict.fromkeys(ERROR_KEYS, 3.0), dict.fromkeys(ERROR_KEYS, math.nan)]
    out = summarise_structure(trials)
    assert out["rmse_hold_k"] == {"mean": 2.0, "sd": pytest.approx(math.sqrt(2.0))}


@pytest.mark.parametrize("n", [16, 17, 500, 7001])
def test_periodogram_is_scipys_linear_detrended_spectrum(n):
    # The numpy periodogram in place of scipy.signal's (whose import costs a process most of a
    # second): the same frequencies to the bit, the same powers to rounding, the same peak, on
    # even and odd lengths (the Nyquist bin) and a trend on top of noise and a tone.
    from scipy.signal import periodogram

    from lasertwin.tasks.errors import _periodogram

    rng = np.random.default_rng(n)
    t = DT * np.arange(n)
    x = 3.0 + 0.8 * t + rng.normal(0.0, 0.3, n) + 0.5 * np.sin(2 * np.pi * 1.3 * t)
    f_ref, p_ref = periodogram(x, fs=1.0 / DT, detrend="linear", scaling="spectrum")
    f, p = _periodogram(x, 1.0 / DT)
    assert np.array_equal(f, f_ref)
    np.testing.assert_allclose(p, p_ref, rtol=1e-9, atol=1e-12 * p_ref.max())
    assert np.argmax(p[1:]) == np.argmax(p_ref[1:])
