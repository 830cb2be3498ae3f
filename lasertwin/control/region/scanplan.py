"""Planning a galvanometer scan on the linear twin: which pattern, under which spot, at which rate,
and the power per radial zone of the pattern.

Why it works
------------
With constant properties Eq. 1 is linear, so over times long against a pattern's period the
surface answers the pattern's time-averaged irradiance, and the swing about it is a separate,
periodic term.  A pattern whose laser power is its own power fraction times a power P_k per
radial zone k of the spot's path has the time average sum_k c_k P_k M_k
(:mod:`lasertwin.control.region.patterns.coverage`: M_k the zone's map normalised to 1 W, c_k its
duty), so each zone is one source of the planner's response bank
(:class:`lasertwin.control.region.bank.ResponseBank` with ``sources``), exactly as a ring of the
arm's scan is, with q_k = c_k (1 - R) P_k the zone's time-averaged transmitted power bounded by
c_k (1 - R) P_max: the same bounded least squares (scipy's BVLS, :mod:`.lsq`) and the same
receding horizon on the camera's zone means (:class:`lasertwin.control.region.planner.RegionPlanner`).

The choice (:func:`plan_scan`):

1. every candidate pattern under every candidate spot radius gets its bank and its open-loop
   design over the whole profile on the nominal model (:func:`lasertwin.control.region.design.design_plan`);
   the lowest cost wins: the area-weighted RMS error of the disc's bands against r(t), plus the
   spatial SD of the model's disc at the end, point by point (:attr:`ScanCandidate.cost_k`);
   the time average does not depend on the rate, so the rate plays no part here;
2. the rate: the winner's swing about its average at the hold's planned zone powers, in closed
   form (:func:`lasertwin.control.region.patterns.swing_k`) at points over the disc and its rim,
   falls with the rate; the slowest candidate rate whose largest swing is within
   ``swing_budget_k`` and that ``feasible`` (the scanner's limits) allows is taken, or, if none
   is within the budget, the fastest feasible one.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Any, Callable

import numpy as np

from lasertwin.common import validate as check
from lasertwin.common.blas import one_blas_thread
from lasertwin.exceptions import ParameterError
from lasertwin.physics.bioheat import BioheatSolver, Boundary, Grid
from lasertwin.physics.tissue import Tissue
from lasertwin.tasks.region.geometry import Region
from lasertwin.tasks.region.measurement import RegionZones
from lasertwin.tasks.spot import Profile
from .bank import ResponseBank
from .design import Design, design_plan
from .patterns import PATTERNS, CirclePattern, RingsPattern, ScanPattern, SpiralPattern, swing_k, zone_duty, zone_maps, zone_of
from .planconfig import PlannerConfig

__all__ = ["ScanPlanConfig", "ScanCandidate", "ScanPlan", "make_pattern", "candidate_patterns", "pattern_zone_edges_m",
           "plan_scan",
           "disc_points_m", "SCAN_PLANNER", "WIDE_SCAN_PLAN"]

#: The receding horizon's settings for the scanner: the planned method's (0.5 s re-plans over a
#: 6 s horizon, its ceilings at 45 degC on the bands beyond the margin and on the margin's line),
#: with 8 bands inside the disc (the spread goal is 0.5 K, so the bands are 0.6 mm wide) and no
#: peak rows (they hold the arm's slow circling spot; the scanner's swing is bounded by the rate
#: instead), and 6 s blocks in the open-loop design (it only ranks the candidates; the horizon
#: re-plans every 0.5 s).  ``ring_s`` and ``spot_radii_m`` are the scan plan's, not these.
SCAN_PLANNER = PlannerConfig(n_inside_bands=8, peak_rows=False, ripple_cycles=0.0, design_block_s=6.0)


@dataclass(frozen=True)
class ScanPlanConfig:
    """Settings of the scan planner (module docstring).

    Attributes:
        patterns: candidate pattern names (:data:`lasertwin.control.region.patterns.PATTERNS`).
        spot_radii_m: candidate 1/e^2 spot radii on the tissue [m].
        rates_hz: candidate repetition rates [Hz], each a whole number of figures per 10 ms
            camera frame or a whole number of frames per figure (so that a cycle average spans
            whole figures).
        n_zones: radial zones of the path, the planner's sources (for the rings: one per ring).
        swing_budget_k: the largest swing about the time average the rate is chosen for [K].
        planner: the receding horizon's settings (:data:`SCAN_PLANNER`).
        samples_per_period: samples of one period for the zone maps and the swing.
        ring_counts: the rings' candidate counts, one candidate each (empty: one ring per zone,
            ``n_zones``, named "rings"; else named "rings<n>").
        circle_s: the circle's candidate radii as fractions of R, one candidate each ("circle<s>").
        spiral_turns: the spiral's candidate turns, one candidate each (empty: its default,
            named "spiral"; else "spiral<turns>").
        rank_by_swing: False: the candidates are ranked by their cost on the model and the rate
            is chosen for the winner alone.  True: every candidate gets its rate first, and its
            closed-form swing at that rate beyond ``swing_budget_k`` is added to its cost, so a
            pattern that is flat on average but that the mirrors can only draw slowly loses to
            one a little less flat that they draw fast enough.
    """

    patterns: tuple[str, ...] = ("rings", "spiral", "raster", "lissajous")
    spot_radii_m: tuple[float, ...] = (0.75e-3, 1.0e-3)
    rates_hz: tuple[float, ...] = (10.0, 20.0, 25.0, 50.0, 100.0, 200.0)
    n_zones: int = 8
    swing_budget_k: float = 0.4
    planner: PlannerConfig = SCAN_PLANNER
    samples_per_period: int = 2048
    ring_counts: tuple[int, ...] = ()
    circle_s: tuple[float, ...] = (0.5,)
    spiral_turns: tuple[float, ...] = ()
    rank_by_swing: bool = False

    def __post_init__(self) -> None:
        if not self.patterns or any(p not in PATTERNS for p in self.patterns):
            raise ParameterError("patterns", self.patterns, f"one or more of {tuple(PATTERNS)}")
        w = check.array("spot_radii_m", self.spot_radii_m, (None,), min_value=0.0, unit="m")
        if w.size < 1 or float(w.min()) < 2e-4 or float(w.max()) > 5e-3:
            raise ParameterError("spot_radii_m", list(self.spot_radii_m), "one or more radii in [0.2e-3, 5e-3] m")
        r = check.array("rates_hz", self.rates_hz, (None,), min_value=0.0, unit="Hz")
        if r.size < 1 or np.any(np.diff(r) <= 0) or r[0] < 1.0 or r[-1] > 5000.0:
            raise ParameterError("rates_hz", list(self.rates_hz), "increasing rates in [1, 5000] Hz")
        for f in r:
            per_frame = f * 0.01
            if not (abs(per_frame - round(per_frame)) < 1e-9 or abs(1.0 / per_frame - round(1.0 / per_frame)) < 1e-9):
                raise ParameterError("rates_hz", float(f), "a whole number of figures per 10 ms frame or of frames per figure")
        n = check.integer("n_zones", self.n_zones, 1, "an integer in [1, 16]")
        if n > 16:
            raise ParameterError("n_zones", n, "an integer in [1, 16]")
        check.positive("swing_budget_k", self.swing_budget_k, "K")
        if not isinstance(self.planner, PlannerConfig):
            raise ParameterError("planner", self.planner, "a lasertwin.control.region.planconfig.PlannerConfig")
        check.integer("samples_per_period", self.samples_per_period, 64)
        for k in self.ring_counts:
            if check.integer("ring_counts", k, 1, "integers in [1, 16]") > 16:
                raise ParameterError("ring_counts", list(self.ring_counts), "integers in [1, 16]")
        for v in self.circle_s:
            check.in_range("circle_s", v, 0.0, 1.0)
        for v in self.spiral_turns:
            check.in_range("spiral_turns", v, 1.0, 64.0)
        if not isinstance(self.rank_by_swing, bool):
            raise ParameterError("rank_by_swing", self.rank_by_swing, "True or False")


#: The wide candidates: spot radii of 1-4 mm (d_f 0.05-0.20 m on the paper's beam, well inside the
#: arm's reach of 0.01-0.55 m), few rings, one circle (an offset spot turning, or at s = 0 a still
#: spot), spirals of few turns, and rates up to 1 kHz, ranked with their swing at the rate the
#: mirrors follow (``rank_by_swing``).  Why: a point's swing per pass scales like the zone power
#: / (w f L) (w the spot radius, f the figure's rate, L the path's length per figure), and the
#: mirrors' tracking error is judged against a quarter of w; a wider spot needs fewer rings and a
#: lower rate, which the mirrors can follow, at the cost of the disc's edge and the 2 mm margin
#: (docs/region.md, "A wider spot").
WIDE_SCAN_PLAN = ScanPlanConfig(
    patterns=("rings", "circle", "spiral"),
    spot_radii_m=(1.0e-3, 1.5e-3, 2.0e-3, 2.5e-3, 3.0e-3, 3.5e-3, 4.0e-3),
    rates_hz=(10.0, 20.0, 25.0, 50.0, 100.0, 200.0, 300.0, 500.0, 1000.0),
    ring_counts=(1, 2, 3, 4, 8), circle_s=(0.0, 0.25, 0.5, 0.7), spiral_turns=(1.0, 2.0, 3.0), rank_by_swing=True)


def make_pattern(name: str, radius_m: float, rate_hz: float, n_zones: int) -> ScanPattern:
    """The candidate ``name`` over the disc of ``radius_m`` [m] at ``rate_hz``: the pattern's
    defaults, and for the rings one ring per zone."""
    cls = PATTERNS[check.choice("pattern", name, tuple(PATTERNS))]
    if cls is RingsPattern:
        return RingsPattern(radius_m=radius_m, rate_hz=rate_hz, n_rings=n_zones)
    return cls(radius_m=radius_m, rate_hz=rate_hz)


def candidate_patterns(config: ScanPlanConfig, radius_m: float, rate_hz: float) -> list[tuple[str, ScanPattern]]:
    """(name, pattern) of every candidate pattern of ``config`` over the disc of ``radius_m`` [m]
    at ``rate_hz``: each of ``patterns``, the rings once per ``ring_counts``, the circle once per
    ``circle_s``, the spiral once per ``spiral_turns`` (:class:`ScanPlanConfig`)."""
    out: list[tuple[str, ScanPattern]] = []
    for name in config.patterns:
        if name == "rings" and config.ring_counts:
            out += [(f"rings{n}", RingsPattern(radius_m=radius_m, rate_hz=rate_hz, n_rings=int(n))) for n in config.ring_counts]
        elif name == "circle":
            out += [(f"circle{s:g}", CirclePattern(radius_m=radius_m, rate_hz=rate_hz, ring_s=float(s))) for s in config.circle_s]
        elif name == "spiral" and config.spiral_turns:
            out += [(f"spiral{n:g}", SpiralPattern(radius_m=radius_m, rate_hz=rate_hz, turns=float(n)))
                    for n in config.spiral_turns]
        else:
            out.append((name, make_pattern(name, radius_m, rate_hz, config.n_zones)))
    return out


def pattern_zone_edges_m(pattern: ScanPattern, n_zones: int) -> np.ndarray:
    """The radial zones of a pattern's path [m]: the rings' own annuli (the circle's one zone),
    or ``n_zones`` annuli of equal area out to the disc's radius (a lit spot never lies beyond
    it), which are narrower towards the rim, where a disc held at one temperature needs its flux
    to rise (the lateral loss outward), and which a uniform pattern lights for equal times."""
    if isinstance(pattern, (RingsPattern, CirclePattern)):
        return pattern.annulus_edges_m
    return pattern.radius_m * np.sqrt(np.arange(n_zones + 1) / n_zones)


def disc_points_m(radius_m: float, spacing_m: float = 0.25e-3) -> np.ndarray:
    """(n, 2) points on a square lattice of ``spacing_m`` [m] within the disc (offsets from its
    centre), where the swing is evaluated."""
    a = np.arange(-radius_m, radius_m + 1e-12, spacing_m)
    X, Y = np.meshgrid(a, a, indexing="ij")
    keep = np.hypot(X, Y) <= radius_m + 1e-12
    return np.column_stack([X[keep], Y[keep]])


@dataclass
class ScanCandidate:
    """One pattern under one spot: its zones' duties, its bank and its open-loop design."""

    name: str
    pattern: ScanPattern
    spot_radius_m: float
    zone_edges_m: np.ndarray
    duty: np.ndarray
    bank: ResponseBank
    design: Design
    #: the spatial SD [K] of the model's disc at the end of the profile under the design
    final_sd_k: float = float("nan")
    #: the model's surface [degC] on the bank's grid at the end of the profile under the design
    final_surface_c: np.ndarray | None = None
    #: the largest closed-form swing [K] at the hold's zone powers, per candidate rate
    swing_by_rate_k: dict[float, float] = field(default_factory=dict)
    #: the rate [Hz] chosen for this candidate (NaN: not yet, or none that the mirrors follow)
    rate_hz: float = float("nan")
    #: the hold's zone powers [W] the swing is taken at
    hold_zone_power_w: np.ndarray | None = None

    @property
    def cost_k(self) -> float:
        """The ranking: the design's band cost (the area-weighted RMS error of the bands against
        r(t) over the profile) plus the SD of the model's disc at the end, point by point (band
        means cannot see a pattern that is not round, such as a raster's hot first and last
        lines)."""
        return float(self.design.cost_k) + float(self.final_sd_k)

    def swing_excess_k(self, budget_k: float) -> float:
        """How far the swing at the chosen rate exceeds ``budget_k`` [K] (0 within it; infinite
        if the mirrors follow the pattern at no candidate rate)."""
        if not math.isfinite(self.rate_hz):
            return math.inf
        return max(0.0, self.swing_by_rate_k[self.rate_hz] - float(budget_k))


