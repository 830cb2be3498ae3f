"""Held-out validation: calibrate on gelatin alone, then predict liver, bone and muscle.

The paper tuned its controller on gelatin; here the twin's set-up unknowns (by default the laser
power, the surface losses, the adaptation gain scale and the camera latency: what one lab shares
across tissues) are calibrated by ABC-SMC against the paper's gelatin RMSE (2.46 +- 0.20 K over
5 trials).  The posterior-predictive study then runs ``--draws`` posterior draws, each a 5-specimen
study of every tissue (specimen properties drawn from their own ranges, not calibrated), and puts
each tissue's predicted mean RMSE and 90 % predictive interval beside the paper's value.

Run (a budget for this shared 2-core machine; the fast level makes it cheap):

    python experiments/heldout_validation.py --population 16 --generations 3 --draws 8
    python experiments/heldout_validation.py --fidelity full ...   # the full twin (slow)

Writes results/heldout/ (posterior.csv, posterior.png, predictive.csv, predictive_summary.csv,
heldout.md: the README table).  Run the same command again to resume an interrupted calibration.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from lasertwin.apps.calibrate import PAPER_RMSE_K, CalibrationSpec, predictive_summary, run_calibration
from lasertwin.physics.tissue import TISSUE_NAMES


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--unknowns", nargs="+", default=["laser_power", "surface_h", "gain_scale", "camera_latency"])
    ap.add_argument("--population", type=int, default=16)
    ap.add_argument("--generations", type=int, default=3)
    ap.add_argument("--trials", type=int, default=5, help="specimens per model run (the paper: 5)")
    ap.add_argument("--draws", type=int, default=8, help="posterior draws in the predictive study")
    ap.add_argument("--fidelity", choices=("fast", "full"), default="fast")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--hold-s", type=float, default=70.0, help="hold of the profile [s] (the paper: 70)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="results/heldout")
    a = ap.parse_args()
    spec = CalibrationSpec(name="heldout", unknowns=tuple(a.unknowns), target="summary", tissues=("gelatin",),
                           trials=a.trials, population=a.population, generations=a.generations, seed=a.seed,
                           fidelity=a.fidelity, workers=a.workers, predict_tissues=TISSUE_NAMES, predict_draws=a.draws,
                           base=(("profile.hold_s", a.hold_s),))
    t0 = time.perf_counter()
    res = run_calibration(spec, a.out)
    wall = time.perf_counter() - t0
    post = {r["unknown"]: r for r in res.summary}
    lines = [f"Calibrated on gelatin ({a.fidelity} level; ABC-SMC population {a.population}, {res.posterior.generations} "
             f"generations, {res.posterior.simulations} model runs of {a.trials} trials, final epsilon "
             f"{res.posterior.epsilon:.3g}); {res.simulated_trials} simulated trials in {wall / 60:.1f} min wall.", "",
             "| unknown | prior | posterior median | 90 % credible interval |", "| --- | --- | --- | --- |"]
    for name, r in post.items():
        lines.append(f"| {name} | {r['prior_low']:.4g}–{r['prior_high']:.4g} {r['unit']} | {r['median']:.4g} | "
                     f"{r['q05']:.4g}–{r['q95']:.4g} |")
    lines += ["", "| tissue | paper RMSE [K] | predicted mean RMSE [K] | 90 % predictive interval [K] | predicted SD [K] "
              "| paper inside? |", "| --- | --- | --- | --- | --- | --- |"]
    for r in predictive_summary(spec, res.predictive):
        role = " (calibrated)" if r["tissue"] == "gelatin" else " (held out)"
        m, s = PAPER_RMSE_K[r["tissue"]]
        inside = "yes" if r["paper_inside_pi90"] else "**no**"
        lines.append(f"| {r['tissue']}{role} | {m:.2f} ± {s:.2f} | {r['predicted_rmse_mean_k']:.2f} | "
                     f"{r['pi90_low_k']:.2f}–{r['pi90_high_k']:.2f} | {r['predicted_rmse_sd_k']:.2f} | {inside} |")
    text = "\n".join(lines)
    Path(a.out, "heldout.md").write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
