"""Fast against full: the 20 study trials (same specimens, same seeds) at both fidelity levels.

For each trial: the measured RMSE (the paper's figure), the maximum true temperature, and the d_f
trace (RMS of the tick-by-tick difference), with the fast level's tolerances (0.05 K, 0.1 K, 1 mm), and
the CPU seconds of each level.  Writes results/fast_vs_full.json.

    python experiments/fast_vs_full.py [--trials N] [--duration S] [--workers W]
"""

from __future__ import annotations

import argparse
import os
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np

from lasertwin.common.files import write_json
from lasertwin.apps.study import StudyConfig, plan_trials

TOLERANCES = {"rmse_measured_k": 0.05, "max_true_c": 0.1, "d_f_rms_mm": 1.0}
_ROBOT = None


def compare(full: dict, fast: dict) -> dict:
    """Per-trial differences of two runs' metrics and d_f series."""
    n = min(len(full["d_f_actual_m"]), len(fast["d_f_actual_m"]))
    d = np.asarray(full["d_f_actual_m"][:n]) - np.asarray(fast["d_f_actual_m"][:n])
    return {
        "rmse_measured_k": abs(full["metrics"]["rmse_measured_k"] - fast["metrics"]["rmse_measured_k"]),
        "max_true_c": abs(full["metrics"]["max_true_c"] - fast["metrics"]["max_true_c"]),
        "d_f_rms_mm": float(np.sqrt(np.mean(d**2))) * 1e3,
    }


def run_pair(cfg, robot=None, levels=("full", "fast")) -> dict:
    """Run ``cfg`` at both levels; returns their metrics, d_f series and CPU seconds."""
    from lasertwin.apps.trial import run_trial

    out = {}
    for level in levels:
        t0 = time.process_time()
        res = run_trial(replace(cfg, bench=replace(cfg.bench, fidelity=level)), robot=robot if level == "full" else None)
        out[level] = {"metrics": {k: float(v) for k, v in res.metrics.items()}, "status": res.status,
                      "d_f_actual_m": res.series["d_f_actual_m"].tolist(), "cpu_s": time.process_time() - t0}
    return out


def _worker(args) -> tuple[str, dict]:
    global _ROBOT
    label, cfg, levels = args
    from lasertwin.physics.robot import PandaTwin

    if _ROBOT is None and "full" in levels:
        _ROBOT = PandaTwin(cfg.bench.robot)
    return label, run_pair(cfg, _ROBOT, levels)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=5, help="specimens per tissue (the study: 5)")
    ap.add_argument("--duration", type=float, default=None, help="shorter profile [s] (default: the study's 90 s)")
    ap.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--out", type=Path, default=Path("results/fast_vs_full.json"))
    ap.add_argument("--full-from", type=Path, default=None,
                    help="reuse the full runs of an earlier --out (its 'runs'), run the fast level only")
    a = ap.parse_args()
    import json

    earlier = json.loads(a.full_from.read_text())["runs"] if a.full_from is not None else {}
    specs = plan_trials(StudyConfig(trials=a.trials))
    jobs = []
    for sp in specs:
        cfg = sp.config
        if a.duration is not None:
            from lasertwin.apps.trial import SpotTaskConfig
            from lasertwin.tasks.spot import Profile

            profile = cfg.task.profile
            ramp = min(profile.ramp_s, a.duration / 2)
            cfg = replace(cfg, task=SpotTaskConfig(Profile(target_c=profile.target_c, ramp_s=ramp, hold_s=a.duration - ramp)))
        jobs.append((sp.label, cfg, ("fast",) if sp.label in earlier else ("full", "fast")))
    t0 = time.perf_counter()
    with ProcessPoolExecutor(a.workers) as pool:
        results = dict(pool.map(_worker, jobs))
    for label, r in results.items():
        if "full" not in r:
            r["full"] = earlier[label]["full"]
    rows = {}
    print(f"{'trial':<11} {'RMSE full':>9} {'fast':>7} {'|d|':>7}   {'max T full':>10} {'fast':>7} {'|d|':>6}   "
          f"{'d_f RMS':>8}   {'CPU full':>8} {'fast':>6}")
    for label, _, _ in jobs:
        r = results[label]
        diff = compare(r["full"], r["fast"])
        mf, ms = r["full"]["metrics"], r["fast"]["metrics"]
        rows[label] = {"diff": diff, "full": mf, "fast": ms, "status": [r["full"]["status"], r["fast"]["status"]],
                       "cpu_s": [r["full"]["cpu_s"], r["fast"]["cpu_s"]]}
        print(f"{label:<11} {mf['rmse_measured_k']:9.4f} {ms['rmse_measured_k']:7.4f} {diff['rmse_measured_k']:7.4f}   "
              f"{mf['max_true_c']:10.3f} {ms['max_true_c']:7.3f} {diff['max_true_c']:6.3f}   "
              f"{diff['d_f_rms_mm']:6.3f} mm   {r['full']['cpu_s']:7.2f}s {r['fast']['cpu_s']:5.2f}s")
    worst = {k: max(row["diff"][k] for row in rows.values()) for k in TOLERANCES}
    ok = all(worst[k] <= TOLERANCES[k] for k in TOLERANCES)
    cpu = np.array([row["cpu_s"] for row in rows.values()])
    print(f"worst: RMSE {worst['rmse_measured_k']:.4f} K (tol 0.05), max true {worst['max_true_c']:.4f} K (tol 0.1), "
          f"d_f {worst['d_f_rms_mm']:.3f} mm RMS (tol 1) -> {'PASS' if ok else 'FAIL'}")
    print(f"CPU per trial: full {cpu[:, 0].mean():.2f} s, fast {cpu[:, 1].mean():.3f} s "
          f"({cpu[:, 0].mean() / cpu[:, 1].mean():.0f}x); wall {time.perf_counter() - t0:.0f} s")
    write_json(a.out, {"rows": rows, "worst": worst, "tolerances": TOLERANCES, "pass": ok,
                       "cpu_mean_s": {"full": float(cpu[:, 0].mean()), "fast": float(cpu[:, 1].mean())},
                       "duration_s": a.duration, "runs": {k: {"full": v["full"]} for k, v in results.items()}})


if __name__ == "__main__":
    main()
