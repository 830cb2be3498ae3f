"""Planning the scan on the linear twin: ring powers by bounded least squares over a receding horizon.

Why it works
------------
With constant properties, Eq. 1 is linear and time-invariant, so the surface temperature under
any scan is a superposition.  The scan (:class:`lasertwin.control.region.scan.RingScan`) turns fast on
each ring (several turns per second), so over a plan interval of ``interval_s`` the beam's
time-averaged irradiance is a sum of *ring maps*: ring j (radius s_j R(theta)) spreads 1 W of
transmitted power evenly over the angle.  One run of the exact modal solver
(:class:`lasertwin.physics.bioheat.BioheatSolver`, exact in time for a piecewise-constant source, so a
0.5 s step is exact) per ring gives the response bank G[j, i, b]: the rise of the mean surface
temperature of band b (:class:`lasertwin.tasks.region.measurement.RegionZones`: annuli of the region
and bands of the surface around it) at i + 1 intervals after a unit pulse on ring j.  Any plan
q[k, j] (the time-averaged transmitted power on ring j in interval k, [W]) then predicts

    T_b(e dt) = T0_b + sum_{k < e} sum_j q[k, j] G[j, e - k - 1, b].

Choosing q is then a linear least-squares problem with bounds: the inside bands' means on r(t)
(weighted by their areas), the bands beyond the margin held under ``outside_limit_c`` and each
point of the margin's line (the cells just beyond it, where the goal reads the hottest point
outside) under ``line_limit_c``, the moving spot's ripple there included (hinges, added for the
rows that the last solve put above them, the active set of the constraint), and a small penalty
on changes of q.  The bounds 0 <= q_j <= f_j (1 - R) P_max are
the laser's limits exactly: ring j gets the share f_j of the scan's time (its dwell), during which
the laser runs at P_j = q_j / (f_j (1 - R)).

Why bounded least squares (scipy's BVLS) and not a general QP solver: once the dwell shares
fix each ring's share of the time, every constraint of the problem is a bound on one variable
(the total power is sum f_j P_j <= P_max automatically), and the outside ceiling is a one-sided
penalty handled by its active set.  BVLS is an exact active-set method for exactly that
problem; the problems are small (rings x horizon blocks, a few dozen variables) and dense;
scipy is already a dependency; and the answer is deterministic to the bit (an ADMM solver such as
OSQP stops at a tolerance and adds a dependency).  NNLS would do for the lower bounds only.

Two stages:

* :func:`design_plan` (open loop, once per trial, on the nominal model): for each candidate spot
  radius, q over the whole profile; the spot with the lowest predicted cost wins, and the dwell
  shares are the rings' shares of the hold's planned energy (floored at ``min_share``).
* :class:`RegionPlanner` (closed loop): each interval, from the camera's band means, it updates a
  per-band gain (measured rise / model rise, low-passed; the specimen's absorption, heat
  capacity, conductivity and emissivity are unknown to it) and a per-band offset (the rest of
  the error, as in dynamic matrix control), predicts the horizon from the committed plan, and
  re-solves.  Only the first interval of each solve is applied.

The planner's model is the twin's own solver on the nominal tissue and a coarser grid; the plant
it controls is the full twin (drawn specimen, robot, moving beam, camera).  The model is never
run back on itself.
"""

from __future__ import annotations

import math
import time

import numpy as np

from lasertwin.tasks.spot import Profile
from .bank import ResponseBank, planner_grid, ring_irradiance, scan_ripple_k_per_w
from .design import Design, design_plan
from .lsq import inside_rows, line_rows, power_cap_w, smoothing_rows, solve_bounded
from .planconfig import PlannerConfig

__all__ = ["PlannerConfig", "ResponseBank", "Design", "design_plan", "RegionPlanner", "ring_irradiance",
           "planner_grid", "power_cap_w", "inside_rows", "scan_ripple_k_per_w"]


