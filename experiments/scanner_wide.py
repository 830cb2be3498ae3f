"""Can a wider spot meet the scanner's goal?  Every pattern under spot radii of 1-4 mm: its
open-loop design on the nominal model, the model's disc at the end (its SD, its +-1 K share, the
hottest point more than 2 mm outside), and per rate the closed-form swing against the rates the
galvanometer follows.

    python experiments/scanner_wide.py [--tissue gelatin] [--samples-per-frame 16] \\
        [--json results/scanwide/wide.json] [--figure docs/img/scanner_wide.png]

The closed-form argument: a point's swing per pass scales like the zone power / (w f L), w the
spot radius, f the figure rate and L the path's length per figure, and the mirrors' tracking
error is judged against a quarter of w, so a wider spot asks for fewer rings and a lower rate,
which the mirrors can follow, at the cost of the disc's edge (a wide Gaussian spills over the
rim) and the 2 mm margin.  The planner's own pieces give the numbers
(lasertwin.control.region.scanplan with ``rank_by_swing``: each candidate's design, its swing per
rate and its followed rates, the head at the spot's distance).  The planner checks the mirrors on the drive the bench
gives them (``--samples-per-frame`` samples per 10 ms frame, held as the bench's
``ScannerConfig.reference_hold`` says, the staircase by default: lasertwin.apps.region.scanner);
each candidate's fastest followed rate is also given for the chord through the same samples
(``"linear"``) and for the pattern at every servo step (continuous, which no hold beats).
Prints a markdown table (one row per candidate, the best of each spot in bold), writes the
figures as JSON and draws the picture: per candidate the model disc's SD at the end of the
design against the largest closed-form swing at the fastest rate the mirrors follow, one panel
per drive, the goal's corner (SD <= 0.5 K, swing <= the plan's 0.4 K budget) shaded, and the
margin's hottest point against the spot radius.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

from lasertwin.apps.region.trial import SCANNER_HEAD
from lasertwin.bench.config import BenchConfig
from lasertwin.control.region.controller import spot_distance_m
from lasertwin.control.region.scancontrol import scanner_feasible
from lasertwin.control.region.scanplan import WIDE_SCAN_PLAN, candidate_patterns, plan_scan
from lasertwin.physics.bioheat import Boundary
from lasertwin.physics.optics import normal_reflectance
from lasertwin.physics.tissue import get_tissue
from lasertwin.tasks.region import Region, RegionZones
from lasertwin.tasks.spot import Profile

SPOTS_MM = (1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0)
FRAME_S = 0.01  # the bench's tick: one camera frame at 100 fps


def model_figures(cand, region: Region, margin_m: float, target_c: float) -> dict[str, float]:
    """The model's disc at the end of the design: SD [K], the area share within +-1 K, the mean's
    error [K], and the hottest point more than ``margin_m`` outside [degC]."""
    g = cand.bank.grid
    X, Y = np.meshgrid(g.x_centres_m, g.y_centres_m, indexing="ij")
    r = np.hypot(X, Y)
    a = np.outer(g.dx_m, g.dy_m)
    v = cand.final_surface_c
    inside = r <= region.radius_m
    mean = float(np.sum(a[inside] * v[inside]) / a[inside].sum())
    share = float(a[inside][np.abs(v[inside] - target_c) <= 1.0].sum() / a[inside].sum())
    return {"sd_k": cand.final_sd_k, "share_1k": share, "mean_error_k": mean - target_c,
            "margin_peak_c": float(v[r > region.radius_m + margin_m].max())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tissue", default="gelatin")
    ap.add_argument("--json", default=None)
    ap.add_argument("--figure", default=None)
    ap.add_argument("--samples-per-frame", type=int, default=16)
    ap.add_argument("--reuse", action="store_true",
                    help="take the designs (costs, SDs, swings per rate) from --json and redo only the mirrors' checks")
    args = ap.parse_args()
    reg, prof = Region.disc(), Profile()
    tissue = get_tissue(args.tissue)
    tr = 1.0 - float(normal_reflectance())
    beam = BenchConfig().beam
    h = Boundary().top.h_w_per_m2_k

    from dataclasses import replace

    ts = FRAME_S / args.samples_per_frame
    heads = {"continuous": (SCANNER_HEAD, None), "zero": (replace(SCANNER_HEAD, reference_hold="zero"), ts),
             "linear": (replace(SCANNER_HEAD, reference_hold="linear"), ts)}

    def followed(pattern, w, drive):
        head, period = heads[drive]
        return scanner_feasible(pattern, head, spot_distance_m(beam, w) - head.x_mirror_position_m, w, sample_period_s=period)

    def feasible(pattern, w):  # the bench's drive, as the trial's planner checks it
        return followed(pattern, w, SCANNER_HEAD.reference_hold)

    cfg = replace(WIDE_SCAN_PLAN, spot_radii_m=tuple(w * 1e-3 for w in SPOTS_MM))

    def by_drive(pattern, w, swing_by_rate_k):
        fast, rate = {}, float("nan")
        for drive in heads:
            ok = [f for f in cfg.rates_hz if followed(replace(pattern, rate_hz=f), w, drive)]
            fast[drive] = max(ok) if ok else float("nan")
            if drive == SCANNER_HEAD.reference_hold and ok:  # the planner's rate (lasertwin.control.region.scanplan)
                rate = next((f for f in ok if swing_by_rate_k[f] <= cfg.swing_budget_k), max(ok))
        return {"fastest_followed_hz": fast[SCANNER_HEAD.reference_hold], "fastest_followed_hz_by_drive": fast,
                "swing_at_fastest_k_by_drive": {d: swing_by_rate_k.get(f, float("nan")) for d, f in fast.items()},
                "rate_hz": rate, "swing_at_rate_k": swing_by_rate_k.get(rate, float("nan"))}

    if args.reuse:
        old = json.loads(Path(args.json).read_text())
        pats = dict(candidate_patterns(cfg, reg.radius_m, cfg.rates_hz[0]))
        rows = []
        for r in old["rows"]:
            sw = {float(k): v for k, v in r["swing_by_rate_k"].items()}
            r.update(by_drive(pats[r["name"]], r["spot_mm"] * 1e-3, sw))
            r["swing_at_fastest_k"] = sw.get(r["fastest_followed_hz"], float("nan"))
            rows.append(r)
        def score(r):
            return r["cost_k"] + max(0.0, r["swing_at_rate_k"] - cfg.swing_budget_k) if math.isfinite(r["swing_at_rate_k"]) else math.inf

        b = min(rows, key=score)  # the planner's choice on this drive (lasertwin.control.region.scanplan.plan_scan)
        cpu, chosen = old["cpu_s"], [b["name"], b["spot_mm"] * 1e-3, b["rate_hz"]]
    else:
        pc = cfg.planner
        zones = RegionZones(reg, pc.n_inside_bands, pc.outside_edges_m, 2e-3)
        n_int = int(math.ceil(prof.duration_s / pc.interval_s)) + pc.horizon_intervals + 1
        c0 = time.process_time()
        plan = plan_scan(cfg, reg, zones, tissue, n_int, None, prof, BenchConfig().specimen.initial_temperature_c, 30.0, tr,
                         h, feasible)
        cpu = time.process_time() - c0
        chosen = [plan.name, plan.spot_radius_m, plan.pattern.rate_hz]
        rows = []
        for c in plan.candidates:
            d = by_drive(c.pattern, c.spot_radius_m, c.swing_by_rate_k)
            row = {"name": c.name, "spot_mm": c.spot_radius_m * 1e3, "cost_k": c.cost_k,
                   "zone_power_max_w": float(np.max(c.hold_zone_power_w)), **d,
                   "swing_at_fastest_k": c.swing_by_rate_k.get(d["fastest_followed_hz"], float("nan")),
                   "swing_by_rate_k": {f"{k:g}": v for k, v in c.swing_by_rate_k.items()},
                   **model_figures(c, reg, 2e-3, prof.target_c)}
            rows.append(row)
    print(f"{args.tissue}: {len(rows)} candidates planned in {cpu:.0f} s CPU; chosen {chosen[0]} under "
          f"{chosen[1] * 1e3:g} mm at {chosen[2]:g} Hz (mirrors checked on the "
          f"{SCANNER_HEAD.reference_hold} hold of {args.samples_per_frame} samples a frame)\n")
    print("| spot [mm] | pattern | largest zone power [W] | fastest followed [Hz]: staircase / chord / continuous "
          "| swing there [K] | model SD [K] | model ±1 K share | model mean error [K] | > 2 mm outside [°C] "
          "| cost + swing excess [K] |")
    print("| --- " * 10 + "|")
    for w in SPOTS_MM:
        sel = [r for r in rows if abs(r["spot_mm"] - w) < 1e-9]
        best = min(sel, key=lambda r: r["cost_k"] + max(0.0, r["swing_at_rate_k"] - cfg.swing_budget_k)
                   if math.isfinite(r["swing_at_rate_k"]) else math.inf)
        for r in sel:
            b = "**" if r is best else ""
            score = r["cost_k"] + max(0.0, r["swing_at_rate_k"] - cfg.swing_budget_k) if math.isfinite(r["swing_at_rate_k"]) else math.inf
            fd, sd_ = r["fastest_followed_hz_by_drive"], r["swing_at_fastest_k_by_drive"]
            print(f"| {w:g} | {b}{r['name']}{b} | {r['zone_power_max_w']:.1f} | "
                  f"{fd['zero']:g} / {fd['linear']:g} / {fd['continuous']:g} | "
                  f"{sd_['zero']:.2f} / {sd_['linear']:.2f} / {sd_['continuous']:.2f} | {r['sd_k']:.2f} | {r['share_1k']:.2f} | {r['mean_error_k']:+.2f} | "
                  f"{r['margin_peak_c']:.1f} | {score:.2f} |", flush=True)
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps({"tissue": args.tissue, "samples_per_frame": args.samples_per_frame,
                                               "rows": rows, "cpu_s": cpu, "chosen": chosen}, indent=1))
    if args.figure:
        figure(rows, args.figure, cfg.swing_budget_k, args.tissue, args.samples_per_frame)


def figure(rows: list[dict], out: str, budget_k: float, tissue: str, samples_per_frame: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fam = {"rings": "o", "circle": "s", "spiral": "^", "raster": "v", "lissajous": "D"}
    spots = sorted({r["spot_mm"] for r in rows})
    cmap = plt.get_cmap("viridis")
    colour = {w: cmap(i / max(1, len(spots) - 1)) for i, w in enumerate(spots)}
    drives = (("zero", f"staircase, {samples_per_frame} samples / frame"), ("linear", f"chord, {samples_per_frame} samples / frame"),
              ("continuous", "every servo step"))
    fig, axes = plt.subplots(1, 4, figsize=(17, 4.4))
    for ax, (drive, title) in zip(axes[:3], drives):
        for r in rows:
            f = r["fastest_followed_hz_by_drive"][drive]
            sw = r["swing_at_fastest_k_by_drive"][drive]
            m = next(v for k, v in fam.items() if r["name"].startswith(k))
            if not (math.isfinite(f) and f >= 30.0):
                ax.scatter([r["sd_k"]], [60.0], marker=m, facecolors="none", edgecolors=colour[r["spot_mm"]], s=22)
                continue
            ax.scatter([r["sd_k"]], [sw], marker=m, color=colour[r["spot_mm"]], s=26)
        ax.axvspan(0.0, 0.5, ymin=0.0, ymax=1.0, color="0.92", zorder=-2)
        ax.fill_between([0.0, 0.5], [1e-3, 1e-3], [budget_k, budget_k], color="tab:green", alpha=0.25, zorder=-1)
        ax.set_yscale("log")
        ax.set_xscale("log")
        ax.set_ylim(1e-2, 100.0)
        ax.set_xlim(0.3, 50.0)  # the goal's corner (SD <= 0.5 K) in view on every panel
        ax.set_xlabel("model: disc SD at the end of the design [K]")
        ax.set_title(f"mirrors fed: {title}", fontsize=9)
    axes[0].set_ylabel("largest swing at the fastest followed rate >= 30 Hz [K]\n(hollow at 60: none followed)")
    a2 = axes[3]
    for n in sorted({r["name"] for r in rows}):
        sel = sorted((r for r in rows if r["name"] == n), key=lambda r: r["spot_mm"])
        m = next(v for k, v in fam.items() if n.startswith(k))
        a2.plot([r["spot_mm"] for r in sel], [r["margin_peak_c"] for r in sel], marker=m, ms=3, lw=0.8, label=n)
    a2.axhline(45.0, color="k", ls=":", lw=1)
    a2.set_xlabel("spot radius [mm]")
    a2.set_ylabel("model: hottest point > 2 mm outside [°C]")
    a2.legend(fontsize=6, ncol=2)
    for w in spots:
        axes[0].scatter([], [], color=colour[w], label=f"{w:g} mm")
    axes[0].legend(fontsize=6, title="spot radius", title_fontsize=6, loc="upper left")
    fig.suptitle(f"scanner on nominal {tissue}: green, the goal's corner (SD <= 0.5 K, swing <= {budget_k:g} K)", fontsize=10)
    fig.tight_layout()
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    print(out)


if __name__ == "__main__":
    main()
