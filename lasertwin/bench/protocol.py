"""What the loop, the tasks and the front-ends use of a bench: :class:`BenchProtocol`.

A bench owns the physics of one trial and is stepped once per camera frame period
(:mod:`lasertwin.bench.signals`).  :func:`lasertwin.loop.runner.run` and the tasks use only the
members below, so anything that has them can stand in for the twin's benches (both levels,
:class:`lasertwin.bench.full.Bench` and :class:`lasertwin.bench.fast.bench.FastBench`, satisfy
it; a bench of real hardware would have to give the same).  The parts made for each trial
(``solver``, ``camera``, ``interlock``, ``timings_s``, ``last_truth``, and what derives from them)
exist once :meth:`BenchProtocol.reset` has run, so ``isinstance(bench, BenchProtocol)`` holds for
a reset bench.

Optional, looked up by the runner with ``getattr``: ``compiled_support(task, controller)`` and
``run_compiled(...)`` (a compiled loop, the fast level's), and ``substeps`` (the moving beam's
sub-steps per tick, logged by the region task).  The name carries the suffix because ``Bench``
is the full level's class.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

from lasertwin.physics.optics.focus import FocusMap
from lasertwin.physics.safety import Interlock
from .signals import Command, Observation, TickTruth

__all__ = ["BenchProtocol"]


@runtime_checkable
class BenchProtocol(Protocol):
    """A bench as the loop and the tasks use it (module docstring).

    Attributes:
        config: the physics (a :class:`lasertwin.bench.full.BenchConfig`); the runner reads its
            ``validity_limit_c`` [degC].
        frame_period_s: one tick, the camera's frame period [s].
        focus: Eq. 2 and the reachable d_f range (the spot task maps I_peak to d_f through it).
        aim_xy_m: the aim point on the specimen, specimen frame (x, y) [m].
        robot: the arm (the Panda, or the fast level's kinematic arm).
        plane: the tissue plane (specimen frame in the world).
        camera: this trial's thermal camera (after reset).
        solver: this trial's bioheat solver (after reset).
        interlock: this trial's safety interlock; ``interlock.event`` is its trip or None.
        timings_s: CPU time per part of the bench's step [s].
        last_truth: the twin's true state after the last step (None before the first).
    """

    config: Any
    frame_period_s: float
    focus: FocusMap
    aim_xy_m: np.ndarray
    robot: Any
    plane: Any
    camera: Any
    solver: Any
    interlock: Interlock
    timings_s: dict[str, float]
    last_truth: TickTruth | None

    def reset(self, first: Command) -> Observation:
        """A new trial from the config (specimen, camera, interlock, faults), the fibre
        pre-positioned to ``first``, laser on; the observation at t = 0."""
        ...

    def step(self, command: Command) -> Observation:
        """Advance one frame period under ``command``; the observation that has arrived."""
        ...

    def release(self) -> None:
        """Free what the trial held (the runner calls it however the loop ends)."""
        ...

    @property
    def time_s(self) -> float:
        """Simulation time [s]."""
        ...

    @property
    def laser_on(self) -> bool:
        """Whether the laser is on (the interlock has not gated it off)."""
        ...

    @property
    def energy(self) -> Any:
        """The solver's energy ledger (:class:`lasertwin.physics.bioheat.EnergyLedger`)."""
        ...

    def surface_temperature_c(self) -> np.ndarray:
        """The true surface temperature (nx, ny) [degC] on the solver's grid."""
        ...

    def snapshot(self, with_frame: bool = True) -> Any:
        """The twin's state now, for pictures and recordings (not for control)."""
        ...

    def picture_frame(self, time_s: float, surface_c: np.ndarray) -> Any:
        """A camera frame of ``surface_c`` at ``time_s`` [s] for pictures (what a light snapshot lacks)."""
        ...
