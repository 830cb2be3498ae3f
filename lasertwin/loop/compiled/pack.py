"""The compiled loop's state, by name: a fast bench, the spot task and a built-in controller packed
into two one-record structured arrays (:data:`PARAMS`, constant over a trial; :data:`STATE`,
carried from tick to tick) plus the arrays the loop advances in place, and unpacked back into
them afterwards.

This module is the only place that knows both the parts and :func:`lasertwin.loop.compiled.ticks.run_ticks`:
it reads and restores each part through that part's public state (the arm's
:meth:`~lasertwin.bench.fast.arm.KinematicArm.motion_state`, the interlock's memory, the
controllers' attributes, the bench's :meth:`~lasertwin.bench.fast.bench.FastBench.tick_state`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from lasertwin.common.jit import nan_if_none, none_if_nan
from lasertwin.exceptions import ParameterError
from lasertwin.control.builtin import AdaptiveController, FixedIntensityController, PIController
from lasertwin.physics.camera import LAPLACIAN_RADIUS_M, PEAK_RADIUS_M
from lasertwin.physics.safety import REASONS, Interlock
from lasertwin.tasks.spot import SpotTask
from .ticks import KERNEL_COLUMNS, LAWS

__all__ = ["PARAMS", "STATE", "CONTROLLER_LAWS", "Packed", "pack", "unpack", "sync"]

#: The controllers whose law the loop runs, by exact type (a subclass may change the law).
CONTROLLER_LAWS = {AdaptiveController: "adaptive", PIController: "pi", FixedIntensityController: "fixed"}

_VEC3 = ("f8", (3,))
#: What stays constant over a trial: the beam, the arm, the camera, the interlock, the focus map,
#: r(t), the validity limit and the controller's settings (SI units as named).
PARAMS = np.dtype([
    ("dt_s", "f8"), ("focal_distance_m", "f8"), ("waist_m", "f8"), ("rayleigh_range_m", "f8"),
    ("transmitted_power_w", "f8"), ("power_drift_per_s", "f8"), ("t_ref_c", "f8"), ("absorbed_fraction", "f8"),
    ("arm_period_s", "f8"), ("arm_steps_per_tick", "f8"), ("servo_lag_s", "f8"), ("servo_decay", "f8"),
    ("max_accel_m_per_s2", "f8"), ("max_speed_m_per_s", "f8"), ("reach_low_m", "f8"), ("reach_high_m", "f8"),
    ("arm_raises", "?"),
    ("drop_probability", "f8"), ("latency_s", "f8"), ("netd_k", "f8"), ("roi_px", "i8"),
    ("il_enabled", "?"), ("il_max_temperature_c", "f8"), ("il_frame_timeout_s", "f8"), ("il_horizon_s", "f8"),
    ("il_max_offset_m", "f8"), ("il_check_stale", "?"),
    ("i_low_w_per_m2", "f8"), ("i_high_w_per_m2", "f8"), ("i_max_w_per_m2", "f8"),
    ("initial_c", "f8"), ("target_c", "f8"), ("ramp_s", "f8"), ("validity_limit_c", "f8"),
    ("law", "i8"), ("gains", *_VEC3), ("lower", *_VEC3), ("upper", *_VEC3), ("dead_zone_k", "f8"),
    ("time_constant_s", "f8"), ("kp_w_per_m2_k", "f8"), ("ki_w_per_m2_k_s", "f8"), ("intensity_w_per_m2", "f8"),
    # the signal path: the laser's noise, the detector's lag, the command path's delay
    ("power_noisy", "?"), ("lag_on", "?"), ("lag_a", "f8"), ("lag_b0", "f8"), ("lag_b1", "f8"),
    ("cmd_delayed", "?"), ("cmd_latency_s", "f8"), ("cmd_jitter_s", "f8"),
    ("waist_low_m", "f8"), ("waist_high_m", "f8"), ("peak_hottest", "?"),
    ("corrected", "?"), ("half_beta_per_k", "f8"), ("inv_cv_m3_k_per_j", "f8"),
])
#: What a tick carries to the next: the observation, the task's command, the arm, the interlock,
#: the solver's clock and ledger, the queue, the spot, the controller's memory.
STATE = np.dtype([
    ("laser_on", "?"), ("d_command_m", "f8"), ("d_task_m", "f8"), ("request_w_per_m2", "f8"), ("fresh", "?"),
    ("t_exposure_s", "f8"), ("t_measured_c", "f8"), ("t_true_c", "f8"), ("surface_max_c", "f8"),
    ("arm_reference_m", "f8"), ("arm_speed_m_per_s", "f8"), ("arm_target_m", "f8"), ("arm_measured_m", "f8"),
    ("arm_steps", "f8"), ("arm_saturations", "f8"), ("unreachable_m", "f8"),
    ("il_last_fresh_s", "f8"), ("il_history_n", "i8"), ("il_have_image", "?"), ("il_event", "i8"),
    ("il_event_t", "f8"), ("il_event_value", "f8"),
    ("absorbed_j", "f8"), ("solver_time_s", "f8"), ("queue_first", "i8"), ("queue_n", "i8"),
    ("spot_d_m", "f8"), ("spot_w_m", "f8"), ("last_surface_max_c", "f8"), ("last_power_w", "f8"),
    ("coefficients", *_VEC3), ("last_time_s", "f8"), ("last_saturation", "i8"), ("model_c", "f8"),
    ("error_k", "f8"), ("integral_w_per_m2", "f8"),
    ("cmd_head", "i8"), ("cmd_count", "i8"),
])


class Packed:
    """One trial packed for :func:`lasertwin.loop.compiled.ticks.run_ticks`: ``params`` and
    ``state`` (one-record arrays), ``cols`` (where the loop's series go in ``task.columns``) and
    ``arrays`` (its array arguments after ``out``, in order)."""

    def __init__(self, params: np.ndarray, state: np.ndarray, cols: np.ndarray, arrays: tuple) -> None:
        self.params, self.state, self.cols, self.arrays = params, state, cols, arrays


def _pack_controller(p: np.void, s: np.void, controller: Any) -> None:
    kind = CONTROLLER_LAWS[type(controller)]
    p["law"] = LAWS[kind]
    s["error_k"] = controller.error_k
    if kind == "fixed":
        p["intensity_w_per_m2"] = controller.intensity_w_per_m2
    elif kind == "pi":
        c = controller.config
        p["kp_w_per_m2_k"], p["ki_w_per_m2_k_s"] = c.kp_w_per_m2_k, c.ki_w_per_m2_k_s
        s["integral_w_per_m2"], s["last_time_s"] = controller.integral_w_per_m2, nan_if_none(controller.last_time_s)
    else:
        c = controller.config
        p["gains"], p["lower"], p["upper"] = c.gains, c.lower, c.upper
        p["dead_zone_k"], p["time_constant_s"] = c.dead_zone_k, c.reference_time_constant_s
        s["coefficients"] = controller.coefficients
        s["last_time_s"], s["last_saturation"] = nan_if_none(controller.last_time_s), controller.last_saturation
        s["model_c"] = nan_if_none(controller.model_c)


def _unpack_controller(s: np.void, controller: Any) -> None:
    kind = CONTROLLER_LAWS[type(controller)]
    controller.error_k = float(s["error_k"])
    if kind == "pi":
        controller.integral_w_per_m2 = float(s["integral_w_per_m2"])
        controller.last_time_s = none_if_nan(s["last_time_s"])
    elif kind == "adaptive":
        controller.coefficients = np.array(s["coefficients"], dtype=float)
        controller.last_time_s = none_if_nan(s["last_time_s"])
        controller.last_saturation = int(s["last_saturation"])
        controller.model_c = none_if_nan(s["model_c"])


def _pack_interlock(p: np.void, s: np.void, interlock: Interlock, shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    sc = interlock.config
    p["il_enabled"], p["il_max_temperature_c"], p["il_frame_timeout_s"] = sc.enabled, sc.max_temperature_c, sc.frame_timeout_s
    p["il_horizon_s"], p["il_max_offset_m"], p["il_check_stale"] = sc.prediction_horizon_s, sc.max_spot_offset_m, interlock.check_stale
    s["il_last_fresh_s"], s["il_history_n"] = interlock.last_fresh_s, interlock.history_n
    s["il_have_image"] = interlock.last_image is not None
    last = np.zeros(shape) if interlock.last_image is None else np.array(interlock.last_image, dtype=float)
    return interlock.history.copy(), last


def _pack_corrections(p: np.void, solver: Any, air: Any, dt: float, n_ticks: int) -> tuple:
    """The solver's explicit corrections (kappa(T), the top face's exchange) and the air's
    fluctuation series (n_ticks values; zeros when off), as the loop's ``extras`` argument."""
    arrays, (_, exchange, energy) = solver.correction_arrays(dt)
    p["corrected"] = solver.corrected
    p["half_beta_per_k"], p["inv_cv_m3_k_per_j"] = arrays[9], arrays[10]
    if air is not None and n_ticks < 1:
        raise ParameterError("n_ticks", n_ticks, "the ticks the loop may run (>= 1) when the air fluctuates")
    dh = np.zeros(max(n_ticks, 1)) if air is None else air.series(n_ticks)
    return (*arrays[:9], *arrays[11:], exchange, energy, dh)


