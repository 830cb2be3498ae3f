"""The structure of a spot trial's tracking error, not only its RMSE.

The paper reports one RMSE per tissue over the whole trial.  Two trials with the same RMSE can fail
in different ways: a large overshoot at the start and a quiet hold, or a clean ramp and a hold that
wanders.  A twin that matches the paper's RMSE for the wrong reason predicts nothing, so every
trial also reports where its error lies:

* ``rmse_ramp_k`` / ``rmse_hold_k``: the measured RMSE (camera T_peak against r at the frame's
  exposure, as the paper's) over the frames exposed during the ramp and during the hold;
* ``hold_sd_k``: the SD of T_peak - r over the hold (the part of the hold's error that is not a
  steady offset);
* ``hold_frequency_hz``: the dominant frequency of T_peak - r over the hold: the peak of its
  periodogram (linear trend removed, zero frequency excluded) on the frames' uniform time grid;
* ``d_f_chatter_m``: the RMS frame-to-frame change of the d_f command over the hold (how hard the
  controller works the arm once it has settled);
* ``initial_overshoot_k``: the largest excess of T_peak over r during the ramp (0 if it never
  passes r);
* ``early_error_share``: the share of the trial's squared measured error in its first
  :data:`EARLY_WINDOW_S` seconds.

All are computed from the series the loop logs (both levels, both loops), in SI units.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["EARLY_WINDOW_S", "MIN_HOLD_SAMPLES", "ERROR_KEYS", "error_structure", "dominant_frequency_hz", "summarise_structure"]

#: [s] The start of a trial whose share of the squared error ``early_error_share`` reports.
EARLY_WINDOW_S = 5.0
#: Fewest fresh frames in the hold for its SD and dominant frequency (fewer: NaN).
MIN_HOLD_SAMPLES = 16
#: The figures :func:`error_structure` returns, in its order.
ERROR_KEYS = ("rmse_ramp_k", "rmse_hold_k", "hold_sd_k", "hold_frequency_hz", "d_f_chatter_m",
              "initial_overshoot_k", "early_error_share")


def dominant_frequency_hz(time_s: np.ndarray, values: np.ndarray) -> float:
    """The frequency [Hz] of the periodogram's highest non-zero bin of ``values`` sampled at
    ``time_s`` (increasing; gaps, such as lost frames, are filled linearly on the uniform grid of
    the median sample interval), after removing a linear trend.  NaN for fewer than
    :data:`MIN_HOLD_SAMPLES` samples or a constant signal."""
    t = np.asarray(time_s, dtype=float)
    x = np.asarray(values, dtype=float)
    if t.size < MIN_HOLD_SAMPLES:
        return math.nan
    dt = float(np.median(np.diff(t)))
    if not dt > 0.0:
        return math.nan
    grid = t[0] + dt * np.arange(int(round((t[-1] - t[0]) / dt)) + 1)
    xs = np.interp(grid, t, x)
    f, p = _periodogram(xs, 1.0 / dt)
    if f.size < 2 or not np.any(p[1:] > 0.0):
        return math.nan
    return float(f[1 + int(np.argmax(p[1:]))])


def _periodogram(x: np.ndarray, fs_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """(frequencies [Hz], one-sided power spectrum [units^2]) of ``x`` sampled at ``fs_hz`` after
    removing its least-squares line: scipy.signal.periodogram(x, fs, detrend="linear",
    scaling="spectrum") with numpy's FFT (the same frequencies to the bit, the same powers to
    rounding), without importing scipy.signal, which costs a process most of a second of CPU."""
    n = x.size
    k = np.arange(n, dtype=float) - 0.5 * (n - 1)
    centred = x - x.mean()
    slope = float(k @ centred) / float(k @ k) if n > 1 else 0.0
    power = np.abs(np.fft.rfft(centred - slope * k)) ** 2 / float(n * n)
    if n % 2 == 0:
        power[1:-1] *= 2.0  # the Nyquist bin has no negative twin
    else:
        power[1:] *= 2.0
    return np.fft.rfftfreq(n, 1.0 / fs_hz), power


def error_structure(series: dict[str, np.ndarray], ramp_s: float) -> dict[str, float]:
    """The error-structure figures of one spot trial (module docstring) from its logged series:
    ``time_s``, ``t_measured_c``, ``reference_measured_c``, ``frame_age_s`` (absent: frames read
    at their tick) and ``d_f_command_m`` (absent: no chatter figure);
    ``ramp_s`` [s] is the profile's ramp (the hold starts there)."""
    t = np.asarray(series["time_s"], dtype=float)
    err = np.asarray(series["t_measured_c"], dtype=float) - np.asarray(series["reference_measured_c"], dtype=float)
    ok = np.isfinite(err)
    age = np.asarray(series.get("frame_age_s", np.zeros_like(t)), dtype=float)
    t_exp = t - np.where(np.isfinite(age), age, 0.0)
    ramp = ok & (t_exp < ramp_s)
    hold = ok & (t_exp >= ramp_s)

    def rms(mask: np.ndarray) -> float:
        return float(np.sqrt(np.mean(err[mask] ** 2))) if mask.any() else math.nan

    total = float(np.sum(err[ok] ** 2))
    early = float(np.sum(err[ok & (t_exp < EARLY_WINDOW_S)] ** 2))
    n_hold = int(hold.sum())
    d_cmd = np.asarray(series.get("d_f_command_m", np.full_like(t, np.nan)), dtype=float)
    in_hold = t >= ramp_s
    steps = np.diff(d_cmd[in_hold]) if in_hold.sum() > 1 else np.array([])
    steps = steps[np.isfinite(steps)]
    return {
        "rmse_ramp_k": rms(ramp),
        "rmse_hold_k": rms(hold),
        "hold_sd_k": float(np.std(err[hold], ddof=1)) if n_hold >= MIN_HOLD_SAMPLES else math.nan,
        "hold_frequency_hz": dominant_frequency_hz(t_exp[hold], err[hold]) if n_hold >= MIN_HOLD_SAMPLES else math.nan,
        "d_f_chatter_m": float(np.sqrt(np.mean(steps ** 2))) if steps.size else math.nan,
        "initial_overshoot_k": float(max(0.0, np.max(err[ramp]))) if ramp.any() else math.nan,
        "early_error_share": early / total if total > 0.0 else math.nan,
    }


def summarise_structure(trials: list[dict[str, Any]]) -> dict[str, dict[str, float]]:
    """Mean and SD (ddof 1; 0 for one trial) over trials of each error-structure figure (NaNs
    left out; NaN if none is finite)."""
    out: dict[str, dict[str, float]] = {}
    for key in ERROR_KEYS:
        v = np.array([x.get(key, math.nan) for x in trials], dtype=float)
        v = v[np.isfinite(v)]
        out[key] = {"mean": float(v.mean()) if v.size else math.nan,
                    "sd": float(v.std(ddof=1)) if v.size > 1 else (0.0 if v.size else math.nan)}
    return out