class RegionPlanner:
    """Receding-horizon re-planning of the ring powers on the camera's band means.

    Args:
        config: the settings.
        bank: the model's responses (from :func:`design_plan`'s choice).
        time_shares: (n_rings,) each ring's share f_j of the scan's time, when the laser's power
            is set per ring (P_j <= cap bounds q_j <= f_j (1 - R) cap); None when the dwell
            follows the plan at one power per cycle (then q_j <= (1 - R) cap, and the
            controller reports what it could apply with :meth:`applied`).
        transmission: 1 - R, the transmitted fraction of the laser power.
        max_power_w: the laser's limit [W]; the hottest point is held by the peak rows (or,
            without ``peak_rows``, each ring's power P_j = q_j / (f_j transmission) by the
            ripple's cap, :func:`power_cap_w`).
        profile, initial_c: the reference r(t) and its start [degC].
        first_plan_w: the open-loop plan [W] (n, n_rings), used before the first solve and as the
            smoothing anchor of the first one.
    """

    def __init__(self, config: PlannerConfig, bank: ResponseBank, time_shares: np.ndarray, transmission: float,
                 max_power_w: float, profile: Profile, initial_c: float, first_plan_w: np.ndarray | None = None) -> None:
        self.config = config
        self.bank = bank
        self.zones = bank.zones
        self.time_shares = None if time_shares is None else np.asarray(time_shares, dtype=float)
        self.transmission = float(transmission)
        self.max_power_w = float(max_power_w)
        self.profile = profile
        self.initial_c = float(initial_c)
        dt = bank.interval_s
        self.interval_s = dt
        n_total = int(math.ceil(profile.duration_s / dt)) + 1
        self.q = np.zeros((n_total + config.horizon_intervals + 1, bank.n_rings))
        self.first_plan_w = first_plan_w
        self.k = 0  # next interval to commit
        nb = self.zones.n_zones
        self.t0_band_c: np.ndarray | None = None
        self.gain = np.ones(nb)
        self.offset_k = np.zeros(nb)
        self._off_sum = np.zeros(nb)
        self._off_n = 0
        self._last_obs_t: float | None = None
        self._rise_ends = np.zeros((self.q.shape[0] + 1, nb))  # rise at end e of the committed plan
        #: wall time of each re-plan [s]
        self.replan_wall_s: list[float] = []
        #: CPU time of each re-plan [s] (this process; the wall time grows with the machine's load)
        self.replan_cpu_s: list[float] = []
        # the horizon's blocks and its forced responses are the same at every re-plan
        h = config.horizon_intervals
        self._blocks = np.arange(h) // config.block_intervals
        self._forced = bank.forced_matrix(h, self._blocks)  # (h, nb, nblk, J), relative to interval k
        self._forced_line = bank.forced_matrix(h, self._blocks, line=True)
        self._forced_peak = bank.forced_matrix(h, self._blocks, peak=True)

    # ---------------------------------------------------------------- measurement
    def model_rise_at(self, time_s: float) -> np.ndarray:
        """The model's band-mean rise [K] at ``time_s`` under the committed plan (linear between
        interval ends)."""
        e = max(time_s, 0.0) / self.interval_s
        lo = min(int(math.floor(e)), self.k)
        frac = min(e - lo, 1.0)
        r_lo = self._rise_ends[lo]
        r_hi = self._rise_ends[min(lo + 1, self.k)]
        return (1.0 - frac) * r_lo + frac * r_hi

    def observe(self, time_s: float, band_mean_c: np.ndarray) -> None:
        """One camera frame's band means [degC], exposed at ``time_s`` [s]."""
        m = np.asarray(band_mean_c, dtype=float)
        if self.t0_band_c is None:
            self.t0_band_c = m.copy()
        cfg = self.config
        model = self.model_rise_at(time_s)
        meas = m - self.t0_band_c
        dt = 0.0 if self._last_obs_t is None else max(time_s - self._last_obs_t, 0.0)
        self._last_obs_t = time_s
        ok = model > cfg.gain_min_rise_k
        if dt > 0.0 and ok.any():
            a = min(dt / cfg.gain_time_s, 1.0)
            ratio = np.where(ok, meas / np.where(ok, model, 1.0), self.gain)
            self.gain = np.clip(self.gain + a * (ratio - self.gain), *cfg.gain_bounds)
        self._off_sum += meas - self.gain * model
        self._off_n += 1

    # ---------------------------------------------------------------- planning
    def plan(self) -> np.ndarray:
        """Solve over the horizon from interval ``k`` and commit interval k's ring powers [W]."""
        w0 = time.perf_counter()
        c0 = time.process_time()
        cfg = self.config
        bands = self.zones
        if self._off_n:
            self.offset_k = self._off_sum / self._off_n
            self._off_sum[:] = 0.0
            self._off_n = 0
        k = self.k
        h = cfg.horizon_intervals
        dt = self.interval_s
        t0b = self.t0_band_c if self.t0_band_c is not None else np.full(bands.n_zones, self.initial_c)
        if self.t0_band_c is None and self.first_plan_w is not None:
            x0 = self.first_plan_w[min(k, self.first_plan_w.shape[0] - 1)]
            self._commit(x0)
            self.replan_wall_s.append(time.perf_counter() - w0)
            self.replan_cpu_s.append(time.process_time() - c0)
            return x0
        ends = np.arange(k + 1, k + h + 1)
        full = self.bank.rise(self.q[:k], k + h)  # free response of the committed plan
        free = full[ends - 1]
        blocks = self._blocks
        fm = self._forced
        nblk, nj = fm.shape[2], fm.shape[3]
        per_ring = self.time_shares if self.time_shares is not None else np.ones(nj)  # each ring's f_j
        nv = nblk * nj
        ref = np.asarray(self.profile.reference_c(ends * dt, self.initial_c), dtype=float)
        g = self.gain
        ins = bands.inside
        f_in = (fm[:, ins] * g[ins][None, :, None, None]).reshape(h, bands.n_inside, nv)
        want = ref[:, None] - t0b[ins][None, :] - g[ins][None, :] * free[:, ins] - self.offset_k[ins][None, :]
        a_in, y_in = inside_rows(f_in, want, bands.inside_area_fraction, cfg.mean_weight)
        out = bands.beyond_margin
        a_out = (fm[:, out] * g[out][None, :, None, None]).reshape(-1, nv)
        y_out = (cfg.outside_limit_c - t0b[out][None, :] - g[out][None, :] * free[:, out]
                 - self.offset_k[out][None, :]).ravel()
        if cfg.line_limit_c is not None:
            lz = self.bank.line_zone
            nl = self.bank.n_line
            f_line = self._forced_line.reshape(h, nl, nv) * g[lz]
            free_line = self.bank.rise_at(self.q[:k], ends, line=True)
            room = cfg.line_limit_c - t0b[lz] - g[lz] * free_line - self.offset_k[lz]
            a_l, y_l = line_rows(f_line, room, blocks, nj, g[lz] * self.bank.line_ripple_k_per_w / (per_ring * self.transmission))
            a_out, y_out = np.vstack([a_out, a_l]), np.concatenate([y_out, y_l])
        if cfg.peak_rows and self.bank.n_peak:
            zp = self.bank.peak_zone
            f_peak = self._forced_peak.reshape(h, self.bank.n_peak, nv) * g[zp][None, :, None]
            free_peak = self.bank.rise_at(self.q[:k], ends, peak=True)
            room = (self.profile.target_c + cfg.peak_excess_k - t0b[zp][None, :] - g[zp][None, :] * free_peak
                    - self.offset_k[zp][None, :])
            a_p, y_p = line_rows(f_peak, room, blocks, nj, 1.0 / (per_ring * self.transmission),
                                 g[zp] * self.bank.peak_ripple_k_per_w)
            a_out, y_out = np.vstack([a_out, a_p]), np.concatenate([y_out, y_p])
        prev = self.q[k - 1] if k > 0 else (self.first_plan_w[0] if self.first_plan_w is not None else None)
        sm, ysm = smoothing_rows(nblk, nj, cfg.smooth_weight_k2_per_w2, prev)
        blk_end = np.array([ends[np.flatnonzero(blocks == m)[-1]] for m in range(nblk)]) * dt
        cap = power_cap_w(cfg, self.profile.target_c, np.asarray(self.profile.reference_c(blk_end, self.initial_c), dtype=float),
                          self.bank.ripple_k_per_w, self.max_power_w)
        ub = (cap[:, None] * (per_ring * self.transmission)[None, :]).ravel()
        x = solve_bounded(a_in, y_in, a_out, y_out, cfg.outside_weight, sm, ysm, ub)
        x0 = x[:nj].copy()
        self._commit(x0)
        self.replan_wall_s.append(time.perf_counter() - w0)
        self.replan_cpu_s.append(time.process_time() - c0)
        return x0

    def applied(self, q_w: np.ndarray) -> None:
        """Replace the last committed interval's ring powers [W] by what was applied (the
        scan's dwell could not follow the plan exactly, or the power was clipped)."""
        k = self.k - 1
        if 0 <= k < self.q.shape[0]:
            self.q[k] = np.asarray(q_w, dtype=float)
            self._rise_ends[self.k] = self.bank.rise_at(self.q[: self.k], np.array([self.k]))[0]

    def _commit(self, q_w: np.ndarray) -> None:
        if self.k < self.q.shape[0]:
            self.q[self.k] = q_w
        self.k += 1
        if self.k < self._rise_ends.shape[0]:  # the end of the interval just committed
            self._rise_ends[self.k] = self.bank.rise_at(self.q[: self.k], np.array([self.k]))[0]

    def predicted_c(self) -> np.ndarray:
        """Band means [degC] the model predicts now (gain and offset applied)."""
        t0b = self.t0_band_c if self.t0_band_c is not None else np.full(self.zones.n_zones, self.initial_c)
        return t0b + self.gain * self.model_rise_at(self.k * self.interval_s) + self.offset_k