@dataclass
class ScanPlan:
    """What :func:`plan_scan` chose: the pattern at its rate, the spot, the zones' duties, the
    bank and design, the swing per candidate rate [K], and every candidate's cost and final
    spatial SD on the model [K]."""

    pattern: ScanPattern
    name: str
    spot_radius_m: float
    zone_edges_m: np.ndarray
    duty: np.ndarray
    bank: ResponseBank
    design: Design
    swing_by_rate_k: dict[float, float]
    costs_k: dict[str, float]
    final_sd_k: dict[str, float]
    hold_zone_power_w: np.ndarray
    wall_s: float = 0.0
    cpu_s: float = 0.0
    notes: dict[str, Any] = field(default_factory=dict)
    #: every candidate, in the order tried (their swings and rates only with ``rank_by_swing``)
    candidates: list[ScanCandidate] = field(default_factory=list)


def _candidate(name: str, pat: ScanPattern, w: float, region: Region, zones: RegionZones, config: ScanPlanConfig,
               tissue: Tissue, n_intervals: int, boundary: Boundary | None, profile: Profile, initial_c: float,
               max_power_w: float, transmission: float) -> ScanCandidate:
    pc = config.planner
    edges = pattern_zone_edges_m(pat, config.n_zones)
    duty = zone_duty(pat, edges, config.samples_per_period)
    lit = duty > 1e-9
    if not lit.all():
        raise ParameterError("n_zones", config.n_zones, f"zones that the {name} pattern lights (duties {duty.tolist()})")
    c = region.centroid_m

    def sources(grid: Grid) -> np.ndarray:
        m = zone_maps(pat, edges, grid.x_edges_m, grid.y_edges_m, c, w, config.samples_per_period)
        return m / duty[:, None, None]  # 1 W of time-averaged power per zone

    labels = tuple(0.5 * (edges[1:] + edges[:-1]) / region.radius_m)
    bank = ResponseBank(tissue, region, zones, labels, w, pc.interval_s, n_intervals, pc.cell_m, boundary, None, 0.0,
                        sources=sources)
    design = design_plan([bank], profile, initial_c, pc, max_power_w, transmission, lambda _shares: duty, passes=1)
    sd, surface = _final_surface(bank, sources, design, region, tissue, boundary)
    return ScanCandidate(name, pat, w, edges, duty, bank, design, sd, surface)


