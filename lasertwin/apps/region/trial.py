"""One closed-loop region trial on the shared bench (robot, camera, moving-beam solver,
interlock, faults): :class:`RegionConfig` -> :class:`RegionTrial` -> :class:`RegionResult`.

The bench (:class:`lasertwin.bench.full.Bench`) owns the physics, the latency queue, the
pre-positioning, the interlock and the faults; :class:`lasertwin.tasks.region.task.RegionTask` owns the
goal and the figures; the controller is the planner's (``method="planned"``) or today's ring
scan (``"ring"``); :func:`lasertwin.loop.runner.run` is the loop.

:class:`RegionConfig` is composed as :class:`lasertwin.apps.trial.TrialConfig` is: ``bench``
(the physics; :data:`REGION_BENCH` by default), ``task`` (:class:`RegionTaskConfig`: the region,
its margin, r(t), the dose settings) and ``controller`` (:class:`RegionControllerConfig`: the
method and its settings).  :data:`LEGACY_PATHS` maps the old flat fields (``specimen``,
``region``, ``method``, ``control``, ...) to their paths today, so old dotted paths and tables
still load (:mod:`lasertwin.common.serial`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import Any, Callable, Mapping

import numpy as np

from lasertwin.common import validate as check
from lasertwin.bench.config import BenchConfig, LaserConfig
from lasertwin.bench.full import Bench
from lasertwin.physics.bioheat import Grid
from lasertwin.physics.camera import CameraConfig
from lasertwin.physics.dose import ARRHENIUS_SETS
from lasertwin.exceptions import ParameterError
from lasertwin.physics.optics import normal_reflectance
from lasertwin.physics.robot import PandaTwin
from lasertwin.physics.safety import SafetyConfig
from lasertwin.loop.runner import run
from lasertwin.physics.tissue import TISSUE_NAMES, Tissue, get_tissue
from lasertwin.tasks.spot import Profile, check_reachable
from lasertwin.control.region.controller import DefocusController, PlannedController, spot_distance_m
from lasertwin.control.region.scancontrol import ScannerController, servo_delay_s
from lasertwin.control.region.scanplan import ScanPlanConfig
from lasertwin.physics.scanner import ScannerConfig
from .scanner import ScanFigures, scanner_plan
from lasertwin.control.region.meanlaw import RegionMeanConfig, RegionMeanLaw
from lasertwin.tasks.region.geometry import Region
from lasertwin.tasks.region.measurement import RegionZones
from lasertwin.control.region.planner import PlannerConfig, RegionPlanner, ResponseBank, design_plan
from lasertwin.control.region.scan import RingScan, ScanConfig
from lasertwin.tasks.region.task import RegionTask

__all__ = ["METHODS", "REGION_BENCH", "LEGACY_PATHS", "region_grid", "RegionTaskConfig", "RegionControllerConfig", "RegionConfig", "RegionResult", "RegionTrial", "run_region_trial", "planner_banks"]

#: Region controllers: the planner's ring powers, today's ring scan through the defocus, or the
#: planned pattern on a galvanometer scanner with the arm held still.
METHODS = ("planned", "ring", "scanner")

#: The scanner method's scan head unless the bench names one: the default galvanometer
#: (lasertwin.physics.scanner.ScannerConfig) with the circular spot model (the deflection at the
#: disc's rim is under 4 deg optical, so the tilted footprint differs from the circle by
#: less than its fast-path bound, at a fraction of the cost).
SCANNER_HEAD = ScannerConfig(spot_model="circular")
#: [s] the camera's detector lag on the scanner method's bench when the bench leaves it off: the
#: typical microbolometer time constant, 10 ms (8-12 ms; docs/parameters.md, [IEN]).
SCANNER_DETECTOR_TAU_S = 0.010


def region_grid(region: Region, margin_m: float = 2e-3, cell_m: float = 3e-4) -> Grid:
    """Solver grid for a region: uniform ``cell_m`` cells over the region, the margin and 2.5 mm
    more (centred on the specimen, so the core covers |x|, |y| <= that reach), growing by 25 %
    outward; the default depth grading (1 um top cell)."""
    c = region.centroid_m
    reach = float(np.max(np.abs(c))) + region.max_radius_m + margin_m + 2.5e-3
    return Grid.graded(core_half_width_m=reach, core_cell_m=cell_m, lateral_growth=1.25)


#: The region trials' physics unless told otherwise: the camera's window a 96 px square (the
#: region and its margins), the laser's power limits and slew rate, the moving-beam solver step,
#: and an interlock that watches the hottest specimen pixel of that window (the beam scans the
#: disc, so the fit at the centre the spot task's interlock reads misses the hottest point; the
#: window reaches well beyond every point the beam can heat, docs/region.md).
#: The laser: 30 W, the rating of the paper's Sharplan 30C (a 30 W class surgical CO2 laser);
#: 300 W/s, an assumption (no datasheet gives how fast the 30C follows a remote power command; a
#: DC-excited CO2 tube follows its current within milliseconds), chosen slow: 0 to 30 W in 100 ms,
#: still 3 W per 10 ms tick, so the power can change between two rings within one transfer.
REGION_BENCH = BenchConfig(camera=CameraConfig(roi_size_px=96), laser=LaserConfig(slew_w_per_s=300.0), moving_beam=True,
                           safety=SafetyConfig(watch="hottest"))

#: The fields of the old, flat RegionConfig -> their dotted paths today
#: (lasertwin.common.serial.canonical_path; as lasertwin.apps.trial.LEGACY_PATHS).
LEGACY_PATHS: Mapping[str, str] = MappingProxyType({
    **{name: f"bench.{name}" for name in ("specimen", "beam", "camera", "robot", "grid", "boundary", "faults", "safety",
                                          "laser", "seed")},
    **{name: f"task.{name}" for name in ("region", "margin_m", "profile", "arrhenius", "depth_dose_period_s",
                                         "snapshot_period_s")},
    **{name: f"controller.{name}" for name in ("method", "scan", "planner", "planner_tissue")},
    "control": "controller.ring",
})


@dataclass(frozen=True)
class RegionTaskConfig:
    """The region task's settings (:class:`lasertwin.tasks.region.task.RegionTask`).

    Attributes:
        region: the region (default the task's 10 mm disc at the specimen centre).
        margin_m: the margin beyond the region for the outside metrics [m].
        profile: r(t) of the region's mean.
        arrhenius: constants of the damage integral (lasertwin.physics.dose.ARRHENIUS_SETS name).
        depth_dose_period_s: the depth-section dose is accumulated this often [s].
        snapshot_period_s: surface maps kept for pictures this often [s] (0: none).
    """

    region: Region = field(default_factory=Region.disc)
    margin_m: float = 2e-3
    profile: Profile = Profile()
    arrhenius: str = "skin"
    depth_dose_period_s: float = 0.1
    snapshot_period_s: float = 0.5

    def __post_init__(self) -> None:
        if not isinstance(self.region, Region):
            raise ParameterError("region", self.region, "a lasertwin.tasks.region.geometry.Region")
        check.in_range("margin_m", self.margin_m, 0.0, 0.02, "m")
        if not isinstance(self.profile, Profile):
            raise ParameterError("profile", self.profile, "a lasertwin.tasks.spot.Profile")
        check.choice("arrhenius", self.arrhenius, tuple(ARRHENIUS_SETS))
        check.in_range("depth_dose_period_s", self.depth_dose_period_s, 0.01, 10.0, "s")
        check.in_range("snapshot_period_s", self.snapshot_period_s, 0.0, 100.0, "s")


@dataclass(frozen=True)
class RegionControllerConfig:
    """The region trial's controller.

    Attributes:
        method: "planned" (lasertwin.control.region.planner) or "ring" (today's defocus ring scan).
        scan: the ring scan (for "planned" its rings are the planner's ``ring_s``).
        planner: the planner's settings ("planned").
        planner_tissue: the planner's model tissue (None: the nominal tissue of the specimen's
            type; the planner never sees the drawn specimen).
        ring: the ring scan's mean law ("ring"; lasertwin.control.region.meanlaw).
        scan_plan: the scanner's plan ("scanner"; lasertwin.control.region.scanplan).
        samples_per_frame: the scanner's reference samples per 10 ms frame ("scanner"; 1-4096;
            each is one heat sub-step of the bench, which sets the trial's cost).
    """

    method: str = "planned"
    scan: ScanConfig = ScanConfig()
    planner: PlannerConfig = PlannerConfig()
    planner_tissue: Tissue | None = None
    ring: RegionMeanConfig = RegionMeanConfig()
    scan_plan: ScanPlanConfig = ScanPlanConfig()
    samples_per_frame: int = 16

    def __post_init__(self) -> None:
        check.choice("method", self.method, METHODS)
        if not isinstance(self.scan_plan, ScanPlanConfig):
            raise ParameterError("scan_plan", self.scan_plan, "a lasertwin.control.region.scanplan.ScanPlanConfig")
        n = check.integer("samples_per_frame", self.samples_per_frame, 1, "an integer in [1, 4096]")
        if n > 4096:
            raise ParameterError("samples_per_frame", n, "an integer in [1, 4096]")
        if self.planner_tissue is not None and not isinstance(self.planner_tissue, Tissue):
            raise ParameterError("planner_tissue", self.planner_tissue, "None or a lasertwin.physics.tissue.Tissue")


@dataclass(frozen=True)
class RegionConfig:
    """Everything one region trial needs.

    Attributes:
        bench: the physics (lasertwin.bench.config.BenchConfig; default :data:`REGION_BENCH`).
            ``grid`` None: :func:`region_grid` of the task's region and margin; ``aim_xy_m``
            None: the region's centroid (where the camera's window and the interlock centre);
            ``beam.power_w`` is the ring scan's constant power.  The region task scans the beam
            on the full bench: ``moving_beam`` must be True and ``fidelity`` "full".
        task: the goal and its figures (:class:`RegionTaskConfig`).
        controller: the law (:class:`RegionControllerConfig`).
    """

    __legacy_paths__ = LEGACY_PATHS

    bench: BenchConfig = REGION_BENCH
    task: RegionTaskConfig = RegionTaskConfig()
    controller: RegionControllerConfig = RegionControllerConfig()

    def __post_init__(self) -> None:
        if not isinstance(self.bench, BenchConfig):
            raise ParameterError("bench", self.bench, "a lasertwin.bench.config.BenchConfig")
        if not self.bench.moving_beam:
            raise ParameterError("bench.moving_beam", False,
                                 "True: the region task scans the beam (start from lasertwin.apps.region.trial.REGION_BENCH)")
        if self.bench.fidelity != "full":
            raise ParameterError("bench.fidelity", self.bench.fidelity, "'full': the region task moves the beam laterally")
        if not isinstance(self.task, RegionTaskConfig):
            raise ParameterError("task", self.task, "a lasertwin.apps.region.trial.RegionTaskConfig")
        if not isinstance(self.controller, RegionControllerConfig):
            raise ParameterError("controller", self.controller, "a lasertwin.apps.region.trial.RegionControllerConfig")
        check_reachable(self.task.profile, self.bench.specimen.initial_temperature_c)

    def bench_config(self) -> BenchConfig:
        """The bench this trial runs on: ``bench`` with the task's grid and aim point filled in
        where it leaves them to the task."""
        b, t = self.bench, self.task
        grid = b.grid if b.grid is not None else region_grid(t.region, t.margin_m)
        c = t.region.centroid_m
        aim = b.aim_xy_m if b.aim_xy_m is not None else (float(c[0]), float(c[1]))
        if self.controller.method != "scanner" or b.scanner is not None:
            return replace(b, grid=grid, aim_xy_m=aim)
        # the scanner method's default head, and the camera's detector lag on at its typical 10 ms
        # (docs/parameters.md): under a scanned spot each pixel pulses within the frame, and the
        # microbolometer's reading is what the interlock and the planner see of it
        cam = b.camera if b.camera.detector_time_constant_s > 0 else replace(b.camera, detector_time_constant_s=SCANNER_DETECTOR_TAU_S)
        return replace(b, grid=grid, aim_xy_m=aim, scanner=SCANNER_HEAD, camera=cam)


@dataclass
class RegionResult:
    """Series (one row per 10 ms tick), dose maps, snapshots and metrics of one region trial.

    ``series``: :data:`lasertwin.tasks.region.task.REGION_COLUMNS`, band_<j>_true_c and the
    controller's state.  ``histogram_times_s``/``histograms``: the disc's area fractions per
    bin of :data:`lasertwin.tasks.region.task.HISTOGRAM_EDGES_C` (offsets from the target [K]).
    """

    config: RegionConfig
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
    interlock: dict[str, Any] | None = None
    energy: Any = None
    final_surface_c: np.ndarray | None = None
    final_cycle_surface_c: np.ndarray | None = None
    histogram_times_s: np.ndarray | None = None
    histograms: np.ndarray | None = None
    design: dict[str, Any] | None = None
    #: the scanner's reference spot path within each tick, (n_ticks, n_sub, 2) [m], specimen frame
    #: (the aim plus the pattern's offsets); None for the arm's methods
    scan_path_m: np.ndarray | None = None


_BANKS: dict[str, list[ResponseBank]] = {}


def planner_banks(config: RegionConfig, zones: RegionZones, n_intervals: int, scan: RingScan) -> list[ResponseBank]:
    """The planner's response banks (one per candidate spot radius) for ``config``, built on its
    model tissue and kept for the process (trials of one tissue share them)."""
    ctrl, task, specimen = config.controller, config.task, config.bench.specimen
    pc = ctrl.planner.for_tissue(specimen.name)
    tissue = ctrl.planner_tissue
    if tissue is None:
        tissue = get_tissue(specimen.name) if specimen.name in TISSUE_NAMES else specimen
    boundary = config.bench.boundary
    key = repr((tissue, task.region.as_dict(), pc, task.margin_m, n_intervals, boundary, scan.config,
                scan.max_accel_m_per_s2, scan.max_speed_m_per_s))
    hit = _BANKS.get(key)
    if hit is None:
        hit = [ResponseBank(tissue, task.region, zones, pc.ring_s, w, pc.interval_s, n_intervals, pc.cell_m, boundary,
                            scan, pc.ripple_cycles)
               for w in pc.spot_radii_m]
        if len(_BANKS) >= 8:
            _BANKS.pop(next(iter(_BANKS)))
        _BANKS[key] = hit
    return hit


class RegionTrial:
    """One region trial on the bench (module docstring).

    Args:
        config: the trial.
        robot: a PandaTwin for ``config.bench.robot`` to reuse (None: build one).
    """

    def __init__(self, config: RegionConfig, robot: PandaTwin | None = None) -> None:
        if not isinstance(config, RegionConfig):
            raise ParameterError("config", config, "a lasertwin.apps.region.trial.RegionConfig")
        self.config = config
        bench_cfg = config.bench_config()
        task, ctrl = config.task, config.controller
        grid = bench_cfg.grid
        self.grid = grid
        self.bench = Bench(bench_cfg, robot)
        self.robot = self.bench.robot
        rc = self.robot.config
        dt = self.bench.frame_period_s
        initial_c = bench_cfg.specimen.initial_temperature_c
        region, profile, beam = task.region, task.profile, bench_cfg.beam
        self.design = None
        if ctrl.method == "planned":
            pc = ctrl.planner.for_tissue(bench_cfg.specimen.name)
            scan_cfg = replace(ctrl.scan, ring_s=pc.ring_s, accel_fraction=pc.turn_accel_fraction, spin_up_s=pc.spin_up_s)
            self.scan = RingScan(region, scan_cfg, rc.max_accel_m_per_s2, rc.max_speed_m_per_s)
            zones = RegionZones(region, pc.n_inside_bands, pc.outside_edges_m, task.margin_m)
            n_int = int(math.ceil(profile.duration_s / pc.interval_s)) + pc.horizon_intervals + 1
            banks = planner_banks(config, zones, n_int, self.scan)
            laser_max = bench_cfg.laser.max_power_w
            p_max = laser_max if pc.max_power_w is None else min(pc.max_power_w, laser_max)
            transmission = 1.0 - float(normal_reflectance())
            design = design_plan(banks, profile, initial_c, pc, p_max, transmission, self.scan.set_time_shares)
            shares = self.scan.time_shares()
            planner = RegionPlanner(pc, design.bank, shares, transmission, p_max, profile, initial_c, design.plan_w)
            self.controller: Any = PlannedController(planner, design, self.scan, beam, dt, p_max)
            self.design = design
            state_cols = tuple(f"ring_power_{j}_w" for j in range(self.scan.n_rings)) + tuple(
                f"gain_{b}" for b in range(zones.n_zones))
        elif ctrl.method == "scanner":
            pc = ctrl.scan_plan.planner
            zones = RegionZones(region, pc.n_inside_bands, pc.outside_edges_m, task.margin_m)
            n_int = int(math.ceil(profile.duration_s / pc.interval_s)) + pc.horizon_intervals + 1
            laser_max = bench_cfg.laser.max_power_w
            p_max = laser_max if pc.max_power_w is None else min(pc.max_power_w, laser_max)
            transmission = 1.0 - float(normal_reflectance())
            plan = scanner_plan(config, zones, n_int, bench_cfg.scanner, transmission, p_max, dt)
            design = plan.design
            planner = RegionPlanner(pc, plan.bank, plan.duty, transmission, p_max, profile, initial_c, design.plan_w)
            c = region.centroid_m
            self.controller = ScannerController(planner, plan, (float(c[0]), float(c[1])),
                                                spot_distance_m(beam, plan.spot_radius_m), dt, p_max, transmission,
                                                ctrl.samples_per_frame, servo_delay_s(bench_cfg.scanner),
                                                bench_cfg.scanner.reference_hold)
            self.design = design
            self.scan_plan = plan
            # the cycle-averaged figures average whole figures: at least one frame
            self.scan = ScanFigures(max(plan.pattern.period_s, dt))
            state_cols = tuple(f"zone_power_{j}_w" for j in range(plan.duty.size)) + tuple(
                f"gain_{b}" for b in range(zones.n_zones))
        else:
            zones = None
            self.scan = RingScan(region, ctrl.scan, rc.max_accel_m_per_s2, rc.max_speed_m_per_s)
            inner = RegionMeanLaw(ctrl.ring, self.scan, beam, grid, self.robot.focus_range_m)
            self.controller = DefocusController(inner, profile, initial_c, dt, self.robot.focus_range_m)
            state_cols = ("a_T", "a_f", "a_r") + tuple(f"dwell_{j}" for j in range(self.scan.n_rings))
        # the task's logged annuli: the planner's inside bands (its rings may lie beyond the
        # boundary), or the ring scan's own annuli
        edges = zones.s_edges if zones is not None else self.scan.band_edges()
        self.scan_plan = getattr(self, "scan_plan", None)
        self.task = RegionTask(region, profile, initial_c, grid, task.margin_m, self.scan.period_s, zones,
                               edges, task.arrhenius, task.depth_dose_period_s, state_columns=state_cols,
                               snapshot_period_s=task.snapshot_period_s)

    @property
    def solver(self) -> Any:
        return self.bench.solver

    def run(self, progress: Callable[[float], None] | None = None) -> RegionResult:
        cfg = self.config
        res = run(self.bench, self.task, self.controller, progress=progress)
        task = self.task
        snaps = task.snapshots
        metrics = res.metrics
        metrics["lateral_limited_fraction"] = self.robot.lateral_limited_periods / max(1, len(res.series["time_s"]))
        metrics["wall_time_s"] = res.wall_time_s
        design = None
        if self.design is not None:
            d = self.design
            metrics["design_wall_s"] = d.wall_s
            metrics["bank_build_s"] = float(d.bank.build_s)
            design = {"spot_radius_m": d.bank.spot_radius_m, "shares": d.shares.tolist(), "cost_k": d.cost_k,
                      "costs_k": {f"{k:g}": v for k, v in d.costs_k.items()}, "ring_s": d.bank.ring_s.tolist(),
                      "time_shares": self.scan.time_shares().tolist()}
            sp = self.scan_plan
            if sp is not None:
                design.update(pattern=sp.name, pattern_config=repr(sp.pattern), rate_hz=sp.pattern.rate_hz,
                              swing_by_rate_k={f"{k:g}": v for k, v in sp.swing_by_rate_k.items()}, costs_k=sp.costs_k,
                              final_sd_k=sp.final_sd_k,
                              zone_edges_m=sp.zone_edges_m.tolist(), duty=sp.duty.tolist(),
                              hold_zone_power_w=sp.hold_zone_power_w.tolist(), plan_wall_s=sp.wall_s, **sp.notes)
                metrics["scan_plan_wall_s"] = sp.wall_s
                metrics["scan_plan_cpu_s"] = sp.cpu_s
        g = self.grid
        sd = task.surface_dose
        return RegionResult(
            config=cfg, series=res.series, metrics=metrics, surface_x_m=g.x_centres_m.copy(), surface_y_m=g.y_centres_m.copy(),
            cem43_surface_min=sd.cem43_min, omega_surface=sd.omega, peak_surface_c=sd.peak_c,
            depth_x_m=task.depth_x_m, depth_z_m=task.depth_z_m, cem43_depth_min=task.depth_dose.cem43_min,
            omega_depth=task.depth_dose.omega, snapshots=snaps, status=res.status, wall_time_s=res.wall_time_s,
            ring_s=self.scan.s_rings.copy(), interlock=res.interlock, energy=res.energy,
            final_surface_c=task.final_surface_c, final_cycle_surface_c=task.final_cycle_surface_c,
            histogram_times_s=np.array(task.histogram_times_s), histograms=np.array(task.histograms), design=design,
            scan_path_m=self._scan_path(),
        )

    def _scan_path(self) -> np.ndarray | None:
        paths = getattr(self.controller, "frame_paths", None)
        if not paths:
            return None
        return np.stack(paths) + np.asarray(self.controller.centre, dtype=np.float32)[None, None, :]


def run_region_trial(config: RegionConfig, robot: PandaTwin | None = None, **kwargs: Any) -> RegionResult:
    """Build and run one region trial."""
    return RegionTrial(config, robot).run(**kwargs)
