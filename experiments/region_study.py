"""Region-of-interest study: a 10 mm disc held at 50 degC on the four tissues.

Run:

    python experiments/region_study.py                       # planned power, 5 drawn specimens per tissue
    python experiments/region_study.py --method ring --power 2.0   # today's ring scan on the same specimens
    python experiments/region_study.py --figure results/roi_planned results/roi_ring   # the README figure

Any `lasertwin region` flag works.  Writes summary.json (rewritten after each trial, atomic), a dose
PNG and a maps .npz per trial.  ``--figure PLANNED RING`` reads two such folders and writes
docs/img/region_heating.png (each tissue's first specimen: the surface at the end of the hold
and the disc's temperature histogram over time, beside each other) and prints the table.
"""

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from lasertwin.apps.region.cli import add_region_arguments, run_region_from_args
from lasertwin.apps.region.pictures import write_comparison_png
from lasertwin.physics.tissue import TISSUE_NAMES

KEYS = ("hold_max_abs_mean_cycle_error_k", "hold_max_abs_mean_cycle_error_measured_k",
        "hold_fraction_area90_within_2k_measured", "hold_rmse_mean_true_k", "hold_sd_cycle_max_k", "hold_sd_cycle_mean_k",
        "hold_fraction_area90_within_2k", "hold_fraction_area90_within_2k_cycle", "surface_peak_c", "margin_peak_c",
        "margin_cem43_max_min", "arm_speed_max_m_per_s", "arm_accel_max_m_per_s2", "delivered_power_max_w",
        "delivered_power_slew_max_w_per_s", "replan_wall_mean_s", "replan_wall_max_s", "replan_cpu_mean_s", "replan_cpu_max_s")
#: the README table's columns: (metric, header, format)
TABLE = (("hold_max_abs_mean_cycle_error_k", "mean, largest error [K]", "{:.2f}"),
         ("hold_max_abs_mean_cycle_error_measured_k", "mean, largest error, camera [K]", "{:.2f}"),
         ("hold_sd_cycle_max_k", "SD over a cycle, largest [K]", "{:.2f}"),
         ("hold_fraction_area90_within_2k", "share of the hold with ≥ 90 % within ±2 K", "{:.2f}"),
         ("hold_fraction_area90_within_2k_measured", "the same, camera", "{:.2f}"),
         ("surface_peak_c", "hottest point [°C]", "{:.1f}"),
         ("margin_peak_c", "> 2 mm outside, hottest [°C]", "{:.1f}"),
         ("margin_cem43_max_min", "> 2 mm outside, CEM43 [min]", "{:.2g}"),
         ("arm_speed_max_m_per_s", "arm speed [m/s]", "{:.3f}"),
         ("arm_accel_max_m_per_s2", "arm accel. [m/s²]", "{:.2f}"),
         ("delivered_power_max_w", "power [W]", "{:.1f}"))


def _span(values: list[float], fmt: str) -> str:
    v = np.array(values, dtype=float)
    v = v[np.isfinite(v)]
    if not v.size:
        return "–"
    lo, hi = fmt.format(v.min()), fmt.format(v.max())
    return lo if lo == hi else f"{lo}–{hi}"


def markdown_table(rows: list[dict]) -> str:
    """One line per method and tissue: n trials, interlock trips, each TABLE metric's range."""
    out = ["| tissue | method | trials | interlock | " + " | ".join(h for _, h, _ in TABLE) + " |",
           "| --- " * (4 + len(TABLE)) + "|"]
    for method in sorted({r["method"] for r in rows}, reverse=True):
        for t in TISSUE_NAMES:
            sel = [r for r in rows if r["method"] == method and r["tissue"] == t]
            if not sel:
                continue
            trips = [r["interlock"]["time_s"] for r in sel if r["interlock"]]
            trip = "none" if not trips else f"{len(trips)} of {len(sel)} ({_span(trips, '{:.0f}')} s)"
            cells = [_span([r["metrics"].get(k, float("nan")) for r in sel], f) for k, _, f in TABLE]
            out.append(f"| {t} | {method} | {len(sel)} | {trip} | " + " | ".join(cells) + " |")
    return "\n".join(out)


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
    print(markdown_table(table))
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
    add_region_arguments(parser)
    args = parser.parse_args(sys.argv[1:])
    if not args.method:
        args.method = ["planned"]
    if args.specimens == 0:
        args.specimens = 5
    sys.exit(run_region_from_args(args))
