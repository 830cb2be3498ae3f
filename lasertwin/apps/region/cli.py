"""``lasertwin region``: the region study over tissues and laser powers, its CLI and benchmark."""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from lasertwin.physics.optics import GaussianBeam
from lasertwin.physics.robot import PandaTwin
from lasertwin.physics.tissue import TISSUE_NAMES, get_tissue, sample_specimen
from lasertwin.tasks.spot import Profile
from lasertwin.control.region.meanlaw import RegionMeanConfig
from lasertwin.tasks.region.geometry import Region
from lasertwin.tasks.region.metrics import goal_met, summary
from .pictures import write_dose_png
from .trial import (METHODS, REGION_BENCH, RegionConfig, RegionControllerConfig, RegionTaskConfig, RegionTrial, region_grid,
                    run_region_trial)

__all__ = ["specimens", "run_region_study", "add_region_arguments", "run_region_from_args", "run_benchmark"]


def specimens(tissue: str, n: int, seed: int) -> list[Any]:
    """``n`` drawn specimens of ``tissue`` (seeded: [seed, tissue index, i]); n = 0: the nominal one."""
    if n == 0:
        return [get_tissue(tissue)]
    k = TISSUE_NAMES.index(tissue)
    return [sample_specimen(tissue, np.random.default_rng([seed, k, i])) for i in range(n)]


def _row(res: Any, method: str, index: int) -> dict[str, Any]:
    row = summary(res)
    row["method"] = method
    row["specimen_index"] = index
    specimen = res.config.bench.specimen
    row["specimen"] = {f: getattr(specimen, f) for f in specimen.__dataclass_fields__}
    row["interlock"] = res.interlock
    row["design"] = res.design
    return row


def run_region_study(
    tissues: Sequence[str] = TISSUE_NAMES,
    out_dir: str | Path = "results/region",
    powers_w: Sequence[float] = (GaussianBeam().power_w,),
    base: RegionConfig | None = None,
    progress: Callable[[str], None] | None = None,
    rerun: bool = False,
    methods: Sequence[str] = ("planned",),
    n_specimens: int = 0,
    seed: int = 0,
) -> dict[str, Any]:
    """Region trials: per method ("planned": ``powers_w`` is ignored, the planner sets the power;
    "ring": one run per power), tissue and specimen (``n_specimens`` drawn ones, or the nominal
    one).  Writes, into ``out_dir``: ``summary.json`` (rewritten after every trial), one dose PNG
    and one ``.npz`` (final surface, cycle-averaged surface, the disc histogram over time) per
    trial, and a .rrd per trial with ``rerun``.  The folder is locked for the run (one writer)."""
    from lasertwin.common.files import write_json

    from tqdm import tqdm

    base = base if base is not None else RegionConfig()
    out = Path(out_dir)
    robot = PandaTwin(base.bench.robot)
    plan = []
    drawn = {name: specimens(name, n_specimens, seed) for name in tissues}
    for method in methods:
        for p in (powers_w if method == "ring" else (None,)):
            # specimen-major: every tissue's first specimen comes first
            for i in range(max(len(v) for v in drawn.values())):
                for name in tissues:
                    plan.append((method, p, name, i, drawn[name][i]))
    from lasertwin.apps.sweep.lock import folder_lock
    from lasertwin.common.files import check_output_dir

    check_output_dir(out, "out")
    out.mkdir(parents=True, exist_ok=True)
    with folder_lock(out, "region study"):  # one writer per folder, before anything in it is touched
        rows: list[dict[str, Any]] = []
        bar = tqdm(total=100 * len(plan), desc="roi trials", unit="%", disable=progress is None, file=sys.stderr,
                   bar_format="{l_bar}{bar}| {n_fmt}/{total_fmt} [{elapsed}<{remaining}]")
        try:
            _trials(plan, base, robot, out, seed, rerun, progress, bar, rows)
        finally:
            bar.close()  # also on an error, so that its line ends before the error's
        data = {"trials": rows, "goal": _GOAL}
        write_json(out / "summary.json", data)
    return data


