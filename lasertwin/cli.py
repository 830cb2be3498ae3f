"""Command line of lasertwin.

    lasertwin study [--tissue T ...] [--trials N] [--controller adaptive|pi|fixed] [--seed S] [--out DIR]
    lasertwin run   [--tissue T] [--controller C] [--seed S] [--save F.rrd | --spawn | --connect [URL]]
    lasertwin sweep CONFIG.toml [--backend ray|process|serial] [--address ADDR] [--out DIR]
    lasertwin roi   [--tissue T ...] [--power W] [--radius-mm R] [--out DIR]   (region-of-interest heating)
    lasertwin bench NAME [--quick] [--json]
"""

from __future__ import annotations

import argparse
import sys
import time

from .exceptions import LaserTwinError

__all__ = ["main", "build_parser"]


def build_parser() -> argparse.ArgumentParser:
    from .benchmarks import BENCHMARKS
    from .tissue import TISSUE_NAMES
    from .twin import CONTROLLERS

    parser = argparse.ArgumentParser(prog="lasertwin", description="Digital twin of robotic laser tissue heating.")
    sub = parser.add_subparsers(dest="command", required=True)

    study = sub.add_parser("study", help="the paper's four-tissue study (the main job)")
    study.add_argument("--tissue", action="append", choices=TISSUE_NAMES, help="tissue (repeat for several; default all four)")
    study.add_argument("--trials", type=int, default=5, help="specimens per tissue (default 5, as the paper)")
    study.add_argument("--controller", choices=CONTROLLERS, default="adaptive")
    study.add_argument("--seed", type=int, default=0)
    study.add_argument("--out", default="results/study", help="output folder (default results/study)")
    study.add_argument("--workers", type=int, default=None, help="parallel processes (default: all cores)")
    study.add_argument("--no-progress", action="store_true", help="no progress bar")
    study.add_argument("--record", choices=("none", "median", "all"), default="median",
                       help="Rerun recordings: each tissue's median trial (default), every trial, or none")
    study.add_argument("--max-rmse", type=float, default=None,
                       help="exit 1 if any tissue's mean RMSE [K] exceeds this, or a trial runs away or trips the interlock (CI)")

    run = sub.add_parser("run", help="one closed-loop trial, optionally shown in Rerun")
    run.add_argument("--tissue", choices=TISSUE_NAMES, default="gelatin")
    run.add_argument("--controller", choices=CONTROLLERS, default="adaptive")
    run.add_argument("--seed", type=int, default=0, help="study seed: the specimen is trial 0 of this tissue")
    run.add_argument("--nominal", action="store_true", help="the tissue's default properties instead of a drawn specimen")
    from . import viz

    viz.add_viewer_args(run)

    from .sweep import add_sweep_arguments

    sweep = sub.add_parser("sweep", help="parameter sweep from a TOML file (Ray, process pool or serial)")
    add_sweep_arguments(sweep)

    from .roi import add_roi_arguments

    roi = sub.add_parser("roi", help="heat a region of interest by scanning the fibre (the paper's future work)")
    add_roi_arguments(roi)

    bench = sub.add_parser("bench", help="print speed figures of a part of the twin")
    bench.add_argument("name", choices=sorted(BENCHMARKS), help="what to benchmark")
    bench.add_argument("--json", action="store_true", help="also print the figures as JSON")
    bench.add_argument("--quick", action="store_true", help="a shorter run (smoke check)")
    return parser


def _study(args: argparse.Namespace) -> int:
    from .study import StudyConfig, format_table, run_study
    from .tissue import TISSUE_NAMES

    tissues = tuple(args.tissue) if args.tissue else TISSUE_NAMES
    config = StudyConfig(tissues=tissues, trials=args.trials, controller=args.controller, seed=args.seed)
    t0 = time.perf_counter()
    outcome = run_study(config, args.out, workers=args.workers, progress=not args.no_progress, record=args.record)
    summary = outcome.summary
    print(format_table(summary))
    cpu = summary["cpu_time_by_part_s"]
    total_cpu = sum(cpu.values()) or 1.0
    parts = ", ".join(f"{k} {100 * v / total_cpu:.0f} %" for k, v in sorted(cpu.items(), key=lambda kv: -kv[1]))
    n = sum(len(t["trials"]) for t in summary["tissues"].values())
    print(f"{n} trials of {config.template.profile.duration_s:g} s in {time.perf_counter() - t0:.1f} s wall "
          f"({summary['wall_time_s']:.1f} s running trials); loop CPU time: {parts}")
    rec = summary.get("recordings", {})
    extra = f", {len(rec)} Rerun recordings ({args.out}/<tissue>_median.rrd; view with `rerun FILE`)" if rec else ""
    print(f"wrote {args.out}/summary.json, {args.out}/fig3.png, {args.out}/trials/*.csv|json{extra}")
    if rec and not all(r["reproduces_trial"] for r in rec.values()):
        print("FAIL: a median trial rerun for its recording did not reproduce the trial", file=sys.stderr)
        return 1
    if args.max_rmse is not None:
        bad = [k for k, t in summary["tissues"].items()
               if not t["rmse_measured_k"]["mean"] <= args.max_rmse or t["runaways"] or t["interlocks"]]
        if bad:
            print(f"FAIL: mean RMSE above {args.max_rmse} K, a runaway or an interlock trip in: {', '.join(bad)}", file=sys.stderr)
            return 1
        print(f"OK: every tissue's mean RMSE is at most {args.max_rmse} K; no trial ran away or tripped the interlock")
    return 0


def _run(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from tqdm import tqdm

    from . import viz
    from .study import StudyConfig, plan_trials, run_recorded
    from .tissue import get_tissue

    spec = plan_trials(StudyConfig(tissues=(args.tissue,), trials=1, controller=args.controller, seed=args.seed))[0]
    config = replace(spec.config, specimen=get_tissue(args.tissue)) if args.nominal else spec.config
    options = viz.viewer_options(args)
    bar = tqdm(total=100, desc=f"{args.tissue} trial", unit="%", file=sys.stderr)

    def progress(fraction: float) -> None:
        bar.update(int(round(100 * fraction)) - bar.n)

    result, path = run_recorded(config, options, progress=progress)
    bar.update(100 - bar.n)
    bar.close()
    m = result.metrics
    print(f"{args.tissue} ({args.controller}): RMSE {m['rmse_measured_k']:.2f} K measured, {m['rmse_true_k']:.2f} K true; "
          f"max {m['max_true_c']:.1f} degC; d_f {100 * m['d_f_min_m']:.1f}-{100 * m['d_f_max_m']:.1f} cm; "
          f"status {result.status}{' (' + result.interlock['reason'] + ')' if result.interlock else ''}; "
          f"{result.wall_time_s:.1f} s wall")
    if path is not None:
        print(f"wrote {path} (view with `rerun {path}`)")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        if args.command == "study":
            return _study(args)
        if args.command == "run":
            return _run(args)
        if args.command == "roi":
            from .roi import run_roi_from_args

            return run_roi_from_args(args)
        if args.command == "sweep":
            from .sweep import run_sweep_from_args

            return run_sweep_from_args(args)
        if args.command == "bench":
            from .benchmarks import dump, get_benchmark

            figures = get_benchmark(args.name)(quick=args.quick)
            if args.json:
                print(dump(figures))
            return 0
    except LaserTwinError as err:
        print(f"lasertwin: error: {err}", file=sys.stderr)
        return 2
    parser.error(f"unknown command {args.command!r}")
    return 2


if __name__ == "__main__":
    sys.exit(main())