def _pack_signals(bench: Any, p: np.void, s: np.void, n_ticks: int) -> tuple:
    """The laser's noise (its next ``n_ticks`` scales, drawn now from the bench's stream), the
    detector's lag and the command path, as the loop's ``signals`` argument and its parameters."""
    noise = bench.laser_noise
    p["power_noisy"] = noise is not None
    scales = noise.series(n_ticks) if noise is not None else np.ones(1)
    lag = bench.camera.lag
    p["lag_on"] = lag is not None
    if lag is not None:
        p["lag_a"], p["lag_b0"], p["lag_b1"] = lag.coefficients
        reading, scene = lag.reading.copy(), lag.scene.copy()
    else:
        reading, scene = np.zeros(1), np.zeros(1)
    path = bench.command_path
    p["cmd_delayed"] = path is not None
    if path is not None:
        p["cmd_latency_s"], p["cmd_jitter_s"] = path.latency_s, path.jitter_s
        s["cmd_head"], s["cmd_count"] = path.head, path.count
        d_f, arrival, rng = path.d_f_m, path.arrival_s, path.rng
    else:
        d_f, arrival, rng = np.zeros(1), np.zeros(1), np.random.default_rng(0)
    return (scales, reading, scene, d_f, arrival), rng


def pack(bench: Any, task: SpotTask, controller: Any, n_ticks: int) -> Packed:
    """``bench`` (a freshly reset FastBench), ``task`` and ``controller`` as the loop's arguments,
    for a run of at most ``n_ticks`` ticks (the laser noise's and the air's draws are made for that many)."""
    tick = bench.tick_state()
    cfg, cam, arm, solver = bench.config, bench.camera, bench.robot, bench.solver
    dt = bench.frame_period_s
    params, state = np.zeros(1, PARAMS), np.zeros(1, STATE)
    p, s = params[0], state[0]
    beam = cfg.beam
    p["dt_s"], p["focal_distance_m"], p["waist_m"], p["rayleigh_range_m"] = dt, beam.focal_distance_m, beam.waist_m, beam.rayleigh_range_m
    p["transmitted_power_w"], p["power_drift_per_s"] = tick["transmitted_power_w"], cfg.faults.power_drift_per_s
    p["t_ref_c"], p["absorbed_fraction"] = solver.reference_temperature_c, solver.absorbed_fraction
    rc = arm.config
    p["arm_period_s"], p["arm_steps_per_tick"] = rc.ik_period_s, float(round(rc.ik_period_s / rc.timestep_s))
    p["servo_lag_s"], p["servo_decay"] = arm.servo_lag_s, arm.servo_decay
    p["max_accel_m_per_s2"], p["max_speed_m_per_s"] = rc.max_accel_m_per_s2, rc.max_speed_m_per_s
    p["reach_low_m"], p["reach_high_m"] = arm.focus_range_m
    p["arm_raises"] = rc.on_unreachable == "raise"
    cc = cam.config
    p["drop_probability"], p["latency_s"], p["netd_k"], p["roi_px"] = cc.drop_probability, cc.latency_s, cc.netd_k, cc.roi_size_px
    focus = bench.focus
    p["i_low_w_per_m2"], p["i_high_w_per_m2"] = focus.limits.low_w_per_m2, focus.limits.high_w_per_m2
    p["i_max_w_per_m2"] = focus.beam.focus_peak_intensity_w_per_m2
    p["waist_low_m"], p["waist_high_m"] = focus.waist_range_m
    p["peak_hottest"] = cc.peak_estimator == "hottest"
    p["initial_c"], p["target_c"], p["ramp_s"] = task.initial_c, task.profile.target_c, task.profile.ramp_s
    p["validity_limit_c"] = cfg.validity_limit_c
    s["laser_on"], s["d_command_m"], s["d_task_m"] = tick["laser_on"], tick["d_f_command_m"], task.command_m
    s["request_w_per_m2"], s["fresh"], s["t_measured_c"] = task.request_w_per_m2, tick["fresh"], tick["peak_c"]
    s["t_true_c"], s["surface_max_c"] = tick["t_true_c"], tick["surface_max_c"]
    motion = arm.motion_state()
    for name in ("reference_m", "speed_m_per_s", "target_m", "measured_m", "steps", "saturations"):
        s[f"arm_{name}"] = motion[name]
    shape = cam.crop_shape
    hist, last_img = _pack_interlock(p, s, bench.interlock, shape)
    s["absorbed_j"], s["solver_time_s"] = solver.absorbed_j, solver.time_s
    s["spot_d_m"], s["spot_w_m"] = tick["spot"]
    _pack_controller(p, s, controller)
    fresh_img = np.zeros(shape)
    if tick["fresh"]:
        fresh_img[:] = tick["frame"].image_c
        s["t_exposure_s"] = tick["frame"].exposure_time_s
    pending = tick["pending"]
    cap = int(math.ceil(cc.latency_s / dt)) + 2 + len(pending)
    q_img, q_exp, q_arr = np.zeros((cap, *shape)), np.zeros(cap), np.zeros(cap)
    for i, f in enumerate(pending):
        q_img[i], q_exp[i], q_arr[i] = f.image_c, f.exposure_time_s, f.arrival_time_s
    s["queue_first"], s["queue_n"] = 0, len(pending)
    flat_t, w_t, _ = cam.fit_stencil(PEAK_RADIUS_M)
    flat_l, _, w_l = cam.fit_stencil(LAPLACIAN_RADIUS_M)
    fits = (np.ascontiguousarray(flat_t, dtype=np.int64), np.ascontiguousarray(w_t), np.ascontiguousarray(flat_l, dtype=np.int64),
            np.ascontiguousarray(w_l), np.empty(flat_t.size), np.empty(flat_l.size))
    kernel = (*solver.kernel_arrays(dt), tick["centre_weights"])
    optics = (tick["ring_r2_edges_m2"], tick["ring_power_prev_w"], tick["ring_power_mean_w"])
    cols = np.array([task.columns.index(c) for c in KERNEL_COLUMNS], dtype=np.int64)
    signals, cmd_rng = _pack_signals(bench, p, s, n_ticks)
    extras = _pack_corrections(p, solver, bench.air, dt, n_ticks)
    arrays = (kernel, optics, cam.kernel_args(), fits, (q_img, q_exp, q_arr), fresh_img, last_img, hist, cam.rng, signals,
              cmd_rng, extras)
    return Packed(params, state, cols, arrays)


