"""The galvanometer scanner on the full bench, one frame at a time: :class:`ScanHead`.

Each tick (one camera frame, ``dt``) with ``BenchConfig.scanner`` set, :meth:`ScanHead.frame`

1. turns the command's :class:`lasertwin.bench.signals.ScanReference` into mirror angle
   references through the head's inverse map for the measured tip pose at the tick's end
   (:func:`lasertwin.physics.scanner.mirror_angles_rad`), clipped to the mirrors' stops;
2. runs both servos through them (:func:`lasertwin.physics.scanner.servo_track`, sub-steps of at
   most ``servo_step_s``; ``ScannerConfig.reference_hold`` says whether each sample is held over
   its part of the frame or the reference ramps to it from the sample before at every servo step,
   :func:`lasertwin.physics.scanner.held_references`), with the scanner faults of :class:`lasertwin.physics.faults.FaultConfig`,
   and beside them the nominal servos the watchdog compares with
   (:func:`lasertwin.physics.scanner.watchdog_scan`); a trip blanks the laser from that servo
   sample on and latches the bench's interlock (a disabled interlock disables the watchdog's
   action too, as it does every other rule);
3. heats the solver in N = n_sub x ``substeps_per_sample`` equal sub-steps, each with the
   trapezoidal mean of the footprints of the deflected beam at its two ends, scaled by the
   sample's power fraction, the laser's scale (linear over the tick between its values at the
   tick's start and end) and the part of the sub-step before a watchdog trip.  Cell averages
   keep the spot's power, so the energy delivered is the sum of P h over the sub-steps; the
   heat converges to the exact time integral of the moving spot at second order in h
   (tests/bench/test_scanhead.py measures the order);
4. with the camera's detector lag on, advances the lag over the sub-steps, and :meth:`scene`
   hands the lagged map to the camera, whose own once-a-frame lag the bench then turns off.

A frame's N sub-steps go to the solver in one modal update
(:meth:`lasertwin.physics.bioheat.BioheatSolver.step_path`: the same state as N steps to
rounding, and the lag in closed form, exact for the modes' exponentials), unless the watchdog
trips within the frame (the sub-step of the trip is split where the light goes off) or the solver
evaluates explicit corrections (the exchange with the room, kappa(T)), which N steps re-evaluate
at every sub-step and one update would hold from the frame's start, misplacing the evaporation's
sink of a moving spot.  Then each sub-step is one solver step, and the lag advances at every
sub-step on the surface the solver has then (the exact first-order filter of the sub-step
sequence, each sub-step's surface taken linear within it; it converges to the closed form at
second order in h).
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np

from lasertwin.physics.camera import lag_coefficients, lag_step
from lasertwin.physics.optics import gaussian_cell_average
from lasertwin.physics.optics.separable import SeparableStack
from lasertwin.physics.optics.spots import circular_factors, circular_spots
from lasertwin.physics.scanner import (REASON, ScannerConfig, deflected_poses, held_references, mirror_angles_rad, servo_track,
                                       watchdog_scan)

__all__ = ["ScanHead"]


@functools.cache
def _compiled() -> tuple[Any, Any]:
    """The servo and watchdog laws compiled by numba (a frame runs ~10^3 servo sub-steps per axis)."""
    from numba import njit

    return njit(cache=True, nogil=True)(servo_track), njit(cache=True, nogil=True)(watchdog_scan)


def _index_from(time_s: float, t0_s: float, h_s: float, total: int) -> int:
    """The first sub-step index whose start is at or after ``time_s`` (``total``: none in the frame)."""
    if not time_s < t0_s + total * h_s:
        return total
    return max(0, int(math.ceil((time_s - t0_s) / h_s - 1e-9)))


class ScanHead:
    """The scanner's state across ticks and its part of one tick (module docstring).

    Args:
        config: the scanner.
        beam: the bench's :class:`lasertwin.physics.optics.GaussianBeam`.
        plane: the tissue plane.
        edges: the solver grid's :class:`lasertwin.physics.optics.CellEdges`.
        frame_period_s: the tick [s].
        detector_time_constant_s: the camera's detector lag tau [s] (0: off).

    Attributes: ``angles_rad`` and ``rates_rad_per_s`` (2,) of the mirrors now; ``references_rad``
    (the last frame's angle references, (n, 2)); ``samples_rad``
    (the last frame's measured angles, (2, N m + 1)); ``last_footprint`` (the deflected spot at
    the tick's end); ``substeps`` (N of the last frame); ``trip_time_s`` (the watchdog's trip, or
    None).
    """

    def __init__(self, config: ScannerConfig, beam: Any, plane: Any, edges: Any, frame_period_s: float,
                 detector_time_constant_s: float = 0.0) -> None:
        self.config = config
        self.beam = beam
        self.plane = plane
        self.edges = edges
        self.frame_period_s = frame_period_s
        self.tau_s = float(detector_time_constant_s)
        self.angles_rad = np.zeros(2)
        self.rates_rad_per_s = np.zeros(2)
        self._nominal = np.zeros(2)
        self._nominal_rates = np.zeros(2)
        self.references_rad = np.zeros((1, 2))
        self._over_s = np.zeros(2)
        self.samples_rad = np.zeros((2, 1))
        self.last_footprint: Any = None
        self.substeps = 0
        self.trip_time_s: float | None = None
        self.surface_max_at_trip_c = math.nan  # the hottest true surface when the watchdog blanked the laser [degC]
        self._reading: np.ndarray | None = None  # the detector's lagged map
        self._scene: np.ndarray | None = None

    # -- camera ----------------------------------------------------------------------------------
    def scene(self, surface_c: np.ndarray) -> np.ndarray:
        """What the camera's pixels read of ``surface_c`` now: the sub-step lagged map when the
        detector lag is on (the first call: the surface itself, the detector in equilibrium),
        else ``surface_c``."""
        if self.tau_s <= 0.0:
            return surface_c
        if self._reading is None:
            self._reading = np.array(surface_c, dtype=np.float64)
            self._scene = self._reading.copy()
        return self._reading.copy()

    # -- one tick --------------------------------------------------------------------------------
    def angle_references(self, tip_position_m: np.ndarray, tip_rotation: np.ndarray, reference: Any) -> tuple[np.ndarray, np.ndarray]:
        """(angle references (n, 2) [rad], clipped to the stops; power fractions (n,)) for a frame's
        :class:`ScanReference` (None: the last references, power on)."""
        if reference is None:
            return self.references_rad[-1:].copy(), np.ones(1)
        refs = mirror_angles_rad(tip_position_m, tip_rotation, reference.offsets_m, self.config, self.plane, clip=True)
        return refs, np.asarray(reference.power_fractions)

    def frame(self, solver: Any, t0_s: float, tip_position_m: np.ndarray, tip_rotation: np.ndarray, reference: Any,
              scale_start: float, scale_end: float, faults: Any, interlock: Any) -> Any:
        """Run the scanner and heat ``solver`` over the tick from ``t0_s`` [s] (module docstring);
        returns the deflected footprint at the tick's end."""
        cfg = self.config
        track, watch = _compiled()
        dt = self.frame_period_s
        previous = self.references_rad[-1].copy()
        refs, fractions = self.angle_references(tip_position_m, tip_rotation, reference)
        self.references_rad = refs
        per = cfg.substeps_per_sample
        n_heat = refs.shape[0] * per
        h = dt / n_heat
        m = max(1, int(math.ceil(h / cfg.servo_step_s - 1e-9)))
        hs = h / m
        total = n_heat * m
        samples = np.empty((2, total + 1))
        nominal = np.empty((2, total + 1))
        trip_k, trip_err, trip_sub = -1, 0.0, -1
        for a, axis in enumerate(cfg.axes):
            wn, z, lim, rate = axis.omega_n_rad_per_s, axis.damping_ratio, axis.max_angle_rad, axis.max_rate_rad_per_s
            stuck_s, failed_s = faults.mirror_fault_times_s(a)
            if cfg.reference_hold == "zero":
                ref_a, m_a = np.repeat(np.ascontiguousarray(refs[:, a]), per), m
            else:
                ref_a, m_a = held_references(refs[:, a], float(previous[a]), per * m, cfg.reference_hold), 1
            self.angles_rad[a], self.rates_rad_per_s[a] = track(
                float(self.angles_rad[a]), float(self.rates_rad_per_s[a]), ref_a, m_a, hs, wn, z, lim, rate,
                _index_from(stuck_s, t0_s, hs, total), _index_from(failed_s, t0_s, hs, total), samples[a])
            self._nominal[a], self._nominal_rates[a] = track(
                float(self._nominal[a]), float(self._nominal_rates[a]), ref_a, m_a, hs, wn, z, lim, rate, total, total, nominal[a])
            k, err, self._over_s[a] = watch(samples[a], nominal[a], cfg.watchdog_tolerance_rad, cfg.watchdog_hold_s, hs,
                                            float(self._over_s[a]))
            if k >= 0 and (trip_k < 0 or k < trip_k):
                trip_k, trip_err = k, err
        self.samples_rad = samples
        on = np.ones(n_heat) if self.trip_time_s is None else np.zeros(n_heat)  # a trip latches the laser gate
        if trip_k >= 0 and self.trip_time_s is None and interlock.config.enabled and not interlock.tripped:
            self.trip_time_s = t0_s + trip_k * hs
            interlock.trip(self.trip_time_s, REASON, trip_err)
            kk = trip_k // m
            trip_sub = kk if trip_k % m else kk - 1  # the sub-step in which the light goes off
            if kk < n_heat:
                on[kk] = (trip_k - kk * m) / m
                on[kk + 1:] = 0.0
        # the deflected spot at each heat sub-step's boundary
        idx = np.arange(n_heat + 1) * m
        poses, rots = deflected_poses(tip_position_m, tip_rotation, samples[0, idx], samples[1, idx], cfg)
        scales = scale_start + (scale_end - scale_start) * np.arange(n_heat + 1) / n_heat
        weights = np.repeat(np.asarray(fractions, dtype=np.float64), per) * on
        lag = self.tau_s > 0.0 and self._reading is not None
        self.substeps = n_heat
        self.last_footprint = self.beam.footprint(poses[-1], rots[-1], self.plane)
        self.last_scale = float(scales[-1] * (weights[-1] if n_heat else 1.0))
        if n_heat > 1 and trip_sub < 0 and not solver.explicit_corrections:  # the frame in one modal update
            lagged = solver.step_path(h, self._path_sources(poses, rots, scales, weights), self.tau_s if lag else 0.0)
            if lag:
                self._reading = math.exp(-n_heat * h / self.tau_s) * self._reading + lagged
                self._scene = solver.surface_temperature_c()
            return self.last_footprint
        fps = [self.beam.footprint(poses[k], rots[k], self.plane) for k in range(n_heat)] + [self.last_footprint]
        maps = [self._cell_average(fp) * scales[k] for k, fp in enumerate(fps)]
        if lag:
            a_, b0, b1 = lag_coefficients(h, self.tau_s)
        for k in range(n_heat):
            source = 0.5 * (maps[k] + maps[k + 1]) * weights[k]
            if k == trip_sub and 0.0 < on[k] < 1.0:  # the light goes off within this sub-step
                part = h * on[k]
                solver.step(part, source / on[k])
                self.surface_max_at_trip_c = float(solver.surface_temperature_c().max())
                solver.step(h - part, np.zeros_like(source))
            else:
                solver.step(h, source)
                if k == trip_sub:
                    self.surface_max_at_trip_c = float(solver.surface_temperature_c().max())
            if lag:
                s = solver.surface_temperature_c()
                self._reading = lag_step(self._reading, self._scene, s, a_, b0, b1)
                self._scene = s
        return fps[-1]

    def _path_sources(self, poses: np.ndarray, rots: np.ndarray, scales: np.ndarray, weights: np.ndarray) -> Any:
        """The frame's sub-step sources for :meth:`BioheatSolver.step_path`: sub-step k the
        trapezoidal mean of the spots at its two ends (``poses``, ``rots``: the n + 1 deflected
        beams) scaled by ``scales`` at the ends and ``weights[k]``.  The circular spot model gives
        them as one separable stack of rank 2; the footprint model as maps (a tilted footprint's
        cell average is not an outer product)."""
        c0, c1 = 0.5 * weights * scales[:-1], 0.5 * weights * scales[1:]
        if self.config.spot_model == "circular":
            fx, fy = circular_factors(self.edges, *circular_spots(self.beam, poses, rots, self.plane))
            return SeparableStack(np.stack((fx[:-1], fx[1:]), axis=1),
                                  np.stack((fy[:-1] * c0[:, None], fy[1:] * c1[:, None]), axis=1))
        maps = [self.beam.footprint(poses[k], rots[k], self.plane).cell_average_on(self.edges, separable=True)
                for k in range(len(poses))]
        return [maps[k] * float(c0[k]) + maps[k + 1] * float(c1[k]) for k in range(len(weights))]

    def _cell_average(self, fp: Any) -> np.ndarray:
        if self.config.spot_model == "circular":
            e = self.edges
            return gaussian_cell_average(e.x_edges_m, e.y_edges_m, (float(fp.centre_m[0]), float(fp.centre_m[1])),
                                         fp.spot_radius_m, fp.transmitted_power_w)
        return fp.cell_average_on(self.edges)