def _final_surface(bank: ResponseBank, sources: Callable[[Grid], np.ndarray], design: Design, region: Region,
                   tissue: Tissue, boundary: Boundary | None) -> tuple[float, np.ndarray]:
    """(the area-weighted spatial SD [K] over the disc, the surface [degC]) of the model at the
    end of the design's plan (the zones' maps times their planned powers, interval by interval,
    on the model's own solver)."""
    g = bank.grid
    maps = sources(g)
    solver = BioheatSolver(tissue, g, boundary)
    for q in design.plan_w:
        solver.step(bank.interval_s, np.maximum(np.tensordot(np.maximum(q, 0.0), maps, axes=1), 0.0))
    X, Y = np.meshgrid(g.x_centres_m, g.y_centres_m, indexing="ij")
    inside = region.contains(X, Y)
    a = np.outer(g.dx_m, g.dy_m)[inside]
    surface = solver.surface_temperature_c()
    v = surface[inside]
    m = float(np.sum(a * v) / a.sum())
    return float(np.sqrt(np.sum(a * (v - m) ** 2) / a.sum())), surface


def _hold_zone_power_w(cand: ScanCandidate, profile: Profile, transmission: float, max_power_w: float) -> np.ndarray:
    """The largest planned zone powers [W] of the hold (peak, before the pattern's fraction)."""
    d = cand.design
    dt = cand.bank.interval_s
    t_mid = dt * (np.arange(d.plan_w.shape[0]) + 0.5)
    hold = (t_mid >= profile.ramp_s) & (t_mid <= profile.duration_s)
    q_hold = d.plan_w[hold].max(axis=0) if hold.any() else d.plan_w.max(axis=0)
    return np.minimum(q_hold / (cand.duty * transmission), max_power_w)


