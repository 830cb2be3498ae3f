"""Why the scanner method misses the +-1 K share: the swing at each rate against the rates the
galvanometer follows.

    python experiments/scanner_limits.py [--tissue gelatin] [--spot-mm 1.0]

For each pattern under the spot: its open-loop design on the nominal model (the zone powers that
hold the disc at 50 degC, lasertwin.control.region.scanplan), then per rate the largest swing
about the time average in the disc (closed form, lasertwin.control.region.patterns.swing) and the
lit path's tracking error through the scanner's own servo law (the positions led by the servo's
delay; lasertwin.control.region.scancontrol), with the head at the spot's distance: fed the
pattern at every servo step (continuous), and fed the bench's 16 samples a frame as a staircase
(zero-order hold) and as the chord through them (linear hold, ScannerConfig.reference_hold).
Prints a markdown table.
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import replace

import numpy as np

from lasertwin.apps.region.trial import SCANNER_HEAD
from lasertwin.bench.config import BenchConfig
from lasertwin.control.region.controller import spot_distance_m
from lasertwin.control.region.patterns import swing_k, zone_of
from lasertwin.control.region.scancontrol import TRACKING_SHARE, servo_delay_s, tracking_error_m
from lasertwin.control.region.scanplan import ScanPlanConfig, disc_points_m, plan_scan
from lasertwin.physics.bioheat import Boundary
from lasertwin.physics.optics import normal_reflectance
from lasertwin.physics.tissue import get_tissue
from lasertwin.tasks.region import Region, RegionZones
from lasertwin.tasks.spot import Profile

SAMPLES_PER_FRAME = 16  # the scanner method's default (RegionControllerConfig.samples_per_frame)
FRAME_S = 0.01  # the bench's tick: one frame of the camera at 100 fps

RATES_HZ = (10.0, 25.0, 50.0, 100.0, 200.0, 400.0, 1000.0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tissue", default="gelatin")
    ap.add_argument("--spot-mm", type=float, default=1.0)
    args = ap.parse_args()
    w = args.spot_mm * 1e-3
    reg, prof = Region.disc(), Profile()
    tissue = get_tissue(args.tissue)
    tr = 1.0 - float(normal_reflectance())
    bench = BenchConfig()
    h = Boundary().top.h_w_per_m2_k
    throw = spot_distance_m(bench.beam, w) - SCANNER_HEAD.x_mirror_position_m
    lead = servo_delay_s(SCANNER_HEAD)
    print(f"{args.tissue}, spot {args.spot_mm:g} mm, head {throw * 1e3:.0f} mm from the tissue; "
          f"followed: tracking error <= {TRACKING_SHARE:g} w = {TRACKING_SHARE * w * 1e3:.2f} mm\n")
    ts = FRAME_S / SAMPLES_PER_FRAME
    print("| pattern | largest zone power [W] | rate [Hz] | tracking error [mm]: continuous / staircase / linear "
          "| followed | largest swing [K] |")
    print("| --- | --- | --- | --- | --- | --- |")
    pts = disc_points_m(reg.radius_m)
    for name in ("rings", "spiral", "raster", "lissajous"):
        t0 = time.process_time()
        cfg = ScanPlanConfig(patterns=(name,), spot_radii_m=(w,), rates_hz=(10.0,))
        pc = cfg.planner
        zones = RegionZones(reg, pc.n_inside_bands, pc.outside_edges_m, 2e-3)
        n_int = int(math.ceil(prof.duration_s / pc.interval_s)) + pc.horizon_intervals + 1
        plan = plan_scan(cfg, reg, zones, tissue, n_int, None, prof, bench.specimen.initial_temperature_c, 30.0, tr, h)
        for f in RATES_HZ:
            pat = replace(plan.pattern, rate_hz=f)
            n = 2048
            t = (np.arange(n) + 0.5) * (pat.period_s / n)
            p_t = plan.hold_zone_power_w[zone_of(pat.offset_m(t), plan.zone_edges_m)]
            up, down = swing_k(tissue, h, pat, pts, w, p_t, tr, n)
            errs = [tracking_error_m(pat, SCANNER_HEAD, throw, lead)]
            errs += [tracking_error_m(pat, SCANNER_HEAD, throw, lead, sample_period_s=ts, hold=hold) for hold in ("zero", "linear")]
            ok = " / ".join("yes" if e <= TRACKING_SHARE * w else "no" for e in errs)
            shown = " / ".join(f"{e * 1e3:.2f}" for e in errs)
            print(f"| {name} | {plan.hold_zone_power_w.max():.1f} | {f:g} | {shown} | {ok} | {max(up.max(), down.max()):.1f} |",
                  flush=True)
        print(f"<!-- {name}: {time.process_time() - t0:.0f} s CPU -->", flush=True)


if __name__ == "__main__":
    main()
