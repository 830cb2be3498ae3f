"""``lasertwin sweep``: its arguments and its run."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .plan import plan_sweep
from .report import format_summary
from .run import rerun_trial, run_sweep
from .spec import load_sweep
from .table import TABLE_NAME
from .backends import BACKENDS

__all__ = ["add_sweep_arguments", "run_sweep_from_args"]

# ------------------------------------------------------------------------------------------ CLI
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


def run_sweep_from_args(args: argparse.Namespace) -> int:
    """``lasertwin sweep``: 0 when done (failed trials are recorded, not fatal), 130 if interrupted.
    Bad input raises ParameterError (a LaserTwinError) before any trial starts."""
    spec = load_sweep(args.config)
    out = Path(args.out) if args.out else Path("results") / "sweep" / spec.name
    if args.dry_run:
        trials = plan_sweep(spec)
        print(f"sweep {spec.name}: {spec.n_points} points x {spec.trials_per_point} = {len(trials)} trials; "
              f"swept: {', '.join(spec.swept_keys) or '(nothing)'}; config OK")
        return 0
    if args.rerun:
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
          f"{outcome.failed} failed; wrote {out}/{TABLE_NAME}, summary.json" + ("" if args.no_plot else ", rmse.png"))
    if outcome.interrupted:
        print("interrupted: run the same command again to finish (done trials are kept)", file=sys.stderr)
        return 130
    return 0


