"""Region controllers that turn camera band means into bench commands, one frame at a time.

* :class:`PlannedController`: the planner's (:mod:`lasertwin.control.region.planner`) ring powers on
  the ring scan, with power and dwell as the actuators: d_f fixed at the designed spot radius,
  the path from :class:`lasertwin.control.region.scan.RingScan` with the design's dwell shares; every
  ``interval_s`` it re-plans and sets each ring's laser power from the plan
  (:meth:`PlannedController._apply`).
* :class:`DefocusController`: today's ring scan, :class:`lasertwin.control.region.meanlaw.RegionMeanLaw`
  (MRAC on the region mean through d_f, dwell adaptation) at the beam's constant power.

Both give :meth:`first_command` (for the bench's pre-positioning), take :meth:`observe` on each
fresh frame's :class:`lasertwin.tasks.region.measurement.RegionMeasurement`, and give
:meth:`command` for the tick starting at t: the region task's
:class:`lasertwin.tasks.region.task.RegionController`.
"""

from __future__ import annotations

import math

import numpy as np

from lasertwin.control.builtin import ControllerInput
from lasertwin.physics.optics import GaussianBeam, normal_reflectance
from lasertwin.bench.signals import Command
from lasertwin.tasks.spot import Profile
from .meanlaw import RegionMeanLaw
from lasertwin.tasks.region.measurement import RegionMeasurement
from .design import Design
from .lsq import power_cap_w
from .planner import RegionPlanner
from .scan import RingScan

__all__ = ["spot_distance_m", "PlannedController", "DefocusController"]


def spot_distance_m(beam: GaussianBeam, spot_radius_m: float) -> float:
    """Tip-to-tissue distance [m] at which the beam's 1/e^2 radius is ``spot_radius_m`` (Eq. 2's
    beam, beyond the waist)."""
    w0, zr = beam.waist_m, beam.rayleigh_range_m
    d = zr * math.sqrt(max((spot_radius_m / w0) ** 2 - 1.0, 0.0))
    return float(beam.tip_distance_for(d))


class _ScanCommands:
    """The path's point and velocity at the end of the tick (the robot's servos aim there)."""

    def __init__(self, scan: RingScan, frame_period_s: float) -> None:
        self.scan = scan
        self.dt = frame_period_s

    def lateral(self, t_s: float) -> tuple[tuple[float, float], tuple[float, float]]:
        p = self.scan.point_m(t_s + self.dt)
        v = self.scan.velocity_m_per_s(t_s + self.dt)
        return (float(p[0]), float(p[1])), (float(v[0]), float(v[1]))


