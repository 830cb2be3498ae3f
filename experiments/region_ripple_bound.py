"""The region goal's +-2 K band against the scan's own pulsing: a bound no controller
can beat, for one Gaussian spot turned on a circle under the arm's acceleration.

For each layout (spot radius w, circle radius rho = s R), the twin's own solver (nominal tissue,
the planner's grid) gives the time-averaged surface after 90 s at the constant power that brings
the disc's mean to the target; its spread (SD) and the hottest point 2 mm outside follow.  The
closed form of :mod:`lasertwin.control.region.ripple` gives each point's swing at the turning rate
(the fastest the arm allows at 0.8 of its 2.4 m/s^2, as the planned scan turns):
A(r) = |T/q| m(r) q_mean(r).  A point at mean deviation D(r) from the target is outside +-2 K
for the share of every turn where |D + A cos(phase)| > 2 K; the scan's pattern turns rigidly, so
at every instant the share of the disc's area outside the band is the area average of that
(taken at the best shift of the whole field within the goal's +-0.5 K on the mean), and the goal
("90 % of the area within +-2 K") needs it under 10 %.  Only the fundamental of the swing is
counted and the mean profile is the constant-power one (a controller changes its level, not
its shape, with one circle), so the share is a floor for that layout.

    python experiments/region_ripple_bound.py            # gelatin
"""

import argparse
import math

import numpy as np

from lasertwin.physics.bioheat import BioheatSolver
from lasertwin.physics.bioheat.grid import EFFECTIVE_SURFACE_H_W_PER_M2_K
from lasertwin.tasks.region.geometry import Region
from lasertwin.control.region.bank import planner_grid, ring_irradiance
from lasertwin.control.region.ripple import max_turn_rate_rad_per_s, periodic_surface_gain_k_per_w_m2, ring_modulation
from lasertwin.physics.tissue import TISSUE_NAMES, get_tissue

R_M, TARGET_C, BAND_K, MARGIN_M = 5e-3, 50.0, 2.0, 2e-3
ACCEL_M_PER_S2, SPEED_M_PER_S, TURN_FRACTION = 2.4, 0.3, 0.8
#: shifts of the whole field within the goal's +-0.5 K on the mean; the best one is kept
OFFSETS_K = np.linspace(-0.5, 0.5, 11)
PHASES = np.linspace(0.0, 2 * math.pi, 361)[:-1]


def _outside_share(dev_k: np.ndarray, swing_k: np.ndarray, area_m2: np.ndarray) -> float:
    """Area-weighted share of the turn during which dev + swing cos(phase) leaves +-BAND_K."""
    out = np.abs(dev_k[:, None] + swing_k[:, None] * np.cos(PHASES)[None, :]) > BAND_K
    return float((out.mean(axis=1) * area_m2).sum() / area_m2.sum())


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--tissue", default="gelatin", choices=TISSUE_NAMES)
    p.add_argument("--spots", default="4,5,6,7,8,10,12", help="spot radii [mm]")
    p.add_argument("--rings", default="0.6,0.8,0.9,1.0,1.05,1.1,1.2,1.3", help="circle radii as fractions of R")
    a = p.parse_args()
    tissue = get_tissue(a.tissue)
    region = Region.disc((0.0, 0.0), R_M)
    grid = planner_grid(region, 4.5e-3, 5e-4)
    x, y = np.meshgrid(grid.x_centres_m, grid.y_centres_m, indexing="ij")
    rad = np.hypot(x, y)
    area = np.outer(grid.dx_m, grid.dy_m)
    inside = rad <= R_M
    beyond = rad > R_M + MARGIN_M
    solver = BioheatSolver(tissue, grid)
    rise_goal = TARGET_C - tissue.initial_temperature_c
    print(f"{a.tissue}: the disc's mean at {TARGET_C:.0f} degC after 90 s at constant power; swing at the turning rate "
          f"under {TURN_FRACTION:.1f} x {ACCEL_M_PER_S2} m/s^2")
    print("| spot radius [mm] | circle [x R] | turn [Hz] | power in [W] | SD [K] | 2 mm outside [degC] | "
          "the same with its swing [degC] | largest swing in the disc [K] | disc area outside +-2 K at every instant, at least |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for w_mm in (float(v) for v in a.spots.split(",")):
        for s in (float(v) for v in a.rings.split(",")):
            w, rho = w_mm * 1e-3, s * R_M
            solver.reset()
            m = ring_irradiance(grid, region, s, w)  # 1 W transmitted, time-averaged over the turn
            for _ in range(45):
                solver.step(2.0, m)
            rise = solver.surface_temperature_c() - solver.reference_temperature_c
            scale = rise_goal / float((rise * area)[inside].sum() / area[inside].sum())
            t_c = tissue.initial_temperature_c + scale * rise
            mean_c = float((t_c * area)[inside].sum() / area[inside].sum())
            sd = math.sqrt(float((((t_c - mean_c) ** 2) * area)[inside].sum() / area[inside].sum()))
            omega = max_turn_rate_rad_per_s(rho, TURN_FRACTION * ACCEL_M_PER_S2, 0.9 * SPEED_M_PER_S)
            gain = periodic_surface_gain_k_per_w_m2(tissue, omega, EFFECTIVE_SURFACE_H_W_PER_M2_K)
            swing = gain * ring_modulation(rad, rho, w) * scale * m  # [K] (nx, ny)
            out_area = min(_outside_share(t_c[inside] - TARGET_C + c, swing[inside], area[inside]) for c in OFFSETS_K)
            line_c = float((t_c + swing)[beyond].max())
            print(f"| {w_mm:g} | {s:g} | {omega / (2 * math.pi):.1f} | {scale:.2f} | {sd:.2f} | {float(t_c[beyond].max()):.1f} | "
                  f"{line_c:.1f} | {float(swing[inside].max()):.2f} | {100 * out_area:.0f} % |", flush=True)


if __name__ == "__main__":
    main()
