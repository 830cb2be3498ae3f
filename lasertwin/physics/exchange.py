"""The top face's explicit exchange with the room, as the solvers' per-tick kernels take it: one
float64 array (:data:`EXCHANGE_FIELDS`) from the evaporation's and the air's configs.

Both mechanisms act as a surface heat flux on the top layer that the solvers add each tick
(their h is baked into their modes): the evaporative sink of :mod:`.evaporation` and the
fluctuating convection -dh (T_s - T_air) of :mod:`.air`, whose dh also moves the sink's h.
"""

from __future__ import annotations

import numpy as np

from lasertwin.common import validate as check
from lasertwin.exceptions import ParameterError
from .air import AirConfig
from .evaporation import EvaporationConfig

__all__ = ["EXCHANGE_FIELDS", "exchange_parameters"]

#: The layout of the array (flags as 0.0 / 1.0; temperatures in degC; h in W/(m^2 K)).
EXCHANGE_FIELDS = ("evaporation_on", "evaporation_h_w_per_m2_k", "wet_fraction", "relative_humidity",
                   "evaporation_air_c", "air_on", "air_c")


def exchange_parameters(evaporation: EvaporationConfig, air: AirConfig, wet_fraction: float,
                        ambient_c: float) -> np.ndarray:
    """The array of :data:`EXCHANGE_FIELDS` (all zeros when both mechanisms are off); an air
    temperature left None is ``ambient_c`` [degC], the solver's ambient."""
    if not isinstance(evaporation, EvaporationConfig):
        raise ParameterError("evaporation", evaporation, "an EvaporationConfig")
    if not isinstance(air, AirConfig):
        raise ParameterError("air", air, "an AirConfig")
    wet = check.in_range("wet_fraction", wet_fraction, 0.0, 1.0)
    amb = check.finite("ambient_c", ambient_c, "degC")
    out = np.zeros(len(EXCHANGE_FIELDS))
    if evaporation.enabled:
        t_air = amb if evaporation.air_temperature_c is None else evaporation.air_temperature_c
        out[:5] = (1.0, evaporation.convective_h_w_per_m2_k, wet, evaporation.relative_humidity, t_air)
    if air.active:
        out[5:] = (1.0, amb if air.air_temperature_c is None else air.air_temperature_c)
    return out
