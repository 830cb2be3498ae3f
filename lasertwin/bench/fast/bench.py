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
from .axisym import AxisymSolver
from .rings import AxisymGrid, RadialSampler, gaussian_peak_w_per_m2, normal_spot, ring_mean
from lasertwin.bench.config import BenchConfig
from lasertwin.bench.exchange import air_process, set_exchange
from lasertwin.bench.full import PICTURE_SIZE_PX, Snapshot
from lasertwin.common.blas import one_blas_thread
from lasertwin.bench.gate import gate_command, start_distance_m
from lasertwin.physics.bioheat import Grid
from lasertwin.physics.camera import WINDOW_MODES, ThermalCamera, hottest_pixel, peak_temperature
from lasertwin.exceptions import ParameterError
from lasertwin.physics.air import AirProcess
from lasertwin.physics.faults import FaultInjector
from lasertwin.physics.optics.focus import FocusMap
from .arm import KinematicArm
from lasertwin.physics.laser import LaserSource, PowerNoise
from lasertwin.physics.optics import footprint
from .camera import ReducedCamera
from lasertwin.physics.robot import CommandPath
from lasertwin.physics.safety import Interlock, hottest_pixel_c
from lasertwin.bench.signals import Command, FrameQueue, Observation, TickTruth

__all__ = ["FastBench"]