def _choose_rate(cand: ScanCandidate, config: ScanPlanConfig, region: Region, tissue: Tissue, h_w_per_m2_k: float,
                 transmission: float, p_zone: np.ndarray,
                 feasible: Callable[[ScanPattern, float], bool]) -> tuple[dict[float, float], ScanPattern | None, ScanPattern | None]:
    """(the largest swing [K] per candidate rate, the slowest followed rate's pattern within the
    budget or None, the fastest followed one or None) of one candidate at its hold powers."""
    pts = disc_points_m(region.radius_m)
    swings: dict[float, float] = {}
    chosen = None
    fastest_ok = None
    for f in config.rates_hz:
        pat = replace(cand.pattern, rate_hz=float(f))
        n = config.samples_per_period
        t = (np.arange(n) + 0.5) * (pat.period_s / n)
        p_t = p_zone[zone_of(pat.offset_m(t), cand.zone_edges_m)]
        up, down = swing_k(tissue, h_w_per_m2_k, pat, pts, cand.spot_radius_m, p_t, transmission, n)
        swings[float(f)] = float(max(up.max(), down.max()))
        if not feasible(pat, cand.spot_radius_m):
            continue
        fastest_ok = pat
        if chosen is None and swings[float(f)] <= config.swing_budget_k:
            chosen = pat
    return swings, chosen, fastest_ok


