"""The region task's layout search on the planner's own model.

For each candidate layout (spot radius, ring radii as fractions of the disc's radius), the
planner's open-loop design on the nominal tissue (response bank, BVLS power schedule, dwell
shares), then :func:`lasertwin.control.region.modelcheck.check_design`: that plan run on the model's
solver with the moving spot along the scan's path, which gives the goal's instantaneous figures
(hottest point, +-2 K area share, hottest point beyond the margin) that the time-averaged bank
cannot.  Prints one row per layout and the score (:func:`lasertwin.control.region.modelcheck.score`,
0 when every term of the goal is met).  The plant never enters: this is the model.

    python experiments/region_design.py                    # gelatin, the default candidates
    python experiments/region_design.py --tissue bone --layout 9:1.3 --layout 6:0.3,0.65,1.0
"""

import argparse
import json
import time
from dataclasses import replace

from lasertwin.physics.optics import normal_reflectance
from lasertwin.tasks.region.geometry import Region
from lasertwin.apps.region.trial import REGION_BENCH, RegionConfig, RegionControllerConfig, RegionTaskConfig, RegionTrial, region_grid
from lasertwin.control.region.modelcheck import check_design, score
from lasertwin.physics.tissue import TISSUE_NAMES, get_tissue

CANDIDATES = ("10:1.4", "10:1.2", "9:1.3", "9:1.15", "8:1.2", "8:1.1", "7:1.1", "7:1.05", "7:1.0", "6.5:1.0", "6:1.0", "12:1.0")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--tissue", default="gelatin", choices=TISSUE_NAMES)
    p.add_argument("--layout", action="append", help="spot radius [mm]:ring fractions, e.g. 9:1.3")
    p.add_argument("--dt", type=float, default=0.01, help="step of the model check [s]")
    p.add_argument("--out", default=None, help="write the rows as JSON here")
    p.add_argument("--accel-fraction", type=float, default=None, help="share of the arm's acceleration the rings turn at")
    p.add_argument("--outside-limit", type=float, default=None, help="the planner's ceiling on the band means beyond the margin [degC]")
    p.add_argument("--cycle", type=float, default=None, help="the scan's out-and-back cycle over several rings [s]")
    p.add_argument("--line-limit", default=None, help="the planner's ceiling on the margin's line [degC], or 'off'")
    a = p.parse_args()
    region = Region.disc((0.0, 0.0), 5e-3)
    bench = replace(REGION_BENCH, specimen=get_tissue(a.tissue), grid=region_grid(region, 2e-3, 5e-4))
    planner = replace(RegionControllerConfig().planner, tissue_layouts=())  # the layouts asked for, on every tissue
    if a.accel_fraction is not None:
        planner = replace(planner, turn_accel_fraction=a.accel_fraction)
    if a.outside_limit is not None:
        planner = replace(planner, outside_limit_c=a.outside_limit)
    if a.line_limit is not None:
        planner = replace(planner, line_limit_c=None if a.line_limit == "off" else float(a.line_limit))
    scan = RegionControllerConfig().scan if a.cycle is None else replace(RegionControllerConfig().scan, cycle_s=a.cycle)
    base = RegionConfig(bench=bench, task=RegionTaskConfig(region=region, snapshot_period_s=0.0),
                        controller=RegionControllerConfig(scan=scan, planner=planner))
    rows = []
    for spec in a.layout or CANDIDATES:
        w_mm, rings = spec.split(":")
        ring_s = tuple(float(x) for x in rings.split(","))
        ctrl = base.controller
        cfg = replace(base, controller=replace(ctrl, planner=replace(ctrl.planner, spot_radii_m=(float(w_mm) * 1e-3,), ring_s=ring_s)))
        c0 = time.process_time()
        trial = RegionTrial(cfg)  # builds the bank and the open-loop design; the bench is not stepped
        c1 = time.process_time()
        fig = check_design(trial.design, trial.scan, get_tissue(a.tissue), cfg.task.profile, cfg.bench.specimen.initial_temperature_c,
                           region, cfg.task.margin_m, 1.0 - normal_reflectance(), dt_s=a.dt)
        row = {"spot_radius_mm": float(w_mm), "ring_s": ring_s, "design_cost_k": trial.design.cost_k,
               "score": score(fig, cfg.task.profile.target_c), **fig, "design_cpu_s": c1 - c0,
               "check_cpu_s": time.process_time() - c1}
        rows.append(row)
        print(f"w {w_mm:>4s} mm rings {rings:<14s} score {row['score']:5.2f} | SD cycle max {fig['sd_cycle_max_k']:.2f} K, "
              f"area90 {fig['area90_fraction']:.2f}, peak {fig['peak_c']:.1f} degC, margin {fig['margin_peak_c']:.1f} degC, "
              f"mean err {fig['mean_cycle_error_max_k']:.2f} K, ripple {fig['ripple_max_k']:.2f} K | design {c1 - c0:.0f} s, "
              f"check {row['check_cpu_s']:.0f} s CPU", flush=True)
    if a.out:
        with open(a.out, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
