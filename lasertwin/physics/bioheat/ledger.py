"""The solver's energy bookkeeping as it is read (:class:`EnergyLedger`); the solver
(:class:`lasertwin.physics.bioheat.BioheatSolver`) keeps it exact in closed form."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

__all__ = ["EnergyLedger"]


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
