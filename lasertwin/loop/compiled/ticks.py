"""The fast level's spot trial as one compiled loop: FastBench's ticks, the spot task and a
built-in controller, tick for tick the numbers of the Python loop.

Why
---
At the fast level the physics of a tick costs a few microseconds (a handful of rings, a 7 x 7
crop); what :func:`lasertwin.loop.runner.run` adds around it (the task, Eq. 3 with its checks, the
interlock, the latency queue, the fits, logging) is Python, about 0.3 ms a tick.  Sweeps,
sensitivity analysis and calibration run thousands of fast trials of the paper's set-up, so
:func:`run_ticks` runs those ticks in numba.

It restates no law: every per-tick rule is the function the Python classes call
(:mod:`lasertwin.common.jit`), here compiled: the controllers' :func:`adaptive_law`, :func:`pi_law`
and :func:`fixed_law`, r(t) (:func:`reference_c`), Eq. 2's inverse (:func:`distance_for_intensity`),
the interlock (:func:`interlock_check`, :func:`repeats_image`), the gate (:func:`gate_law`), the
arm (:func:`arm_step`, :func:`clip_focus`), the beam (:func:`normal_spot`, :func:`ring_mean`), the
frame queue (:func:`has_arrived`) and the validity limit (:func:`runaway`); with the same compiled
kernels (the solver's step, the camera's crop) and the same BLAS dot products for the fits, so
that the series are bit-identical (tests/loop/test_fast_loop.py).  What is left here is the
order of a tick and the bookkeeping of the state records of :mod:`lasertwin.loop.compiled.pack`,
read by field name.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from lasertwin.bench.fast.axisym import step_top_kernel
from lasertwin.bench.fast.camera import frame_kernel
from lasertwin.bench.fast.extras import extra_source_kernel
from lasertwin.bench.fast.arm import arm_step
from lasertwin.bench.fast.rings import gaussian_peak_w_per_m2, normal_spot, ring_mean
from lasertwin.bench.gate import WORKSPACE_REASON, gate_law
from lasertwin.bench.signals import has_arrived, runaway
from lasertwin.control.builtin import adaptive_law, fixed_law, pi_law
from lasertwin.physics.camera.lag import lag_step
from lasertwin.physics.faults import power_drift_scale
from lasertwin.physics.robot.delay import command_arrival_s, newest_arrived
from lasertwin.physics.optics.focus import distance_for_intensity, saturation_side
from lasertwin.physics.robot import clip_focus
from lasertwin.physics.safety import REASONS, interlock_check, repeats_image
from lasertwin.tasks.spot import reference_c

__all__ = ["KERNEL_COLUMNS", "LAWS", "STOP_REASONS", "WORKSPACE_CODE", "run_ticks"]

#: The spot task's series the loop fills, in the order of its ``cols`` argument.
KERNEL_COLUMNS = ("time_s", "reference_measured_c", "t_measured_c", "t_true_c", "laplacian_k_per_m2", "i_request_w_per_m2",
                  "i_delivered_w_per_m2", "d_f_command_m", "d_f_actual_m", "spot_radius_m", "spot_offset_m", "frame_age_s",
                  "saturation", "laser_on", "a_T", "a_f", "a_r")
#: The controller laws the loop runs, by the code in the parameters' ``law`` field.
LAWS = {"adaptive": 1, "pi": 2, "fixed": 3}
_ADAPTIVE, _PI, _FIXED = LAWS["adaptive"], LAWS["pi"], LAWS["fixed"]
#: The interlock's reason code (lasertwin.physics.safety.REASONS) for a command outside the workspace.
WORKSPACE_CODE = REASONS.index(WORKSPACE_REASON) + 1
#: Why run_ticks stopped before its last tick (0: it ran them all).
STOP_REASONS = {1: "runaway", 2: "non-finite camera scene", 3: "unreachable d_f command"}
_RUNAWAY, _NONFINITE, _UNREACHABLE = 1, 2, 3


@njit(cache=True, nogil=True)
def _trip(p, s, t, code, value):  # pragma: no cover - compiled
    """Interlock.trip: latch the first event of an enabled interlock."""
    if s.il_event == 0 and p.il_enabled:
        s.il_event, s.il_event_t, s.il_event_value = code, t, value


@njit(cache=True, nogil=True)
def _check(p, s, hist, t, fresh, t_peak, has_peak):  # pragma: no cover - compiled
    """Interlock.check: True when it lets the tick pass (no trip now; a tripped one has no more to say)."""
    if s.il_event != 0:
        return True
    code, value, s.il_history_n, s.il_last_fresh_s = interlock_check(
        p.il_enabled, p.il_max_temperature_c, p.il_frame_timeout_s, p.il_horizon_s, p.il_max_offset_m, hist,
        s.il_history_n, s.il_last_fresh_s, t, fresh, t_peak, has_peak, 0.0)  # the fast level's spot is on the axis
    if code != 0:
        _trip(p, s, t, code, value)
    return code == 0


@njit(cache=True, nogil=True)
def _command(p, s, d):  # pragma: no cover - compiled
    """KinematicArm.command_focus_distance; False when the command must raise (unreachable)."""
    accepted, saturated = clip_focus(d, p.reach_low_m, p.reach_high_m)
    if saturated and p.arm_raises:
        s.unreachable_m = d
        return False
    s.arm_target_m = accepted
    s.arm_saturations += 1.0 if saturated else 0.0
    return True


@njit(cache=True, nogil=True)
def _controller(p, s, t, temp, lap, r):  # pragma: no cover - compiled
    """The built-in controller's update(): its law, and the memory its class keeps."""
    if p.law == _FIXED:
        request, s.error_k = fixed_law(p.intensity_w_per_m2, temp, r)
        return request
    if p.law == _PI:
        request, s.integral_w_per_m2, s.error_k = pi_law(s.integral_w_per_m2, s.last_time_s, p.kp_w_per_m2_k,
                                                         p.ki_w_per_m2_k_s, t, temp, r, p.i_low_w_per_m2, p.i_high_w_per_m2)
        s.last_time_s = t
        return request
    request, s.model_c, s.error_k = adaptive_law(s.coefficients, p.gains, p.lower, p.upper, p.dead_zone_k,
                                                 p.time_constant_s, s.last_time_s, s.last_saturation, s.model_c, t, temp,
                                                 lap, r)
    s.last_time_s = t
    s.last_saturation = saturation_side(request, p.i_low_w_per_m2, p.i_high_w_per_m2)
    return request


