"""The scanner method's picture: one short trial on nominal gelatin, the true surface at its end
and the disc's temperature histogram over time.

    python experiments/scanner_figure.py [--ramp 6] [--hold 6] [--interlock on|off] [--plan default|wide] \\
        [--out docs/img/region_scanner.png] [--rerun results/scanner.rrd]

The plan's choice (pattern, spot, rate, swing per rate), the trial's CPU time and its metrics
are printed; ``--interlock off`` shows what the pattern does to the surface past the point where
the interlock would stop it (the trial then ends at the model's 100 degC validity limit).
``--plan wide`` plans on WIDE_SCAN_PLAN (1-4 mm spots, lasertwin.control.region.scanplan), whose
screen of 84 candidates takes minutes of CPU.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace

import numpy as np

from lasertwin.apps.region.pictures import write_comparison_png
from lasertwin.apps.region.trial import REGION_BENCH, RegionConfig, RegionControllerConfig, RegionTaskConfig, run_region_trial
from lasertwin.tasks.spot import Profile


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ramp", type=float, default=6.0)
    ap.add_argument("--hold", type=float, default=6.0)
    ap.add_argument("--interlock", choices=("on", "off"), default="on")
    ap.add_argument("--out", default="docs/img/region_scanner.png")
    ap.add_argument("--rerun", default=None)
    ap.add_argument("--plan", choices=("default", "wide"), default="default", help="the scan plan's candidates")
    args = ap.parse_args()
    from lasertwin.control.region.scanplan import WIDE_SCAN_PLAN, ScanPlanConfig

    scan_plan = WIDE_SCAN_PLAN if args.plan == "wide" else ScanPlanConfig()
    bench = replace(REGION_BENCH, safety=replace(REGION_BENCH.safety, enabled=args.interlock == "on"))
    cfg = RegionConfig(bench=bench, task=RegionTaskConfig(profile=Profile(ramp_s=args.ramp, hold_s=args.hold)),
                       controller=RegionControllerConfig(method="scanner", scan_plan=scan_plan))
    c0 = time.process_time()
    res = run_region_trial(cfg)
    cpu = time.process_time() - c0
    d = res.design
    sim_s = float(res.series["time_s"][-1])
    print(json.dumps({k: d[k] for k in ("pattern", "rate_hz", "spot_radius_m", "swing_by_rate_k", "costs_k", "final_sd_k",
                                        "hold_zone_power_w", "plan_wall_s")}, indent=1))
    plan_cpu = res.metrics["scan_plan_cpu_s"]
    print(f"status {res.status}, interlock {res.interlock}; {cpu:.1f} s CPU for {sim_s:.2f} s simulated, of which the "
          f"plan {plan_cpu:.1f} s: {(cpu - plan_cpu) / sim_s:.2f} s CPU per simulated second")
    for k in sorted(res.metrics):
        if k.startswith("goal_scanner") or k in ("surface_peak_c", "margin_peak_c", "margin_cem43_max_min",
                                                 "hold_max_abs_mean_cycle_error_measured_k", "hold_sd_cycle_max_k",
                                                 "hold_fraction_area90_within_1k", "mirror_rate_max_rad_per_s",
                                                 "replan_cpu_mean_s", "replan_cpu_max_s", "delivered_power_max_w"):
            print(f"  {k} = {res.metrics[k]:.4g}")
    note = f"{d['pattern']} at {d['rate_hz']:g} Hz, {d['spot_radius_m'] * 1e3:g} mm spot"
    if res.interlock:
        note += f"; interlock at {res.interlock['time_s']:.2f} s"
    elif res.status != "ok":
        note += f"; {res.status} at {sim_s:.2f} s"
    case = {"x_m": res.surface_x_m, "y_m": res.surface_y_m, "final_c": res.final_surface_c,
            "hist_t_s": res.histogram_times_s, "hist": res.histograms, "note": note}
    print(write_comparison_png({"gelatin": {"scanner": case}}, args.out,
                               title=f"scanner, nominal gelatin, {args.ramp:g} s ramp + {args.hold:g} s hold, interlock {args.interlock}"))
    if args.rerun:
        from lasertwin.apps.viz.region import record_region_trial

        print(record_region_trial(res, args.rerun))


if __name__ == "__main__":
    main()