def sync(bench: Any, packed: Packed, ticks: int, last_tick: dict[str, float] | None = None, steppable: bool = True) -> None:
    """The bench's clock, arm, solver clock, spot and shutter from the loop's state after
    ``ticks`` ticks (what :meth:`~lasertwin.bench.fast.bench.FastBench.snapshot` reads)."""
    s = packed.state[0]
    bench.solver.record_steps(float(s["solver_time_s"]), float(s["absorbed_j"]))
    bench.robot.set_motion_state(*(float(s[f"arm_{n}"]) for n in ("reference_m", "speed_m_per_s", "target_m", "measured_m",
                                                                   "steps", "saturations")))
    bench.continue_from(ticks, bool(s["laser_on"]), float(s["d_command_m"]), (float(s["spot_d_m"]), float(s["spot_w_m"])),
                        last_tick, steppable)


def _unpack_signals(bench: Any, packed: Packed) -> None:
    """The detector's lag and the command path's end state back into the bench's camera and path."""
    s = packed.state[0]
    _, reading, scene, _, _ = packed.arrays[9]
    lag = bench.camera.lag
    if lag is not None:
        lag.reading, lag.scene = reading.copy(), scene.copy()
    path = bench.command_path
    if path is not None:
        path.head, path.count = int(s["cmd_head"]), int(s["cmd_count"])


def unpack(bench: Any, task: SpotTask, controller: Any, packed: Packed, out: np.ndarray, ticks: int) -> None:
    """The end state of a run into the bench's parts and the controller (the series stay in
    ``out``); the bench then needs a reset to step on (its queue and interlock memory stayed in
    the loop)."""
    s = packed.state[0]
    last_tick = None
    if ticks > 0:
        row = {c: out[i, ticks - 1] for i, c in enumerate(task.columns)}
        last_tick = {"t_true_c": row["t_true_c"], "surface_max_c": s["last_surface_max_c"],
                     "delivered_peak_w_per_m2": row["i_delivered_w_per_m2"], "delivered_power_w": s["last_power_w"],
                     "laser_on": row["laser_on"]}
    sync(bench, packed, ticks, last_tick, steppable=False)
    _unpack_controller(s, controller)
    _unpack_signals(bench, packed)
    if s["il_event"] != 0:
        bench.interlock.trip(float(s["il_event_t"]), REASONS[int(s["il_event"]) - 1], float(s["il_event_value"]))