@njit(cache=True, nogil=True)
def _fit(image, flat, weights, buf):  # pragma: no cover - compiled
    """weights @ image.ravel()[flat] (the camera's fit), through the same BLAS dot."""
    n_cols = image.shape[1]
    for i in range(flat.size):
        buf[i] = image[flat[i] // n_cols, flat[i] % n_cols]
    return np.dot(weights, buf)


@njit(cache=True, nogil=True)
def _copy(dst, src):  # pragma: no cover - compiled
    """dst[...] = src for two (h, w) images (a loop: numba's broadcasting assignment compiles slowly)."""
    for i in range(src.shape[0]):
        for j in range(src.shape[1]):
            dst[i, j] = src[i, j]


@njit(cache=True, nogil=True)
def _hottest(surface):  # pragma: no cover - compiled
    """ndarray.max: NaN wins."""
    hottest = surface[0]
    for i in range(1, surface.size):
        v = surface[i]
        if v > hottest or v != v:
            hottest = v
            if v != v:
                break
    return hottest


@njit(cache=True, nogil=True)
def run_ticks(k0, k1, params, state, cols, out, solver, optics, cam, fits, queue, fresh_img, last_img, hist,
              rng, signals, cmd_rng, extras):  # pragma: no cover - compiled
    """Ticks k0 .. k1 - 1 of a FastBench trial under the spot task (runner, SpotTask.act,
    FastBench.step and its observation, in their order), on the one-record arrays ``params`` and
    ``state`` (:data:`lasertwin.loop.compiled.pack.PARAMS`, :data:`~lasertwin.loop.compiled.pack.STATE`).
    Returns (stop code (STOP_REASONS, 0: none), the tick it stopped at)."""
    p = params[0]
    s = state[0]
    c, decay, gain_gz, gain_b, prT, pr, pz_top, qint, top, centre = solver
    r2_edges, q_prev, q_mean = optics
    scene, bg, br, bc, to_tab, from_tab, prm, noise_origin = cam
    flat_t, w_t, flat_l, w_l, buf_t, buf_l = fits
    q_img, q_exp, q_arr = queue
    noise_scales, lag_y, lag_prev, cmd_d, cmd_arr = signals
    n_lag = lag_y.size
    seen = np.empty(top.size)
    x_pr, x_prT, x_pz, x_pzT, x_pz_top, x_area, x_dz, x_g_r, x_g_z, x_gain_cv, x_gain_b, x_forcing, x_sint, x_exchange, \
        x_energy, x_dh = extras
    dt = p.dt_s
    roi = p.roi_px
    cap = q_exp.size
    surface = np.empty(top.size)
    nc = centre.size
    for k in range(k0, k1):
        t = k * dt
        # -- the task acts on the observation (SpotTask.act) --
        sat = 0
        fresh = s.fresh
        laser_on = s.laser_on
        if fresh:
            t_exp = s.t_exposure_s
            lap = _fit(fresh_img, flat_l, w_l, buf_l)
            r_frame = reference_c(t_exp, p.initial_c, p.target_c, p.ramp_s)
            if laser_on:
                s.request_w_per_m2 = _controller(p, s, t_exp, s.t_measured_c, lap, r_frame)
                d_waist, sat = distance_for_intensity(s.request_w_per_m2, p.i_max_w_per_m2, p.rayleigh_range_m,
                                                      p.waist_low_m, p.waist_high_m, p.i_low_w_per_m2, p.i_high_w_per_m2)
                s.d_task_m = d_waist + p.focal_distance_m  # FocusMap.distance_m: the tip's distance
            out[cols[2], k] = s.t_measured_c
            out[cols[1], k] = r_frame
            out[cols[4], k] = lap
            out[cols[11], k] = t - t_exp
        out[cols[5], k] = s.request_w_per_m2
        out[cols[12], k] = sat
        # -- the bench's tick (FastBench.step through the gate) --
        d_cmd = s.d_task_m if laser_on else s.d_command_m
        passes = laser_on and _check(p, s, hist, t, fresh, s.t_measured_c, fresh)
        send, outside, laser_on, d_cmd = gate_law(laser_on, passes, s.il_event != 0, p.il_enabled, d_cmd, math.nan,
                                                  p.reach_low_m, p.reach_high_m)
        if passes:
            if not p.cmd_delayed:
                if not _command(p, s, send):
                    return _UNREACHABLE, k
            else:  # CommandPath.send
                u = cmd_rng.random() if p.cmd_jitter_s > 0.0 else 0.0
                n_cmd = s.cmd_count
                cmd_d[n_cmd % cmd_d.size] = send
                cmd_arr[n_cmd % cmd_d.size] = command_arrival_s(t, p.cmd_latency_s, p.cmd_jitter_s, u)
                s.cmd_count = n_cmd + 1
            if outside:
                _trip(p, s, t, WORKSPACE_CODE, send)
        if not laser_on:
            s.cmd_head = s.cmd_count  # the retract is not delayed, and overrides what is in flight
            if not _command(p, s, d_cmd):
                return _UNREACHABLE, k
        if p.cmd_delayed:  # CommandPath.deliver
            best = newest_arrived(cmd_arr, s.cmd_head, s.cmd_count, t)
            if best >= 0:
                s.cmd_head = best + 1
                if not _command(p, s, cmd_d[best % cmd_d.size]):
                    return _UNREACHABLE, k
        s.laser_on = laser_on
        s.d_command_m = d_cmd
        s.arm_reference_m, s.arm_speed_m_per_s, s.arm_measured_m = arm_step(
            s.arm_reference_m, s.arm_speed_m_per_s, s.arm_target_m, s.arm_measured_m, p.max_accel_m_per_s2,
            p.max_speed_m_per_s, p.arm_period_s, p.servo_lag_s, p.servo_decay)
        s.arm_steps += p.arm_steps_per_tick
        d_end, w_end = normal_spot(s.arm_measured_m, p.focal_distance_m, p.waist_m, p.rayleigh_range_m)
        scale = power_drift_scale(p.power_drift_per_s, t + dt) if laser_on else 0.0
        if p.power_noisy:
            scale *= noise_scales[k]
        p_t = p.transmitted_power_w * scale
        ring_mean(r2_edges, w_end, p_t, q_prev, q_mean)
        forcing = gain_b
        if p.corrected:  # the solver's explicit corrections, as AxisymSolver.step_power adds them
            extra_source_kernel(c, x_pr, x_prT, x_pz, x_pzT, x_pz_top, x_area, x_dz, x_g_r, x_g_z, p.half_beta_per_k,
                                p.inv_cv_m3_k_per_j, x_gain_cv, x_gain_b, x_forcing, x_sint, dt, p.t_ref_c, x_exchange,
                                x_dh[k] if x_exchange[5] != 0.0 else 0.0, x_energy)
            forcing = x_forcing
        total = step_top_kernel(c, decay, gain_gz, forcing, prT, pr, pz_top, q_mean, qint, dt, top)
        s.absorbed_j += dt * total * p.absorbed_fraction
        s.solver_time_s += dt
        # -- the runner logs the truth and the controller's state --
        out[cols[3], k] = s.t_true_c
        out[cols[6], k] = gaussian_peak_w_per_m2(p_t, w_end)
        out[cols[7], k] = d_cmd
        out[cols[8], k] = d_end
        out[cols[9], k] = w_end
        out[cols[10], k] = 0.0
        out[cols[13], k] = 1.0 if laser_on else 0.0
        if p.law == _ADAPTIVE:
            out[cols[14], k], out[cols[15], k], out[cols[16], k] = s.coefficients[0], s.coefficients[1], s.coefficients[2]
        s.spot_d_m, s.spot_w_m = d_end, w_end
        t_true, surf_max = s.t_true_c, s.surface_max_c
        s.last_surface_max_c, s.last_power_w = surf_max, p_t  # the tick's truth beyond the series
        # -- the next observation --
        t1 = (k + 1) * dt
        for i in range(top.size):
            surface[i] = top[i] + p.t_ref_c
        scene_c = surface
        if p.lag_on:  # DetectorLag on the rings the camera reads, before the drop
            new = lag_step(lag_y, lag_prev, surface[:n_lag], p.lag_a, p.lag_b0, p.lag_b1)
            for i in range(n_lag):
                lag_y[i] = new[i]
                lag_prev[i] = surface[i]
                seen[i] = new[i]
            scene_c = seen
        if not (p.drop_probability > 0.0 and rng.random() < p.drop_probability):
            if p.netd_k > 0.0:
                noise = rng.standard_normal((roi, roi))
            else:
                noise = np.zeros((1, 1))
            image, total_img = frame_kernel(scene, scene_c, bg, br, bc, to_tab, from_tab, prm, noise, noise_origin[0],
                                            noise_origin[1])
            if not math.isfinite(total_img):
                return _NONFINITE, k
            n = s.queue_n
            _copy(q_img[n % cap], image)
            q_exp[n % cap] = t1
            q_arr[n % cap] = t1 + p.latency_s
            s.queue_n = n + 1
        # the latency queue: the newest frame that has arrived (older arrived ones are dropped)
        arrived = -1
        j = s.queue_first
        while j < s.queue_n and has_arrived(q_arr[j % cap], t1):
            arrived = j
            j += 1
        s.queue_first = j
        s.t_true_c = np.dot(centre, surface[:nc])
        s.surface_max_c = _hottest(surface)
        is_fresh = False
        if arrived >= 0:
            img = q_img[arrived % cap]
            is_fresh = not repeats_image(p.il_check_stale, s.il_have_image, img, last_img)
            if is_fresh:
                _copy(last_img, img)
                s.il_have_image = True
                _copy(fresh_img, img)
                s.t_exposure_s = q_exp[arrived % cap]
        s.fresh = is_fresh
        if not is_fresh:
            s.t_measured_c = math.nan
        elif p.peak_hottest:
            s.t_measured_c = _hottest(fresh_img.ravel())
        else:
            s.t_measured_c = _fit(fresh_img, flat_t, w_t, buf_t)
        if runaway(t_true, surf_max, p.validity_limit_c):
            return _RUNAWAY, k
    return 0, k1
