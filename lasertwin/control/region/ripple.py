"""How much a spot circling the disc must make its surface pulse: the closed form behind the
region goal's +-2 K band (see the README, "Region heating").

A point of the surface at radius r from the centre of a circle of radius rho, on which a Gaussian
spot of 1/e^2 radius w turns at angular rate omega, receives an irradiance that is periodic in
time.  Its mean is the ring's angle-averaged irradiance, and its component at the turning rate
has the relative amplitude

    m(x) = 2 I1(x) / I0(x),   x = 4 r rho / w^2

(the Fourier series of exp(x cos phi) is I0(x) + 2 sum_n In(x) cos(n phi)).  The surface's
answer to a heat source mu_a q exp(-mu_a z) exp(i omega t) in a half-space with conductivity
kappa, diffusivity alpha and a surface loss h is, exactly,

    T(0) / q = mu_a / ((mu_a + k) (kappa k + h)),   k = sqrt(i omega / alpha),

so the point's temperature swings at the turning rate by |T(0)/q| m(x) q_mean(r), whatever the
controller does: only a faster turn (omega is at most sqrt(a / rho) under the arm's acceleration
a) or a smaller modulation (a spot wider than the ring, which heats the centre more than the
rim) lowers it.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.special import i0e, i1e

from lasertwin.common import validate as check
from lasertwin.physics.tissue import Tissue

__all__ = ["periodic_surface_gain_k_per_w_m2", "ring_modulation", "max_turn_rate_rad_per_s"]


def periodic_surface_gain_k_per_w_m2(tissue: Tissue, omega_rad_per_s: float, h_w_per_m2_k: float) -> float:
    """|T(0) / q| [K per W/m^2]: the surface temperature's amplitude per unit amplitude of an
    irradiance modulated at ``omega_rad_per_s`` [rad/s] on a half-space of ``tissue`` with the
    surface loss ``h_w_per_m2_k`` [W/(m^2 K)] (module docstring; exact, laterally uniform)."""
    w = check.positive("omega_rad_per_s", omega_rad_per_s, "rad/s")
    h = check.non_negative("h_w_per_m2_k", h_w_per_m2_k, "W/(m^2 K)")
    kappa = tissue.conductivity_w_per_m_k
    alpha = kappa / tissue.heat_capacity_j_per_m3_k
    mu = tissue.absorption_per_m
    k = np.sqrt(1j * w / alpha)
    return float(abs(mu / ((mu + k) * (kappa * k + h))))


def ring_modulation(r_m: np.ndarray | float, ring_radius_m: float, spot_radius_m: float) -> np.ndarray:
    """m(x) = 2 I1(x) / I0(x), x = 4 r rho / w^2: the amplitude of the irradiance's component at
    the turning rate at radius ``r_m`` [m], relative to its mean (module docstring)."""
    rho = check.non_negative("ring_radius_m", ring_radius_m, "m")
    w = check.positive("spot_radius_m", spot_radius_m, "m")
    x = 4.0 * np.asarray(r_m, dtype=float) * rho / (w * w)
    return 2.0 * i1e(x) / i0e(x)  # the exponential scalings cancel


def max_turn_rate_rad_per_s(ring_radius_m: float, max_accel_m_per_s2: float, max_speed_m_per_s: float) -> float:
    """The fastest turn on a circle of radius ``ring_radius_m`` [m] under the arm's acceleration
    and speed limits: min(sqrt(a / rho), v / rho) [rad/s]."""
    rho = check.positive("ring_radius_m", ring_radius_m, "m")
    a = check.positive("max_accel_m_per_s2", max_accel_m_per_s2, "m/s^2")
    v = check.positive("max_speed_m_per_s", max_speed_m_per_s, "m/s")
    return min(math.sqrt(a / rho), v / rho)