_GOAL = ("goal: 10 mm disc, ramp and hold to 50 degC; hold: cycle-averaged disc mean within +-0.5 K, "
         "cycle-averaged SD <= 1 K, >= 90 % of the disc within +-2 K for >= 90 % of the hold; always: no "
         "surface point above 55 degC, nothing > 2 mm outside above 45 degC, arm within 0.3 m/s and 2.4 m/s^2, "
         "power within the laser's limits")


def _trials(plan: list[Any], base: RegionConfig, robot: Any, out: Path, seed: int, rerun: bool,
            progress: Callable[[str], None] | None, bar: Any, rows: list[dict[str, Any]]) -> None:
    """Run the planned region trials, writing each one's files and the summary as it finishes."""
    from lasertwin.common.files import atomic_write, write_json

    goal = _GOAL
    for j, (method, p, name, i, sp) in enumerate(plan):
        beam = base.bench.beam if p is None else replace(base.bench.beam, power_w=float(p))
        # the camera's seed: the same per specimen for every method, so both see the same noise
        camera_seed = int(seed) * 1000 + 10 * TISSUE_NAMES.index(name) + i
        cfg = replace(base, bench=replace(base.bench, specimen=sp, beam=beam, seed=camera_seed),
                      controller=replace(base.controller, method=method))
        done = bar.n

        def advance(fraction: float, done: int = done) -> None:
            bar.update(done + int(round(100 * fraction)) - bar.n)

        res = run_region_trial(cfg, robot, progress=advance)
        bar.update(done + 100 - bar.n)
        row = _row(res, method, i)
        row["goal"] = goal_met(res.metrics)
        tag = f"{method}_{name}_{i}" + ("" if p is None else f"_{p:g}W")
        row["png"] = str(write_dose_png(res, out / f"dose_{tag}.png"))

        def save(tmp: str, res: Any = res) -> None:
            with open(tmp, "wb") as fh:
                np.savez_compressed(fh, x_m=res.surface_x_m, y_m=res.surface_y_m, final_c=res.final_surface_c,
                                    final_cycle_c=res.final_cycle_surface_c, hist_t_s=res.histogram_times_s,
                                    hist=res.histograms, time_s=res.series["time_s"],
                                    mean_true_c=res.series["mean_true_c"], reference_c=res.series["reference_c"],
                                    surface_max_c=res.series["surface_max_c"], power_w=res.series["power_command_w"])

        row["npz"] = str(atomic_write(out / f"maps_{tag}.npz", save))
        if rerun:
            from lasertwin.apps.viz import record_region_trial

            row["rrd"] = str(record_region_trial(res, out / f"roi_{tag}.rrd"))
        rows.append(row)
        write_json(out / "summary.json", {"trials": rows, "goal": goal})
        if progress is not None:
            m = res.metrics
            progress(f"{tag}: {res.status}, cycle mean err max {m['hold_max_abs_mean_cycle_error_k']:.2f} K, "
                     f"SD cycle max {m['hold_sd_cycle_max_k']:.2f} K, area90 {m.get('hold_fraction_area90_within_2k', float('nan')):.2f}, "
                     f"peak {m.get('surface_peak_c', float('nan')):.1f} degC, margin peak {m['margin_peak_c']:.1f} degC, "
                     f"{res.wall_time_s:.0f} s")


