"""The fast level's spot trial as one compiled loop: FastBench's ticks, SpotTask and a built-in
controller, tick for tick the numbers of the Python loop.

Why
---
At the fast level the physics of a tick costs a few microseconds (a handful of rings, a 7 x 7
crop); what :func:`lasertwin.loop.runner.run` adds around it (the task, Eq. 3 with its checks, the
interlock, the latency queue, the fits, logging) is Python, about 0.3 ms a tick.  Sweeps,
sensitivity analysis and calibration run thousands of fast trials of the paper's set-up, so
:func:`run_ticks` runs those ticks in numba: the same operations in the same order, calling the
same compiled kernels as the Python loop (the solver's step, the ring powers, the camera's crop)
and the same BLAS dot products for the fits, so that the series are bit-identical
(tests/loop/test_fast_loop.py).  Everything a plug-in controller, a fault other than power drift, a
snapshot or a live viewer needs stays on the Python loop (:meth:`FastBench.compiled_support`
says why a run is not compiled).

The layout of the flat arrays below is this module's contract with
:meth:`lasertwin.bench.fast.bench.FastBench.run_compiled`, which packs and unpacks them.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from lasertwin.bench.fast.axisym import step_top_kernel
from lasertwin.bench.fast.camera import frame_kernel
from lasertwin.physics.robot import trapezoid_advance

__all__ = ["P", "S", "KERNEL_COLUMNS", "CONTROLLER_KINDS", "STOP_REASONS", "TRIP_REASONS", "ring_mean", "run_ticks"]

_trapezoid = njit(cache=True, nogil=True)(trapezoid_advance)


class P:
    """Indices of the float parameters (constant over a trial)."""

    DT, FOCAL, W0, ZR, P_T0, DRIFT, T_REF, ABS_FRAC = range(8)
    ARM_PERIOD, ARM_TAU, ARM_DECAY, ARM_ACCEL, ARM_SPEED, RANGE_LO, RANGE_HI, ARM_RAISE = range(8, 16)
    DROP_P, LATENCY, NETD, ROI = range(16, 20)
    IL_ENABLED, IL_MAX_T, IL_TIMEOUT, IL_HORIZON, IL_STALE = range(20, 25)
    I_LOW, I_HIGH, I_MAX, INITIAL_C, TARGET_C, RAMP_S, LIMIT_C = range(25, 32)
    SIZE = 32


class S:
    """Indices of the float state (carried from tick to tick)."""

    LASER, D_CMD, D_TASK, REQUEST, FRESH, T_EXP, T_MEAS, T_TRUE, SURF_MAX = range(9)
    ARM_X, ARM_V, ARM_TARGET, ARM_D, ARM_X0, ARM_D0, ARM_STEPS, ARM_SAT = range(9, 17)
    IL_LAST_FRESH, IL_HIST_N, IL_HAVE_IMAGE, IL_EVENT, IL_EVENT_T, IL_EVENT_VALUE = range(17, 23)
    ABSORBED_J, SOLVER_T, QUEUE_FIRST, QUEUE_N, SPOT_D, SPOT_W, LAST_SURF_MAX, LAST_P_T = range(23, 31)
    SIZE = 31


# numba reads module-level ints as constants, not class attributes: P_DT, S_LASER, ...
for _layout in (P, S):
    for _name in dir(_layout):
        if _name.isupper() and _name != "SIZE":
            globals()[f"{_layout.__name__}_{_name}"] = getattr(_layout, _name)

#: The spot task's series the loop fills, in the order of its ``cols`` argument.
KERNEL_COLUMNS = ("time_s", "reference_measured_c", "t_measured_c", "t_true_c", "laplacian_k_per_m2", "i_request_w_per_m2",
                  "i_delivered_w_per_m2", "d_f_command_m", "d_f_actual_m", "spot_radius_m", "spot_offset_m", "frame_age_s",
                  "saturation", "laser_on", "a_T", "a_f", "a_r")
#: Controller laws the loop runs (lasertwin.control.builtin's compiled_law()).
CONTROLLER_KINDS = {"adaptive": 1, "pi": 2, "fixed": 3}
#: Interlock reasons by code (S_IL_EVENT), as lasertwin.physics.safety names them.
TRIP_REASONS = {1: "over temperature", 2: "no fresh frame", 3: "spot off target", 4: "command outside workspace"}
#: Why run_ticks stopped before its last tick (0: it ran them all).
STOP_REASONS = {1: "runaway", 2: "non-finite camera scene", 3: "unreachable d_f command"}


@njit(cache=True, nogil=True)
def ring_mean(r2_edges, radius_m, power_w, q_prev, q_mean):  # pragma: no cover - compiled
    """q_mean <- (q_prev + q)/2 and q_prev <- q for the ring powers [W] of a Gaussian spot of
    1/e^2 radius ``radius_m`` [m] and power ``power_w`` [W], q_i = P (exp(-2 r_i^2/w^2) -
    exp(-2 r_{i+1}^2/w^2)) on the rings of squared edges ``r2_edges`` [m^2]; returns sum(q_mean)."""
    c = -2.0 / (radius_m * radius_m)
    e0 = np.exp(r2_edges[0] * c)
    total = 0.0
    for i in range(q_prev.size):
        e1 = np.exp(r2_edges[i + 1] * c)
        q = (e0 - e1) * power_w
        m = 0.5 * (q_prev[i] + q)
        q_mean[i] = m
        total += m
        q_prev[i] = q
        e0 = e1
    return total


@njit(cache=True, nogil=True)
def _trip(s, t, code, value):  # pragma: no cover - compiled
    if s[S_IL_EVENT] == 0.0:
        s[S_IL_EVENT], s[S_IL_EVENT_T], s[S_IL_EVENT_VALUE] = code, t, value


@njit(cache=True, nogil=True)
def _interlock_check(p, s, hist, t, fresh, t_peak, has_peak):  # pragma: no cover - compiled
    """Interlock.check: True if it trips now."""
    if s[S_IL_EVENT] != 0.0 or p[P_IL_ENABLED] == 0.0:
        return False
    if fresh:
        s[S_IL_LAST_FRESH] = t
    predicted = t_peak
    if has_peak:
        n = int(s[S_IL_HIST_N])
        if n == 4:  # deque(maxlen=4): drop the oldest
            for i in range(3):
                hist[i, 0], hist[i, 1] = hist[i + 1, 0], hist[i + 1, 1]
            n = 3
        hist[n, 0], hist[n, 1] = t, t_peak
        n += 1
        s[S_IL_HIST_N] = n
        if n == 4:
            predicted = t_peak + max(0.0, (hist[3, 1] - hist[0, 1]) / (hist[3, 0] - hist[0, 0])) * p[P_IL_HORIZON]
    if has_peak and not predicted <= p[P_IL_MAX_T]:
        _trip(s, t, 1.0, t_peak)
    elif t - s[S_IL_LAST_FRESH] > p[P_IL_TIMEOUT]:
        _trip(s, t, 2.0, t - s[S_IL_LAST_FRESH])
    # (spot off target cannot trip: the fast level's spot stays on the axis, offset 0)
    return s[S_IL_EVENT] != 0.0


@njit(cache=True, nogil=True)
def _command(p, s, d):  # pragma: no cover - compiled
    """KinematicArm.command_focus_distance: (saturated, ok); ok False if it must raise."""
    accepted = min(max(d, p[P_RANGE_LO]), p[P_RANGE_HI])
    saturated = accepted != d
    if saturated and p[P_ARM_RAISE] != 0.0:
        return saturated, False
    s[S_ARM_TARGET] = accepted
    s[S_ARM_SAT] += 1.0 if saturated else 0.0
    return saturated, True


@njit(cache=True, nogil=True)
def _arm_step(p, s):  # pragma: no cover - compiled
    """KinematicArm.step(period): one segment of the trapezoid, the lag followed to its end."""
    s[S_ARM_X0] = s[S_ARM_X]
    s[S_ARM_D0] = s[S_ARM_D]
    e = s[S_ARM_TARGET] - s[S_ARM_X]
    sign = 1.0 if e >= 0.0 else -1.0
    dist, u = _trapezoid(abs(e), sign * s[S_ARM_V], p[P_ARM_ACCEL], p[P_ARM_SPEED], p[P_ARM_PERIOD])
    s[S_ARM_X] += sign * dist
    s[S_ARM_V] = sign * u
    if s[S_ARM_V] == 0.0 and abs(s[S_ARM_TARGET] - s[S_ARM_X]) < 1e-12:
        s[S_ARM_X] = s[S_ARM_TARGET]
    x0, x1, period, tau = s[S_ARM_X0], s[S_ARM_X], p[P_ARM_PERIOD], p[P_ARM_TAU]
    if tau == 0.0:
        s[S_ARM_D] = x0 + (x1 - x0) * period / period
    else:
        k = (x1 - x0) / period
        xs = x0 + k * period
        s[S_ARM_D] = xs - tau * k + (s[S_ARM_D0] - x0 + tau * k) * p[P_ARM_DECAY]


@njit(cache=True, nogil=True)
def _reference(p, t):  # pragma: no cover - compiled
    if p[P_RAMP_S] == 0.0:
        return p[P_TARGET_C]
    frac = min(max(t / p[P_RAMP_S], 0.0), 1.0)
    return p[P_INITIAL_C] + (p[P_TARGET_C] - p[P_INITIAL_C]) * frac


@njit(cache=True, nogil=True)
def _clip_side(p, v):  # pragma: no cover - compiled
    if v > p[P_I_HIGH]:
        return 1
    if not v >= p[P_I_LOW]:
        return -1
    return 0


@njit(cache=True, nogil=True)
def _controller(kind, cp, cs, t, temp, lap, r, p):  # pragma: no cover - compiled
    """The built-in laws of lasertwin.control.builtin (their update(), operation for operation)."""
    if kind == 3:  # fixed
        cs[0] = temp - r
        return cp[0]
    if kind == 2:  # PI: cs = (integral, last time or NaN, error)
        dt = 0.0 if math.isnan(cs[1]) else t - cs[1]
        e = r - temp
        cs[2] = -e
        candidate = cs[0] + cp[1] * e * dt
        side = _clip_side(p, candidate + cp[0] * e)
        value = candidate if (side == 0 or (side > 0 and e < 0) or (side < 0 and e > 0)) else cs[0]
        cs[0] = min(max(value, p[P_I_LOW]), p[P_I_HIGH])
        cs[1] = t
        return cs[0] + cp[0] * e
    # adaptive: cp = (gains 3, lower 3, upper 3, dead zone, tau); cs = (a 3, last time, last side, model, error)
    dt = 0.0 if math.isnan(cs[3]) else t - cs[3]
    phi = np.empty(3)
    phi[0], phi[1], phi[2] = temp, lap / 1.0e6, r
    tau = cp[10]
    if tau == 0.0 or math.isnan(cs[5]):
        model = r
    else:
        model = r + (cs[5] - r) * math.exp(-dt / tau)
    cs[5] = model
    e = temp - model
    cs[6] = e
    dz = cp[9]
    if dt > 0.0 and abs(e) > dz:
        e_eff = e - math.copysign(dz, e)
        pushes_up = e_eff < 0.0
        last = cs[4]
        if not ((last > 0 and pushes_up) or (last < 0 and not pushes_up)):
            for i in range(3):
                step = -cp[i] * e_eff * phi[i] * dt
                cs[i] = min(max(cs[i] + step, cp[3 + i]), cp[6 + i])
    cs[3] = t
    request = np.dot(cs[:3], phi) * 1.0e3
    cs[4] = _clip_side(p, request)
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
def _same(a, b):  # pragma: no cover - compiled
    """np.array_equal for two (h, w) images of one shape."""
    for i in range(a.shape[0]):
        for j in range(a.shape[1]):
            if a[i, j] != b[i, j]:
                return False
    return True


@njit(cache=True, nogil=True)
def run_ticks(k0, k1, p, s, cols, out, solver, optics, cam, fits, queue, fresh_img, last_img, hist, ctrl_kind, cp, cs,
              rng):  # pragma: no cover - compiled
    """Ticks k0 .. k1 - 1 of a FastBench trial under the spot task (runner, SpotTask.act,
    FastBench.step and _observe in their order).  Returns (stop code (STOP_REASONS, 0: none), the
    tick it stopped at)."""
    c, decay, gain_gz, gain_b, prT, pr, pz_top, qint, top, centre = solver
    r2_edges, q_prev, q_mean = optics
    scene, bg, br, bc, to_tab, from_tab, prm, noise_origin = cam
    flat_t, w_t, flat_l, w_l, buf_t, buf_l = fits
    q_img, q_exp = queue
    dt = p[P_DT]
    roi = int(p[P_ROI])
    cap = q_exp.size
    surface = np.empty(top.size)
    nc = centre.size
    for k in range(k0, k1):
        t = k * dt
        # -- the task acts on the observation (SpotTask.act) --
        sat = 0
        fresh = s[S_FRESH] != 0.0
        laser_on = s[S_LASER] != 0.0
        if fresh:
            t_exp = s[S_T_EXP]
            lap = _fit(fresh_img, flat_l, w_l, buf_l)
            r_frame = _reference(p, t_exp)
            if laser_on:
                req = _controller(ctrl_kind, cp, cs, t_exp, s[S_T_MEAS], lap, r_frame, p)
                s[S_REQUEST] = req
                side = _clip_side(p, req)
                if side > 0:
                    s[S_D_TASK], sat = p[P_RANGE_LO], 1
                elif side < 0:
                    s[S_D_TASK], sat = p[P_RANGE_HI], -1
                else:
                    d = p[P_ZR] * math.sqrt(p[P_I_MAX] / req - 1.0)
                    s[S_D_TASK] = min(max(d, p[P_RANGE_LO]), p[P_RANGE_HI])
            out[cols[2], k] = s[S_T_MEAS]
            out[cols[1], k] = r_frame
            out[cols[4], k] = lap
            out[cols[11], k] = t - t_exp
        out[cols[5], k] = s[S_REQUEST]
        out[cols[12], k] = sat
        # -- the bench's tick (FastBench.step with gate_command) --
        d_cmd = s[S_D_TASK] if laser_on else s[S_D_CMD]
        if laser_on and not _interlock_check(p, s, hist, t, fresh, s[S_T_MEAS], fresh):
            saturated, ok = _command(p, s, d_cmd)
            if not ok:
                return 3, k
            if saturated and p[P_IL_ENABLED] != 0.0:
                _trip(s, t, 4.0, d_cmd)
        if laser_on and s[S_IL_EVENT] != 0.0:
            laser_on = False
            d_cmd = p[P_RANGE_HI]
        if not laser_on:
            saturated, ok = _command(p, s, d_cmd)
            if not ok:
                return 3, k
        s[S_LASER] = 1.0 if laser_on else 0.0
        s[S_D_CMD] = d_cmd
        _arm_step(p, s)
        d_end = s[S_ARM_D] - p[P_FOCAL]
        ratio = d_end / p[P_ZR]
        w_end = p[P_W0] * math.sqrt(1.0 + ratio * ratio)
        scale = max(0.0, 1.0 + p[P_DRIFT] * (t + dt)) if laser_on else 0.0
        p_t = p[P_P_T0] * scale
        ring_mean(r2_edges, w_end, p_t, q_prev, q_mean)
        total = step_top_kernel(c, decay, gain_gz, gain_b, prT, pr, pz_top, q_mean, qint, dt, top)
        s[S_ABSORBED_J] += dt * total * p[P_ABS_FRAC]
        s[S_SOLVER_T] += dt
        # -- the runner logs the truth and the controller's state --
        out[cols[3], k] = s[S_T_TRUE]
        out[cols[6], k] = 2.0 * p_t / (math.pi * w_end * w_end)
        out[cols[7], k] = d_cmd
        out[cols[8], k] = d_end
        out[cols[9], k] = w_end
        out[cols[10], k] = 0.0
        out[cols[13], k] = s[S_LASER]
        if ctrl_kind == 1:
            out[cols[14], k], out[cols[15], k], out[cols[16], k] = cs[0], cs[1], cs[2]
        s[S_SPOT_D], s[S_SPOT_W] = d_end, w_end
        t_true, surf_max = s[S_T_TRUE], s[S_SURF_MAX]
        s[S_LAST_SURF_MAX], s[S_LAST_P_T] = surf_max, p_t  # the tick's truth beyond the series
        # -- the next observation (FastBench._observe) --
        t1 = (k + 1) * dt
        for i in range(top.size):
            surface[i] = top[i] + p[P_T_REF]
        if not (p[P_DROP_P] > 0.0 and rng.random() < p[P_DROP_P]):
            if p[P_NETD] > 0.0:
                noise = rng.standard_normal((roi, roi))
            else:
                noise = np.zeros((1, 1))
            image, total_img = frame_kernel(scene, surface, bg, br, bc, to_tab, from_tab, prm, noise, noise_origin[0],
                                            noise_origin[1])
            if not math.isfinite(total_img):
                return 2, k
            n = int(s[S_QUEUE_N])
            _copy(q_img[n % cap], image)
            q_exp[n % cap] = t1
            s[S_QUEUE_N] = n + 1
        # the latency queue: the newest frame that has arrived (older arrived ones are dropped)
        arrived = -1
        j = int(s[S_QUEUE_FIRST])
        n = int(s[S_QUEUE_N])
        while j < n and q_exp[j % cap] + p[P_LATENCY] <= t1 + 1e-9:
            arrived = j
            j += 1
        s[S_QUEUE_FIRST] = j
        s[S_T_TRUE] = np.dot(centre, surface[:nc])
        hottest = surface[0]
        for i in range(1, surface.size):  # ndarray.max: NaN wins
            v = surface[i]
            if v > hottest or v != v:
                hottest = v
                if v != v:
                    break
        s[S_SURF_MAX] = hottest
        is_fresh = False
        if arrived >= 0:
            img = q_img[arrived % cap]
            is_fresh = True
            if p[P_IL_STALE] != 0.0 and s[S_IL_HAVE_IMAGE] != 0.0 and _same(img, last_img):
                is_fresh = False
            if is_fresh:
                _copy(last_img, img)
                s[S_IL_HAVE_IMAGE] = 1.0
                _copy(fresh_img, img)
                s[S_T_EXP] = q_exp[arrived % cap]
        s[S_FRESH] = 1.0 if is_fresh else 0.0
        s[S_T_MEAS] = _fit(fresh_img, flat_t, w_t, buf_t) if is_fresh else math.nan
        if not (t_true < p[P_LIMIT_C] and surf_max < p[P_LIMIT_C]):
            return 1, k
    return 0, k1
