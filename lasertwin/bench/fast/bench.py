"""The fast fidelity level: a reduced bench for the paper's set-up, with the full bench's API.

What it is
----------
:class:`FastBench` is :class:`lasertwin.bench.full.Bench` for a normal beam on the specimen's axis
where only d_f moves, with each part reduced to what that set-up needs:

* the arm: :class:`lasertwin.bench.fast.arm.KinematicArm` (d_f under the lab's speed and
  acceleration limits, the MuJoCo arm's servo lag; no joints);
* the heat: :class:`lasertwin.bench.fast.axisym.AxisymSolver` on the rings of
  :meth:`lasertwin.bench.fast.axisym.AxisymGrid.from_grid` of the bench's 3-D grid (same layers, finer
  rings), with the exact ring average of the Gaussian spot;
* the camera: :class:`lasertwin.bench.fast.camera.ReducedCamera` (the camera model unchanged, the
  fit stencil rendered; the same noise stream for the same seed);
* the beam: the spot of a normal beam at the measured d_f, w(d) and P (1 - R(0)) as
  :func:`lasertwin.physics.optics.footprint` gives them at normal incidence.

The loop (interlock, faults, latency queue, pre-positioning, the trapezoidal mean of the sources
at a tick's start and end) is the full bench's, in the same order, so a task and a controller
cannot tell the levels apart but by their numbers (``experiments/fast_vs_full.py``).

It refuses (ParameterError, naming the setting) what it cannot represent: a lateral aim or
command (the region task, scanning), a moving beam, a target off the specimen's axis, pushes on
the arm, different conditions on the block's four sides.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from typing import Any

import numpy as np

from lasertwin.common import validate as check
from lasertwin.loop.compiled import ticks as fast_loop
from .axisym import AxisymGrid, AxisymSolver, RadialSampler
from lasertwin.bench.config import BenchConfig
from lasertwin.bench.full import PICTURE_SIZE_PX, Snapshot, gate_command, one_blas_thread
from lasertwin.physics.bioheat import Grid
from lasertwin.physics.camera import LAPLACIAN_RADIUS_M, PEAK_RADIUS_M, WINDOW_MODES, ThermalCamera, peak_temperature
from lasertwin.control.builtin import AdaptiveController, FixedIntensityController, PIController
from lasertwin.exceptions import ParameterError, UnreachableError
from lasertwin.physics.faults import FaultInjector
from lasertwin.physics.optics.focus import FocusMap
from .arm import KinematicArm
from lasertwin.physics.laser import LaserSource
from lasertwin.physics.layout import SPECIMEN_CENTRE_M
from lasertwin.physics.optics import footprint
from .camera import ReducedCamera
from lasertwin.physics.safety import Interlock
from lasertwin.bench.signals import Command, FrameQueue, Observation, TickTruth
from lasertwin.tasks.spot import SpotTask

__all__ = ["FastBench"]

#: The controllers whose law lasertwin.loop.compiled.ticks compiles (their exact types: a subclass may change it).
_COMPILED_CONTROLLERS = (AdaptiveController, PIController, FixedIntensityController)



def _refuse_unrepresentable(config: BenchConfig) -> None:
    if config.moving_beam:
        raise ParameterError("moving_beam", True, "False for fidelity 'fast' (a scanning beam needs 'full')")
    centre = SPECIMEN_CENTRE_M[:2]
    if tuple(config.robot.target_xy.tolist()) != tuple(centre):
        raise ParameterError("robot.target_xy_m", config.robot.target_xy_m,
                             f"None or the specimen's centre {list(centre)} for fidelity 'fast' (the beam on the axis)")
    if config.aim_xy_m is not None and tuple(config.aim_xy_m) != (0.0, 0.0):
        raise ParameterError("aim_xy_m", config.aim_xy_m, "None for fidelity 'fast' (the region task needs 'full')")
    f = config.faults
    if f.push_s > 0.0 and math.isfinite(f.push_start_s) and any(v != 0.0 for v in f.push_force_n):
        raise ParameterError("faults.push_force_n", f.push_force_n, "(0, 0, 0) for fidelity 'fast' (a push needs the MuJoCo arm)")


class FastBench:
    """The reduced bench (module docstring); the public API of :class:`lasertwin.bench.full.Bench`.

    Args:
        config: the physics (``config.fidelity`` must be "fast").
        robot: ignored (the full bench's MuJoCo arm is not used); accepted for the same call.

    Attributes (after :meth:`reset`): ``robot`` (a KinematicArm), ``solver`` (an AxisymSolver),
    ``camera`` (a ReducedCamera), ``interlock``, ``faults``, ``focus``, ``plane``, ``aim_xy_m``,
    ``last_truth``, ``timings_s``, ``frame_period_s``.
    """

    def __init__(self, config: BenchConfig, robot: Any = None) -> None:
        if not isinstance(config, BenchConfig):
            raise ParameterError("config", config, "a lasertwin.bench.config.BenchConfig")
        if config.fidelity != "fast":
            raise ParameterError("fidelity", config.fidelity, "'fast' for FastBench (Bench is the 'full' one)")
        _refuse_unrepresentable(config)
        self.config = config
        self.robot = KinematicArm(config.robot)
        self.plane = self.robot.tissue_plane
        self.focus = FocusMap(config.beam, self.robot.focus_range_m)
        target = np.append(config.robot.target_xy, self.plane.origin_m[2])
        self.aim_xy_m = self.plane.to_specimen(target)[:2]
        self._aim_ro = self.aim_xy_m.copy()  # read-only copies handed out with every TickTruth
        self._aim_ro.flags.writeable = False
        self._nan_q = np.full(7, np.nan)  # the kinematic arm has no joints
        self._nan_q.flags.writeable = False
        self._tip_xy = tuple(config.robot.target_xy.tolist())
        self._plane_z = float(self.plane.origin_m[2])
        self.grid3d = Grid.default() if config.grid is None else config.grid
        self.rings = AxisymGrid.from_grid(self.grid3d)
        self.frame_period_s = 1.0 / WINDOW_MODES[config.camera.window].frame_rate_hz
        beam = config.beam
        self._w0, self._zr = beam.waist_m, beam.rayleigh_range_m
        r2 = self.rings.r_edges_m**2
        self._r2_edges = r2
        centre = RadialSampler(self.rings, [0.0])
        self._centre = np.ascontiguousarray(centre.matrix[0, :centre.columns])
        self._ready = False
        self._x_sampler: np.ndarray | None = None
        self._map_sampler: np.ndarray | None = None

    # -- episode -------------------------------------------------------------------------------
    def reset(self, first: Command) -> Observation:
        """As :meth:`lasertwin.bench.full.Bench.reset`: fresh block, camera, interlock and faults from
        the seed; the fibre pre-positioned to ``first.d_f_m`` with the laser off; the
        observation at t = 0."""
        if not isinstance(first, Command):
            raise ParameterError("first", first, "a lasertwin.bench.signals.Command")
        if first.tip_xy_m is not None:
            raise ParameterError("first.tip_xy_m", first.tip_xy_m, "None for fidelity 'fast' (no lateral motion)")
        cfg = self.config
        self.robot.reset()
        self.solver = AxisymSolver(cfg.specimen, self.rings, cfg.boundary)
        g = self.grid3d
        cam_pos, cam_rot = self.robot.camera_pose()
        self.camera = ReducedCamera(
            cfg.camera, cam_pos, cam_rot, self.plane, g.x_centres_m, g.y_centres_m, np.random.default_rng(cfg.seed),
            emissivity_true=cfg.specimen.emissivity, rings=self.rings, axis_xy_m=self.aim_xy_m, spot_xy_m=self.aim_xy_m,
        )
        # each step reads out only the inner rings the camera and the centre probe need
        self.solver.read_rings = max(self.camera.rings_read, self._centre.size)
        self.faults = FaultInjector(cfg.faults, np.random.default_rng([cfg.seed, 2]))
        self.interlock = Interlock(cfg.safety, check_stale=cfg.camera.netd_k > 0.0)
        self.timings_s = dict.fromkeys(("camera", "robot", "optics", "solver"), 0.0)
        self._d_cmd = self._preposition(first)
        pos, rot = self.robot.fibre_tip_pose()
        self._tip_pos = pos
        fp = footprint(cfg.beam, pos, rot, self.plane)  # at normal incidence: P (1 - R(0)), w(d)
        self._p_t = fp.transmitted_power_w
        self._spot = self._spot_at(self.robot.focus_distance_m())
        self._q_prev = self._ring_power(self._spot[1], self._p_t)
        self._q_mean = np.zeros_like(self._q_prev)
        self.laser = LaserSource(cfg.laser, cfg.beam.power_w)
        self._k = 0
        self._laser_on = True
        self._queue = FrameQueue()
        self.last_truth: TickTruth | None = None
        self._snapshot_camera: ThermalCamera | None = None
        self._ready = True
        return self._observe()

    def _preposition(self, first: Command, tolerance_m: float = 1e-4, max_time_s: float = 10.0) -> float:
        d0 = first.d_f_m
        robot = self.robot
        robot.command_focus_distance(d0)
        dt = self.frame_period_s
        for _ in range(int(max_time_s / dt)):
            robot.step(dt)
            if abs(robot.focus_distance_m() - d0) < tolerance_m and abs(robot.focus_reference_m - d0) < 1e-12:
                break
        return d0

    def _spot_at(self, tip_distance_m: float) -> tuple[float, float]:
        """(axial distance from the waist [m], 1/e^2 spot radius [m]) of the normal beam."""
        d = tip_distance_m - self.config.beam.focal_distance_m
        ratio = d / self._zr
        return d, self._w0 * math.sqrt(1.0 + ratio * ratio)  # x * x: CPython's x ** 2 (libm pow) can differ by an ulp

    def _tip_at(self, tip_distance_m: float) -> np.ndarray:
        """The tip's world position [m] (read-only) over the target at ``tip_distance_m``."""
        pos = np.array([self._tip_xy[0], self._tip_xy[1], self._plane_z + tip_distance_m])
        pos.flags.writeable = False
        return pos

    def _ring_power(self, radius_m: float, power_w: float) -> np.ndarray:
        e = np.exp(self._r2_edges * (-2.0 / (radius_m * radius_m)))
        return (e[:-1] - e[1:]) * power_w

    @property
    def time_s(self) -> float:
        return self._k * self.frame_period_s

    @property
    def laser_on(self) -> bool:
        return self._laser_on

    def surface_temperature_c(self) -> np.ndarray:
        """The true surface now on the 3-D grid's cell centres, (nx, ny) [degC] (from the rings;
        for metrics and pictures, never for control)."""
        if self._map_sampler is None:
            xx, yy = np.meshgrid(self.grid3d.x_centres_m - self.aim_xy_m[0], self.grid3d.y_centres_m - self.aim_xy_m[1],
                                 indexing="ij")
            self._map_sampler = RadialSampler(self.rings, np.hypot(xx, yy).ravel()).matrix
        return (self._map_sampler @ self.solver.surface_temperature_c()).reshape(self.grid3d.shape[:2])

    def _observe(self) -> Observation:
        c0 = time.perf_counter()
        t = self._k * self.frame_period_s
        faults = self.faults
        faults.step_properties(self.solver, t)
        surface = self.solver.inner_surface_c()
        self._surface = surface
        frame = faults.frame(self.camera.expose(t, surface), t)
        self._queue.push(frame)
        fresh = self._queue.arrived(t)
        self._frame = fresh
        self._t_true = float(self._centre @ surface[:self._centre.size])
        is_fresh = self.interlock.is_fresh(fresh)
        self._fresh = is_fresh
        self._t_meas = peak_temperature(fresh, self.aim_xy_m, self.camera) if is_fresh else math.nan
        self.timings_s["camera"] += time.perf_counter() - c0
        return Observation(t, fresh, is_fresh, self._t_meas, self._tip_pos, self._spot[0], self._laser_on)

    def step(self, command: Command) -> Observation:
        """Run one tick under ``command``; returns the next tick's observation.

        Raises:
            ParameterError: not a Command, a lateral command, or the bench was not reset; the
                state is then unchanged.
        """
        with one_blas_thread():
            return self._step(command)

    def _step(self, command: Command) -> Observation:
        if type(command) is not Command:
            raise ParameterError("command", command, "a lasertwin.bench.signals.Command")
        if command.tip_xy_m is not None:
            raise ParameterError("command.tip_xy_m", command.tip_xy_m, "None for fidelity 'fast' (no lateral motion)")
        if not self._ready:
            raise ParameterError("bench", "not reset", "FastBench.reset(first_command) before step")
        c1 = time.perf_counter()
        k = self._k
        dt = self.frame_period_s
        t = k * dt
        robot = self.robot
        faults = self.faults
        interlock = self.interlock
        d_cmd = command.d_f_m if self._laser_on else self._d_cmd
        t_meas = self._t_meas if self._fresh else None
        self._laser_on, d_cmd = gate_command(t, d_cmd, self._laser_on, self._fresh, t_meas, 0.0, interlock, faults, robot)
        self._d_cmd = d_cmd
        robot.step(dt)
        c2 = time.perf_counter()
        self.timings_s["robot"] += c2 - c1
        tip_d = robot.focus_distance_m()
        d_end, w_end = self._spot_at(tip_d)
        self._tip_pos = self._tip_at(tip_d)
        scale = faults.power_scale(t + dt) if self._laser_on else 0.0
        if command.power_w is not None and self._laser_on:
            scale *= self.laser.slew(command.power_w, dt) / self.config.beam.power_w
        p_t = self._p_t * scale
        fast_loop.ring_mean(self._r2_edges, w_end, p_t, self._q_prev, self._q_mean)
        c3 = time.perf_counter()
        self.timings_s["optics"] += c3 - c2
        self.solver.step_power(dt, self._q_mean)
        self.timings_s["solver"] += time.perf_counter() - c3
        self.last_truth = TickTruth(
            time_s=t, t_true_c=self._t_true, surface_max_c=float(self._surface.max()),  # over the inner rings
            delivered_peak_w_per_m2=2.0 * p_t / (math.pi * w_end * w_end), delivered_power_w=p_t,
            d_f_command_m=d_cmd, d_f_actual_m=d_end, spot_radius_m=w_end, spot_centre_m=self._aim_ro,
            spot_offset_m=0.0, laser_on=self._laser_on, qpos=self._nan_q,
        )
        self._spot = (d_end, w_end)
        self._k = k + 1
        return self._observe()

    def release(self) -> None:
        """Nothing to release (no push on a kinematic arm)."""

    # -- the compiled loop ---------------------------------------------------------------------
    def compiled_support(self, task: Any, controller: Any) -> str | None:
        """None if :meth:`run_compiled` can run ``task`` under ``controller`` from here, else why
        not (then :func:`lasertwin.loop.runner.run` steps the Python loop, which runs everything)."""
        if not self._ready or self._k != 0:
            return "the bench is not freshly reset"
        if type(task) is not SpotTask:
            return f"the task is a {type(task).__name__}, not the spot task"
        if type(controller) not in _COMPILED_CONTROLLERS:
            return f"the controller is a {type(controller).__name__} (a plug-in; built-ins: adaptive, pi, fixed)"
        if replace(self.config.faults, power_drift_per_s=0.0).active:
            return "faults other than power drift are injected"
        if self.camera.kernel_args() is None:
            return "the camera has no blur (its numpy path)"
        if self.frame_period_s != self.robot.config.ik_period_s or not self.robot.ticks_whole:
            return "the camera's frame period is not the arm's IK period"
        if self.interlock.tripped:
            return "the interlock has tripped"
        lat = self.camera.config.latency_s
        if any(f.arrival_time_s != f.exposure_time_s + lat for f in self._queue.pending):
            return "a queued frame is late"
        return None

    def run_compiled(self, task: SpotTask, controller: Any, n_ticks: int, progress: Any = None, every: int = 0,
                     at_tick: Any = None) -> tuple[dict[str, np.ndarray], str]:
        """Run ``n_ticks`` ticks of ``task`` under ``controller`` in :func:`lasertwin.loop.compiled.ticks.run_ticks`
        (the numbers of the Python loop, bit for bit): returns (series, "ok" or "runaway"; a
        runaway's series end at its tick).  Afterwards the bench, the arm, the solver, the
        interlock and the controller hold the end state (snapshot() and energy work); stepping
        on needs a :meth:`reset`.

        Args:
            progress: called with the fraction done after every 100th tick, as by the runner.
            every, at_tick: ``at_tick(k, series)`` before each tick k that is a multiple of
                ``every`` (> 0), with the bench at tick k's start (for :meth:`snapshot`) and the
                series filled up to row k (the runner's snapshots and live series).

        Raises:
            ParameterError: :meth:`compiled_support` says no (the state is then unchanged), or a
                non-finite scene reached the camera.
            UnreachableError: an unreachable d_f command under ``on_unreachable="raise"``.
        """
        why = self.compiled_support(task, controller)
        if why is not None:
            raise ParameterError("compiled", True, f"a run the compiled loop can represent ({why})")
        n = check.integer("n_ticks", n_ticks, 1)
        every = check.integer("every", every, 0, "an integer >= 0 (0: no calls)")
        with one_blas_thread():
            return self._run_compiled(task, controller, n, progress, every, at_tick)

    def _run_compiled(self, task: SpotTask, controller: Any, n: int, progress: Any, every: int,
                      at_tick: Any) -> tuple[dict[str, np.ndarray], str]:
        c0 = time.perf_counter()
        args, state = self._kernel_args(task, controller)
        p, s, cs = state
        kind = fast_loop.CONTROLLER_KINDS[controller.compiled_law()[0]]
        cols = np.array([task.columns.index(c) for c in fast_loop.KERNEL_COLUMNS], dtype=np.int64)
        out = np.full((len(task.columns), n), np.nan)
        full = {c: out[i] for i, c in enumerate(task.columns)}
        k, stop = 0, 0
        while k < n and stop == 0:
            if every and at_tick is not None and k % every == 0:
                self._sync(s, k)
                at_tick(k, full)
            k1 = min(n, (k // 100 + 1) * 100, (k // every + 1) * every if every else n)
            stop, k_end = fast_loop.run_ticks(k, k1, p, s, cols, out, *args[:8], kind, args[8], cs, self.camera.rng)
            if progress is not None:
                for j in range(-(-k // 100) * 100, (k_end + 1 if stop else k1), 100):
                    progress(j * self.frame_period_s / task.duration_s)
            k = k_end if stop == 0 else k_end + 1
        self._unpack(task, controller, s, cs, out, k)
        self.timings_s["compiled"] = time.perf_counter() - c0
        if stop == 2:
            raise ParameterError("surface_c", "array with non-finite values in view", "finite values [degC]")
        if stop == 3:
            lo, hi = self.robot.focus_range_m
            raise UnreachableError(f"d_f={s[fast_loop.S.D_CMD]:g} m is outside the reachable range [{lo:g}, {hi:g}] m")
        series = {c: out[i, :k] for i, c in enumerate(task.columns)}
        return series, "runaway" if stop == 1 else "ok"

    def _kernel_args(self, task: SpotTask, controller: Any) -> tuple[tuple, tuple]:
        P, S = fast_loop.P, fast_loop.S
        cfg, cam, arm, solver = self.config, self.camera, self.robot, self.solver
        dt = self.frame_period_s
        p = np.zeros(P.SIZE)
        p[P.DT], p[P.FOCAL], p[P.W0], p[P.ZR] = dt, cfg.beam.focal_distance_m, self._w0, self._zr
        p[P.P_T0], p[P.DRIFT] = self._p_t, cfg.faults.power_drift_per_s
        p[P.T_REF], p[P.ABS_FRAC] = solver.reference_temperature_c, solver.absorbed_fraction
        p[P.ARM_PERIOD:P.ARM_RAISE + 1] = arm.kernel_params()
        cc, sc = cam.config, cfg.safety
        p[P.DROP_P], p[P.LATENCY], p[P.NETD], p[P.ROI] = cc.drop_probability, cc.latency_s, cc.netd_k, cc.roi_size_px
        p[P.IL_ENABLED], p[P.IL_MAX_T], p[P.IL_TIMEOUT] = float(sc.enabled), sc.max_temperature_c, sc.frame_timeout_s
        p[P.IL_HORIZON], p[P.IL_STALE] = sc.prediction_horizon_s, float(self.interlock.check_stale)
        p[P.I_LOW], p[P.I_HIGH] = self.focus.limits.low_w_per_m2, self.focus.limits.high_w_per_m2
        p[P.I_MAX] = self.focus.beam.focus_peak_intensity_w_per_m2
        p[P.INITIAL_C], p[P.TARGET_C], p[P.RAMP_S] = task.initial_c, task.profile.target_c, task.profile.ramp_s
        p[P.LIMIT_C] = cfg.validity_limit_c
        s = np.zeros(S.SIZE)
        s[S.LASER], s[S.D_CMD], s[S.D_TASK], s[S.REQUEST] = float(self._laser_on), self._d_cmd, task.command_m, task.request_w_per_m2
        s[S.FRESH], s[S.T_MEAS], s[S.T_TRUE], s[S.SURF_MAX] = float(self._fresh), self._t_meas, self._t_true, self._surface.max()
        s[S.ARM_X:S.ARM_SAT + 1] = arm.kernel_state()
        last_fresh, history, last_image = self.interlock.kernel_state()
        hist = np.zeros((4, 2))
        hist[:len(history)] = history
        s[S.IL_LAST_FRESH], s[S.IL_HIST_N], s[S.IL_HAVE_IMAGE] = last_fresh, len(history), float(last_image is not None)
        s[S.ABSORBED_J], s[S.SOLVER_T] = solver.absorbed_j, solver.time_s
        s[S.SPOT_D], s[S.SPOT_W] = self._spot
        shape = cam.crop_shape
        last_img = np.zeros(shape) if last_image is None else np.array(last_image, dtype=float)
        fresh_img = np.zeros(shape)
        if self._fresh:
            fresh_img[:] = self._frame.image_c
            s[S.T_EXP] = self._frame.exposure_time_s
        pending = self._queue.pending
        cap = int(math.ceil(cc.latency_s / dt)) + 2 + len(pending)
        q_img, q_exp = np.zeros((cap, *shape)), np.zeros(cap)
        for i, f in enumerate(pending):
            q_img[i], q_exp[i] = f.image_c, f.exposure_time_s
        s[S.QUEUE_FIRST], s[S.QUEUE_N] = 0.0, float(len(pending))
        flat_t, w_t, _ = cam.fit_stencil(PEAK_RADIUS_M)
        flat_l, _, w_l = cam.fit_stencil(LAPLACIAN_RADIUS_M)
        fits = (np.ascontiguousarray(flat_t, dtype=np.int64), np.ascontiguousarray(w_t), np.ascontiguousarray(flat_l, dtype=np.int64),
                np.ascontiguousarray(w_l), np.empty(flat_t.size), np.empty(flat_l.size))
        kernel = (*solver.kernel_arrays(dt), self._centre)
        _, cp, cs = controller.compiled_law()
        args = (kernel, (self._r2_edges, self._q_prev, self._q_mean), cam.kernel_args(), fits, (q_img, q_exp), fresh_img,
                last_img, hist, cp)
        return args, (p, s, cs)

    def _sync(self, s: np.ndarray, ticks: int) -> None:
        """The bench's clock, arm, solver clock, spot and shutter from a compiled run's state
        ``s`` after ``ticks`` ticks (what :meth:`snapshot` reads)."""
        S = fast_loop.S
        self.solver.record_steps(s[S.SOLVER_T], s[S.ABSORBED_J])
        self.robot.set_kernel_state(s[S.ARM_X:S.ARM_SAT + 1])
        self._k = ticks
        self._laser_on = bool(s[S.LASER])
        self._d_cmd = float(s[S.D_CMD])
        self._spot = (float(s[S.SPOT_D]), float(s[S.SPOT_W]))
        self._tip_pos = self._tip_at(self.robot.focus_distance_m())

    def _unpack(self, task: SpotTask, controller: Any, s: np.ndarray, cs: np.ndarray, out: np.ndarray,
                ticks: int) -> None:
        """The end state of a compiled run into the bench's parts (the series stay in ``out``)."""
        S = fast_loop.S
        self._sync(s, ticks)
        controller.set_compiled_state(cs)
        if s[S.IL_EVENT] != 0.0:
            self.interlock.trip(float(s[S.IL_EVENT_T]), fast_loop.TRIP_REASONS[int(s[S.IL_EVENT])], float(s[S.IL_EVENT_VALUE]))
        if ticks > 0:
            cols = {c: out[i, ticks - 1] for i, c in enumerate(task.columns)}
            self.last_truth = TickTruth(
                time_s=(ticks - 1) * self.frame_period_s, t_true_c=float(cols["t_true_c"]),
                surface_max_c=float(s[S.LAST_SURF_MAX]), delivered_peak_w_per_m2=float(cols["i_delivered_w_per_m2"]),
                delivered_power_w=float(s[S.LAST_P_T]),
                d_f_command_m=self._d_cmd, d_f_actual_m=self._spot[0], spot_radius_m=self._spot[1],
                spot_centre_m=self._aim_ro, spot_offset_m=0.0, laser_on=bool(cols["laser_on"]), qpos=self._nan_q)
        self._ready = False  # the queue and the interlock's memory stayed in the kernel: reset to step on

    @property
    def energy(self) -> Any:
        """The solver's ledger since reset (faces top, bottom, side)."""
        return self.solver.energy

    def snapshot(self, with_frame: bool = True) -> Snapshot:
        """The state now, for pictures: the true surface on the 3-D grid's centres and the depth
        section through the axis (from the rings), NaN joints, the footprint and (``with_frame``)
        a camera frame from :meth:`picture_frame`."""
        with one_blas_thread():
            return self._snapshot(with_frame)

    def _snapshot(self, with_frame: bool) -> Snapshot:
        if self._x_sampler is None:
            self._x_sampler = RadialSampler(self.rings, np.abs(self.grid3d.x_centres_m - self.aim_xy_m[0])).matrix
        pos, rot = self.robot.fibre_tip_pose()
        surface = self.surface_temperature_c()
        return Snapshot(
            time_s=self.time_s, surface_c=surface, section_c=self._x_sampler @ self.solver.temperature_c(),
            frame=self.picture_frame(self.time_s, surface) if with_frame else None, qpos=np.full(7, np.nan),
            tip_position_m=pos, tip_rotation=rot, spot_centre_m=self.aim_xy_m.copy(), spot_radius_m=self._spot[1],
        )

    def picture_frame(self, time_s: float, surface_c: np.ndarray) -> Any:
        """As :meth:`lasertwin.bench.full.Bench.picture_frame`: a :data:`lasertwin.bench.full.PICTURE_SIZE_PX`
        square frame of ``surface_c`` ((nx, ny) on the 3-D grid's centres, as :meth:`snapshot`
        gives it) from a full camera with its own noise stream (``[seed, 1]``), float32."""
        if self._snapshot_camera is None:
            g = self.grid3d
            c = self.camera
            self._snapshot_camera = ThermalCamera(
                replace(c.config, roi_size_px=min(PICTURE_SIZE_PX, c.mode.height_px)), c.position_m, c.rotation,
                self.plane, g.x_centres_m, g.y_centres_m, np.random.default_rng([self.config.seed, 1]),
                emissivity_true=c.emissivity_true,
            )
        frame = self._snapshot_camera.expose(time_s, surface_c, spot_xy_m=self.aim_xy_m)
        if frame is not None:
            frame = replace(frame, image_c=frame.image_c.astype(np.float32))
        return frame