class PlannedController:
    """Ring powers re-planned on the camera (module docstring).

    Args:
        planner: the receding-horizon planner (its bank's rings are the scan's).
        design: the open-loop design (spot radius, dwell shares, first plan).
        scan: the ring scan, its time shares already set to the design's.
        beam: the beam (waist, for the d_f of the spot radius).
        frame_period_s: one tick [s].
        max_power_w: the laser's limit [W].
    """

    def __init__(self, planner: RegionPlanner, design: Design, scan: RingScan, beam: GaussianBeam,
                 frame_period_s: float, max_power_w: float) -> None:
        self.planner = planner
        self.design = design
        self.scan = scan
        self.shares = scan.time_shares()
        self.transmission = 1.0 - float(normal_reflectance())
        self.max_power_w = float(max_power_w)
        self.d_f_m = spot_distance_m(beam, design.bank.spot_radius_m)
        self._path = _ScanCommands(scan, frame_period_s)
        self.ring_power_w = np.zeros(scan.n_rings)
        self.power_w = 0.0
        self._next_plan_s = 0.0
        cfg = planner.config
        ripple = design.bank.ripple_k_per_w
        profile, initial = planner.profile, planner.initial_c
        def cap(t_s: float) -> float:
            r = np.array([float(profile.reference_c(float(t_s), initial))])
            return float(power_cap_w(cfg, profile.target_c, r, ripple, self.max_power_w)[0])

        #: the ripple's power cap at time t [W]
        self.power_cap_w = cap

    def _replan_until(self, t_s: float) -> None:
        while t_s >= self._next_plan_s - 1e-9:
            q = np.maximum(self.planner.plan(), 0.0)
            self._apply(q)
            self._next_plan_s += self.planner.interval_s

    def _apply(self, q: np.ndarray) -> None:
        """Ring j gets the laser power P_j = q_j / (f_j (1 - R)) for its fixed share f_j of the
        scan's time (the design's dwell), so that f_j P_j (1 - R) = q_j: the power is modulated
        along the path; each P_j is held under the ripple's cap and the laser's limit, and the
        planner is told what was applied."""
        cap = min(float(self.power_cap_w(self._next_plan_s + self.planner.interval_s)), self.max_power_w)
        self.ring_power_w = np.minimum(q / (self.shares * self.transmission), cap)
        self.planner.applied(self.shares * self.ring_power_w * self.transmission)

    def first_command(self) -> Command:
        """The command at t = 0 (the bench pre-positions to it, laser off)."""
        xy, v = self._path.lateral(-self._path.dt)
        q0 = np.maximum(self.design.plan_w[0], 0.0)
        j = self.scan.nearest_ring(0.0)
        p0 = float(q0[j]) / (float(self.shares[j]) * self.transmission)
        return Command(self.d_f_m, xy, v, min(p0, self.power_cap_w(0.0), self.max_power_w))

    def observe(self, m: RegionMeasurement) -> None:
        """One fresh frame's band means."""
        if m.zone_mean_c is not None:
            self.planner.observe(m.time_s, m.zone_mean_c)

    def command(self, t_s: float) -> Command:
        """The command for the tick that starts at ``t_s`` [s]."""
        self._replan_until(t_s)
        xy, v = self._path.lateral(t_s)
        j = self.scan.nearest_ring(t_s + self._path.dt)
        self.power_w = float(self.ring_power_w[j])
        return Command(self.d_f_m, xy, v, self.power_w)

    def state(self) -> dict[str, float]:
        out = {f"ring_power_{j}_w": float(p) for j, p in enumerate(self.ring_power_w)}
        out.update({f"gain_{b}": float(g) for b, g in enumerate(self.planner.gain)})
        return out


class DefocusController:
    """Today's ring scan on the bench: MRAC on the region mean through d_f at constant power.

    Args:
        inner: the :class:`lasertwin.control.region.meanlaw.RegionMeanLaw` (its scan is the path).
        profile, initial_c: r(t) and its start [degC].
        frame_period_s: one tick [s].
        focus_range_m: the robot's d_f range [m].
    """

    def __init__(self, inner: RegionMeanLaw, profile: Profile, initial_c: float, frame_period_s: float,
                 focus_range_m: tuple[float, float]) -> None:
        self.inner = inner
        self.scan = inner.scan
        self.profile = profile
        self.initial_c = float(initial_c)
        self._path = _ScanCommands(inner.scan, frame_period_s)
        self._lo, self._hi = focus_range_m
        self.power_w = float(inner.beam.power_w)
        self.d_f_m = self._first_distance()

    def _first_distance(self) -> float:
        import copy

        probe = copy.deepcopy(self.inner.law)
        lim = self.inner.limits()
        first = probe.update(ControllerInput(0.0, self.initial_c, 0.0, self.profile.reference_c(0.0, self.initial_c)), lim)
        value, _ = lim.clip(first)
        w0 = self.inner.radius_for_fraction(value * self.inner.area_m2 / self.inner.p_t)
        return self.inner.distance_for_radius_m(w0)

    def first_command(self) -> Command:
        xy, v = self._path.lateral(-self._path.dt)
        return Command(self.d_f_m, xy, v, None)

    def observe(self, m: RegionMeasurement) -> None:
        w = self.inner.update(m, self.profile.reference_c(m.time_s, self.initial_c))
        self.d_f_m = min(max(self.inner.distance_for_radius_m(w), self._lo), self._hi)

    def command(self, t_s: float) -> Command:
        xy, v = self._path.lateral(t_s)
        return Command(self.d_f_m, xy, v, None)

    def state(self) -> dict[str, float]:
        return self.inner.state()
