"""One closed-loop region trial on the shared bench (robot, camera, moving-beam solver,
interlock, faults): :class:`RegionConfig` -> :class:`RegionTrial` -> :class:`RegionResult`.

The bench (:class:`lasertwin.bench.full.Bench`) owns the physics, the latency queue, the
pre-positioning, the interlock and the faults; :class:`lasertwin.tasks.region.task.RegionTask` owns the
goal and the figures; the controller is the planner's (``method="planned"``) or today's ring
scan (``"ring"``); :func:`lasertwin.loop.runner.run` is the loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, Callable

import numpy as np

from lasertwin.common import validate as check
from lasertwin.bench.full import Bench, BenchConfig, LaserConfig
from lasertwin.physics.bioheat import Boundary, Grid
from lasertwin.physics.camera import CameraConfig
from lasertwin.physics.dose import ARRHENIUS_SETS
from lasertwin.exceptions import ParameterError
from lasertwin.physics.faults import FaultConfig
from lasertwin.physics.optics import GaussianBeam, normal_reflectance
from lasertwin.physics.robot import PandaTwin, RobotConfig
from lasertwin.loop.runner import run
from lasertwin.physics.safety import SafetyConfig
from lasertwin.physics.tissue import TISSUE_NAMES, Tissue, get_tissue
from lasertwin.tasks.spot import Profile
from lasertwin.control.region.controller import DefocusController, PlannedController
from lasertwin.control.region.meanlaw import RegionMeanConfig, RegionMeanLaw
from lasertwin.tasks.region.geometry import Region
from lasertwin.tasks.region.measurement import RegionZones
from lasertwin.control.region.planner import PlannerConfig, RegionPlanner, ResponseBank, design_plan
from lasertwin.control.region.scan import RingScan, ScanConfig
from lasertwin.tasks.region.task import RegionTask

__all__ = ["METHODS", "region_grid", "RegionConfig", "RegionResult", "RegionTrial", "run_region_trial", "planner_banks"]

#: Region controllers: the planner's ring powers, or today's ring scan through the defocus.
METHODS = ("planned", "ring")


def region_grid(region: Region, margin_m: float = 2e-3, cell_m: float = 3e-4) -> Grid:
    """Solver grid for a region: uniform ``cell_m`` cells over the region, the margin and 2.5 mm
    more (centred on the specimen, so the core covers |x|, |y| <= that reach), growing by 25 %
    outward; the default depth grading (1 um top cell)."""
    c = region.centroid_m
    reach = float(np.max(np.abs(c))) + region.max_radius_m + margin_m + 2.5e-3
    return Grid.graded(core_half_width_m=reach, core_cell_m=cell_m, lateral_growth=1.25)


@dataclass(frozen=True)
class RegionConfig:
    """Everything one region trial needs.

    Attributes:
        region: the region (default the task's 10 mm disc at the specimen centre).
        margin_m: the margin beyond the region for the outside metrics [m].
        specimen, profile, beam, camera, robot, boundary, faults, safety: as in
            lasertwin.bench.full.BenchConfig (camera: a square window of ``roi_size_px`` around the
            region centre).  ``beam.power_w`` is the ring scan's constant power.
        laser: the laser's power limits and slew rate (lasertwin.bench.full.LaserConfig): 30 W, the
            rating of the paper's Sharplan 30C (a 30 W class surgical CO2 laser); 300 W/s, an
            assumption (no datasheet gives how fast the 30C follows a remote power command; a
            DC-excited CO2 tube follows its current within milliseconds), chosen slow: 0 to 30 W
            in 100 ms, still 3 W per 10 ms tick, so the power can change between two rings
            within one transfer.
        grid: solver grid (None: :func:`region_grid`).
        method: "planned" (lasertwin.control.region.planner) or "ring" (today's defocus ring scan).
        scan: the ring scan (for "planned" its rings are the planner's ``ring_s``).
        control: today's controller's settings ("ring").
        planner: the planner's settings ("planned").
        planner_tissue: the planner's model tissue (None: the nominal tissue of the specimen's
            type; the planner never sees the drawn specimen).
        arrhenius: constants of the damage integral (lasertwin.physics.dose.ARRHENIUS_SETS name).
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
    faults: FaultConfig = FaultConfig()
    safety: SafetyConfig = SafetyConfig()
    laser: LaserConfig = LaserConfig(slew_w_per_s=300.0)
    method: str = "planned"
    scan: ScanConfig = ScanConfig()
    control: RegionMeanConfig = RegionMeanConfig()
    planner: PlannerConfig = PlannerConfig()
    planner_tissue: Tissue | None = None
    arrhenius: str = "skin"
    depth_dose_period_s: float = 0.1
    snapshot_period_s: float = 0.5
    seed: int = 0

    def __post_init__(self) -> None:
        if not isinstance(self.region, Region):
            raise ParameterError("region", self.region, "a lasertwin.tasks.region.geometry.Region")
        if not isinstance(self.specimen, Tissue):
            raise ParameterError("specimen", self.specimen, "a lasertwin.physics.tissue.Tissue")
        check.in_range("margin_m", self.margin_m, 0.0, 0.02, "m")
        check.choice("method", self.method, METHODS)
        check.choice("arrhenius", self.arrhenius, tuple(ARRHENIUS_SETS))
        check.in_range("depth_dose_period_s", self.depth_dose_period_s, 0.01, 10.0, "s")
        check.in_range("snapshot_period_s", self.snapshot_period_s, 0.0, 100.0, "s")
        check.seed("seed", self.seed)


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


_BANKS: dict[str, list[ResponseBank]] = {}


def planner_banks(config: RegionConfig, zones: RegionZones, n_intervals: int, scan: RingScan) -> list[ResponseBank]:
    """The planner's response banks (one per candidate spot radius) for ``config``, built on its
    model tissue and kept for the process (trials of one tissue share them)."""
    pc = config.planner.for_tissue(config.specimen.name)
    tissue = config.planner_tissue
    if tissue is None:
        tissue = get_tissue(config.specimen.name) if config.specimen.name in TISSUE_NAMES else config.specimen
    key = repr((tissue, config.region.as_dict(), pc, config.margin_m, n_intervals, config.boundary, scan.config,
                scan.max_accel_m_per_s2, scan.max_speed_m_per_s))
    hit = _BANKS.get(key)
    if hit is None:
        hit = [ResponseBank(tissue, config.region, zones, pc.ring_s, w, pc.interval_s, n_intervals, pc.cell_m, config.boundary,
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
        robot: a PandaTwin for ``config.robot`` to reuse (None: build one).
    """

    def __init__(self, config: RegionConfig, robot: PandaTwin | None = None) -> None:
        if not isinstance(config, RegionConfig):
            raise ParameterError("config", config, "a lasertwin.apps.region.trial.RegionConfig")
        self.config = cfg = config
        grid = cfg.grid if cfg.grid is not None else region_grid(cfg.region, cfg.margin_m)
        self.grid = grid
        c = cfg.region.centroid_m
        self.bench = Bench(BenchConfig(
            specimen=cfg.specimen, beam=cfg.beam, camera=cfg.camera, robot=cfg.robot, grid=grid, boundary=cfg.boundary,
            faults=cfg.faults, safety=cfg.safety, laser=cfg.laser, seed=cfg.seed, aim_xy_m=(float(c[0]), float(c[1])),
            moving_beam=True), robot)
        self.robot = self.bench.robot
        rc = self.robot.config
        dt = self.bench.frame_period_s
        initial_c = cfg.specimen.initial_temperature_c
        self.design = None
        if cfg.method == "planned":
            pc = cfg.planner.for_tissue(cfg.specimen.name)
            scan_cfg = replace(cfg.scan, ring_s=pc.ring_s, accel_fraction=pc.turn_accel_fraction, spin_up_s=pc.spin_up_s)
            self.scan = RingScan(cfg.region, scan_cfg, rc.max_accel_m_per_s2, rc.max_speed_m_per_s)
            zones = RegionZones(cfg.region, pc.n_inside_bands, pc.outside_edges_m, cfg.margin_m)
            n_int = int(math.ceil(cfg.profile.duration_s / pc.interval_s)) + pc.horizon_intervals + 1
            banks = planner_banks(cfg, zones, n_int, self.scan)
            p_max = cfg.laser.max_power_w if pc.max_power_w is None else min(pc.max_power_w, cfg.laser.max_power_w)
            transmission = 1.0 - float(normal_reflectance())
            design = design_plan(banks, cfg.profile, initial_c, pc, p_max, transmission, self.scan.set_time_shares)
            shares = self.scan.time_shares()
            planner = RegionPlanner(pc, design.bank, shares, transmission, p_max, cfg.profile, initial_c, design.plan_w)
            self.controller: Any = PlannedController(planner, design, self.scan, cfg.beam, dt, p_max)
            self.design = design
            state_cols = tuple(f"ring_power_{j}_w" for j in range(self.scan.n_rings)) + tuple(
                f"gain_{b}" for b in range(zones.n_zones))
        else:
            zones = None
            self.scan = RingScan(cfg.region, cfg.scan, rc.max_accel_m_per_s2, rc.max_speed_m_per_s)
            inner = RegionMeanLaw(cfg.control, self.scan, cfg.beam, grid, self.robot.focus_range_m)
            self.controller = DefocusController(inner, cfg.profile, initial_c, dt, self.robot.focus_range_m)
            state_cols = ("a_T", "a_f", "a_r") + tuple(f"dwell_{j}" for j in range(self.scan.n_rings))
        # the task's logged annuli: the planner's inside bands (its rings may lie beyond the
        # boundary), or the ring scan's own annuli
        edges = zones.s_edges if zones is not None else self.scan.band_edges()
        self.task = RegionTask(cfg.region, cfg.profile, initial_c, grid, cfg.margin_m, self.scan.period_s, zones,
                               edges, cfg.arrhenius, cfg.depth_dose_period_s, state_columns=state_cols,
                               snapshot_period_s=cfg.snapshot_period_s)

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
        )


def run_region_trial(config: RegionConfig, robot: PandaTwin | None = None, **kwargs: Any) -> RegionResult:
    """Build and run one region trial."""
    return RegionTrial(config, robot).run(**kwargs)
