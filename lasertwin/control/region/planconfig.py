"""The planner's settings (see :mod:`lasertwin.control.region.planner`)."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from lasertwin.common import validate as check
from lasertwin.exceptions import ParameterError

__all__ = ["PlannerConfig"]


@dataclass(frozen=True)
class PlannerConfig:
    """Settings of the planner (module docstring).

    Attributes:
        ring_s: the scan's ring radii as fractions of R(theta) (increasing, in (0, 1.5]).  The
            default, one circle at 1.05 R under a 7 mm spot, is the layout that missed the goal
            least on the model with the margin's line held at 45 degC
            (``experiments/region_design.py``; README, "Region heating").
        spot_radii_m: candidate 1/e^2 spot radii on the tissue [m]; the design picks one.
        interval_s: plan interval and re-plan period [s].
        horizon_s: receding horizon [s].
        block_intervals: intervals per decision block within the horizon (move blocking).
        design_block_s: decision block of the open-loop design [s].
        n_inside_bands: annuli of the region (equal in s).
        outside_edges_m: bands of the distance outside the region [m].
        outside_limit_c: ceiling of the band means beyond the margin [degC].
        line_limit_c: ceiling of each point of the margin's line (the cells just beyond the
            margin, where the goal's "hottest point beyond the margin" lies), the moving spot's
            ripple there included [degC]; None: no ceiling on the line (the band means only).
        outside_weight: weight of the ceilings' hinge rows against the inside rows (whose
            weights are 1 to ``mean_weight``): large, so that a ceiling is broken by at most
            about 1e-4 of the inside rows' residual, i.e. it acts as a constraint.
        smooth_weight_k2_per_w2: penalty on a change of q between blocks [K^2/W^2].
        gain_time_s: time constant of the per-band gain estimate [s].
        gain_bounds: bounds of the per-band gain.
        gain_min_rise_k: the gain is updated only where the model's rise exceeds this [K].
        min_share: the least dwell share of any ring.
        cell_m: lateral cell of the planner's grid [m].
        max_power_w: the planner's own ceiling on the laser power [W] (None: the laser's).
        peak_excess_k: the hottest surface point may pass r(t)'s target by at most this [K].
        peak_rows: hold the hottest point under ``target + peak_excess_k`` point by point: each
            point near the path that no other bounds from above gets a ceiling row, its
            time-averaged rise plus its own ripple times the lit ring's power
            (:attr:`lasertwin.control.region.bank.ResponseBank.g_peak`).  The hottest ripple lies under
            the path, where the average is below r(t), so this leaves the power that the cap
            below takes away.  False: the cap (the laser's power bounded by
            (target + peak_excess_k - r - hot_excess_k) / ripple_k_per_w).
        hot_excess_k: with ``peak_rows`` False, the cycle-averaged hottest point is taken this far
            above r(t) [K]; the rest of ``target + peak_excess_k`` is left to the moving spot's
            ripple.
        ripple_cycles: scan cycles simulated on the model for the ripple (0: no ripple cap).
        mean_weight: weight of the region mean's row against the area-weighted band rows.
        turn_accel_fraction: share of the robot's acceleration limit the scan's rings turn at
            (a circle has no transfers, and the servos follow it without overshoot).
        spin_up_s: the scan's spin-up from rest [s] (:class:`lasertwin.control.region.scan.ScanConfig`):
            a 0.116 m/s circle cannot start at speed without the spot lagging > 1 mm, which trips
            the interlock's spot-offset check.
        tissue_layouts: (tissue name, ring_s, spot_radii_m) entries that replace ``ring_s`` and
            ``spot_radii_m`` for specimens of that tissue class (:meth:`for_tissue`), e.g. a
            layout chosen on the class's nominal model with ``experiments/region_design.py``.
            Default empty: one layout for every tissue (the README's "Region heating" gives
            what bone's own layout did on the plant).
    """

    ring_s: tuple[float, ...] = (1.05,)
    spot_radii_m: tuple[float, ...] = (7.0e-3,)
    interval_s: float = 0.5
    horizon_s: float = 6.0
    block_intervals: int = 2
    design_block_s: float = 2.0
    n_inside_bands: int = 5
    outside_edges_m: tuple[float, ...] = (0.0, 1e-3, 2e-3, 3e-3, 4.5e-3)
    outside_limit_c: float = 45.0
    line_limit_c: float | None = 45.0
    outside_weight: float = 1e4
    smooth_weight_k2_per_w2: float = 2.0
    gain_time_s: float = 4.0
    gain_bounds: tuple[float, float] = (0.5, 2.0)
    gain_min_rise_k: float = 2.0
    min_share: float = 0.05
    cell_m: float = 5e-4
    max_power_w: float | None = None
    peak_excess_k: float = 5.0
    peak_rows: bool = True
    hot_excess_k: float = 0.0
    ripple_cycles: float = 1.5
    mean_weight: float = 4.0
    turn_accel_fraction: float = 0.8
    spin_up_s: float = 0.3
    tissue_layouts: tuple[tuple[str, tuple[float, ...], tuple[float, ...]], ...] = ()

    def __post_init__(self) -> None:
        s = check.array("ring_s", self.ring_s, (None,), min_value=0.0)
        if s.size < 1 or s.size > 12 or s[0] <= 0.0 or s[-1] > 1.5 or np.any(np.diff(s) <= 0):
            raise ParameterError("ring_s", list(self.ring_s), "1-12 increasing fractions in (0, 1.5]")
        w = check.array("spot_radii_m", self.spot_radii_m, (None,), min_value=0.0, unit="m")
        if w.size < 1 or float(w.min()) < 2e-4 or float(w.max()) > 0.02:
            raise ParameterError("spot_radii_m", list(self.spot_radii_m), "one or more radii in [0.2e-3, 0.02] m")
        dt = check.in_range("interval_s", self.interval_s, 0.05, 5.0, "s")
        check.in_range("horizon_s", self.horizon_s, dt, 60.0, "s")
        if isinstance(self.block_intervals, bool) or not isinstance(self.block_intervals, (int, np.integer)) \
                or not 1 <= self.block_intervals <= 20:
            raise ParameterError("block_intervals", self.block_intervals, "an integer in [1, 20]")
        check.in_range("design_block_s", self.design_block_s, dt, 30.0, "s")
        check.in_range("outside_limit_c", self.outside_limit_c, 0.0, 100.0, "degC")
        if self.line_limit_c is not None:
            check.in_range("line_limit_c", self.line_limit_c, 0.0, 100.0, "degC")
        check.non_negative("outside_weight", self.outside_weight)
        check.non_negative("smooth_weight_k2_per_w2", self.smooth_weight_k2_per_w2, "K^2/W^2")
        check.positive("gain_time_s", self.gain_time_s, "s")
        lo, hi = (check.positive(f"gain_bounds[{i}]", v) for i, v in enumerate(self.gain_bounds))
        if not lo <= 1.0 <= hi:
            raise ParameterError("gain_bounds", self.gain_bounds, "lo <= 1 <= hi, both > 0")
        check.non_negative("gain_min_rise_k", self.gain_min_rise_k, "K")
        check.in_range("min_share", self.min_share, 0.0, 1.0 / s.size)
        check.in_range("cell_m", self.cell_m, 1e-4, 2e-3, "m")
        if self.max_power_w is not None:
            check.positive("max_power_w", self.max_power_w, "W")
        check.in_range("peak_excess_k", self.peak_excess_k, 0.0, 50.0, "K")
        if not isinstance(self.peak_rows, bool):
            raise ParameterError("peak_rows", self.peak_rows, "True or False")
        check.in_range("hot_excess_k", self.hot_excess_k, 0.0, 50.0, "K")
        check.in_range("ripple_cycles", self.ripple_cycles, 0.0, 20.0)
        check.non_negative("mean_weight", self.mean_weight)
        check.in_range("turn_accel_fraction", self.turn_accel_fraction, 0.05, 0.9)
        check.in_range("spin_up_s", self.spin_up_s, 0.0, 5.0, "s")
        if not isinstance(self.tissue_layouts, tuple):
            raise ParameterError("tissue_layouts", self.tissue_layouts, "a tuple of (tissue name, ring_s, spot_radii_m)")
        for i, entry in enumerate(self.tissue_layouts):
            if not (isinstance(entry, tuple) and len(entry) == 3 and isinstance(entry[0], str)):
                raise ParameterError(f"tissue_layouts[{i}]", entry, "(tissue name, ring_s, spot_radii_m)")
            try:
                replace(self, ring_s=tuple(entry[1]), spot_radii_m=tuple(entry[2]), tissue_layouts=())  # checks them
            except (ParameterError, TypeError) as exc:
                raise ParameterError(f"tissue_layouts[{i}]", entry, f"a valid layout ({exc})") from None

    def for_tissue(self, name: str) -> "PlannerConfig":
        """These settings with ``name``'s entry of ``tissue_layouts`` in force (unchanged when
        the tissue has none)."""
        for tissue, rings, spots in self.tissue_layouts:
            if tissue == name:
                return replace(self, ring_s=tuple(rings), spot_radii_m=tuple(spots), tissue_layouts=())
        return self

    @property
    def horizon_intervals(self) -> int:
        return max(1, int(round(self.horizon_s / self.interval_s)))
