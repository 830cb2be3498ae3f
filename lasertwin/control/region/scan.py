"""The ring scan: closed rings about the region's centroid, visited out and back under the
robot's speed and acceleration limits (see :mod:`lasertwin.tasks.region`)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from lasertwin.common import validate as check
from lasertwin.exceptions import ParameterError
from lasertwin.tasks.region.geometry import Region

__all__ = ["ScanConfig", "RingScan"]


@dataclass(frozen=True)
class ScanConfig:
    """The ring scan (module docstring).

    Attributes:
        n_rings: rings (>= 2); 0: one per ~1.7 mm of the region's smallest radius.
        rim_inset_m: the outer ring sits this far inside the boundary (at its smallest radius) [m];
            negative: beyond it (a guard ring: the rim loses heat outward, so the outer ring
            heats the boundary from both sides).
        cycle_s: one out-and-back cycle over the rings, transfers included [s].
        transition_s: duration of one radial transfer between neighbouring rings [s].
        accel_fraction: share of the robot's acceleration limit used by the rings' turning.
        max_rev_hz: most turns per second on any ring [1/s].
        ring_s: explicit ring radii as fractions of R(theta) (increasing, in (0, 1.5]; one ring
            is a circle turned at a constant rate); empty: ``n_rings`` evenly spaced out to the
            rim inset.
        transfer_accel_fraction: share of the robot's acceleration limit that a transfer's path
            may use (the servos overshoot a path that uses all of it).
        spin_up_s: the path starts at rest on the first ring and its turning rate rises to the
            ring's on a raised cosine over this time [s] (the spot cannot jump to speed); 0: the
            path starts at full speed and the robot's limiter takes the start (today's ring scan).
    """

    n_rings: int = 0
    rim_inset_m: float = -0.5e-3
    cycle_s: float = 1.5
    transition_s: float = 0.06
    accel_fraction: float = 0.6
    max_rev_hz: float = 6.0
    ring_s: tuple[float, ...] = ()
    transfer_accel_fraction: float = 0.95
    spin_up_s: float = 0.0

    def __post_init__(self) -> None:
        if self.ring_s:
            rs = check.array("ring_s", self.ring_s, (None,), min_value=0.0)
            if rs.size > 12 or rs[0] <= 0.0 or rs[-1] > 1.5 or np.any(np.diff(rs) <= 0):
                raise ParameterError("ring_s", list(self.ring_s), "1-12 increasing fractions in (0, 1.5]")
            object.__setattr__(self, "ring_s", tuple(float(v) for v in rs))
        if isinstance(self.n_rings, bool) or not isinstance(self.n_rings, (int, np.integer)) or not (
                self.n_rings == 0 or 2 <= self.n_rings <= 12):
            raise ParameterError("n_rings", self.n_rings, "0 (automatic) or an integer in [2, 12]")
        check.in_range("rim_inset_m", self.rim_inset_m, -0.005, 0.01, "m")
        check.in_range("cycle_s", self.cycle_s, 0.2, 10.0, "s")
        check.in_range("transition_s", self.transition_s, 0.02, 1.0, "s")
        check.in_range("accel_fraction", self.accel_fraction, 0.05, 0.9)
        check.in_range("transfer_accel_fraction", self.transfer_accel_fraction, 0.05, 0.95)
        check.in_range("spin_up_s", self.spin_up_s, 0.0, 5.0, "s")
        check.in_range("max_rev_hz", self.max_rev_hz, 0.1, 50.0, "1/s")


@dataclass(frozen=True)
class _Segment:
    """s and the turning rate both move from (s_a, om_a) to (s_b, om_b) on a raised cosine
    (a plateau has s_a == s_b, om_a == om_b), so position, velocity and turning rate are
    continuous across segments."""

    t0: float
    dur: float
    s_a: float
    s_b: float
    theta0: float
    om_a: float
    om_b: float
    ring: int  # ring index of a plateau, -1 for a transfer

    def at(self, t_s: float) -> tuple[float, float]:
        if t_s < self.t0:  # before the start: keep turning at om_a
            return self.s_a, self.theta0 + self.om_a * (t_s - self.t0)
        tau = min(t_s - self.t0, self.dur)
        u = tau / self.dur
        c = 0.5 * (1.0 - math.cos(math.pi * u))
        s = self.s_a + (self.s_b - self.s_a) * c
        # theta = theta0 + int_0^tau om dt, om = om_a + (om_b - om_a) c
        th = self.theta0 + self.om_a * tau + (self.om_b - self.om_a) * 0.5 * (
            tau - self.dur / math.pi * math.sin(math.pi * u))
        extra = max(t_s - self.t0 - self.dur, 0.0)  # beyond the end: keep turning at om_b
        return s, th + self.om_b * extra

    @property
    def theta_end(self) -> float:
        return self.at(self.t0 + self.dur)[1]


class RingScan:
    """Scan path over a region: rings visited out and back with adaptive dwell (module docstring).

    ``point_m(t)`` and ``velocity_m_per_s(t)`` give the path in specimen coordinates for any t up
    to the planned horizon; :meth:`plan_until` extends the plan with the current dwell shares.
    """

    def __init__(self, region: Region, scan: ScanConfig, max_accel_m_per_s2: float, max_speed_m_per_s: float) -> None:
        self.region = region
        self.config = scan
        r_min = region.min_radius_m
        if scan.ring_s:
            self.s_rings = np.array(scan.ring_s, dtype=float)
            n = self.s_rings.size
        else:
            n = scan.n_rings or max(2, int(round(r_min / 1.7e-3)))
            outer = max(0.2, 1.0 - scan.rim_inset_m / r_min)
            #: ring radii as fractions s of R(theta): evenly spaced out to ``outer``, none at the
            #: centre (the centre is heated by every ring's tail and by conduction from all sides)
            self.s_rings = outer * (np.arange(n) + 1.0) / n
        self.n_rings = n
        self.visits = list(range(n)) + list(range(n - 2, 0, -1))
        self._visit_count = np.array([self.visits.count(j) for j in range(n)], dtype=float)
        #: the robot's limits the path keeps to [m/s^2], [m/s]
        self.max_accel_m_per_s2 = float(max_accel_m_per_s2)
        self.max_speed_m_per_s = float(max_speed_m_per_s)
        self._a_turn = scan.accel_fraction * max_accel_m_per_s2
        self._a_max = max_accel_m_per_s2
        self._transfer_cache: dict[tuple[float, float], float] = {}
        self._vmax = max_speed_m_per_s
        self._r_max = region.max_radius_m
        self.dwell = self.default_dwell()
        self._segments: list[_Segment] = []
        self._next_visit = 0
        self._theta = 0.0
        self._t_end = 0.0

    def default_dwell(self) -> np.ndarray:
        """Initial dwell shares: proportional to each ring's annulus area (uniform irradiance)."""
        edges = self.band_edges()
        share = np.diff(edges**2)
        return share / share.sum()

    def band_edges(self) -> np.ndarray:
        """Annulus boundaries in s owned by the rings: 0, midpoints between rings, 1 (or, when the
        last midpoint lies beyond the boundary, the last ring plus half its spacing)."""
        s = self.s_rings
        mid = 0.5 * (s[1:] + s[:-1])
        last = 1.0 if mid.size == 0 or mid[-1] < 1.0 else float(s[-1] + 0.5 * (s[-1] - s[-2]))
        return np.concatenate([[0.0], mid, [last]])

    def omega_for(self, s: float) -> float:
        """Fastest turning rate [rad/s] on a ring at s: centripetal a_turn, speed, max_rev_hz."""
        r = max(s * self._r_max, 1e-6)
        return min(2 * math.pi * self.config.max_rev_hz, math.sqrt(self._a_turn / r), 0.9 * self._vmax / r)

    @property
    def period_s(self) -> float:
        """The path's period [s]: ``cycle_s``, or for one ring the whole number of turns nearest
        to it (at least one)."""
        if self.n_rings > 1:
            return float(self.config.cycle_s)
        turn = 2 * math.pi / self.omega_for(float(self.s_rings[0]))
        return turn * max(1, round(self.config.cycle_s / turn))

    def set_dwell(self, shares: Any) -> None:
        f = check.array("shares", shares, (self.n_rings,), min_value=0.0)
        if f.sum() <= 0:
            raise ParameterError("shares", f.tolist(), "non-negative shares with a positive sum")
        self.dwell = f / f.sum()

    def transfer_s(self, s_a: float, s_b: float) -> float:
        """Shortest transfer duration (>= ``transition_s``, in 25 % steps) whose path keeps the
        acceleration (centripetal, radial, tangential and Coriolis together) within the
        robot's limit (``transfer_accel_fraction``) on the circle of the region's largest radius;
        cached per ring pair."""
        key = (round(s_a, 12), round(s_b, 12))
        hit = self._transfer_cache.get(key)
        if hit is not None:
            return hit
        om_a, om_b = self.omega_for(s_a), self.omega_for(s_b)
        dur = self.config.transition_s
        limit = self.config.transfer_accel_fraction * self._a_max
        for _ in range(24):
            seg = _Segment(0.0, dur, s_a, s_b, 0.0, om_a, om_b, -1)
            h = dur / 200.0
            t = np.arange(-2 * h, dur + 2.5 * h, h)
            # on the circle of the largest radius: a polygon's corners are the robot limiter's
            p = np.array([(lambda st: st[0] * self._r_max * np.array([math.cos(st[1]), math.sin(st[1])]))(seg.at(float(x)))
                          for x in t])
            acc = np.diff(p, 2, axis=0) / (h * h)
            if float(np.hypot(acc[:, 0], acc[:, 1]).max()) <= limit:
                break
            dur *= 1.25
        self._transfer_cache[key] = dur
        return dur

    def time_shares(self) -> np.ndarray:
        """Each ring's share of the scan's time with the current dwell: its plateaus plus half of
        every transfer into or out of it (the beam is nearer that ring for that half)."""
        v = self.visits
        dwell_time = max(self.config.cycle_s - self.cycle_transfer_s(), 0.05 * len(v))
        t = np.array([max(0.02, float(self.dwell[j]) * dwell_time / self._visit_count[j]) for j in v])
        out = np.zeros(self.n_rings)
        for i, j in enumerate(v):
            out[j] += t[i]
            nxt = v[(i + 1) % len(v)]
            tr = self.transfer_s(float(self.s_rings[j]), float(self.s_rings[nxt]))
            out[j] += 0.5 * tr
            out[nxt] += 0.5 * tr
        return out / out.sum()

    def set_time_shares(self, shares: Any) -> np.ndarray:
        """Set the plateau dwell so that :meth:`time_shares` comes close to ``shares`` (each
        plateau at least 5 % of its fair part); returns the time shares reached."""
        f = check.array("shares", shares, (self.n_rings,), min_value=0.0)
        if f.sum() <= 0:
            raise ParameterError("shares", f.tolist(), "non-negative shares with a positive sum")
        f = f / f.sum()
        d = f.copy()
        for _ in range(20):  # fixed point on the plateau shares
            err = f - self.time_shares()
            d = np.maximum(d + err, 0.05 / self.n_rings)
            self.set_dwell(d)
            if float(np.abs(err).max()) < 1e-4:
                break
        return self.time_shares()

    def nearest_ring(self, t_s: float) -> int:
        """Index of the ring nearest to the path at time t (in s)."""
        s, _, ring = self.polar_at(t_s)
        return ring if ring >= 0 else int(np.argmin(np.abs(self.s_rings - s)))

    def _xy(self, s: float, th: float) -> np.ndarray:
        r = s * float(self.region.boundary_radius_m(th))
        return self.region.centroid_m + r * np.array([math.cos(th), math.sin(th)])

    def cycle_transfer_s(self) -> float:
        """Time per cycle spent in transfers [s]."""
        v = self.visits
        return sum(self.transfer_s(float(self.s_rings[v[i]]), float(self.s_rings[v[(i + 1) % len(v)]]))
                   for i in range(len(v)))

    def plan_until(self, t_s: float) -> None:
        cfg = self.config
        dwell_time = max(cfg.cycle_s - self.cycle_transfer_s(), 0.05 * len(self.visits))
        if not self._segments and cfg.spin_up_s > 0.0:  # spin up from rest on the first ring: the robot starts at rest there
            j = self.visits[0]
            s = float(self.s_rings[j])
            self._append(_Segment(0.0, cfg.spin_up_s, s, s, 0.0, 0.0, self.omega_for(s), j))
        while self._t_end <= t_s:
            j = self.visits[self._next_visit]
            s = float(self.s_rings[j])
            dur = max(0.02, float(self.dwell[j]) * dwell_time / self._visit_count[j])
            om = self.omega_for(s)
            self._append(_Segment(self._t_end, dur, s, s, self._theta, om, om, j))
            self._next_visit = (self._next_visit + 1) % len(self.visits)
            s_next = float(self.s_rings[self.visits[self._next_visit]])
            self._append(_Segment(self._t_end, self.transfer_s(s, s_next), s, s_next, self._theta, om,
                                  self.omega_for(s_next), -1))
        # keep the plan short
        while len(self._segments) > 2 and self._segments[1].t0 + self._segments[1].dur < t_s - 1.0:
            self._segments.pop(0)

    def _append(self, seg: _Segment) -> None:
        self._segments.append(seg)
        self._t_end = seg.t0 + seg.dur
        self._theta = seg.theta_end

    def _segment(self, t: float) -> _Segment:
        self.plan_until(t)
        for seg in reversed(self._segments):
            if seg.t0 <= t:
                return seg
        return self._segments[0]

    def polar_at(self, t_s: float) -> tuple[float, float, int]:
        """(s, theta, ring index or -1) at time t."""
        seg = self._segment(t_s)
        s, th = seg.at(t_s)
        return s, th, seg.ring

    def point_m(self, t_s: float) -> np.ndarray:
        s, th, _ = self.polar_at(t_s)
        return self._xy(s, th)

    def velocity_m_per_s(self, t_s: float, h: float = 1e-4) -> np.ndarray:
        return (self.point_m(t_s + h) - self.point_m(max(t_s - h, 0.0))) / (t_s + h - max(t_s - h, 0.0))
