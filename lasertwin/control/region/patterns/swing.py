"""How far a point's surface swings about its time average under a periodic pattern, in closed
form, and how that falls with the pattern's rate.

A point at (x, y) receives an irradiance I(t) that repeats with the pattern's period 1 / f: the
spot's Gaussian at the point, times the power along the path.  Its Fourier series
I(t) = sum_n I_n exp(i n omega t), omega = 2 pi f, is taken by the FFT of one period's samples.
The surface's answer to a source mu_a I_n exp(-mu_a z) exp(i n omega t) in a half-space of
conductivity kappa and diffusivity alpha with a surface loss h is exactly

    T_n / I_n = H(n omega) = mu_a / ((mu_a + k) (kappa k + h)),   k = sqrt(i n omega / alpha)

(:mod:`lasertwin.control.region.ripple` gives its modulus and the test against the solver), so
the periodic swing is T(t) - mean = sum_{n != 0} H(n omega) I_n exp(i n omega t).  The source is
taken laterally uniform about the point: the heat's lateral reach at the fundamental,
sqrt(2 alpha / omega), is 20-40 um at 25-100 Hz on soft tissue, against a spot radius of 0.5 mm
or more, so this is exact to that ratio, and lateral diffusion only lowers the swing.  |H| falls
as (n omega)^(-1/2) while k << mu_a and as (n omega)^(-1) beyond, so raising the rate lowers the
swing at every point (:func:`swing_k`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from lasertwin.common import validate as check
from lasertwin.physics.tissue import Tissue
from .base import ScanPattern

__all__ = ["surface_transfer", "point_irradiance", "swing_k"]


def surface_transfer(tissue: Tissue, omega_rad_per_s: np.ndarray, h_w_per_m2_k: float) -> np.ndarray:
    """H(omega) [K per W/m^2], complex (module docstring); H(0) is left 0 (the mean is the solver's)."""
    w = np.asarray(omega_rad_per_s, dtype=float)
    h = check.non_negative("h_w_per_m2_k", h_w_per_m2_k, "W/(m^2 K)")
    kappa = tissue.conductivity_w_per_m_k
    alpha = kappa / tissue.heat_capacity_j_per_m3_k
    mu = tissue.absorption_per_m
    k = np.sqrt(1j * w / alpha)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = mu / ((mu + k) * (kappa * k + h))
    return np.where(w > 0.0, out, 0.0)


def point_irradiance(pattern: ScanPattern, points_m: np.ndarray, spot_radius_m: float, power_w: np.ndarray | float,
                     n_samples: int) -> np.ndarray:
    """(n_points, n_samples) the irradiance [W/m^2] at each point (offsets from the aim [m],
    (n_points, 2)) at the middles of ``n_samples`` equal parts of one period; ``power_w`` [W] is
    the peak power, a number or one per sample (the pattern's power fraction is applied)."""
    n = check.integer("n_samples", n_samples, 8)
    w = check.positive("spot_radius_m", spot_radius_m, "m")
    t = (np.arange(n) + 0.5) * (pattern.period_s / n)
    p = pattern.offset_m(t)
    f = pattern.power_fraction(t) * np.broadcast_to(np.asarray(power_w, dtype=float), (n,))
    pts = np.asarray(points_m, dtype=float).reshape(-1, 2)
    d2 = (pts[:, None, 0] - p[None, :, 0]) ** 2 + (pts[:, None, 1] - p[None, :, 1]) ** 2
    return 2.0 * f[None, :] / (math.pi * w * w) * np.exp(-2.0 * d2 / (w * w))


def swing_k(tissue: Tissue, h_w_per_m2_k: float, pattern: ScanPattern, points_m: np.ndarray, spot_radius_m: float,
            power_w: np.ndarray | float, transmission: float, n_samples: int = 2048) -> tuple[np.ndarray, np.ndarray]:
    """(largest rise above the time average [K], largest fall below it [K]) (n_points,) of each
    point's surface under the pattern at ``power_w`` [W] (peak, a number or one per sample) with
    the transmitted share ``transmission`` (module docstring)."""
    tr = check.in_range("transmission", transmission, 0.0, 1.0)
    i_t = tr * point_irradiance(pattern, points_m, spot_radius_m, power_w, n_samples)
    spec = np.fft.rfft(i_t, axis=1)
    n = i_t.shape[1]
    omega = 2.0 * math.pi * pattern.rate_hz * np.arange(spec.shape[1])
    t_dev = np.fft.irfft(spec * surface_transfer(tissue, omega, h_w_per_m2_k)[None, :], n=n, axis=1)
    return t_dev.max(axis=1), -t_dev.min(axis=1)
