"""Region-of-interest study (issues 9 and 17): a 10 mm disc held at 50 degC on the four tissues.

Run:

    python experiments/roi_study.py                       # planned power, 5 drawn specimens per tissue
    python experiments/roi_study.py --method ring --power 2.0   # today's ring scan on the same specimens
    python experiments/roi_study.py --figure results/roi_planned results/roi_ring   # the README figure

Any `lasertwin roi` flag works.  Writes summary.json (rewritten after each trial, atomic), a dose
PNG and a maps .npz per trial.  ``--figure PLANNED RING`` reads two such folders and writes
docs/img/region_heating.png (each tissue's first specimen: the surface at the end of the hold
and the disc's temperature histogram over time, beside each other) and prints the table.
"""

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from lasertwin.region import add_roi_arguments, run_roi_from_args
from lasertwin.region.pictures import write_comparison_png
from lasertwin.tissue import TISSUE_NAMES

KEYS = ("hold_max_abs_mean_cycle_error_k", "hold_sd_cycle_max_k", "hold_sd_cycle_mean_k", "hold_fraction_area90_within_2k",
        "hold_fraction_area90_within_2k_cycle", "surface_peak_c", "margin_peak_c", "margin_cem43_max_min",
        "arm_speed_max_m_per_s", "arm_accel_max_m_per_s2", "delivered_power_max_w", "replan_wall_mean_s", "replan_wall_max_s")


def figure(folders: list[str], out: str = "docs/img/region_heating.png") -> None:
    cases: dict[str, dict[str, object]] = {}
    table = []
    for folder in folders:
        data = json.loads((Path(folder) / "summary.json").read_text())
        for row in data["trials"]:
            t, m = row["tissue"], row["method"]
            table.append(row)
            if row["specimen_index"] == 0:
                d = dict(np.load(row["npz"]))
                if row["interlock"]:
                    d["note"] = f"interlock at {row['interlock']['time_s']:.0f} s"
                cases.setdefault(t, {})[m] = d
    ordered = {t: cases[t] for t in TISSUE_NAMES if t in cases}
    print(write_comparison_png(ordered, out, title="10 mm disc, ramp and hold to 50 degC (first specimen of each tissue)"))
    for method in sorted({r["method"] for r in table}):
        for t in TISSUE_NAMES:
            rows = [r for r in table if r["method"] == method and r["tissue"] == t]
            if not rows:
                continue
            vals = {k: [r["metrics"].get(k, float("nan")) for r in rows] for k in KEYS}
            vals = {k: v for k, v in vals.items() if np.isfinite(v).any()}
            trips = sum(r["interlock"] is not None for r in rows)
            print(f"{method:8s} {t:8s} n={len(rows)} trips={trips} " + " ".join(
                f"{k}={np.nanmean(v):.3g}[{np.nanmin(v):.3g},{np.nanmax(v):.3g}]" for k, v in vals.items()))


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--figure":
        figure(sys.argv[2:])
        sys.exit(0)
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_roi_arguments(parser)
    args = parser.parse_args(sys.argv[1:])
    if not args.method:
        args.method = ["planned"]
    if args.specimens == 0:
        args.specimens = 5
    sys.exit(run_roi_from_args(args))
