"""Tissue properties in SI units: the four specimen types of the paper and seeded specimen draws.

Every figure comes from docs/parameters.md (sources quoted beside each range).  A
specimen is one draw of all properties, uniformly and independently within each tissue's range:
the five trials of a tissue in the study are five specimens.

>>> import numpy as np
>>> liver = get_tissue("liver")
>>> specimen = sample_specimen("liver", np.random.default_rng(0))
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from types import MappingProxyType
from typing import Mapping

import numpy as np

from lasertwin.common import validate as check
from lasertwin.common.serial import OMIT_DEFAULT
from lasertwin.exceptions import ParameterError

__all__ = [
    "Tissue",
    "PropertyRange",
    "TISSUE_NAMES",
    "TISSUE_RANGES",
    "EXTRA_RANGES",
    "get_tissue",
    "sample_specimen",
]


@dataclass(frozen=True)
class Tissue:
    """Homogeneous tissue, as Eq. 1 of the paper sees it.

    Attributes:
        name: label of the tissue type.
        conductivity_w_per_m_k: thermal conductivity kappa, in [W/(m K)].
        heat_capacity_j_per_m3_k: volumetric heat capacity c_v, in [J/(m^3 K)].
        absorption_per_m: absorption coefficient mu_a at 10.6 um, in [1/m] (1/mu_a is the
            absorption depth; scattering is negligible for CO2 light in water-rich tissue).
        emissivity: LWIR (7.5-14 um) emissivity of the surface, in (0, 1].
        initial_temperature_c: uniform temperature of the specimen at t = 0, in [degC].
        conductivity_per_k: beta of kappa(T) = kappa (1 + beta (T - T0)), T0 the initial
            temperature, in [1/K], within [-0.01, 0.01] (0: constant kappa, today's solvers).
        wet_fraction: fraction of the top face that is wet and evaporates, in [0, 1] (acts only
            with the bench's evaporation on).

    The last two are not drawn by :func:`sample_specimen` (a specimen draw takes their tissue
    defaults, so the draws of the other properties are unchanged); their prior ranges are in
    :data:`EXTRA_RANGES`.
    """

    name: str
    conductivity_w_per_m_k: float
    heat_capacity_j_per_m3_k: float
    absorption_per_m: float
    emissivity: float
    initial_temperature_c: float = 21.0
    conductivity_per_k: float = field(default=0.0, metadata=OMIT_DEFAULT)
    wet_fraction: float = field(default=1.0, metadata=OMIT_DEFAULT)

    def __post_init__(self) -> None:
        for f in ("conductivity_w_per_m_k", "heat_capacity_j_per_m3_k", "absorption_per_m"):
            unit = {"conductivity_w_per_m_k": "W/(m K)", "heat_capacity_j_per_m3_k": "J/(m^3 K)",
                    "absorption_per_m": "1/m"}[f]
            object.__setattr__(self, f, check.positive(f, getattr(self, f), unit))
        object.__setattr__(
            self, "emissivity", check.in_range("emissivity", self.emissivity, 0.0, 1.0, lo_open=True)
        )
        object.__setattr__(
            self,
            "initial_temperature_c",
            check.in_range("initial_temperature_c", self.initial_temperature_c, -50.0, 100.0, "degC"),
        )
        object.__setattr__(self, "conductivity_per_k",
                           check.in_range("conductivity_per_k", self.conductivity_per_k, -0.01, 0.01, "1/K"))
        object.__setattr__(self, "wet_fraction", check.in_range("wet_fraction", self.wet_fraction, 0.0, 1.0))

    @property
    def diffusivity_m2_per_s(self) -> float:
        """Thermal diffusivity kappa / c_v, in [m^2/s]."""
        return self.conductivity_w_per_m_k / self.heat_capacity_j_per_m3_k

    @property
    def absorption_depth_m(self) -> float:
        """1/mu_a, in [m]."""
        return 1.0 / self.absorption_per_m

    def with_(self, **changes: float) -> "Tissue":
        """A copy with some properties changed (validated like a new one)."""
        return replace(self, **changes)


@dataclass(frozen=True)
class PropertyRange:
    """Plausible range of one property, its default and where the figure comes from."""

    low: float
    high: float
    default: float
    source: str

    def __post_init__(self) -> None:
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.low <= self.default <= self.high):
            raise ParameterError("PropertyRange", (self.low, self.default, self.high), "low <= default <= high, finite")


_EMISSIVITY_WET = PropertyRange(0.92, 0.98, 0.95, "water-rich tissue 0.92-0.98; skin 0.98 +- 0.01 (Steketee 1973)")
# Ex-vivo specimens rest at room temperature; the lab's room is not documented: an assumption.
_ROOM = PropertyRange(19.0, 23.0, 21.0, "assumed: ex-vivo specimen at room temperature")

_RANGES: dict[str, dict[str, PropertyRange]] = {
    "gelatin": {
        "absorption_per_m": PropertyRange(7.8e4, 8.4e4, 8.1e4, "derived from water (98 %), Hale & Querry; the lab's FEM code uses 2-4e4"),
        "conductivity_w_per_m_k": PropertyRange(0.52, 0.62, 0.57, "agar phantoms 0.52-0.57 (Menikou & Damianou 2017); lab code 0.62"),
        "heat_capacity_j_per_m3_k": PropertyRange(4.15e6, 4.3e6, 4.2e6, "~4.2 MJ/(m^3 K), lab code 4.2-4.3"),
        "emissivity": _EMISSIVITY_WET,
        "initial_temperature_c": _ROOM,
    },
    "liver": {
        "absorption_per_m": PropertyRange(5.7e4, 6.2e4, 5.95e4, "derived from water content 71-72 %"),
        "conductivity_w_per_m_k": PropertyRange(0.50, 0.52, 0.51, "bovine liver ~0.50-0.52"),
        "heat_capacity_j_per_m3_k": PropertyRange(3.5e6, 3.7e6, 3.6e6, "c = 3.41 J/(g K) (Haemmerich 2006) x rho 1.06 g/cm^3"),
        "emissivity": _EMISSIVITY_WET,
        "initial_temperature_c": _ROOM,
    },
    "bone": {
        "absorption_per_m": PropertyRange(1.0e4, 1.7e4, 1.35e4, "derived from water content 10-20 %; mineral absorption unsourced"),
        "conductivity_w_per_m_k": PropertyRange(0.28, 0.80, 0.30, "0.29 cancellous, 0.30 femur, 0.7-0.8 cortical (wide spread)"),
        "heat_capacity_j_per_m3_k": PropertyRange(2.8e6, 3.2e6, 3.05e6, "~3.05 MJ/(m^3 K) cancellous"),
        "emissivity": PropertyRange(0.90, 0.98, 0.94, "assumed: drier surface than soft tissue; unsourced"),
        "initial_temperature_c": _ROOM,
    },
    "muscle": {
        "absorption_per_m": PropertyRange(5.8e4, 6.4e4, 6.1e4, "derived from water content 73 %"),
        "conductivity_w_per_m_k": PropertyRange(0.47, 0.51, 0.49, "0.476 + 6e-4 T[degC] over 0-60 degC (Sweat 1973)"),
        "heat_capacity_j_per_m3_k": PropertyRange(3.45e6, 3.65e6, 3.56e6, "c = 3.39 J/(g K) x rho 1.05 g/cm^3"),
        "emissivity": _EMISSIVITY_WET,
        "initial_temperature_c": _ROOM,
    },
}

#: The four tissue types of the paper, in the paper's order.
TISSUE_NAMES: tuple[str, ...] = ("gelatin", "liver", "bone", "muscle")
#: Read-only view: tissue name -> property name -> PropertyRange.
TISSUE_RANGES: Mapping[str, Mapping[str, PropertyRange]] = MappingProxyType(
    {k: MappingProxyType(v) for k, v in _RANGES.items()}
)
_EXTRA_NAMES = ("conductivity_per_k", "wet_fraction")
_PROPERTY_NAMES = tuple(f.name for f in fields(Tissue) if f.name not in ("name", *_EXTRA_NAMES))

# kappa(T) of water-rich tissue rises linearly, reversibly below denaturation: beta ~ +0.26 %/K
# (Valvano, Cochran & Diller 1985, Int. J. Thermophys. 6:301; Bhattacharya & Mahajan 2003, Physiol.
# Meas. 24:769, liver linear over 25-90 degC); muscle 0.476 + 6e-4 T (Sweat 1973) is 0.12 %/K.  The
# default is 0 (off); the range is the prior.  Wet fraction: agar gel is water and stays wet; a cut
# liver or muscle surface is wet when laid out (drying in minutes is not sourced for these
# trials: assumed 0.8-1); a cut bone surface is mostly mineral with 10-20 % water: assumed 0.2-0.8.
# Every default is the dataclass's (0 and 1), so a saved config without these fields loads the same.
_BETA_SOFT = PropertyRange(0.0, 0.003, 0.0, "0.12-0.3 %/K (Sweat 1973; Valvano 1985; Bhattacharya & Mahajan 2003); 0 = off")
_EXTRA: dict[str, dict[str, PropertyRange]] = {
    "gelatin": {"conductivity_per_k": PropertyRange(0.0, 0.003, 0.0, "water: +0.25 %/K near 25 degC (IAPWS); 0 = off"),
                "wet_fraction": PropertyRange(1.0, 1.0, 1.0, "agar gel: ~98 % water, stays wet")},
    "liver": {"conductivity_per_k": _BETA_SOFT,
              "wet_fraction": PropertyRange(0.8, 1.0, 1.0, "assumed: a fresh cut surface, wet")},
    "bone": {"conductivity_per_k": PropertyRange(0.0, 0.003, 0.0, "assumed as soft tissue; unsourced for bone; 0 = off"),
             "wet_fraction": PropertyRange(0.2, 1.0, 1.0, "assumed: 10-20 % water, a partly dry cut face 0.2-0.8; unsourced")},
    "muscle": {"conductivity_per_k": _BETA_SOFT,
               "wet_fraction": PropertyRange(0.8, 1.0, 1.0, "assumed: a fresh cut surface, wet")},
}
#: Read-only: tissue name -> {"conductivity_per_k", "wet_fraction"} -> PropertyRange (priors;
#: not drawn by :func:`sample_specimen`, which takes their defaults).
EXTRA_RANGES: Mapping[str, Mapping[str, PropertyRange]] = MappingProxyType(
    {k: MappingProxyType(v) for k, v in _EXTRA.items()}
)


def _extra_defaults(name: str) -> dict[str, float]:
    return {p: EXTRA_RANGES[name][p].default for p in _EXTRA_NAMES}


def _ranges(name: str) -> Mapping[str, PropertyRange]:
    check.choice("tissue", name, TISSUE_NAMES)
    return TISSUE_RANGES[name]


def get_tissue(name: str) -> Tissue:
    """The tissue ``name`` (one of TISSUE_NAMES) with every property at its default."""
    ranges = _ranges(name)
    return Tissue(name=name, **{p: ranges[p].default for p in _PROPERTY_NAMES}, **_extra_defaults(name))


def sample_specimen(name: str, rng: np.random.Generator) -> Tissue:
    """One specimen of tissue ``name``: each property drawn uniformly within its range.

    Args:
        name: one of TISSUE_NAMES.
        rng: the seeded generator every draw comes from.
    """
    if not isinstance(rng, np.random.Generator):
        raise ParameterError("rng", rng, "a numpy.random.Generator (np.random.default_rng(seed))")
    ranges = _ranges(name)
    values = {p: float(rng.uniform(ranges[p].low, ranges[p].high)) for p in _PROPERTY_NAMES}
    return Tissue(name=name, **values, **_extra_defaults(name))