def _refuse_unrepresentable(config: BenchConfig) -> None:
    if config.moving_beam:
        raise ParameterError("moving_beam", True, "False for fidelity 'fast' (a scanning beam needs 'full')")
    centre = config.robot.layout.specimen_centre_m[:2]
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
    ``last_truth``, ``timings_s``, ``frame_period_s``, ``air`` (the air's fluctuation series,
    None when off).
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
        self._k = 0
        self.air: AirProcess | None = None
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
        self.air = air_process(cfg, self.frame_period_s)
        set_exchange(self.solver, cfg)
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
        rc = cfg.robot
        self.command_path = (CommandPath(rc.command_latency_s, rc.command_jitter_s, self.frame_period_s,
                                         np.random.default_rng([cfg.seed, 5])) if rc.command_delayed else None)
        self.laser_noise = PowerNoise(cfg.laser, self.frame_period_s, np.random.default_rng([cfg.seed, 3])) if cfg.laser.noisy else None
        self._k = 0
        self._laser_on = True
        self._queue = FrameQueue()
        self.last_truth: TickTruth | None = None
        self._snapshot_camera: ThermalCamera | None = None
        self._ready = True
        return self._observe()

    def _start_distance_m(self, first: Command) -> float:
        """Where the fibre waits for the laser [m] (:func:`lasertwin.bench.gate.start_distance_m`)."""
        return start_distance_m(self.config.robot.start_focus_distance_m, self.robot.focus_range_m, first.d_f_m)

    def _preposition(self, first: Command, tolerance_m: float = 1e-4, max_time_s: float = 10.0) -> float:
        robot = self.robot
        d0 = self._start_distance_m(first)
        robot.command_focus_distance(d0)
        dt = self.frame_period_s
        for _ in range(int(max_time_s / dt)):
            robot.step(dt)
            if abs(robot.focus_distance_m() - d0) < tolerance_m and abs(robot.focus_reference_m - d0) < 1e-12:
                break
        return d0

    def _spot_at(self, tip_distance_m: float) -> tuple[float, float]:
        """(axial distance from the waist [m], 1/e^2 spot radius [m]) of the normal beam."""
        return normal_spot(tip_distance_m, self.config.beam.focal_distance_m, self._w0, self._zr)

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

    def _read_peak(self, frame: Any) -> float:
        """T_peak [degC] of a fresh frame by the camera's ``peak_estimator``."""
        if self.config.camera.peak_estimator == "hottest":
            return hottest_pixel(frame)
        return peak_temperature(frame, self.aim_xy_m, self.camera)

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
        self._t_meas = self._read_peak(fresh) if is_fresh else math.nan
        self._t_watch = self._t_meas  # what the interlock reads (SafetyConfig.watch)
        if is_fresh and self.config.safety.watch == "hottest":
            self._t_watch = hottest_pixel_c(fresh)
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
        t_meas = self._t_watch if self._fresh else None
        self._laser_on, d_cmd = gate_command(t, d_cmd, self._laser_on, self._fresh, t_meas, 0.0, interlock, faults, robot,
                                             path=self.command_path)
        self._d_cmd = d_cmd
        if self.command_path is not None:
            self._deliver(t)
        robot.step(dt)
        c2 = time.perf_counter()
        self.timings_s["robot"] += c2 - c1
        tip_d = robot.focus_distance_m()
        d_end, w_end = self._spot_at(tip_d)
        self._tip_pos = self._tip_at(tip_d)
        scale = faults.power_scale(t + dt) if self._laser_on else 0.0
        if self.laser_noise is not None:  # the tube fluctuates whether the shutter is open or not
            scale *= self.laser_noise.step()
        if command.power_w is not None and self._laser_on:
            scale *= self.laser.slew(command.power_w, dt) / self.config.beam.power_w
        p_t = self._p_t * scale
        ring_mean(self._r2_edges, w_end, p_t, self._q_prev, self._q_mean)
        c3 = time.perf_counter()
        self.timings_s["optics"] += c3 - c2
        if self.air is None:
            self.solver.step_power(dt, self._q_mean)
        else:
            self.solver.step_power(dt, self._q_mean, self.air.value(k))
        self.timings_s["solver"] += time.perf_counter() - c3
        self.last_truth = TickTruth(
            time_s=t, t_true_c=self._t_true, surface_max_c=float(self._surface.max()),  # over the inner rings
            delivered_peak_w_per_m2=gaussian_peak_w_per_m2(p_t, w_end), delivered_power_w=p_t,
            d_f_command_m=d_cmd, d_f_actual_m=d_end, spot_radius_m=w_end, spot_centre_m=self._aim_ro,
            spot_offset_m=0.0, laser_on=self._laser_on, qpos=self._nan_q,
        )
        self._spot = (d_end, w_end)
        self._k = k + 1
        return self._observe()

    def _deliver(self, t: float) -> None:
        """Hand the arm the newest command that has come through the command path by ``t`` [s]."""
        d = self.command_path.deliver(t)
        if not math.isnan(d):
            self.robot.command_focus_distance(d)

    def release(self) -> None:
        """Nothing to release (no push on a kinematic arm)."""

    # -- what a loop that continues the bench reads and restores -------------------------------
    def tick_state(self) -> dict[str, Any]:
        """The bench between two ticks, by name, for a loop that runs its ticks elsewhere
        (:mod:`lasertwin.loop.compiled`): ``ready`` (reset and steppable) and ``ticks`` (done since
        reset); when ready also ``laser_on``, ``d_f_command_m`` (in force [m]), ``fresh`` and
        ``peak_c`` (this tick's observation), ``frame`` (the frame that arrived, or None),
        ``pending`` (frames queued), ``t_true_c`` and ``surface_max_c`` (this tick's truth
        [degC]), ``spot`` (axial distance from the waist, 1/e^2 radius [m]),
        ``transmitted_power_w`` (at full power), ``ring_r2_edges_m2``, ``ring_power_prev_w`` and
        ``ring_power_mean_w`` (the source's trapezoid: arrays the loop advances in place) and
        ``centre_weights`` (the true temperature's weights on the inner rings)."""
        if not self._ready:
            return {"ready": False, "ticks": self._k}
        return {
            "ready": True, "ticks": self._k, "laser_on": self._laser_on, "d_f_command_m": self._d_cmd,
            "fresh": self._fresh, "peak_c": self._t_meas, "frame": self._frame, "pending": self._queue.pending,
            "t_true_c": self._t_true, "surface_max_c": float(self._surface.max()), "spot": self._spot,
            "transmitted_power_w": self._p_t, "ring_r2_edges_m2": self._r2_edges, "ring_power_prev_w": self._q_prev,
            "ring_power_mean_w": self._q_mean, "centre_weights": self._centre,
        }

    def continue_from(self, ticks: int, laser_on: bool, d_f_command_m: float, spot: tuple[float, float],
                      last_tick: dict[str, float] | None = None, steppable: bool = True) -> None:
        """Take over a loop's state after ``ticks`` ticks since reset: the shutter, the d_f command
        in force [m], the spot (axial distance, radius [m]) and, as :attr:`last_truth`, the last
        tick's ``t_true_c``, ``surface_max_c``, ``delivered_peak_w_per_m2``, ``delivered_power_w``
        and ``laser_on`` (the arm and the solver are restored through their own methods).
        ``steppable`` False: the queue and the interlock's memory stayed with that loop, so
        stepping on needs a :meth:`reset`."""
        self._k = check.integer("ticks", ticks, 0)
        self._laser_on = bool(laser_on)
        self._d_cmd = float(d_f_command_m)
        self._spot = (float(spot[0]), float(spot[1]))
        self._tip_pos = self._tip_at(self.robot.focus_distance_m())
        if last_tick is not None:
            self.last_truth = TickTruth(
                time_s=(self._k - 1) * self.frame_period_s, t_true_c=float(last_tick["t_true_c"]),
                surface_max_c=float(last_tick["surface_max_c"]),
                delivered_peak_w_per_m2=float(last_tick["delivered_peak_w_per_m2"]),
                delivered_power_w=float(last_tick["delivered_power_w"]), d_f_command_m=self._d_cmd,
                d_f_actual_m=self._spot[0], spot_radius_m=self._spot[1], spot_centre_m=self._aim_ro, spot_offset_m=0.0,
                laser_on=bool(last_tick["laser_on"]), qpos=self._nan_q)
        self._ready = self._ready and steppable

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
                replace(c.config, detector_time_constant_s=0.0, roi_size_px=min(PICTURE_SIZE_PX, c.mode.height_px)), c.position_m, c.rotation,
                self.plane, g.x_centres_m, g.y_centres_m, np.random.default_rng([self.config.seed, 1]),
                emissivity_true=c.emissivity_true,
            )
        frame = self._snapshot_camera.expose(time_s, surface_c, spot_xy_m=self.aim_xy_m)
        if frame is not None:
            frame = replace(frame, image_c=frame.image_c.astype(np.float32))
        return frame
