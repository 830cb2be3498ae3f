"""The solver's energy bookkeeping as it is read (:class:`EnergyLedger`); the solver
(:class:`lasertwin.physics.bioheat.BioheatSolver`) keeps it exact in closed form, from running
integrals of its sources over the steps (:func:`add_scaled`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np
from numba import njit

__all__ = ["EnergyLedger", "add_scaled"]


def add_scaled(total: np.ndarray, dt: float, rate: np.ndarray) -> None:
    """total <- total + dt x rate (2-D arrays, ``total`` float64) in one compiled pass: numpy's
    ``total += dt * rate`` to the bit (the product in ``rate``'s precision, as numpy takes a
    Python float, then the sum; no fused multiply-add) without its temporary array."""
    _add_scaled(total, rate.dtype.type(dt), rate)


@njit(cache=True, nogil=True)
def _add_scaled(total, dt, rate):  # pragma: no cover - compiled
    nx, ny = total.shape
    for i in range(nx):
        for j in range(ny):
            total[i, j] += dt * rate[i, j]


@dataclass(frozen=True)
class EnergyLedger:
    """Energy bookkeeping since the last reset [J].

    Attributes:
        absorbed_j: laser energy absorbed in the block.
        lost_j: net heat that left through each face (negative: heat came in).
        stored_j: c_v sum V (T - T_ref), the energy stored above T_ref.
        initial_stored_j: stored energy at the start of the bookkeeping (after reset: 0).
    """

    absorbed_j: float
    lost_j: Mapping[str, float]
    stored_j: float
    initial_stored_j: float = 0.0

    @property
    def total_lost_j(self) -> float:
        return float(sum(self.lost_j.values()))

    @property
    def residual_j(self) -> float:
        """stored change - (absorbed - lost): zero up to round-off."""
        return (self.stored_j - self.initial_stored_j) - (self.absorbed_j - self.total_lost_j)
