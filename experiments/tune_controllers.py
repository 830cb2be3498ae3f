"""Tune the controllers on simulated nominal gelatin, as the paper tuned Eq. 3 on gelatin phantoms.

Run:

    python experiments/tune_controllers.py [--out experiments/tuning_results.json]

What is tuned:

* adaptive: the paper fixes the initial coefficients; it leaves the adaptation gain open.  We
  scale a base set (gamma_T, gamma_f, gamma_r) = (2e-3, 2e-2, 2e-3) by powers of two.
* PI: a grid over Kp and Ki.
* fixed focus: the constant intensity whose trial ends at the target (secant on the final true
  temperature).

How a candidate is chosen.  Every candidate runs the study's profile (20 s ramp, 70 s hold) and
two others: a fast ramp (3 s, ~10 K/s) and a slow one (40 s), both with a 20 s hold.  It is
*stable* if none of the three trips the interlock or overshoots the target by more than 3 K
(the slowest adaptation overshoots the fast ramp by ~2.4 K without being unstable; an unstable
loop overshoots by 8 K and trips the interlock).
It is *acceptable* if it is stable and so is the same controller with every gain doubled: a gain
margin of two, because the other tissues' plants differ from gelatin's.  PI candidates must
also keep the arm calm: RMS change of the d_f command from frame to frame during the hold
("chatter") at most 0.5 mm.  Among the acceptable ones we take the lowest measured RMSE on the
study's profile.  All on one nominal gelatin specimen (lasertwin.physics.tissue.get_tissue("gelatin")),
camera seed 0.  The defaults in lasertwin/control/builtin.py and lasertwin/apps/trial.py quote the result.
"""

import argparse
import sys
from dataclasses import replace

import numpy as np

from lasertwin.common.files import write_json
from lasertwin.control.builtin import AdaptiveConfig, PIConfig
from lasertwin.apps.study import TrialSpec, run_trials
from lasertwin.physics.tissue import get_tissue
from lasertwin.tasks.spot import Profile
from lasertwin.apps.trial import SpotTaskConfig, TrialConfig, run_trial
from lasertwin.bench.config import BenchConfig
from lasertwin.control.config import ControllerConfig

PROFILES = {"study": Profile(ramp_s=20.0, hold_s=70.0), "fast": Profile(ramp_s=3.0, hold_s=20.0),
            "slow": Profile(ramp_s=40.0, hold_s=20.0)}
BASE_GAINS = np.array([2e-3, 2e-2, 2e-3])
SCALES = (0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0)
KP = (500.0, 1000.0, 2000.0, 4000.0, 8000.0)
KI = (1000.0, 2000.0, 4000.0, 8000.0, 16000.0)


OVERSHOOT_LIMIT_K = 3.0
CHATTER_LIMIT_MM = 0.5


def choose(rows: list[dict]) -> dict:
    """The acceptable candidate of lowest RMSE on the study's profile, per controller."""
    for r in rows:
        r["stable"] = all(r[f"status_{n}"] == "ok" and r[f"overshoot_{n}_k"] <= OVERSHOOT_LIMIT_K for n in PROFILES)
    by_key = {(r["controller"], tuple(r["params"])): r for r in rows}
    best = {}
    for kind in ("adaptive", "pi"):
        ok = [r for r in rows if r["controller"] == kind and r["stable"]
              and (d := by_key.get((kind, tuple(2 * p for p in r["params"])))) is not None and d["stable"]
              and (kind == "adaptive" or r["chatter_mm"] <= CHATTER_LIMIT_MM)]
        best[kind] = min(ok, key=lambda r: r["rmse_study_k"]) if ok else None
    return best


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="experiments/tuning_results.json")
    parser.add_argument("--rechoose", action="store_true", help="apply the choice rule to the rows already in --out")
    args = parser.parse_args(argv)
    if args.rechoose:
        import json

        data = json.loads(open(args.out, encoding="utf-8").read())
        data["chosen"] = {**choose(data["rows"]), "fixed": data["chosen"]["fixed"]}
        print("chosen:", data["chosen"])
        write_json(args.out, data)
        return 0
    base = TrialConfig(bench=BenchConfig(specimen=get_tissue("gelatin"), seed=0))
    candidates = [("adaptive", (s,)) for s in SCALES] + [("pi", (kp, ki)) for kp in KP for ki in KI]

    def config(kind, params, profile):
        if kind == "adaptive":
            return replace(base, task=SpotTaskConfig(profile),
                           controller=ControllerConfig("adaptive", adaptive=AdaptiveConfig(gains=tuple(BASE_GAINS * params[0]))))
        pi = replace(PIConfig(), kp_w_per_m2_k=params[0], ki_w_per_m2_k_s=params[1])
        return replace(base, task=SpotTaskConfig(profile), controller=ControllerConfig("pi", pi=pi))

    def fixed(intensity_w_per_m2):
        return replace(base, controller=ControllerConfig("fixed", fixed_intensity_w_per_m2=intensity_w_per_m2))

    specs = [TrialSpec(f"{kind}:{params}:{name}", i, config(kind, params, prof))
             for i, (kind, params, name, prof) in enumerate(
                 (k, p, n, pr) for k, p in candidates for n, pr in PROFILES.items())]
    results = {spec.tissue: res for spec, res in run_trials(specs)}
    rows = []
    for kind, params in candidates:
        runs = {name: results[f"{kind}:{params}:{name}"] for name in PROFILES}
        study = runs["study"]
        hold = study.series["time_s"] >= PROFILES["study"].ramp_s
        chatter = float(np.sqrt(np.mean(np.diff(study.series["d_f_command_m"][hold]) ** 2)) * 1e3)
        rows.append({"controller": kind, "params": list(params), "chatter_mm": chatter,
                     **{f"rmse_{n}_k": r.metrics["rmse_measured_k"] for n, r in runs.items()},
                     **{f"overshoot_{n}_k": r.metrics["overshoot_k"] for n, r in runs.items()},
                     **{f"status_{n}": r.status for n, r in runs.items()}})
        print(rows[-1])
    best = choose(rows)
    # Fixed focus: secant on the final true temperature of the study's profile.
    target = base.task.profile.target_c
    i0, i1 = 8e3, 14e3
    f0 = run_trial(fixed(i0)).series["t_true_c"][-1] - target
    f1 = run_trial(fixed(i1)).series["t_true_c"][-1] - target
    for _ in range(6):
        if abs(f1) < 0.05 or f1 == f0:
            break
        i0, i1, f0 = i1, i1 - f1 * (i1 - i0) / (f1 - f0), f1
        f1 = run_trial(fixed(i1)).series["t_true_c"][-1] - target
    best["fixed"] = {"intensity_w_per_m2": float(i1), "final_error_k": float(f1)}
    print("chosen:", best)
    write_json(args.out, {"profiles": {k: vars(v) for k, v in PROFILES.items()}, "rows": rows, "chosen": best})
    return 0


if __name__ == "__main__":
    sys.exit(main())