# ---------------------------------------------------------------------------------------- CLI
def add_region_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``lasertwin region``."""
    parser.add_argument("--tissue", action="append", choices=TISSUE_NAMES,
                        help="tissue (repeat for several; default all four)")
    parser.add_argument("--power", type=float, action="append", help="laser power [W] (repeatable; default 0.88)")
    parser.add_argument("--radius-mm", type=float, default=5.0, help="disc radius [mm] (default 5)")
    parser.add_argument("--margin-mm", type=float, default=2.0, help="margin for the outside metrics [mm]")
    parser.add_argument("--target", type=float, default=50.0, help="target temperature [degC]")
    parser.add_argument("--hold", type=float, default=70.0, help="hold time [s]")
    parser.add_argument("--ramp", type=float, default=20.0, help="ramp time [s]")
    parser.add_argument("--law", choices=("adaptive", "pi"), default="adaptive", help="today's ring scan's mean law")
    parser.add_argument("--method", action="append", choices=METHODS,
                        help="planned (power planned on the linear twin) or ring (today's defocus ring scan); repeatable")
    parser.add_argument("--specimens", type=int, default=0, help="drawn specimens per tissue (0: the nominal tissue)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the specimen draws and the camera")
    parser.add_argument("--cell-mm", type=float, default=0.3, help="lateral cell of the twin's solver grid [mm]")
    parser.add_argument("--out", default="results/region", help="output folder (summary.json, dose PNGs)")
    parser.add_argument("--rerun", action="store_true", help="also write a Rerun recording per trial")


def run_region_from_args(args: argparse.Namespace) -> int:
    """Run ``lasertwin region``: returns the exit code (0; 1 if a trial ran away)."""
    region = Region.disc((0.0, 0.0), args.radius_mm * 1e-3)
    margin_m = args.margin_mm * 1e-3
    base = RegionConfig(
        bench=replace(REGION_BENCH, grid=region_grid(region, margin_m, args.cell_mm * 1e-3)),
        task=RegionTaskConfig(region=region, margin_m=margin_m,
                              profile=Profile(target_c=args.target, ramp_s=args.ramp, hold_s=args.hold)),
        controller=RegionControllerConfig(ring=RegionMeanConfig(law=args.law)),
    )
    data = run_region_study(args.tissue or TISSUE_NAMES, args.out, args.power or (GaussianBeam().power_w,), base,
                         progress=print, rerun=args.rerun, methods=args.method or ("planned",),
                         n_specimens=args.specimens, seed=args.seed)
    print(f"wrote {Path(args.out) / 'summary.json'}")
    return 1 if any(r["status"] == "runaway" for r in data["trials"]) else 0


# ---------------------------------------------------------------------------------- benchmark
def run_benchmark(quick: bool = False) -> dict[str, Any]:
    """Wall time of a planned region trial on gelatin (9 s of the profile with ``quick``, else
    90 s): the planner's build (response banks, ripple, design) and its cost per re-plan (wall
    and CPU), and the loop's cost per tick."""
    prof = Profile(ramp_s=2.0, hold_s=7.0) if quick else Profile()
    cfg = RegionConfig(task=RegionTaskConfig(profile=prof, snapshot_period_s=0.0))
    t0 = time.perf_counter()
    trial = RegionTrial(cfg)
    build = time.perf_counter() - t0
    res = trial.run()
    n = len(res.series["time_s"])
    m = res.metrics
    figures = {
        "simulated_s": prof.duration_s,
        "build_s": build,
        "bank_build_s": m.get("bank_build_s", float("nan")),
        "design_s": m.get("design_wall_s", float("nan")),
        "replan_mean_ms": 1e3 * m.get("replan_wall_mean_s", float("nan")),
        "replan_max_ms": 1e3 * m.get("replan_wall_max_s", float("nan")),
        "replan_cpu_mean_ms": 1e3 * m.get("replan_cpu_mean_s", float("nan")),
        "replan_cpu_max_ms": 1e3 * m.get("replan_cpu_max_s", float("nan")),
        "wall_s": res.wall_time_s,
        "ms_per_tick": 1e3 * res.wall_time_s / n,
        "real_time_factor": prof.duration_s / res.wall_time_s,
        "grid_shape": list(trial.solver.grid.shape),
        "mean_substeps": float(np.nanmean(res.series["substeps"])),
    }
    print(f"roi: {prof.duration_s:g} s planned region trial (10 mm disc, gelatin), grid {figures['grid_shape']}")
    print(f"  build {build:.2f} s (one response bank {figures['bank_build_s']:.2f} s, design {figures['design_s']:.2f} s), "
          f"re-plan {figures['replan_mean_ms']:.1f} ms mean, {figures['replan_max_ms']:.1f} ms max "
          f"(CPU {figures['replan_cpu_mean_ms']:.1f} ms mean, {figures['replan_cpu_max_ms']:.1f} ms max)")
    print(f"  run {res.wall_time_s:.2f} s = {figures['ms_per_tick']:.2f} ms per 10 ms tick "
          f"({figures['real_time_factor']:.1f}x real time), {figures['mean_substeps']:.1f} solver sub-steps per tick")
    return figures
