"""Can a wider spot meet the scanner's goal?  Every pattern under spot radii of 1-4 mm: its
open-loop design on the nominal model, the model's disc at the end (its SD, its +-1 K share, the
hottest point more than 2 mm outside), and per rate the closed-form swing against the rates the
galvanometer follows.

    python experiments/scanner_wide.py [--tissue gelatin] [--json results/scanwide/wide.json] \\
        [--figure docs/img/scanner_wide.png]

The closed-form argument: a point's swing per pass scales like the zone power / (w f L), w the
spot radius, f the figure rate and L the path's length per figure, and the mirrors' tracking
error is judged against a quarter of w, so a wider spot asks for fewer rings and a lower rate,
which the mirrors can follow, at the cost of the disc's edge (a wide Gaussian spills over the
rim) and the 2 mm margin.  The planner's own pieces give the numbers
(lasertwin.control.region.scanplan with ``rank_by_swing``: each candidate's design, its swing per
rate and its followed rates, the head at the spot's distance, the mirrors fed the pattern
continuously).  Prints a markdown table (one row per candidate, the best of each spot in bold),
writes the figures as JSON and draws the picture: the largest swing at the fastest followed rate
and the margin's hottest point against the spot radius.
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
from lasertwin.control.region.scanplan import WIDE_SCAN_PLAN, plan_scan
from lasertwin.physics.bioheat import Boundary
from lasertwin.physics.optics import normal_reflectance
from lasertwin.physics.tissue import get_tissue
from lasertwin.tasks.region import Region, RegionZones
from lasertwin.tasks.spot import Profile

SPOTS_MM = (1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0)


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
    args = ap.parse_args()
    reg, prof = Region.disc(), Profile()
    tissue = get_tissue(args.tissue)
    tr = 1.0 - float(normal_reflectance())
    beam = BenchConfig().beam
    h = Boundary().top.h_w_per_m2_k

    def feasible(pattern, w):
        return scanner_feasible(pattern, SCANNER_HEAD, spot_distance_m(beam, w) - SCANNER_HEAD.x_mirror_position_m, w)

    from dataclasses import replace

    cfg = replace(WIDE_SCAN_PLAN, spot_radii_m=tuple(w * 1e-3 for w in SPOTS_MM))
    pc = cfg.planner
    zones = RegionZones(reg, pc.n_inside_bands, pc.outside_edges_m, 2e-3)
    n_int = int(math.ceil(prof.duration_s / pc.interval_s)) + pc.horizon_intervals + 1
    c0 = time.process_time()
    plan = plan_scan(cfg, reg, zones, tissue, n_int, None, prof, BenchConfig().specimen.initial_temperature_c, 30.0, tr, h,
                     feasible)
    cpu = time.process_time() - c0
    rows = []
    for c in plan.candidates:
        followed = [f for f in cfg.rates_hz if feasible(replace(c.pattern, rate_hz=f), c.spot_radius_m)]
        fmax = max(followed) if followed else float("nan")
        row = {"name": c.name, "spot_mm": c.spot_radius_m * 1e3, "cost_k": c.cost_k,
               "zone_power_max_w": float(np.max(c.hold_zone_power_w)), "fastest_followed_hz": fmax,
               "swing_at_fastest_k": c.swing_by_rate_k.get(fmax, float("nan")), "rate_hz": c.rate_hz,
               "swing_at_rate_k": c.swing_by_rate_k.get(c.rate_hz, float("nan")),
               "swing_by_rate_k": {f"{k:g}": v for k, v in c.swing_by_rate_k.items()},
               **model_figures(c, reg, 2e-3, prof.target_c)}
        rows.append(row)
    print(f"{args.tissue}: {len(rows)} candidates planned in {cpu:.0f} s CPU; chosen {plan.name} under "
          f"{plan.spot_radius_m * 1e3:g} mm at {plan.pattern.rate_hz:g} Hz\n")
    print("| spot [mm] | pattern | largest zone power [W] | fastest followed [Hz] | swing there [K] | model SD [K] "
          "| model ±1 K share | model mean error [K] | > 2 mm outside [°C] | cost + swing excess [K] |")
    print("| --- " * 10 + "|")
    for w in SPOTS_MM:
        sel = [r for r in rows if abs(r["spot_mm"] - w) < 1e-9]
        best = min(sel, key=lambda r: r["cost_k"] + max(0.0, r["swing_at_rate_k"] - cfg.swing_budget_k)
                   if math.isfinite(r["swing_at_rate_k"]) else math.inf)
        for r in sel:
            b = "**" if r is best else ""
            score = r["cost_k"] + max(0.0, r["swing_at_rate_k"] - cfg.swing_budget_k) if math.isfinite(r["swing_at_rate_k"]) else math.inf
            print(f"| {w:g} | {b}{r['name']}{b} | {r['zone_power_max_w']:.1f} | {r['fastest_followed_hz']:g} | "
                  f"{r['swing_at_fastest_k']:.2f} | {r['sd_k']:.2f} | {r['share_1k']:.2f} | {r['mean_error_k']:+.2f} | "
                  f"{r['margin_peak_c']:.1f} | {score:.2f} |", flush=True)
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps({"tissue": args.tissue, "rows": rows, "cpu_s": cpu,
                                               "chosen": [plan.name, plan.spot_radius_m, plan.pattern.rate_hz]}, indent=1))
    if args.figure:
        figure(rows, args.figure, cfg.swing_budget_k)


def figure(rows: list[dict], out: str, budget_k: float) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    names = sorted({r["name"] for r in rows})
    for n in names:
        sel = sorted((r for r in rows if r["name"] == n), key=lambda r: r["spot_mm"])
        w = [r["spot_mm"] for r in sel]
        a1.semilogy(w, [r["swing_at_fastest_k"] for r in sel], "o-", label=n)
        a2.plot(w, [r["margin_peak_c"] for r in sel], "o-", label=n)
    a1.axhline(budget_k, color="k", ls=":", lw=1)
    a1.set_xlabel("spot radius [mm]")
    a1.set_ylabel("largest swing at the fastest rate the mirrors follow [K]")
    a2.axhline(45.0, color="k", ls=":", lw=1)
    a2.set_xlabel("spot radius [mm]")
    a2.set_ylabel("model: hottest point > 2 mm outside [°C]")
    a1.legend(fontsize=7, ncol=2)
    fig.suptitle("scanner on nominal gelatin: the swing the mirrors allow, and the margin, vs spot radius")
    fig.tight_layout()
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    print(out)


if __name__ == "__main__":
    main()