def plan_scan(config: ScanPlanConfig, region: Region, zones: RegionZones, tissue: Tissue, n_intervals: int,
              boundary: Boundary | None, profile: Profile, initial_c: float, max_power_w: float, transmission: float,
              h_w_per_m2_k: float,
              feasible: Callable[[ScanPattern, float], bool] = lambda _p, _w: True,
              only: tuple[str, float] | None = None) -> ScanPlan:
    """Choose the pattern, its spot, its rate and its zone powers (module docstring).

    Args:
        config: the settings.
        region: the disc (a disc only: the patterns are round).
        zones: the camera's bands the planner closes on.
        tissue: the model's tissue (the nominal one).
        n_intervals: the bank's length in plan intervals.
        boundary: the model's face conditions.
        profile, initial_c: r(t) and its start [degC].
        max_power_w: the laser's limit [W].
        transmission: 1 - R.
        h_w_per_m2_k: the surface loss the swing's closed form takes [W/(m^2 K)].
        feasible: whether the scanner's mirrors follow a pattern under a spot radius [m] (the
            spot sets the head's distance from the tissue, hence the angles and rates).
        only: (candidate name, spot radius [m]) of an earlier plan's choice: that one candidate
            alone is designed and given its rate (the choice made once, on another start, and
            the powers and rate made for this one); None: every candidate of ``config``.
    """
    with one_blas_thread():  # small products by the thousand: threads only contend (half the CPU on 2 cores)
        return _plan_scan(config, region, zones, tissue, n_intervals, boundary, profile, initial_c, max_power_w,
                          transmission, h_w_per_m2_k, feasible, only)


