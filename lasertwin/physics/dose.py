"""Thermal dose: CEM43 (Sapareto & Dewey) and Arrhenius damage, accumulated over a temperature history.

What it models
--------------
Two standard measures of what heat does to tissue, accumulated over a history of temperature maps
(any shape: a surface map, a depth section or the full 3-D field), one increment per time step
with the temperature held over the step (the twin's solver steps are 10 ms, far shorter than any
dose time scale):

* **CEM43**, cumulative equivalent minutes at 43 degC (Sapareto & Dewey 1984, Int. J. Radiat.
  Oncol. Biol. Phys. 10:787):  CEM43 = sum_i R^(43 - T_i) dt_i / 60  [min],  R = 0.5 for
  T >= 43 degC and R = 0.25 below.  (At 43 degC exactly both branches give R^0 = 1; we take 0.5
  from 43 on, as Sapareto & Dewey.)  Thresholds often quoted: 240 min for necrosis of most
  soft tissues (e.g. Yarmolenko et al. 2011), 1-2 min for no-effect in sensitive tissue.
* **Arrhenius damage**  Omega = int A exp(-Ea / (R_gas T)) dt  (T in kelvin; Henriques & Moritz
  1947; the dimensionless damage integral, Omega = 1 is 63 % of cells damaged).  The constants
  are per tissue and the literature spreads over decades; the sets shipped here are
  :data:`ARRHENIUS_SETS`:

  ========  ============  ============  ====================================================
  name      A [1/s]        Ea [J/mol]    source
  ========  ============  ============  ====================================================
  skin      3.1e98        6.28e5        Henriques 1947 (porcine skin), as used by Diller (1985)
  liver     7.39e39       2.577e5       Jacques et al. 1996 (coagulation of liver),
                                         as tabulated by Pearce 2013 (Int. J. Hyperthermia 29:262)
  ========  ============  ============  ====================================================

The molar gas constant is the CODATA exact value 8.314462618 J/(mol K).

Checks (tests/physics/test_dose.py): a constant temperature gives the exact closed forms
R^(43 - T) t / 60 and A exp(-Ea/(R T)) t; a piecewise-constant history gives the sum of the
pieces; the accumulator equals the one-shot functions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from lasertwin.common import validate as check
from lasertwin.exceptions import ParameterError

__all__ = [
    "GAS_CONSTANT_J_PER_MOL_K",
    "CEM43_REFERENCE_C",
    "CEM43_NECROSIS_MIN",
    "ArrheniusConstants",
    "ARRHENIUS_SETS",
    "cem43_rate_per_s",
    "cem43_minutes",
    "arrhenius_rate_per_s",
    "arrhenius_damage",
    "DoseAccumulator",
]

#: Molar gas constant [J/(mol K)] (CODATA 2018, exact).
GAS_CONSTANT_J_PER_MOL_K = 8.314462618
#: The reference temperature of CEM43 [degC].
CEM43_REFERENCE_C = 43.0
#: A commonly quoted CEM43 threshold for thermal necrosis of soft tissue [min].
CEM43_NECROSIS_MIN = 240.0
_KELVIN = 273.15


@dataclass(frozen=True)
class ArrheniusConstants:
    """Frequency factor ``a_per_s`` [1/s] and activation energy ``ea_j_per_mol`` [J/mol]."""

    name: str
    a_per_s: float
    ea_j_per_mol: float
    source: str = ""

    def __post_init__(self) -> None:
        check.positive("a_per_s", self.a_per_s, "1/s")
        check.positive("ea_j_per_mol", self.ea_j_per_mol, "J/mol")


#: Shipped constant sets (see the module docstring for the sources).
ARRHENIUS_SETS: dict[str, ArrheniusConstants] = {
    "skin": ArrheniusConstants("skin", 3.1e98, 6.28e5, "Henriques 1947, porcine skin"),
    "liver": ArrheniusConstants("liver", 7.39e39, 2.577e5, "Jacques et al. 1996, via Pearce 2013"),
}


def _constants(constants: ArrheniusConstants | str) -> ArrheniusConstants:
    if isinstance(constants, ArrheniusConstants):
        return constants
    check.choice("constants", constants, tuple(ARRHENIUS_SETS))
    return ARRHENIUS_SETS[constants]


def _temperature(name: str, value: Any) -> np.ndarray:
    # Tissue below -50 or above 200 degC is outside any dose model (and the twin stops at 100).
    out = check.array(name, value, min_value=-50.0, unit="degC")
    if out.size and float(out.max()) > 200.0:
        raise ParameterError(name, f"array with maximum {float(out.max()):g}", "values in [-50, 200] degC")
    return out


def cem43_rate_per_s(temperature_c: Any) -> np.ndarray:
    """d(CEM43)/dt in [equivalent min at 43 degC per s]: R^(43 - T) / 60, elementwise."""
    t = _temperature("temperature_c", temperature_c)
    r = np.where(t >= CEM43_REFERENCE_C, 0.5, 0.25)
    return np.power(r, CEM43_REFERENCE_C - t) / 60.0


def cem43_minutes(temperature_c: Any, dt_s: Any) -> np.ndarray:
    """CEM43 [min] of a history: ``temperature_c`` of shape (n_steps, ...) held for ``dt_s``
    (a scalar or (n_steps,) [s]) per step."""
    t = _temperature("temperature_c", temperature_c)
    if t.ndim == 0:
        raise ParameterError("temperature_c", "a scalar", "an array of shape (n_steps, ...)")
    dt = _dt(dt_s, t.shape[0])
    rate = cem43_rate_per_s(t)
    return np.tensordot(dt, rate, axes=(0, 0))


def arrhenius_rate_per_s(temperature_c: Any, constants: ArrheniusConstants | str = "skin") -> np.ndarray:
    """dOmega/dt = A exp(-Ea / (R T)) [1/s], elementwise (T in kelvin inside)."""
    c = _constants(constants)
    t = _temperature("temperature_c", temperature_c)
    # log-space: A is up to 1e98, exp(-Ea/RT) down to 1e-110; the product is representable.
    return np.exp(math.log(c.a_per_s) - c.ea_j_per_mol / (GAS_CONSTANT_J_PER_MOL_K * (t + _KELVIN)))


def arrhenius_damage(temperature_c: Any, dt_s: Any, constants: ArrheniusConstants | str = "skin") -> np.ndarray:
    """Omega of a history: ``temperature_c`` (n_steps, ...) held for ``dt_s`` per step."""
    t = _temperature("temperature_c", temperature_c)
    if t.ndim == 0:
        raise ParameterError("temperature_c", "a scalar", "an array of shape (n_steps, ...)")
    dt = _dt(dt_s, t.shape[0])
    return np.tensordot(dt, arrhenius_rate_per_s(t, constants), axes=(0, 0))


def _dt(dt_s: Any, n: int) -> np.ndarray:
    dt = check.array("dt_s", dt_s, min_value=0.0, unit="s")
    if dt.ndim == 0:
        return np.full(n, float(dt))
    if dt.shape != (n,):
        raise ParameterError("dt_s", f"array of shape {dt.shape}", f"a scalar or shape ({n},) [s]")
    return dt


class DoseAccumulator:
    """Running CEM43 [min] and Arrhenius Omega of maps of a fixed shape, plus the peak [degC].

    Args:
        shape: shape of each temperature map.
        constants: Arrhenius set (name in :data:`ARRHENIUS_SETS` or an :class:`ArrheniusConstants`).
    """

    def __init__(self, shape: tuple[int, ...], constants: ArrheniusConstants | str = "skin") -> None:
        if not (isinstance(shape, tuple) and all(isinstance(n, (int, np.integer)) and n > 0 for n in shape)):
            raise ParameterError("shape", shape, "a tuple of positive integers")
        self.constants = _constants(constants)
        self.shape = tuple(int(n) for n in shape)
        self.cem43_min = np.zeros(self.shape)
        self.omega = np.zeros(self.shape)
        self.peak_c = np.full(self.shape, -np.inf)
        self.time_s = 0.0

    def add(self, temperature_c: Any, dt_s: float) -> None:
        """Hold ``temperature_c`` (a map of :attr:`shape`) for ``dt_s`` [s]."""
        t = _temperature("temperature_c", temperature_c)
        if t.shape != self.shape:
            raise ParameterError("temperature_c", f"array of shape {t.shape}", f"shape {self.shape}")
        dt = check.non_negative("dt_s", dt_s, "s")
        self.cem43_min += dt * cem43_rate_per_s(t)
        self.omega += dt * arrhenius_rate_per_s(t, self.constants)
        np.maximum(self.peak_c, t, out=self.peak_c)
        self.time_s += dt
