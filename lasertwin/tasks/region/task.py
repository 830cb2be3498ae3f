"""The region task on the shared bench: hold a region of the surface at r(t) by scanning.

:class:`RegionTask` follows the task protocol :class:`lasertwin.tasks.protocol.Task` (``columns``,
``duration_s``, ``start``, ``act``, ``after_step``, ``finish``), so :func:`lasertwin.loop.runner.run`
drives it on a :class:`lasertwin.bench.full.Bench` with the interlock and the fault injector of the
spot task.  What it measures from a frame is a :class:`lasertwin.tasks.region.measurement.RegionMeasurement`
(region mean and SD, ring annuli, the planner's zones); its controller is a
:class:`RegionController` (``first_command`` for the pre-positioning, ``observe`` on a fresh frame
while the laser is on, ``command`` every tick, ``state`` for the log; checked when the task
starts), such as those of :mod:`lasertwin.control.region.controller`.  From the bench's true surface after each step it logs the clinician's
figures (:func:`lasertwin.tasks.region.metrics.region_metrics`), the dose (CEM43 and Arrhenius, surface
and the depth section through the centroid), the surface averaged over each scan cycle, and the
disc's temperature histogram every ``histogram_period_s``.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

from lasertwin.physics.bioheat import Grid
from lasertwin.physics.dose import DoseAccumulator
from lasertwin.bench.signals import Command, Observation, TickTruth
from lasertwin.tasks.spot import Profile
from lasertwin.tasks.protocol import check_controller
from .geometry import Region
from .measurement import RegionCamera, RegionMeasurement, RegionZones
from .metrics import region_goal, region_metrics, scanner_goal

__all__ = ["REGION_COLUMNS", "HISTOGRAM_EDGES_C", "RegionController", "RegionTask"]

#: The region task's series (SI); controller state columns are appended per trial.
REGION_COLUMNS = tuple(
    "time_s reference_c mean_true_c sd_true_c min_true_c max_true_c mean_measured_c sd_measured_c outside_peak_c "
    "margin_peak_c surface_max_c area_above_43_outside_m2 within_2k_area_fraction spot_radius_m d_f_command_m "
    "d_f_actual_m spot_offset_m spot_x_m spot_y_m path_x_m path_y_m power_command_w delivered_power_w laser_on "
    "tip_x_m tip_y_m tip_z_m sd_cycle_true_c mean_cycle_true_c within_2k_cycle_area_fraction substeps "
    "within_2k_measured_fraction within_1k_area_fraction mirror_angle_max_rad mirror_rate_max_rad_per_s".split()
)
#: Bins of the disc's temperature histogram, offsets from the target [K].
HISTOGRAM_EDGES_C = np.arange(-10.0, 10.001, 0.25)


@runtime_checkable
class RegionController(Protocol):
    """What :class:`RegionTask` needs of its controller: whole bench commands (d_f, the path's
    point and velocity, the laser power), decided from the region's measurements."""

    def first_command(self) -> Command:
        """The command at t = 0 (the bench pre-positions to it, laser off)."""
        ...

    def observe(self, m: RegionMeasurement) -> None:
        """One fresh frame's measurement (while the laser is on)."""
        ...

    def command(self, t_s: float) -> Command:
        """The command for the tick that starts at ``t_s`` [s]."""
        ...

    def state(self) -> dict[str, float]:
        """The controller's state, logged under the task's state columns."""
        ...