def _plan_scan(config: ScanPlanConfig, region: Region, zones: RegionZones, tissue: Tissue, n_intervals: int,
               boundary: Boundary | None, profile: Profile, initial_c: float, max_power_w: float, transmission: float,
               h_w_per_m2_k: float, feasible: Callable[[ScanPattern, float], bool],
               only: tuple[str, float] | None) -> ScanPlan:
    t0 = time.perf_counter()
    c0 = time.process_time()
    if region.kind != "disc":
        raise ParameterError("region", region.as_dict(), "a disc (the scan patterns are round)")
    pairs = [(n, pat, float(w)) for n, pat in candidate_patterns(config, region.radius_m, config.rates_hz[0])
             for w in config.spot_radii_m]
    if only is not None:
        pairs = [(n, pat, w) for n, pat, w in pairs if n == only[0] and abs(w - float(only[1])) <= 1e-12]
        if not pairs:
            raise ParameterError("only", only, "a (name, spot radius [m]) among the config's candidates")
    cands = [_candidate(n, pat, w, region, zones, config, tissue, n_intervals, boundary, profile, initial_c,
                        max_power_w, transmission)
             for n, pat, w in pairs]
    picks: dict[int, tuple[ScanPattern | None, ScanPattern | None]] = {}
    if config.rank_by_swing:
        for i, c in enumerate(cands):
            c.hold_zone_power_w = _hold_zone_power_w(c, profile, transmission, max_power_w)
            c.swing_by_rate_k, chosen, fastest = _choose_rate(c, config, region, tissue, h_w_per_m2_k, transmission,
                                                              c.hold_zone_power_w, feasible)
            pick = chosen if chosen is not None else fastest
            c.rate_hz = float(pick.rate_hz) if pick is not None else float("nan")
            picks[i] = (chosen, fastest)
        i_best = min(range(len(cands)), key=lambda i: cands[i].cost_k + cands[i].swing_excess_k(config.swing_budget_k))
    else:
        i_best = min(range(len(cands)), key=lambda i: cands[i].cost_k)
    best = cands[i_best]
    d = best.design
    if i_best in picks:
        p_zone = best.hold_zone_power_w
        swings = best.swing_by_rate_k
        chosen, fastest_ok = picks[i_best]
    else:
        p_zone = _hold_zone_power_w(best, profile, transmission, max_power_w)
        swings, chosen, fastest_ok = _choose_rate(best, config, region, tissue, h_w_per_m2_k, transmission, p_zone, feasible)
        best.swing_by_rate_k, best.hold_zone_power_w = swings, p_zone
    if fastest_ok is None:
        raise ParameterError("rates_hz", list(config.rates_hz), f"a rate at which the scanner follows the {best.name} pattern")
    pattern = chosen if chosen is not None else fastest_ok
    best.rate_hz = float(pattern.rate_hz)
    return ScanPlan(pattern=pattern, name=best.name, spot_radius_m=best.spot_radius_m, zone_edges_m=best.zone_edges_m,
                    duty=best.duty, bank=best.bank, design=d, swing_by_rate_k=swings,
                    costs_k={f"{c.name}@{c.spot_radius_m * 1e3:g}mm": c.cost_k for c in cands},
                    final_sd_k={f"{c.name}@{c.spot_radius_m * 1e3:g}mm": c.final_sd_k for c in cands}, hold_zone_power_w=p_zone,
                    wall_s=time.perf_counter() - t0, cpu_s=time.process_time() - c0, notes={"within_budget": chosen is not None},
                    candidates=cands)
