"""Where a full-level 90 s trial's CPU goes: the package default and the study's default rig,
each in a fresh process, as a user's first trial runs.

    python experiments/tick_budget.py [--figure docs/img/tick_budget.png] [--json results/tick_budget.json]

Each trial runs in its own new process (so its set-up is paid as a user pays it: the camera's
tables, the pixel map, numba's cache loaded).  Its CPU (``time.process_time`` of the process
around ``Trial.run``) is split by the bench's own per-part clocks (``TrialResult.timings_s``:
the solver, the camera (which evaluates the surface map first), the robot, the optics, the
control); what they do not cover (the set-up, the runner's own Python, logging) is "the rest".
The parts' clocks are wall clocks, so read the split on a quiet machine: the figure names the
CPU and the load averages before and after.  Each kind runs ``--repeats`` times; one stacked bar
per kind (its median run by CPU), with the 5 s goal.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

_TRIAL = """
import json, sys, time
from lasertwin.apps.trial import Trial, TrialConfig
if sys.argv[1] == "rig":
    from lasertwin.apps.study import load_rig
    from lasertwin.apps.study.plan import plan_trials
    config = plan_trials(load_rig().study_config(tissues=("gelatin",), trials=1))[0].config
else:
    config = TrialConfig()
trial = Trial(config)
t0 = time.process_time()
result = trial.run()
print(json.dumps({"cpu_s": time.process_time() - t0, "parts_s": dict(result.timings_s)}))
"""
_PARTS = ("solver", "camera", "robot", "optics", "control")
_LABELS = {"default": "package default\n(no evaporation, no air)", "rig": "the study's default rig\n(evaporation and air on)"}


def measure(kind: str) -> dict:
    """One 90 s trial of ``kind`` ("default" or "rig") in a new process: its CPU and parts [s]."""
    out = subprocess.run([sys.executable, "-c", _TRIAL, kind], capture_output=True, text=True, check=True,
                         env={**os.environ, "OPENBLAS_NUM_THREADS": "1"})
    row = json.loads(out.stdout.strip().splitlines()[-1])
    row["rest_s"] = row["cpu_s"] - sum(row["parts_s"].get(p, 0.0) for p in _PARTS)
    return row


def draw(rows: dict, path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8.0, 3.6))
    colours = dict(zip((*_PARTS, "rest"), plt.cm.tab10.colors))
    for y, (kind, row) in enumerate(rows.items()):
        left = 0.0
        for part in (*_PARTS, "rest"):
            width = row["rest_s"] if part == "rest" else row["parts_s"].get(part, 0.0)
            name = "camera (and the surface map)" if part == "camera" else part
            ax.barh(y, width, left=left, color=colours[part], label=name if y == 0 else None)
            if width > 0.35:
                ax.text(left + width / 2, y, f"{width:.1f}", ha="center", va="center", fontsize=8, color="white")
            left += width
        ax.text(left + 0.1, y, f"{row['cpu_s']:.2f} s", va="center", fontsize=9)
    ax.axvline(5.0, color="k", ls="--", lw=1)
    ax.text(5.05, -0.44, "goal: 5 s", fontsize=8, va="top", bbox=dict(fc="white", ec="none", pad=1))
    ax.set_yticks(range(len(rows)), [_LABELS[k] for k in rows])
    ax.set_xlabel("CPU of one 90 s trial in a new process [s]")
    ax.set_xlim(0.0, max(r["cpu_s"] for r in rows.values()) * 1.18)
    ax.invert_yaxis()
    ax.legend(ncol=6, fontsize=8, loc="lower center", bbox_to_anchor=(0.5, 1.0), frameon=False)
    ax.set_title(title, fontsize=8, pad=22)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.stem + ".part" + path.suffix)
    fig.savefig(tmp, dpi=130)
    plt.close(fig)
    os.replace(tmp, path)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--figure", type=Path, default=Path("docs/img/tick_budget.png"))
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--repeats", type=int, default=3, help="trials per kind; the median by CPU is drawn")
    args = parser.parse_args(argv)
    from lasertwin.apps.perf.report import cpu_model

    before = os.getloadavg()
    if args.repeats < 1:
        parser.error(f"--repeats must be >= 1, got {args.repeats}")
    runs = {kind: sorted((measure(kind) for _ in range(args.repeats)), key=lambda r: r["cpu_s"]) for kind in ("default", "rig")}
    rows = {kind: r[len(r) // 2] for kind, r in runs.items()}
    after = os.getloadavg()
    for kind, row in rows.items():
        parts = ", ".join(f"{p} {row['parts_s'].get(p, 0.0):.2f}" for p in _PARTS)
        every = ", ".join(f"{r['cpu_s']:.2f}" for r in runs[kind])
        print(f"{kind}: median {row['cpu_s']:.2f} s CPU of {every} ({parts}, the rest {row['rest_s']:.2f}) [s]")
    title = (f"{cpu_model()}, {os.cpu_count()} cores; load average {before[0]:.2f} before, {after[0]:.2f} after "
             f"(python experiments/tick_budget.py; the median of {args.repeats})")
    draw(rows, args.figure, title)
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"rows": rows, "runs": runs, "load_before": before, "load_after": after, "cpu": cpu_model()},
                                        indent=2))
    print(f"wrote {args.figure}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
