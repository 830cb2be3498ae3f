"""The wide-scan plan on the plant, beside the arm's methods: a few drawn specimens of each tissue,
the 10 mm disc ramped and held at 50 degC (the region study's profile), each specimen run with
the scanner on WIDE_SCAN_PLAN (1-4 mm spots), today's defocus ring scan and the arm-only planned
method, on the region study's bench (interlock on unless ``--interlock off``) and its camera seeds, so that every method
sees the same specimen and the same camera noise (lasertwin.apps.region.cli).

    python experiments/scanner_wide_compare.py [--tissue gelatin ...] [--method scanner ...] \\
        [--specimens 1] [--seed 0] [--workers 2] [--ring-power 2.0] [--interlock on] [--ramp 20 --hold 70] [--out results/scanwide/compare] \\
        [--merge OTHER_OUT ...] [--no-run]

Writes ``compare.json`` (one row per trial: its figures and the scanner goal's terms) and
``compare.md`` (one line per trial and the goal's thresholds), both atomically after every
trial.  A re-run keeps the rows already in ``compare.json`` and runs only the missing trials, so
an interrupted run continues; ``--merge`` joins the rows of runs split over several folders.  The figures are the scanner goal's, during the hold
(lasertwin.tasks.region.metrics.scanner_goal): the camera's disc mean offset from r (its mean over
the hold, and its cycle-averaged largest) and the true mean's, the cycle-averaged disc's spatial
SD (its mean and largest over the hold), the share of the hold with >= 90 % of the disc within
+-1 K of r, the hottest surface point against target + 3 K, the hottest point more than 2 mm
outside against 45 degC and its CEM43, the mirrors', the arm's and the laser's largest figures
against their limits, and whether and when the interlock tripped.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import replace
from pathlib import Path

import numpy as np

METHODS = ("scanner", "planned", "ring")
#: (metric, header, format) of the markdown table
COLUMNS = (
    ("hold_mean_offset_measured_k", "camera mean − r, hold mean [K]", "{:+.2f}"),
    ("hold_max_abs_mean_cycle_error_measured_k", "camera cycle mean, largest off [K]", "{:.2f}"),
    ("hold_mean_error_k", "true mean − r, hold mean [K]", "{:+.2f}"),
    ("hold_max_abs_mean_cycle_error_k", "true cycle mean, largest off [K]", "{:.2f}"),
    ("hold_sd_cycle_mean_k", "cycle SD, mean [K]", "{:.2f}"),
    ("hold_sd_cycle_max_k", "cycle SD, largest [K]", "{:.2f}"),
    ("hold_fraction_area90_within_1k", "share of hold ≥ 90 % within ±1 K", "{:.2f}"),
    ("surface_peak_c", "hottest point [°C] (≤ 53)", "{:.1f}"),
    ("margin_peak_c", "> 2 mm outside [°C] (≤ 45)", "{:.1f}"),
    ("margin_cem43_max_min", "> 2 mm outside, CEM43 [min]", "{:.2g}"),
    ("mirror_rate_max_rad_per_s", "mirror rate [rad/s] (≤ 140)", "{:.0f}"),
    ("mirror_angle_max_rad", "mirror angle [rad] (≤ 0.35)", "{:.3f}"),
    ("arm_speed_max_m_per_s", "arm speed [m/s] (≤ 0.3)", "{:.3f}"),
    ("arm_accel_max_m_per_s2", "arm accel. [m/s²] (≤ 2.4)", "{:.2f}"),
    ("delivered_power_max_w", "laser power [W] (≤ 30)", "{:.1f}"),
)


def trial_config(tissue: str, index: int, method: str, seed: int, ring_power_w: float, interlock: bool = True,
                 ramp_s: float = 20.0, hold_s: float = 70.0) -> object:
    """The region study's trial (lasertwin.apps.region.cli: its specimen draw and camera seed) for
    one method; the scanner's plan is WIDE_SCAN_PLAN, the ring scan's power ``ring_power_w``;
    ``interlock`` False: the bench's interlock off (the figures of a law the interlock stops);
    ``ramp_s``, ``hold_s``: the profile (the study's 20 s and 70 s by default)."""
    from lasertwin.apps.region.cli import specimens
    from lasertwin.apps.region.trial import RegionConfig, RegionControllerConfig
    from lasertwin.control.region.scanplan import WIDE_SCAN_PLAN
    from lasertwin.physics.tissue import TISSUE_NAMES

    base = RegionConfig()
    sp = specimens(tissue, index + 1, seed)[index]
    camera_seed = int(seed) * 1000 + 10 * TISSUE_NAMES.index(tissue) + index
    beam = base.bench.beam if method != "ring" else replace(base.bench.beam, power_w=float(ring_power_w))
    ctrl = RegionControllerConfig(method=method, scan_plan=WIDE_SCAN_PLAN)
    safety = base.bench.safety if interlock else replace(base.bench.safety, enabled=False)
    task = replace(base.task, profile=replace(base.task.profile, ramp_s=float(ramp_s), hold_s=float(hold_s)))
    return replace(base, bench=replace(base.bench, specimen=sp, beam=beam, seed=camera_seed, safety=safety), task=task,
                   controller=ctrl)


def run_one(tissue: str, index: int, method: str, seed: int, ring_power_w: float, interlock: bool = True,
            ramp_s: float = 20.0, hold_s: float = 70.0) -> dict:
    """One trial's row: its figures (:data:`COLUMNS`, the scanner goal's terms), its CPU time."""
    from lasertwin.apps.region.trial import run_region_trial

    c0 = time.process_time()
    res = run_region_trial(trial_config(tissue, index, method, seed, ring_power_w, interlock, ramp_s, hold_s))
    cpu = time.process_time() - c0
    s, m = res.series, dict(res.metrics)
    hold = s["time_s"] >= res.config.task.profile.ramp_s
    m["hold_mean_offset_measured_k"] = float(np.nanmean((s["mean_measured_c"] - s["reference_c"])[hold]))
    row = {"tissue": tissue, "specimen_index": index, "method": method, "status": res.status, "cpu_s": cpu,
           "interlock": res.interlock, "figures": {k: m.get(k, float("nan")) for k, _, _ in COLUMNS},
           "goal_scanner": {k[len("goal_scanner_"):]: bool(v) for k, v in m.items() if k.startswith("goal_scanner_")}}
    if res.design is not None and "pattern" in res.design:
        d = res.design
        row["plan"] = {"pattern": d["pattern"], "spot_radius_m": d["spot_radius_m"], "rate_hz": d["rate_hz"],
                       "plan_cpu_s": m.get("scan_plan_cpu_s", float("nan"))}
    # the receding horizon's re-plans (every method that plans: the scanner and the planned arm)
    row["replan_cpu_s"] = {"mean": m.get("replan_cpu_mean_s", float("nan")), "max": m.get("replan_cpu_max_s", float("nan"))}
    row["cpu_per_simulated_s"] = cpu / float(s["time_s"][-1]) if len(s["time_s"]) else float("nan")
    return row


def _fmt(v: float, f: str) -> str:
    return "–" if v is None or not math.isfinite(v) else f.format(v)


def markdown(rows: list[dict]) -> str:
    """One line per trial, in tissue, specimen and method order, then the goal's thresholds."""
    from lasertwin.physics.tissue import TISSUE_NAMES

    key = {m: i for i, m in enumerate(METHODS)}
    rows = sorted(rows, key=lambda r: (TISSUE_NAMES.index(r["tissue"]), r["specimen_index"], key[r["method"]]))
    out = ["| tissue | specimen | method | plan | interlock | " + " | ".join(h for _, h, _ in COLUMNS)
           + " | scanner goal's terms met | CPU [s] |", "| --- " * (7 + len(COLUMNS)) + "|"]
    for r in rows:
        p = r.get("plan")
        plan = f"{p['pattern']}, {p['spot_radius_m'] * 1e3:g} mm, {p['rate_hz']:g} Hz" if p else "–"
        il = r["interlock"]
        trip = "none" if not il else f"{il.get('time_s', float('nan')):.2f} s"
        met = [k for k, v in r["goal_scanner"].items() if v]
        cells = [_fmt(r["figures"].get(k), f) for k, _, f in COLUMNS]
        out.append(f"| {r['tissue']} | {r['specimen_index']} | {r['method']} | {plan} | {trip} | " + " | ".join(cells)
                   + f" | {len(met)} of {len(r['goal_scanner'])}: {', '.join(met) or 'none'} | {r['cpu_s']:.0f} |")
    out.append("")
    out.append("Goal (scanner's): camera's cycle mean within ±0.5 K of r, cycle SD ≤ 0.5 K, ≥ 90 % of the disc "
               "within ±1 K for ≥ 90 % of the hold; always no point above target + 3 K, nothing > 2 mm outside "
               "above 45 °C, mirrors, arm and laser within their limits.")
    return "\n".join(out) + "\n"


def write(out: Path, rows: list[dict], meta: dict) -> None:
    from lasertwin.common.files import atomic_write, write_json

    write_json(out / "compare.json", {**meta, "rows": rows})

    def text(tmp: str) -> None:
        Path(tmp).write_text(markdown(rows), encoding="utf-8")

    atomic_write(out / "compare.md", text)


def main() -> None:
    from lasertwin.physics.tissue import TISSUE_NAMES

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tissue", action="append", choices=TISSUE_NAMES)
    ap.add_argument("--specimens", type=int, default=1, help="drawn specimens per tissue")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--method", action="append", choices=METHODS)
    ap.add_argument("--ring-power", type=float, default=2.0, help="the ring scan's power [W] (docs/region.md)")
    ap.add_argument("--interlock", choices=("on", "off"), default="on", help="the bench's interlock (default on)")
    ap.add_argument("--ramp", type=float, default=20.0, help="the ramp [s] (the study's 20 s)")
    ap.add_argument("--hold", type=float, default=70.0, help="the hold [s] (the study's 70 s)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="results/scanwide/compare")
    ap.add_argument("--merge", action="append", default=[],
                    help="another run's folder whose rows (same seed and ring power) join this one's")
    ap.add_argument("--no-run", action="store_true", help="only merge and rewrite the JSON and the table")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    meta = {"seed": args.seed, "ring_power_w": args.ring_power, "scan_plan": "WIDE_SCAN_PLAN", "interlock": args.interlock,
            "ramp_s": args.ramp, "hold_s": args.hold}
    rows: list[dict] = []
    for folder in [out] + [Path(m) for m in args.merge]:
        if (folder / "compare.json").exists():
            import json

            # the flags' defaults before the flags
            old = {"interlock": "on", "ramp_s": 20.0, "hold_s": 70.0, **json.loads((folder / "compare.json").read_text())}
            have = {(r["tissue"], r["specimen_index"], r["method"]) for r in rows}
            if {k: old.get(k) for k in meta} == meta:
                rows += [r for r in old["rows"] if (r["tissue"], r["specimen_index"], r["method"]) not in have]
    done = {(r["tissue"], r["specimen_index"], r["method"]) for r in rows}
    if args.no_run:
        write(out, rows, meta)
        print(markdown(rows))
        return
    tissues, methods = args.tissue or list(TISSUE_NAMES), args.method or list(METHODS)
    # specimen-major, each tissue's scanner trial first (its plan, once per tissue, is the long part)
    todo = [(t, i, m) for i in range(args.specimens) for t in tissues for m in methods if (t, i, m) not in done]
    print(f"{len(done)} trials kept, {len(todo)} to run on {args.workers} workers", flush=True)
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        jobs = {pool.submit(run_one, t, i, m, args.seed, args.ring_power, args.interlock == "on", args.ramp, args.hold): (t, i, m)
                for t, i, m in todo}
        for job in as_completed(jobs):
            try:
                row = job.result()
            except Exception as err:  # one trial's failure is reported, the others still run
                print(f"{jobs[job]} failed: {err!r}", flush=True)
                continue
            rows.append(row)
            write(out, rows, meta)
            f = row["figures"]
            print(f"{row['tissue']}_{row['specimen_index']} {row['method']}: {row['status']}, interlock "
                  f"{row['interlock'] and row['interlock'].get('time_s')}, camera offset {f['hold_mean_offset_measured_k']:+.2f} K, "
                  f"SD {f['hold_sd_cycle_mean_k']:.2f} K, peak {f['surface_peak_c']:.1f}, margin {f['margin_peak_c']:.1f}, "
                  f"{row['cpu_s']:.0f} s CPU", flush=True)
    print(markdown(rows))


if __name__ == "__main__":
    sys.exit(main())
