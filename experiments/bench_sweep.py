"""Trials per minute of a sweep on this machine: serial vs process pool vs local Ray, and the
overhead per trial (what a worker spends outside the trial: scheduling, serialisation, start-up).

Run:

    python experiments/bench_sweep.py           # 24 trials of 5 s simulated per backend (~2 min)
    python experiments/bench_sweep.py --quick   # 8 trials of 2 s (smoke check)
    python experiments/bench_sweep.py --json    # also print the figures as JSON
    python experiments/bench_sweep.py --trials 8 --hold 89   # full-length (90 s) trials (~3 min)

Ray is measured only when it is installed (pip install 'lasertwin[ray]').  Each backend runs the
same sweep (one tissue, one point, N replicates) into a temporary folder.  Overhead per trial is
(wall time x workers - sum of the trials' own time in the worker) / N: worker-seconds not spent
building and running trials, i.e. pool or Ray start-up, scheduling, pickling and the CSV append,
spread over the trials.  It also times an empty Ray task, with and without a TrialConfig argument,
to separate Ray's own round trip from the trial.  The same function is
``lasertwin.apps.sweep.run_benchmark``.
"""

import argparse
import json

from lasertwin.apps.sweep import run_benchmark

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer, shorter trials")
    parser.add_argument("--json", action="store_true", help="also print the figures as JSON")
    parser.add_argument("--trials", type=int, default=None, help="trials per backend (default 24, quick 8)")
    parser.add_argument("--hold", type=float, default=None, help="hold of each trial after its 1 s ramp [s]")
    args = parser.parse_args()
    figures = run_benchmark(quick=args.quick, trials=args.trials, hold_s=args.hold)
    if args.json:
        print(json.dumps(figures, indent=2, sort_keys=True, default=float))
