"""One closed-loop region trial on the full twin (robot, camera, moving-beam solver)."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from .. import _validate as check
from ..bioheat import BioheatSolver, Boundary, Grid
from ..camera import CameraConfig, ThermalCamera
from ..control import AdaptiveController, ControllerInput, PIController
from ..dose import ARRHENIUS_SETS, DoseAccumulator
from ..exceptions import ParameterError
from ..optics import GaussianBeam, footprint
from ..robot import PandaTwin, RobotConfig
from ..tissue import Tissue, get_tissue
from ..twin import RUNAWAY_C, Profile
from .defocus import RoiControlConfig, RoiController
from .geometry import Region
from .measurement import RegionCamera
from .metrics import roi_metrics
from .scan import RingScan, ScanConfig

__all__ = ["roi_grid", "RoiConfig", "RoiResult", "RoiTrial", "run_roi_trial"]


def roi_grid(region: Region, margin_m: float = 2e-3, cell_m: float = 3e-4) -> Grid:
    """Solver grid for a region: uniform ``cell_m`` cells over the region, the margin and 2.5 mm
    more (centred on the specimen, so the core covers |x|, |y| <= that reach), growing by 25 %
    outward; the default depth grading (1 um top cell)."""
    c = region.centroid_m
    reach = float(np.max(np.abs(c))) + region.max_radius_m + margin_m + 2.5e-3
    return Grid.graded(core_half_width_m=reach, core_cell_m=cell_m, lateral_growth=1.25)


@dataclass(frozen=True)
class RoiConfig:
    """Everything one region trial needs.

    Attributes:
        region: the region (default the task's 10 mm disc at the specimen centre).
        margin_m: the margin beyond the region for the outside metrics [m].
        specimen, profile, beam, camera, robot, boundary: as in lasertwin.twin.TrialConfig
            (camera: a square window of ``roi_size_px`` around the region centre).
        grid: solver grid (None: :func:`roi_grid`).
        scan, control: the scan and its controller.
        arrhenius: constants of the damage integral (lasertwin.dose.ARRHENIUS_SETS name).
        depth_dose_period_s: the depth-section dose is accumulated this often [s].
        snapshot_period_s: surface maps kept for pictures this often [s] (0: none).
        seed: camera noise and drops.
    """

    region: Region = field(default_factory=Region.disc)
    margin_m: float = 2e-3
    specimen: Tissue = field(default_factory=lambda: get_tissue("gelatin"))
    profile: Profile = Profile()
    beam: GaussianBeam = GaussianBeam()
    camera: CameraConfig = CameraConfig(roi_size_px=96)
    robot: RobotConfig = RobotConfig()
    grid: Grid | None = None
    boundary: Boundary | None = None
    scan: ScanConfig = ScanConfig()
    control: RoiControlConfig = RoiControlConfig()
    arrhenius: str = "skin"
    depth_dose_period_s: float = 0.1
    snapshot_period_s: float = 0.5
    seed: int = 0

    def __post_init__(self) -> None:
        if not isinstance(self.region, Region):
            raise ParameterError("region", self.region, "a lasertwin.roi.Region")
        if not isinstance(self.specimen, Tissue):
            raise ParameterError("specimen", self.specimen, "a lasertwin.tissue.Tissue")
        check.in_range("margin_m", self.margin_m, 0.0, 0.02, "m")
        check.choice("arrhenius", self.arrhenius, tuple(ARRHENIUS_SETS))
        check.in_range("depth_dose_period_s", self.depth_dose_period_s, 0.01, 10.0, "s")
        check.in_range("snapshot_period_s", self.snapshot_period_s, 0.0, 100.0, "s")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise ParameterError("seed", self.seed, "an integer >= 0")


@dataclass
class RoiResult:
    """Series (one row per 10 ms tick), dose maps, snapshots and metrics of one region trial.

    ``series`` columns: time_s, reference_c, mean_true_c, sd_true_c, min_true_c, max_true_c,
    mean_measured_c, sd_measured_c, outside_peak_c (true, anywhere outside the region),
    margin_peak_c (true, beyond the margin), area_above_43_outside_m2, spot_radius_m,
    d_f_command_m, d_f_actual_m, spot_x_m, spot_y_m (measured, specimen), path_x_m, path_y_m
    (commanded), request_w_per_m2, saturation, a_T, a_f, a_r, dwell_<j>, band_<j>_true_c, substeps.
    """

    config: RoiConfig
    series: dict[str, np.ndarray]
    metrics: dict[str, float]
    surface_x_m: np.ndarray
    surface_y_m: np.ndarray
    cem43_surface_min: np.ndarray
    omega_surface: np.ndarray
    peak_surface_c: np.ndarray
    depth_x_m: np.ndarray
    depth_z_m: np.ndarray
    cem43_depth_min: np.ndarray
    omega_depth: np.ndarray
    snapshots: list[tuple[float, np.ndarray]]
    status: str
    wall_time_s: float
    ring_s: np.ndarray


class RoiTrial:
    """One closed-loop region trial (the scan, the two loops, the moving-beam solver)."""

    def __init__(self, config: RoiConfig, robot: PandaTwin | None = None) -> None:
        self.config = config
        cfg = config
        self.rng = np.random.default_rng(cfg.seed)
        self.robot = robot if robot is not None else PandaTwin(cfg.robot)
        self.robot.reset()
        self.plane = self.robot.tissue_plane
        grid = cfg.grid if cfg.grid is not None else roi_grid(cfg.region, cfg.margin_m)
        self.solver = BioheatSolver(cfg.specimen, grid, cfg.boundary)
        g = self.solver.grid
        cam_pos, cam_rot = self.robot.camera_pose()
        self.camera = ThermalCamera(cfg.camera, cam_pos, cam_rot, self.plane, g.x_centres_m, g.y_centres_m,
                                    self.rng, emissivity_true=cfg.specimen.emissivity)
        rc = self.robot.config
        self.scan = RingScan(cfg.region, cfg.scan, rc.max_accel_m_per_s2, rc.max_speed_m_per_s)
        self.controller = RoiController(cfg.control, self.scan, cfg.beam, g, self.robot.focus_range_m)
        xc, yc = g.x_centres_m, g.y_centres_m
        X, Y = np.meshgrid(xc, yc, indexing="ij")
        self.inside = cfg.region.contains(X, Y)
        dist = cfg.region.distance_outside_m(X, Y)
        self.outside = dist > 0.0
        self.beyond_margin = dist > cfg.margin_m
        self.cell_area = np.outer(g.dx_m, g.dy_m)
        s, _ = cfg.region.polar(X, Y)
        edges = self.scan.band_edges()
        self.bands = [self.inside & (s >= lo) & (s < hi if i < len(edges) - 2 else s <= 1.0)
                      for i, (lo, hi) in enumerate(zip(edges[:-1], edges[1:]))]
        self.j_section = int(np.argmin(np.abs(yc - cfg.region.centre_m[1])))
        # a window wide enough for the region plus the margin
        self._window_x = np.abs(xc - cfg.region.centre_m[0]) <= cfg.region.max_radius_m + cfg.margin_m + 2e-3

    def _world(self, xy_specimen: np.ndarray) -> np.ndarray:
        return self.plane.to_world(np.array([xy_specimen[0], xy_specimen[1], 0.0]))

    def _footprint(self) -> Any:
        return footprint(self.config.beam, *self.robot.fibre_tip_pose(), self.plane)

    def _command(self, t_s: float, d_f: float) -> None:
        p = self._world(self.scan.point_m(t_s))
        v = self.scan.velocity_m_per_s(t_s)
        v_world = self.plane.rotation @ np.array([v[0], v[1], 0.0])
        self.robot.command_tip_xy(p[:2], v_world[:2])
        self.robot.command_focus_distance(d_f)

    def _preposition(self, d_f: float, max_time_s: float = 10.0) -> None:
        """Laser off: bring the tip over the path's start at the first d_f (as twin.Trial)."""
        target = self._world(self.scan.point_m(0.0))[:2]
        self.robot.command_tip_xy(target)
        self.robot.command_focus_distance(d_f)
        dt = self.config.robot.ik_period_s
        for _ in range(int(max_time_s / dt)):
            self.robot.step(dt)
            if (abs(self.robot.focus_distance_m() - d_f) < 1e-4
                    and np.hypot(*(self.robot.spot_position_m()[:2] - target)) < 2e-5):
                break
        # the scan's own start: the path velocity at t = 0
        self._command(0.0, d_f)

    def run(self, progress: Callable[[float], None] | None = None) -> RoiResult:
        cfg = self.config
        g = self.solver.grid
        dt = self.camera.frame_period_s
        n = int(round(cfg.profile.duration_s / dt))
        t0_c = cfg.specimen.initial_temperature_c
        nb = self.scan.n_rings
        cols = ("time_s reference_c mean_true_c sd_true_c min_true_c max_true_c mean_measured_c sd_measured_c "
                "outside_peak_c margin_peak_c area_above_43_outside_m2 spot_radius_m d_f_command_m d_f_actual_m "
                "spot_x_m spot_y_m path_x_m path_y_m request_w_per_m2 saturation a_T a_f a_r substeps "
                "sd_cycle_true_c mean_cycle_true_c").split()
        cols += [f"dwell_{j}" for j in range(nb)] + [f"band_{j}_true_c" for j in range(nb)]
        s = {c: np.full(n, np.nan) for c in cols}
        surf_dose = DoseAccumulator(g.shape[:2], cfg.arrhenius)
        nz_keep = int(np.count_nonzero(g.z_centres_m <= 5e-3))
        depth_x = g.x_centres_m[self._window_x]
        depth_dose = DoseAccumulator((depth_x.size, nz_keep), cfg.arrhenius)
        depth_every = max(1, int(round(cfg.depth_dose_period_s / dt)))
        snap_every = int(round(cfg.snapshot_period_s / dt)) if cfg.snapshot_period_s > 0 else 0
        snapshots: list[tuple[float, np.ndarray]] = []

        # first request on the untouched specimen, as twin.Trial._preposition
        probe_ctrl = AdaptiveController(cfg.control.adaptive) if cfg.control.law == "adaptive" else PIController(cfg.control.pi)
        lim = self.controller.limits()
        first = probe_ctrl.update(ControllerInput(0.0, t0_c, 0.0, cfg.profile.reference_c(0.0, t0_c)), lim)
        value, _ = lim.clip(first)
        w0 = self.controller.radius_for_fraction(value * self.controller.area_m2 / self.controller.p_t)
        d_cmd = self.controller.distance_for_radius_m(w0)
        self._preposition(d_cmd)
        lo_d, hi_d = self.robot.focus_range_m
        region_cam: RegionCamera | None = None
        centre = cfg.region.centroid_m
        fp_prev = self._footprint()
        # the surface averaged over one scan cycle: what the tissue sees once the scan's own
        # ripple (the moving hot spot) is averaged out
        cycle_ticks = max(1, int(round(cfg.scan.cycle_s / dt)))
        cycle_sum = np.zeros(g.shape[:2])
        pending: list[Any] = []
        status = "ok"
        wall0 = time.perf_counter()
        for k in range(n):
            t = k * dt
            surface = self.solver.surface_temperature_c()
            frame = self.camera.expose(t, surface, spot_xy_m=centre)
            if frame is not None:
                pending.append(frame)
            fresh = None
            while pending and pending[0].arrival_time_s <= t + 1e-9:
                fresh = pending.pop(0)
            if fresh is not None:
                if region_cam is None:
                    region_cam = RegionCamera(cfg.region, self.scan.band_edges(), fresh.plane_xy_m, fresh.on_specimen,
                                              cfg.margin_m)
                meas = region_cam.measure(fresh.image_c, fresh.exposure_time_s)
                w = self.controller.update(meas, cfg.profile.reference_c(fresh.exposure_time_s, t0_c))
                d_cmd = min(max(self.controller.distance_for_radius_m(w), lo_d), hi_d)
                s["mean_measured_c"][k] = meas.mean_c
                s["sd_measured_c"][k] = meas.sd_c
            # the path point and velocity at the end of this tick
            self._command(t + dt, d_cmd)
            self.robot.step(dt)
            fp = self._footprint()
            s["substeps"][k] = self.solver.step_moving(dt, fp_prev, fp)
            fp_prev = fp
            # true-surface bookkeeping at the end of the tick
            ts = self.solver.surface_temperature_c()
            reg = ts[self.inside]
            s["time_s"][k] = t + dt
            s["reference_c"][k] = cfg.profile.reference_c(t + dt, t0_c)
            s["mean_true_c"][k] = float(reg.mean())
            s["sd_true_c"][k] = float(reg.std())
            s["min_true_c"][k] = float(reg.min())
            s["max_true_c"][k] = float(reg.max())
            s["outside_peak_c"][k] = float(ts[self.outside].max())
            s["margin_peak_c"][k] = float(ts[self.beyond_margin].max())
            s["area_above_43_outside_m2"][k] = float(self.cell_area[self.outside & (ts > 43.0)].sum())
            for j, b in enumerate(self.bands):
                s[f"band_{j}_true_c"][k] = float(ts[b].mean())
            s["spot_radius_m"][k] = fp.spot_radius_m
            s["d_f_command_m"][k] = d_cmd
            s["d_f_actual_m"][k] = fp.axial_distance_m
            s["spot_x_m"][k], s["spot_y_m"][k] = fp.centre_m
            px = self.scan.point_m(t + dt)
            s["path_x_m"][k], s["path_y_m"][k] = px
            s["request_w_per_m2"][k] = self.controller.request_w_per_m2
            s["saturation"][k] = self.controller.saturation
            for key, value in self.controller.state().items():
                if key in s:
                    s[key][k] = value
            surf_dose.add(ts, dt)
            cycle_sum += ts
            if (k + 1) % cycle_ticks == 0:
                avg = cycle_sum[self.inside] / cycle_ticks
                s["sd_cycle_true_c"][k] = float(avg.std())
                s["mean_cycle_true_c"][k] = float(avg.mean())
                cycle_sum[:] = 0.0
            if k % depth_every == 0:
                sec = self.solver.temperature_section_c(self.j_section)[self._window_x, :nz_keep]
                depth_dose.add(sec, dt * depth_every)
            if snap_every and k % snap_every == 0:
                snapshots.append((t + dt, ts.astype(np.float32)))
            if progress is not None and k % 100 == 0:
                progress(t / cfg.profile.duration_s)
            if not s["max_true_c"][k] < RUNAWAY_C:
                status = "runaway"
                s = {c: v[: k + 1] for c, v in s.items()}
                break
        wall = time.perf_counter() - wall0
        metrics = roi_metrics(s, cfg.profile)
        metrics["runaway"] = float(status == "runaway")
        metrics["lateral_limited_fraction"] = self.robot.lateral_limited_periods / max(1, len(s["time_s"]))
        metrics["path_tracking_error_max_m"] = float(np.nanmax(np.hypot(s["spot_x_m"] - s["path_x_m"],
                                                                         s["spot_y_m"] - s["path_y_m"])))
        metrics["region_cem43_min_min"] = float(surf_dose.cem43_min[self.inside].min())
        metrics["region_cem43_median_min"] = float(np.median(surf_dose.cem43_min[self.inside]))
        metrics["margin_cem43_max_min"] = float(surf_dose.cem43_min[self.beyond_margin].max())
        metrics["region_omega_median"] = float(np.median(surf_dose.omega[self.inside]))
        metrics["margin_omega_max"] = float(surf_dose.omega[self.beyond_margin].max())
        z = g.z_centres_m[:nz_keep]
        inside_x = np.abs(depth_x - cfg.region.centre_m[0]) <= cfg.region.boundary_radius_m(0.0)
        col = np.median(depth_dose.cem43_min[inside_x], axis=0)
        deep = z[col >= 240.0]
        metrics["cem43_240_depth_m"] = float(deep.max()) if deep.size else 0.0
        metrics["wall_time_s"] = wall
        return RoiResult(
            config=cfg, series=s, metrics=metrics, surface_x_m=g.x_centres_m.copy(), surface_y_m=g.y_centres_m.copy(),
            cem43_surface_min=surf_dose.cem43_min, omega_surface=surf_dose.omega, peak_surface_c=surf_dose.peak_c,
            depth_x_m=depth_x, depth_z_m=z, cem43_depth_min=depth_dose.cem43_min, omega_depth=depth_dose.omega,
            snapshots=snapshots, status=status, wall_time_s=wall, ring_s=self.scan.s_rings.copy(),
        )


def run_roi_trial(config: RoiConfig, robot: PandaTwin | None = None, **kwargs: Any) -> RoiResult:
    """Build and run one region trial."""
    return RoiTrial(config, robot).run(**kwargs)
