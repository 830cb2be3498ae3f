"""``lasertwin roi``: the region study over tissues and laser powers, its CLI and benchmark."""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from ..optics import GaussianBeam
from ..robot import PandaTwin
from ..tissue import TISSUE_NAMES, get_tissue
from ..twin import Profile
from .defocus import RoiControlConfig
from .geometry import Region
from .metrics import goal_met, summary
from .pictures import write_dose_png
from .trial import RoiConfig, RoiTrial, run_roi_trial

__all__ = ["run_roi_study", "add_roi_arguments", "run_roi_from_args", "run_benchmark"]


def run_roi_study(
    tissues: Sequence[str] = TISSUE_NAMES,
    out_dir: str | Path = "results/roi",
    powers_w: Sequence[float] = (GaussianBeam().power_w,),
    base: RoiConfig | None = None,
    progress: Callable[[str], None] | None = None,
    rerun: bool = False,
) -> dict[str, Any]:
    """One trial per tissue (nominal properties) and laser power; writes summary.json and one
    dose PNG per trial into ``out_dir`` (and a .rrd per trial with ``rerun``)."""
    from .._io import write_json

    from tqdm import tqdm

    base = base if base is not None else RoiConfig()
    out = Path(out_dir)
    robot = PandaTwin(base.robot)
    rows = []
    n_trials = len(powers_w) * len(tissues)
    # A bar over simulated time: a region trial costs ~30 s of wall time.
    bar = tqdm(total=100 * n_trials, desc="roi trials", unit="%", disable=progress is None, file=sys.stderr,
               bar_format="{l_bar}{bar}| {n_fmt}/{total_fmt} [{elapsed}<{remaining}]")
    for p in powers_w:
        for name in tissues:
            cfg = replace(base, specimen=get_tissue(name), beam=replace(base.beam, power_w=float(p)))
            done = bar.n

            def advance(fraction: float, done: int = done) -> None:
                bar.update(done + int(round(100 * fraction)) - bar.n)

            res = run_roi_trial(cfg, robot, progress=advance)
            bar.update(done + 100 - bar.n)
            row = summary(res)
            row["goal"] = goal_met(res.metrics)
            tag = f"{name}_{p:g}W"
            row["png"] = str(write_dose_png(res, out / f"dose_{tag}.png"))
            if rerun:
                from ..viz import record_roi_trial

                row["rrd"] = str(record_roi_trial(res, out / f"roi_{tag}.rrd"))
            rows.append(row)
            if progress is not None:
                m = res.metrics
                progress(f"{tag}: hold RMSE {m['hold_rmse_mean_true_k']:.2f} K, mean err {m['hold_mean_error_k']:+.2f} K, "
                         f"SD {m['hold_sd_mean_k']:.2f} (max {m['hold_sd_max_k']:.2f}) K, margin peak "
                         f"{m['margin_peak_c']:.1f} degC, {res.wall_time_s:.0f} s")
    bar.close()
    data = {"trials": rows, "goal": "10 mm disc within +-2 K of 50 degC for the 70 s hold, SD <= 1.5 K, "
                                    "nothing beyond a 2 mm margin above 45 degC"}
    write_json(out / "summary.json", data)
    return data


# ---------------------------------------------------------------------------------------- CLI
def add_roi_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``lasertwin roi``."""
    parser.add_argument("--tissue", action="append", choices=TISSUE_NAMES,
                        help="tissue (repeat for several; default all four)")
    parser.add_argument("--power", type=float, action="append", help="laser power [W] (repeatable; default 0.88)")
    parser.add_argument("--radius-mm", type=float, default=5.0, help="disc radius [mm] (default 5)")
    parser.add_argument("--margin-mm", type=float, default=2.0, help="margin for the outside metrics [mm]")
    parser.add_argument("--target", type=float, default=50.0, help="target temperature [degC]")
    parser.add_argument("--hold", type=float, default=70.0, help="hold time [s]")
    parser.add_argument("--ramp", type=float, default=20.0, help="ramp time [s]")
    parser.add_argument("--law", choices=("adaptive", "pi"), default="adaptive")
    parser.add_argument("--out", default="results/roi", help="output folder (summary.json, dose PNGs)")
    parser.add_argument("--rerun", action="store_true", help="also write a Rerun recording per trial")


def run_roi_from_args(args: argparse.Namespace) -> int:
    """Run ``lasertwin roi``: returns the exit code (0; 1 if a trial ran away)."""
    base = RoiConfig(
        region=Region.disc((0.0, 0.0), args.radius_mm * 1e-3),
        margin_m=args.margin_mm * 1e-3,
        profile=Profile(target_c=args.target, ramp_s=args.ramp, hold_s=args.hold),
        control=RoiControlConfig(law=args.law),
    )
    data = run_roi_study(args.tissue or TISSUE_NAMES, args.out, args.power or (GaussianBeam().power_w,), base,
                         progress=print, rerun=args.rerun)
    print(f"wrote {Path(args.out) / 'summary.json'}")
    return 1 if any(r["status"] == "runaway" for r in data["trials"]) else 0


# ---------------------------------------------------------------------------------- benchmark
def run_benchmark(quick: bool = False) -> dict[str, Any]:
    """Wall time of a region trial on gelatin (9 s of the profile with ``quick``, else 90 s)."""
    prof = Profile(ramp_s=2.0, hold_s=7.0) if quick else Profile()
    cfg = RoiConfig(profile=prof, snapshot_period_s=0.0)
    t0 = time.perf_counter()
    trial = RoiTrial(cfg)
    build = time.perf_counter() - t0
    res = trial.run()
    n = len(res.series["time_s"])
    figures = {
        "simulated_s": prof.duration_s,
        "build_s": build,
        "wall_s": res.wall_time_s,
        "ms_per_tick": 1e3 * res.wall_time_s / n,
        "real_time_factor": prof.duration_s / res.wall_time_s,
        "grid_shape": list(trial.solver.grid.shape),
        "mean_substeps": float(np.nanmean(res.series["substeps"])),
    }
    print(f"roi: {prof.duration_s:g} s region trial (10 mm disc, gelatin), grid {figures['grid_shape']}")
    print(f"  build {build:.2f} s, run {res.wall_time_s:.2f} s = {figures['ms_per_tick']:.2f} ms per 10 ms tick "
          f"({figures['real_time_factor']:.1f}x real time), {figures['mean_substeps']:.1f} solver sub-steps per tick")
    return figures
