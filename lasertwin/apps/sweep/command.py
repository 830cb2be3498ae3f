"""``lasertwin sweep``: its arguments and its run."""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path

from lasertwin.common.files import check_output_dir
from lasertwin.exceptions import ParameterError
from .backends import BACKENDS
from .plan import FULL_CHECK_TRIALS, check_plan, find_trial
from .report import format_summary
from .run import WORKERS_PER_CORE, max_workers, rerun_trial, run_sweep
from .spec import load_sweep
from .table import TABLE_NAME

__all__ = ["add_sweep_arguments", "check_sweep_args", "run_sweep_from_args"]


def add_sweep_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``lasertwin sweep``."""
    parser.add_argument("config", help="sweep TOML file (see experiments/sweep_*.toml)")
    parser.add_argument("--out", default=None, help="output folder (default results/sweep/<name>)")
    parser.add_argument("--backend", choices=BACKENDS, default="auto",
                        help="where trials run: auto (Ray if installed, else process), ray, process, serial")
    parser.add_argument("--address", default=None,
                        help="an existing Ray cluster: HOST:6379, auto, or ray://HOST:10001 (needs ray[client])")
    parser.add_argument("--workers", type=int, default=None, help="parallel trials (default: all cores)")
    parser.add_argument("--limit", type=int, default=None, help="run at most N of the remaining trials, then stop")
    parser.add_argument("--retry-errors", action="store_true", help="run again the trials recorded as errors")
    parser.add_argument("--dry-run", action="store_true", help="validate and plan only; print the size")
    parser.add_argument("--rerun", metavar="TRIAL", default=None,
                        help="run one trial alone (e.g. gelatin/g3/d0/k1) and write its time series")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--no-plot", action="store_true", help="no rmse.png")


def check_sweep_args(args: argparse.Namespace) -> None:
    """Check the flags of ``lasertwin sweep`` (ParameterError naming the flag) before any work."""
    if args.workers is not None and args.workers < 1:
        raise ParameterError("--workers", args.workers, "an integer >= 1", "leave --workers out for all cores")
    if args.workers is not None and not args.address and args.workers > max_workers():
        raise ParameterError("--workers", args.workers, f"an integer in [1, {max_workers()}]",
                             f"at most {WORKERS_PER_CORE} local processes per core")
    if args.limit is not None and args.limit < 0:
        raise ParameterError("--limit", args.limit, "an integer >= 0")
    if args.out is not None:
        check_output_dir(args.out, "--out")


def run_sweep_from_args(args: argparse.Namespace) -> int:
    """``lasertwin sweep``: 0 when done; 1 if trials failed (each recorded as an error row, the
    others run; the failed ones are named on stderr), 128 + the
    signal's number if interrupted (130 SIGINT, 143 SIGTERM).  Bad input raises ParameterError
    (a LaserTwinError) before any trial starts; an unusable output folder OutputError."""
    check_sweep_args(args)
    spec = load_sweep(args.config)
    out = Path(args.out) if args.out else Path("results") / "sweep" / spec.name
    if args.dry_run:
        built = check_plan(spec)
        checked = (f"all {built} configs built and valid" if spec.n_trials <= FULL_CHECK_TRIALS else
                   f"{built} checks: every tissue, every grid value, the ends of every random range, each "
                   "value alone; the configs are built as their trials run")
        print(f"sweep {spec.name}: {spec.n_points} points x {spec.trials_per_point} = {spec.n_trials} trials; "
              f"swept: {', '.join(spec.swept_keys) or '(nothing)'}; config OK ({checked})")
        return 0
    check_output_dir(out, "--out")
    if args.rerun:
        find_trial(spec, args.rerun)  # a bad name fails before the trial runs
        result = rerun_trial(spec, args.rerun, out)
        print(f"{args.rerun}: status {result.status}; " + ", ".join(f"{k} {v:.4g}" for k, v in result.metrics.items()))
        print(f"wrote {out / 'rerun' / (args.rerun.replace('/', '_') + '.csv')}")
        return 0
    outcome = run_sweep(spec, out, backend=args.backend, workers=args.workers, address=args.address,
                        limit=args.limit, retry_errors=args.retry_errors, progress=not args.no_progress,
                        plot=not args.no_plot)
    print(format_summary(outcome.summary))
    rate = outcome.summary["last_run"]["trials_per_minute"]
    print(f"ran {outcome.ran} trial(s) on {outcome.backend} in {outcome.wall_time_s:.1f} s"
          + (f" ({rate:.1f} trials/min)" if rate else "") + f", skipped {outcome.skipped} already done, "
          f"{outcome.failed} failed; wrote {out}/{TABLE_NAME}, summary.json" + ("" if args.no_plot or outcome.interrupted else ", rmse.png"))
    if outcome.interrupted:
        name = signal.Signals(outcome.interrupted).name
        print(f"lasertwin: interrupted ({name}): run the same command again to finish (done trials are kept)",
              file=sys.stderr)
        return 128 + outcome.interrupted
    if outcome.failed_trials:  # recorded in the table (--retry-errors runs them again); named here
        from ..exits import EXIT_FAILED, report_error

        report_error(f"error: {len(outcome.failed_trials)} of {outcome.ran} trials failed: "
                     + "; ".join(f"{trial} ({why[:200]})" for trial, why in outcome.failed_trials[:20])
                     + (f"; and {len(outcome.failed_trials) - 20} more" if len(outcome.failed_trials) > 20 else ""))
        return EXIT_FAILED
    return 0