class RegionTask:
    """Hold ``region`` at r(t) (module docstring).

    Args:
        region: the region.
        profile: r(t); ``initial_c`` its start [degC].
        grid: the bench's solver grid (the masks are built on it).
        margin_m: the margin beyond the region for the outside figures [m].
        cycle_s: the scan's cycle, for the cycle-averaged figures [s].
        zones: the planner's zones, measured on each frame (None: none).
        ring_edges: the ring annuli's boundaries in s (today's controller adapts dwell on them).
        arrhenius: Arrhenius constants' name (lasertwin.physics.dose).
        depth_dose_period_s, histogram_period_s: how often the depth dose and the histogram are
            taken [s].
        state_columns: the controller's state names to log.
    """

    #: what the controller given to :meth:`start` must provide
    controller_type = RegionController

    def __init__(self, region: Region, profile: Profile, initial_c: float, grid: Grid, margin_m: float, cycle_s: float,
                 zones: RegionZones | None, ring_edges: np.ndarray, arrhenius: str = "skin",
                 depth_dose_period_s: float = 0.1, histogram_period_s: float = 0.5,
                 state_columns: tuple[str, ...] = (), snapshot_period_s: float = 0.0) -> None:
        self.region = region
        self.profile = profile
        self.initial_c = float(initial_c)
        self.duration_s = profile.duration_s
        self.margin_m = float(margin_m)
        self.cycle_s = float(cycle_s)
        self.zones = zones
        self.ring_edges = np.asarray(ring_edges, dtype=float)
        self.arrhenius = arrhenius
        n_rings = self.ring_edges.size - 1
        self.columns = REGION_COLUMNS + tuple(f"band_{j}_true_c" for j in range(n_rings)) + tuple(state_columns)
        xc, yc = grid.x_centres_m, grid.y_centres_m
        X, Y = np.meshgrid(xc, yc, indexing="ij")
        self.grid = grid
        self.inside = region.contains(X, Y)
        dist = region.distance_outside_m(X, Y)
        self.outside = dist > 0.0
        self.beyond_margin = dist > margin_m
        self.cell_area = np.outer(grid.dx_m, grid.dy_m)
        self._area_in = self.cell_area[self.inside]
        s, _ = region.polar(X, Y)
        e = self.ring_edges
        self.bands = [self.inside & (s >= lo) & (s < hi if i < len(e) - 2 else s <= 1.0)
                      for i, (lo, hi) in enumerate(zip(e[:-1], e[1:]))]
        self.j_section = int(np.argmin(np.abs(yc - region.centre_m[1])))
        self.window_x = np.abs(xc - region.centre_m[0]) <= region.max_radius_m + margin_m + 2e-3
        self.depth_x_m = xc[self.window_x]
        self.nz_keep = int(np.count_nonzero(grid.z_centres_m <= 5e-3))
        self.depth_z_m = grid.z_centres_m[: self.nz_keep]
        self.depth_dose_period_s = float(depth_dose_period_s)
        self.histogram_period_s = float(histogram_period_s)
        self.snapshot_period_s = float(snapshot_period_s)

    # ---------------------------------------------------------------- protocol
    def start(self, bench: Any, controller: Any) -> Command:
        check_controller(controller, self.controller_type)
        self._bench = bench
        self._controller = controller
        dt = bench.frame_period_s
        self._dt = dt
        self.camera: RegionCamera | None = None
        self.surface_dose = DoseAccumulator(self.grid.shape[:2], self.arrhenius)
        self.depth_dose = DoseAccumulator((self.depth_x_m.size, self.nz_keep), self.arrhenius)
        self._depth_every = max(1, int(round(self.depth_dose_period_s / dt)))
        self._hist_every = max(1, int(round(self.histogram_period_s / dt)))
        self._cycle_ticks = max(1, int(round(self.cycle_s / dt)))
        self._cycle_sum = np.zeros(self.grid.shape[:2])
        self.histogram_times_s: list[float] = []
        self.histograms: list[np.ndarray] = []
        self.final_surface_c: np.ndarray | None = None
        self.final_cycle_surface_c: np.ndarray | None = None
        self._snap_every = int(round(self.snapshot_period_s / dt)) if self.snapshot_period_s > 0 else 0
        #: (time [s], true surface (nx, ny) float32 [degC]) every ``snapshot_period_s``
        self.snapshots: list[tuple[float, np.ndarray]] = []
        return controller.first_command()

    def _measure(self, frame: Any) -> Any:
        if self.camera is None:
            self.camera = RegionCamera(self.region, self.ring_edges, frame.plane_xy_m, frame.on_specimen, self.margin_m,
                                       self.zones)
        return self.camera.measure(frame.image_c, frame.exposure_time_s)

    def act(self, k: int, obs: Observation, controller: Any, series: dict[str, np.ndarray]) -> Command:
        if obs.fresh:
            m = self._measure(obs.frame)
            if obs.laser_on:
                controller.observe(m)
            series["mean_measured_c"][k] = m.mean_c
            series["sd_measured_c"][k] = m.sd_c
            # what the camera says of the +-2 K share: its disc pixels within 2 K of r
            r = self.profile.reference_c(m.time_s, self.initial_c)
            v = obs.frame.image_c[self.camera.inside]
            series["within_2k_measured_fraction"][k] = float(np.mean(np.abs(v - r) <= 2.0))
        cmd = controller.command(obs.time_s)
        series["power_command_w"][k] = np.nan if cmd.power_w is None else cmd.power_w
        if cmd.tip_xy_m is not None:
            series["path_x_m"][k], series["path_y_m"][k] = cmd.tip_xy_m
        p = obs.tip_position_m
        series["tip_x_m"][k], series["tip_y_m"][k], series["tip_z_m"][k] = float(p[0]), float(p[1]), float(p[2])
        return cmd

    def after_step(self, k: int, truth: TickTruth, bench: Any, series: dict[str, np.ndarray]) -> None:
        s = series
        dt = self._dt
        t_end = truth.time_s + dt
        ts = bench.surface_temperature_c()
        reg = ts[self.inside]
        r = self.profile.reference_c(t_end, self.initial_c)
        s["time_s"][k] = t_end
        s["reference_c"][k] = r
        s["mean_true_c"][k] = float(reg.mean())
        s["sd_true_c"][k] = float(reg.std())
        s["min_true_c"][k] = float(reg.min())
        s["max_true_c"][k] = float(reg.max())
        s["surface_max_c"][k] = float(ts.max())
        s["outside_peak_c"][k] = float(ts[self.outside].max())
        s["margin_peak_c"][k] = float(ts[self.beyond_margin].max())
        s["area_above_43_outside_m2"][k] = float(self.cell_area[self.outside & (ts > 43.0)].sum())
        within = np.abs(reg - r) <= 2.0
        s["within_2k_area_fraction"][k] = float(self._area_in[within].sum() / self._area_in.sum())
        s["within_1k_area_fraction"][k] = float(self._area_in[np.abs(reg - r) <= 1.0].sum() / self._area_in.sum())
        head = getattr(bench, "scanhead", None)  # the galvanometer scanner's mirrors over the tick
        if head is not None and head.samples_rad.shape[1] > 1:
            a = head.samples_rad
            s["mirror_angle_max_rad"][k] = float(np.abs(a).max())
            h = self._dt / (a.shape[1] - 1)
            s["mirror_rate_max_rad_per_s"][k] = float(np.abs(np.diff(a, axis=1)).max() / h)
        for j, b in enumerate(self.bands):
            s[f"band_{j}_true_c"][k] = float(ts[b].mean())
        s["spot_x_m"][k], s["spot_y_m"][k] = truth.spot_centre_m
        s["substeps"][k] = getattr(bench, "substeps", np.nan)  # the bench's moving-beam sub-steps
        self.surface_dose.add(ts, dt)
        self._cycle_sum += ts
        if (k + 1) % self._cycle_ticks == 0:
            avg = self._cycle_sum / self._cycle_ticks
            a = avg[self.inside]
            s["sd_cycle_true_c"][k] = float(a.std())
            s["mean_cycle_true_c"][k] = float(a.mean())
            w = np.abs(a - r) <= 2.0
            s["within_2k_cycle_area_fraction"][k] = float(self._area_in[w].sum() / self._area_in.sum())
            self.final_cycle_surface_c = avg
            self._cycle_sum = np.zeros_like(self._cycle_sum)
        if k % self._depth_every == 0:
            sec = bench.solver.temperature_section_c(self.j_section)[self.window_x, : self.nz_keep]
            self.depth_dose.add(sec, dt * self._depth_every)
        if (k + 1) % self._hist_every == 0:
            h, _ = np.histogram(reg - self.profile.target_c, bins=HISTOGRAM_EDGES_C, weights=self._area_in)
            self.histogram_times_s.append(t_end)
            self.histograms.append(h / self._area_in.sum())
        if self._snap_every and k % self._snap_every == 0:
            self.snapshots.append((t_end, ts.astype(np.float32)))
        self.final_surface_c = ts

    def _camera_figures(self, s: dict[str, np.ndarray]) -> dict[str, float]:
        """The hold's mean and +-2 K share as the camera reads them (its emissivity setting, its
        noise): the cycle-averaged measured mean's largest error, over the same cycles as the
        true one's, and the share of the hold's frames with >= 90 % of the disc's pixels within
        2 K of r."""
        hold = s["time_s"] >= self.profile.ramp_s
        n = self._cycle_ticks
        ends = np.flatnonzero(np.isfinite(s["mean_cycle_true_c"]) & hold)
        m = s["mean_measured_c"]
        errs = [abs(float(np.nanmean(m[max(k - n + 1, 0): k + 1])) - float(s["reference_c"][k])) for k in ends
                if np.isfinite(m[max(k - n + 1, 0): k + 1]).any()]
        w = s["within_2k_measured_fraction"][hold]
        w = w[np.isfinite(w)]
        return {"hold_max_abs_mean_cycle_error_measured_k": max(errs) if errs else float("nan"),
                "hold_fraction_area90_within_2k_measured": float(np.mean(w >= 0.9)) if w.size else float("nan")}

    def finish(self, series: dict[str, np.ndarray], dt: float) -> dict[str, float]:
        s = series
        metrics = region_metrics(s, self.profile)
        metrics.update(self._camera_figures(s))
        sd = self.surface_dose
        metrics["region_cem43_min_min"] = float(sd.cem43_min[self.inside].min())
        metrics["region_cem43_median_min"] = float(np.median(sd.cem43_min[self.inside]))
        metrics["margin_cem43_max_min"] = float(sd.cem43_min[self.beyond_margin].max())
        metrics["region_omega_median"] = float(np.median(sd.omega[self.inside]))
        metrics["margin_omega_max"] = float(sd.omega[self.beyond_margin].max())
        inside_x = np.abs(self.depth_x_m - self.region.centre_m[0]) <= self.region.boundary_radius_m(0.0)
        col = np.median(self.depth_dose.cem43_min[inside_x], axis=0)
        deep = self.depth_z_m[col >= 240.0]
        metrics["cem43_240_depth_m"] = float(deep.max()) if deep.size else 0.0
        # the command of tick k aims at the path's point at the tick's end, where the spot is logged
        on = s["laser_on"] == 1
        err = np.hypot(s["spot_x_m"] - s["path_x_m"], s["spot_y_m"] - s["path_y_m"])[on]
        metrics["path_tracking_error_max_m"] = float(np.nanmax(err)) if err.size else float("nan")
        tip = np.column_stack([s["tip_x_m"], s["tip_y_m"], s["tip_z_m"]])
        v = np.diff(tip, axis=0) / dt
        a = np.diff(v, axis=0) / dt
        metrics["arm_speed_max_m_per_s"] = float(np.nanmax(np.linalg.norm(v, axis=1))) if len(v) else float("nan")
        metrics["arm_accel_max_m_per_s2"] = float(np.nanmax(np.linalg.norm(a, axis=1))) if len(a) else float("nan")
        pc = s["power_command_w"]
        metrics["power_command_max_w"] = float(np.nanmax(pc)) if np.isfinite(pc).any() else float("nan")
        dp = s["delivered_power_w"]
        metrics["delivered_power_max_w"] = float(np.nanmax(dp))
        metrics["delivered_power_slew_max_w_per_s"] = float(np.nanmax(np.abs(np.diff(dp))) / dt) if len(dp) > 1 else 0.0
        plan = getattr(getattr(self._controller, "planner", None), "replan_wall_s", None)
        if plan:
            w = np.array(plan)
            metrics["replan_wall_mean_s"] = float(w.mean())
            metrics["replan_wall_max_s"] = float(w.max())
            metrics["replans"] = float(w.size)
            c = np.array(self._controller.planner.replan_cpu_s)
            metrics["replan_cpu_mean_s"] = float(c.mean())
            metrics["replan_cpu_max_s"] = float(c.max())
        metrics.update({f"goal_{k}": float(v) for k, v in region_goal(metrics, self.profile.target_c).items()})
        scanner = getattr(getattr(self._bench, "config", None), "scanner", None)
        lim = {} if scanner is None else {
            "max_angle_rad": min(a.max_angle_rad for a in scanner.axes),
            "max_rate_rad_per_s": min(a.max_rate_rad_per_s for a in scanner.axes)}
        metrics.update({f"goal_scanner_{k}": float(v)
                        for k, v in scanner_goal(metrics, self.profile.target_c, **lim).items()})
        return metrics
