"""The bench: the physics of the twin, stepped one camera frame at a time.

A :class:`Bench` owns everything that is physics or hardware — the MuJoCo Panda, the Gaussian
beam, the bioheat solver, the thermal camera with its latency queue, the interlock and the fault
injector — and nothing that is a goal.  It is the dm_control ``Physics`` of this twin: tasks
(:mod:`lasertwin.tasks.spot`) and controllers decide what to do; :func:`lasertwin.loop.runner.run` steps a
bench under a task and a controller; the study, sweeps, Gymnasium environments and the CLI are
front-ends on top.

Timing (one tick = one camera frame period, 10 ms at the paper's 100 fps):

1. at the tick's start the camera exposes the surface as it is (the frame may be dropped) and the
   frame joins a queue; it reaches the controller ``latency_s`` later, at the first tick at or
   after its arrival (time is resolved to one frame period).  :meth:`Bench.reset` and
   :meth:`Bench.step` return that tick's :class:`lasertwin.bench.signals.Observation`;
2. :meth:`Bench.step` takes the controller's :class:`lasertwin.bench.signals.Command`: the interlock
   checks the tick's reading first (a trip closes the shutter and retracts the fibre, latched);
   then the robot runs at 1 kHz for one tick, the beam footprint is computed from the *measured*
   MuJoCo fibre-tip pose at the tick's end, and the solver advances one tick with the
   trapezoidal mean of the footprints at the tick's start and end (or, for a moving beam,
   :meth:`lasertwin.physics.bioheat.BioheatSolver.step_moving` between them).

The signal path's optional mechanisms (each off by default; ``lasertwin.bench.mechanisms``): the
camera's pixels lag the surface (``camera.detector_time_constant_s``); an accepted d_f command goes
through the robot's command path (``robot.command_latency_s``, ``robot.command_jitter_s``; stream
``[seed, 5]``) and reaches the arm at the first tick at or after its arrival, while the
interlock's retract goes at once; the laser's output fluctuates (``laser.power_noise_fraction``,
``laser.power_wander_fraction``; stream ``[seed, 3]``), one step a tick, shutter open or not.

Pre-positioning: :meth:`Bench.reset` moves the fibre, laser off, to the first command's d_f, or to the
robot's ``start_focus_distance_m`` when set (as an
operator positions the fibre before firing), so that t = 0 is the moment the shutter opens.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from lasertwin.common.blas import one_blas_thread
from lasertwin.physics.bioheat import BioheatSolver
from lasertwin.physics.camera import SurfaceProbe, ThermalCamera, hottest_pixel, peak_temperature
from lasertwin.exceptions import ParameterError
from lasertwin.physics.faults import FaultInjector
from lasertwin.physics.optics.focus import FocusMap
from lasertwin.physics.laser import LaserSource, PowerNoise
from lasertwin.physics.optics import CellEdges, PoseFootprints
from lasertwin.physics.robot import CommandPath, PandaTwin
from lasertwin.physics.safety import Interlock, hottest_pixel_c
from .config import BenchConfig
from .exchange import air_process, set_exchange
from .gate import gate_command, start_distance_m
from .scanhead import ScanHead
from .signals import Command, FrameQueue, Observation, TickTruth

__all__ = ["PICTURE_SIZE_PX", "Bench", "Snapshot", "gate_command"]

#: [px] Side of the camera pictures' square around the aim point (~24 mm: a 10 mm disc and its margins fit).
PICTURE_SIZE_PX = 96


@dataclass(frozen=True)
class Snapshot:
    """The state of the twin at one instant, for pictures and recordings (not for control).

    Attributes:
        time_s: simulation time in [s].
        surface_c: solver surface temperature (nx, ny) in [degC] on grid x/y centres.
        section_c: depth cross-section (nx, nz) in [degC] through the aim point.
        frame: full thermal-camera frame (noise and all, as the camera would give it), or None.
        qpos: the Panda's joint positions (7,) in [rad] (fingers excluded).
        tip_position_m, tip_rotation: measured fibre-tip pose in the world frame.
        spot_centre_m: spot centre (x, y) in the specimen frame, in [m].
        spot_radius_m: 1/e^2 spot radius in [m].
    """

    time_s: float
    surface_c: np.ndarray
    section_c: np.ndarray
    frame: Any
    qpos: np.ndarray
    tip_position_m: np.ndarray
    tip_rotation: np.ndarray
    spot_centre_m: np.ndarray
    spot_radius_m: float


class Bench:
    """The full-fidelity bench (module docstring for the timing).

    Args:
        config: the physics.
        robot: a :class:`lasertwin.physics.robot.PandaTwin` built for ``config.robot`` to reuse (building
            the MuJoCo and Pinocchio models costs more than a reset); None builds one.

    Attributes (after :meth:`reset`): ``robot``, ``solver``, ``camera``, ``interlock``,
    ``faults``, ``focus`` (:class:`lasertwin.physics.optics.focus.FocusMap`), ``plane``, ``aim_xy_m``,
    ``last_truth`` (the :class:`lasertwin.bench.signals.TickTruth` of the last step), ``timings_s``.
    """

    def __init__(self, config: BenchConfig, robot: PandaTwin | None = None) -> None:
        if not isinstance(config, BenchConfig):
            raise ParameterError("config", config, "a lasertwin.bench.config.BenchConfig")
        if config.fidelity != "full":
            raise ParameterError("fidelity", config.fidelity, "'full' for Bench (lasertwin.bench.fidelity.make_bench builds the 'fast' one)")
        if robot is not None and robot.config != config.robot:
            raise ParameterError("robot", "a PandaTwin of another RobotConfig", "a PandaTwin built for config.robot")
        self.config = config
        self.robot = robot if robot is not None else PandaTwin(config.robot)
        self.plane = self.robot.tissue_plane
        self.focus = FocusMap(config.beam, self.robot.focus_range_m)
        if config.aim_xy_m is None:
            target = np.append(self.robot.config.target_xy, self.plane.origin_m[2])
            self.aim_xy_m = self.plane.to_specimen(target)[:2]
        else:
            self.aim_xy_m = np.array(config.aim_xy_m, dtype=float)
        self._hand = self.robot.model.body("panda_hand").id
        from lasertwin.physics.camera import WINDOW_MODES

        #: one tick [s]: the camera's frame period
        self.frame_period_s = 1.0 / WINDOW_MODES[config.camera.window].frame_rate_hz
        self._ready = False
        self.scanhead: ScanHead | None = None  # the galvanometer scanner after reset (BenchConfig.scanner)
        self.air = None  # the air's fluctuation series (physics.air.AirProcess) after reset, None when off

    # -- episode -------------------------------------------------------------------------------
    def reset(self, first: Command) -> Observation:
        """A new trial: fresh specimen block at its initial temperature, camera, interlock and
        faults from the config's seed; the fibre pre-positioned to ``first.d_f_m`` (and over
        ``first.tip_xy_m``) with the laser off.  Returns the observation at t = 0."""
        if not isinstance(first, Command):
            raise ParameterError("first", first, "a lasertwin.bench.signals.Command")
        cfg = self.config
        self.robot.reset()
        self.solver = BioheatSolver(cfg.specimen, cfg.grid, cfg.boundary, cfg.solver_precision)
        self.air = air_process(cfg, self.frame_period_s)
        set_exchange(self.solver, cfg)
        g = self.solver.grid
        cam_pos, cam_rot = self.robot.camera_pose()
        self._edges = CellEdges(g.x_edges_m, g.y_edges_m)
        self.scanhead = None if cfg.scanner is None else ScanHead(
            cfg.scanner, cfg.beam, self.plane, self._edges, self.frame_period_s, cfg.camera.detector_time_constant_s)
        camera = cfg.camera if cfg.scanner is None else replace(cfg.camera, detector_time_constant_s=0.0)
        self.camera = ThermalCamera(  # with a scanner the scan head lags the pixels at its sub-steps
            camera, cam_pos, cam_rot, self.plane, g.x_centres_m, g.y_centres_m, np.random.default_rng(cfg.seed),
            emissivity_true=cfg.specimen.emissivity,
        )
        self._snapshot_camera: ThermalCamera | None = None
        self.faults = FaultInjector(cfg.faults, np.random.default_rng([cfg.seed, 2]))
        self.interlock = Interlock(cfg.safety, check_stale=cfg.camera.netd_k > 0.0)
        self._probe = SurfaceProbe(g.x_centres_m, g.y_centres_m)
        self.timings_s = dict.fromkeys(("camera", "robot", "optics", "solver"), 0.0)
        self._d_cmd = self._preposition(first)
        self._target_xy = self.aim_xy_m if first.tip_xy_m is None else np.array(first.tip_xy_m)
        self._tip_pos, rot = self.robot.fibre_tip_pose()
        self._footprints = PoseFootprints(cfg.beam, self.plane)
        self._fp = self._footprints(self._tip_pos, rot)
        self._prev_scale = 1.0
        self._q_prev = self._fp.cell_average_on(self._edges, separable=True)
        self.laser = LaserSource(cfg.laser, cfg.beam.power_w)
        rc = cfg.robot
        self.command_path = (CommandPath(rc.command_latency_s, rc.command_jitter_s, self.frame_period_s,
                                         np.random.default_rng([cfg.seed, 5])) if rc.command_delayed else None)
        self.laser_noise = PowerNoise(cfg.laser, self.frame_period_s, np.random.default_rng([cfg.seed, 3])) if cfg.laser.noisy else None
        self._k = 0
        self._pushed = True  # the first tick clears any force left on the hand
        self._laser_on = True
        self._queue = FrameQueue()
        self.last_truth: TickTruth | None = None
        self._ready = True
        return self._observe()

    def _start_distance_m(self, first: Command) -> float:
        """Where the fibre waits for the laser [m] (:func:`lasertwin.bench.gate.start_distance_m`)."""
        return start_distance_m(self.config.robot.start_focus_distance_m, self.robot.focus_range_m, first.d_f_m)

    def _preposition(self, first: Command, tolerance_m: float = 1e-4, max_time_s: float = 10.0) -> float:
        """Move the fibre, laser off, to ``first`` or the robot's start pose (d_f within ``tolerance_m`` and the reference
        at rest there; laterally within 20 um of the target), at most ``max_time_s``."""
        robot = self.robot
        d0 = self._start_distance_m(first)
        target = None
        if first.tip_xy_m is not None:
            target = self._world_xy(first.tip_xy_m)
            robot.command_tip_xy(target)
        robot.command_focus_distance(d0)
        dt = self.config.robot.ik_period_s if target is not None else self.frame_period_s
        for _ in range(int(max_time_s / dt)):
            robot.step(dt)
            at_d = abs(robot.focus_distance_m() - d0) < tolerance_m and abs(robot.focus_reference_m - d0) < 1e-12
            if target is None:
                if at_d:
                    break
            elif abs(robot.focus_distance_m() - d0) < tolerance_m and np.hypot(*(robot.spot_position_m()[:2] - target)) < 2e-5:
                break
        if target is not None:
            self._command_lateral(first)
        return d0

    def _world_xy(self, xy_specimen: Any) -> np.ndarray:
        return self.plane.to_world(np.array([xy_specimen[0], xy_specimen[1], 0.0]))[:2]

    def _accept_lateral(self, command: Command) -> None:
        """The gate let a lateral command through: send it, and aim the spot check at it."""
        self._command_lateral(command)
        self._target_xy = command.tip_xy_m

    def _command_lateral(self, command: Command) -> None:
        v = command.tip_velocity_m_per_s
        v_world = self.plane.rotation @ np.array([v[0], v[1], 0.0])
        self.robot.command_tip_xy(self._world_xy(command.tip_xy_m), v_world[:2])

    @property
    def time_s(self) -> float:
        """The current tick's time [s]."""
        return self._k * self.frame_period_s

    @property
    def laser_on(self) -> bool:
        return self._laser_on

    def surface_temperature_c(self) -> np.ndarray:
        """The true surface temperature now, (nx, ny) [degC] on the solver's grid (a copy; for
        metrics and pictures, never for control)."""
        return self._surface.copy()

    def _read_peak(self, frame: Any) -> float:
        """T_peak [degC] of a fresh frame by the camera's ``peak_estimator``."""
        if self.config.camera.peak_estimator == "hottest":
            return hottest_pixel(frame)
        return peak_temperature(frame, self.aim_xy_m, self.camera)

    def _observe(self) -> Observation:
        """Expose the camera at the current tick and return what has arrived."""
        c0 = time.perf_counter()
        t = self._k * self.frame_period_s
        faults = self.faults
        faults.step_properties(self.solver, t)
        surface = self.solver.surface_temperature_c()
        self._surface = surface
        scene = surface if self.scanhead is None else self.scanhead.scene(surface)
        frame = faults.frame(self.camera.expose(t, scene, spot_xy_m=self.aim_xy_m), t)
        self._queue.push(frame)
        fresh = self._queue.arrived(t)
        self._t_true = self._probe(surface, self._fp.centre_m)
        is_fresh = self.interlock.is_fresh(fresh)
        self._fresh = is_fresh
        self._t_meas = self._read_peak(fresh) if is_fresh else math.nan
        self._t_watch = self._t_meas  # what the interlock reads (SafetyConfig.watch)
        if is_fresh and self.config.safety.watch == "hottest":
            self._t_watch = hottest_pixel_c(fresh)
        self.timings_s["camera"] += time.perf_counter() - c0
        fp = self._fp
        return Observation(t, fresh, is_fresh, self._t_meas, self._tip_pos, fp.axial_distance_m, self._laser_on)

    def step(self, command: Command) -> Observation:
        """Run one tick under ``command`` (module docstring); returns the next tick's observation.

        BLAS is held to one thread for the tick: the tick's matrix products are small (the grid's
        modes, the camera's stencils), and a threaded product only contends for the cores (on a
        loaded 2-core machine the default grid's ran several times slower).

        Raises:
            ParameterError: ``command`` is not a Command, or the bench was not reset; the state is
                then unchanged.
        """
        with one_blas_thread():
            return self._step(command)

    def _step(self, command: Command) -> Observation:
        if type(command) is not Command:
            raise ParameterError("command", command, "a lasertwin.bench.signals.Command")
        if not self._ready:
            raise ParameterError("bench", "not reset", "Bench.reset(first_command) before step")
        if command.scan is not None and self.scanhead is None:
            raise ParameterError("command.scan", "a ScanReference", "None on a bench without BenchConfig.scanner")
        c1 = time.perf_counter()
        k = self._k
        dt = self.frame_period_s
        t = k * dt
        robot = self.robot
        faults = self.faults
        interlock = self.interlock
        fp = self._fp
        lateral = command.tip_xy_m is not None
        target = self._target_xy  # where the spot should be now: the aim, or the last lateral command
        centre = fp.centre_m
        offset = float(np.hypot(centre[0] - target[0], centre[1] - target[1]))  # the ufunc on scalars
        d_cmd = command.d_f_m if self._laser_on else self._d_cmd
        t_meas = self._t_watch if self._fresh else None
        on_accept = functools.partial(self._accept_lateral, command) if lateral else None
        self._laser_on, self._d_cmd = gate_command(t, d_cmd, self._laser_on, self._fresh, t_meas, offset, interlock,
                                                   faults, robot, on_accept, self.command_path)
        d_cmd = self._d_cmd
        if self.command_path is not None:
            d = self.command_path.deliver(t)
            if not math.isnan(d):
                robot.command_focus_distance(d)
        push = faults.push_force_n(t)
        if push is not None or self._pushed:  # written only while a push is on, and once after it
            robot.data.xfrc_applied[self._hand, :3] = 0.0 if push is None else push
            self._pushed = push is not None
        robot.step(dt)
        c2 = time.perf_counter()
        self.timings_s["robot"] += c2 - c1
        self._tip_pos, rot = robot.fibre_tip_pose()
        fp_end = self._footprints(self._tip_pos, rot)
        scale = faults.power_scale(t + dt) if self._laser_on else 0.0
        if self.laser_noise is not None:  # the tube fluctuates whether the shutter is open or not
            scale *= self.laser_noise.step()
        if command.power_w is not None and self._laser_on:
            scale *= self.laser.slew(command.power_w, dt) / self.config.beam.power_w
        if self.air is not None:
            self.solver.dh_w_per_m2_k = self.air.value(k)
        delivered = fp_end
        if self.scanhead is not None:  # the galvanometer scanner moves the spot within the tick
            c3 = time.perf_counter()
            self.timings_s["optics"] += c3 - c2
            delivered = self.scanhead.frame(self.solver, t, self._tip_pos, rot, command.scan, self._prev_scale, scale,
                                            faults, interlock)
            self._prev_scale = scale
            scale = self.scanhead.last_scale
        elif self.config.moving_beam:
            c3 = time.perf_counter()
            self.timings_s["optics"] += c3 - c2
            self.substeps = self.solver.step_moving(dt, _Scaled(fp, self._prev_scale), _Scaled(fp_end, scale))
            self._prev_scale = scale
        else:
            q = fp_end.cell_average_on(self._edges, separable=True)  # a map when tilted
            if scale != 1.0:
                q = q * scale
            c3 = time.perf_counter()
            self.timings_s["optics"] += c3 - c2
            self.solver.step(dt, 0.5 * (self._q_prev + q))
            self._q_prev = q
        self.timings_s["solver"] += time.perf_counter() - c3
        self.last_truth = TickTruth(
            time_s=t, t_true_c=self._t_true, surface_max_c=float(self._surface.max()),
            delivered_peak_w_per_m2=delivered.peak_irradiance_w_per_m2 * scale,
            delivered_power_w=delivered.transmitted_power_w * scale, d_f_command_m=d_cmd,
            d_f_actual_m=fp_end.axial_distance_m, spot_radius_m=delivered.spot_radius_m, spot_centre_m=delivered.centre_m,
            spot_offset_m=offset, laser_on=self._laser_on, qpos=robot.data.qpos[:7].copy(),
        )
        self._fp = fp_end
        self._k = k + 1
        return self._observe()

    def release(self) -> None:
        """Take the faults' push off the arm (end of a trial)."""
        self.robot.data.xfrc_applied[self._hand, :3] = 0.0

    @property
    def energy(self) -> Any:
        """The solver's energy ledger since reset (:class:`lasertwin.physics.bioheat.EnergyLedger`)."""
        return self.solver.energy

    # -- pictures ------------------------------------------------------------------------------
    def snapshot(self, with_frame: bool = True) -> Snapshot:
        """The state now, for pictures: true surface and depth section, the arm's joints, the
        footprint and (``with_frame``) a full camera frame from :meth:`picture_frame`."""
        g = self.solver.grid
        j = int(np.argmin(np.abs(g.y_centres_m - self.aim_xy_m[1])))
        frame = self.picture_frame(self.time_s, self._surface) if with_frame else None
        pos, rot = self.robot.fibre_tip_pose()
        fp = self._fp
        return Snapshot(
            time_s=self.time_s, surface_c=self._surface.copy(), section_c=self.solver.temperature_section_c(j),
            frame=frame, qpos=np.array(self.robot.data.qpos[:7], dtype=float), tip_position_m=np.array(pos, dtype=float),
            tip_rotation=np.array(rot, dtype=float), spot_centre_m=np.array(fp.centre_m, dtype=float),
            spot_radius_m=float(fp.spot_radius_m),
        )

    def picture_frame(self, time_s: float, surface_c: np.ndarray) -> Any:
        """A camera frame of ``surface_c`` at ``time_s`` for pictures: the :data:`PICTURE_SIZE_PX`
        square of the window around the aim point (what matters, and a fraction of a full
        window's cost), from a second camera with its own noise stream (``[seed, 1]``): taking
        pictures never changes what the controller sees, and frames rendered later from a trial's
        stored surfaces, in the same order, are the frames a live recorder would have got.
        float32 (1 mK is plenty)."""
        if self._snapshot_camera is None:
            g = self.solver.grid
            c = self.camera
            size = min(PICTURE_SIZE_PX, c.mode.height_px)
            self._snapshot_camera = ThermalCamera(
                replace(c.config, detector_time_constant_s=0.0, roi_size_px=size), c.position_m, c.rotation, self.plane, g.x_centres_m,
                g.y_centres_m, np.random.default_rng([self.config.seed, 1]), emissivity_true=c.emissivity_true,
            )
        frame = self._snapshot_camera.expose(time_s, surface_c, spot_xy_m=self.aim_xy_m)
        if frame is not None:
            frame = replace(frame, image_c=frame.image_c.astype(np.float32))
        return frame


class _Scaled:
    """A footprint whose transmitted power is scaled (shutter, drift, power command), in the
    form :meth:`lasertwin.physics.bioheat.BioheatSolver.step_moving` reads."""

    __slots__ = ("centre_m", "spot_radius_m", "transmitted_power_w")

    def __init__(self, fp: Any, scale: float = 1.0) -> None:
        self.centre_m = fp.centre_m
        self.spot_radius_m = fp.spot_radius_m
        self.transmitted_power_w = fp.transmitted_power_w * scale
