"""What both levels set up for the top face's exchange with the room at a reset: the air's
fluctuation series (its own stream ``[seed, 4]``) and the exchange parameters on the solver."""

from __future__ import annotations

from typing import Any

import numpy as np

from lasertwin.physics.air import AIR_STREAM, AirProcess
from lasertwin.physics.exchange import exchange_parameters
from .config import BenchConfig

__all__ = ["air_process", "set_exchange"]


def air_process(config: BenchConfig, dt_s: float) -> AirProcess | None:
    """The air's fluctuation series of a trial with ticks of ``dt_s`` [s] (None: off)."""
    if not config.air.active:
        return None
    return AirProcess(config.air, dt_s, np.random.default_rng([config.seed, AIR_STREAM]))


def set_exchange(solver: Any, config: BenchConfig) -> None:
    """The top face's exchange (evaporation, the air's fluctuation) on ``solver`` (a solver with
    ``set_exchange`` and ``ambient_c``), when either is on; nothing otherwise."""
    exchange = exchange_parameters(config.evaporation, config.air, config.specimen.wet_fraction, solver.ambient_c)
    if exchange.any():
        solver.set_exchange(exchange)
