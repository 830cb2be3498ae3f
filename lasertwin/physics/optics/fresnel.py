"""Fresnel reflection at the tissue surface for the CO2 beam (10.6 um), unpolarised.

Values and where they come from (docs/parameters.md): the refractive index of the tissue surface
is that of water at 10.6 um, n + ik ~ 1.18 + 0.07i (Hale & Querry 1973, Appl. Opt. 12, 555;
k = mu_a lambda / (4 pi) with mu_a ~ 8.3e4 1/m agrees), giving a normal-incidence reflectance
((n-1)^2 + k^2)/((n+1)^2 + k^2) ~ 0.78 %.  Water-rich tissue is taken as water; bone (10-20 %
water) is the least certain.
"""

from __future__ import annotations

import cmath
import math
from typing import Any

import numpy as np

from lasertwin.common import validate as check
from lasertwin.exceptions import ParameterError

__all__ = [
    "WATER_REFRACTIVE_INDEX",
    "REFLECTION_MODES",
    "fresnel_reflectance",
    "normal_reflectance",
    "fresnel",
    "index_arg",
]

#: Complex refractive index n + ik of water at 10.6 um (Hale & Querry 1973), used for tissue.
WATER_REFRACTIVE_INDEX = complex(1.18, 0.07)
#: "fresnel": angle-dependent unpolarised reflectance from the complex index; "normal": the
#: normal-incidence value at every angle; "none": no reflection (all power enters the tissue).
REFLECTION_MODES = ("fresnel", "normal", "none")


def fresnel_reflectance(incidence_angle_rad: Any, refractive_index: complex = WATER_REFRACTIVE_INDEX) -> float:
    """Unpolarised Fresnel reflectance (|r_s|^2 + |r_p|^2)/2 from air into a medium of complex
    index n + ik (k >= 0 absorbing) at an incidence angle in [0, pi/2] [rad]."""
    theta = check.in_range("incidence_angle_rad", incidence_angle_rad, 0.0, math.pi / 2, "rad")
    return fresnel(math.cos(theta), math.sin(theta), index_arg(refractive_index))


def normal_reflectance(refractive_index: complex = WATER_REFRACTIVE_INDEX) -> float:
    """Normal-incidence reflectance ((n-1)^2 + k^2)/((n+1)^2 + k^2); 0.78 % for water at 10.6 um."""
    n = index_arg(refractive_index)
    return ((n.real - 1.0) ** 2 + n.imag**2) / ((n.real + 1.0) ** 2 + n.imag**2)


def fresnel(cos_t: Any, sin_t: Any, n: complex) -> Any:
    """Unpolarised reflectance at the incidence angle of cosine ``cos_t`` and sine ``sin_t``, index
    ``n`` + ik (unchecked: the footprint's hot path); scalars, or arrays of angles (the scan
    head's sub-step poses)."""
    # q = N cos(theta_t) = sqrt(N^2 - sin^2): the principal root has Im >= 0, the decaying wave.
    n2 = n * n
    d = n2 - sin_t * sin_t
    q = cmath.sqrt(d) if isinstance(d, complex) else np.sqrt(d)
    rs = (cos_t - q) / (cos_t + q)
    rp = (n2 * cos_t - q) / (n2 * cos_t + q)
    return 0.5 * (abs(rs) ** 2 + abs(rp) ** 2)


def index_arg(value: Any) -> complex:
    """``value`` as a checked refractive index n + ik (finite n > 0, k >= 0)."""
    try:
        n = complex(value)
    except (TypeError, ValueError):
        raise ParameterError("refractive_index", value, "a complex number n + ik") from None
    if not (math.isfinite(n.real) and math.isfinite(n.imag)) or n.real <= 0.0 or n.imag < 0.0:
        raise ParameterError("refractive_index", value, "n + ik with finite n > 0 and k >= 0")
    return n
