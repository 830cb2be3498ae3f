"""Identifiability on synthetic data: can T_peak and d_f logs give back known hidden values?

1. the twin runs ``--logs`` gelatin trials (specimens drawn from gelatin's ranges) at hidden values
   of the unknowns and writes them as lab trial logs (lasertwin.apps.calibrate.triallog: time_s, t_peak_c, d_f_m, r_c);
2. ``lasertwin calibrate``'s machinery calibrates the same unknowns on those logs (ABC-SMC);
3. the table says, for each unknown, whether the hidden value lies inside its 90 % credible
   interval and how much narrower than the prior the interval is (width ratio; ~0.9 = the logs
   say nothing about it).

Physics to expect: far from focus the peak irradiance is 2P/(pi w(d)^2) with w(d) ~ d lambda/(pi w0),
i.e. ~ P w0^2 / d^2: the d_f trace fixes the product P w0^2, not P and w0 apart.

Run:

    python experiments/identifiability.py --population 16 --generations 3 --logs 2

Writes results/identifiability/ (logs/*.csv, the posterior files, identifiability.md).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from lasertwin.apps.calibrate import CalibrationSpec, plot_marginals, run_calibration, weighted_quantile
from lasertwin.apps.calibrate.triallog import log_from_series, write_trial_log
from lasertwin.apps.trial import run_trial
from lasertwin.apps.unknowns import get_unknowns

HIDDEN = {"laser_power": 0.95, "beam_waist": 1.55e-4, "surface_h": 60.0, "gain_scale": 2.0}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--population", type=int, default=16)
    ap.add_argument("--generations", type=int, default=3)
    ap.add_argument("--logs", type=int, default=2, help="synthetic trial logs (specimens)")
    ap.add_argument("--ramp-s", type=float, default=10.0)
    ap.add_argument("--hold-s", type=float, default=20.0)
    ap.add_argument("--bins", type=int, default=10)
    ap.add_argument("--fidelity", choices=("fast", "full"), default="fast")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="results/identifiability")
    a = ap.parse_args()
    out = Path(a.out)
    base = (("profile.ramp_s", a.ramp_s), ("profile.hold_s", a.hold_s))
    t0 = time.perf_counter()
    # 1. synthetic logs at the hidden values (their own seed, unlike any model run's)
    maker = CalibrationSpec(name="truth", unknowns=tuple(HIDDEN), fidelity=a.fidelity, base=base, seed=a.seed + 1000)
    paths = []
    for k in range(a.logs):
        path = out / "logs" / f"gelatin_{k}.csv"
        if not path.exists():
            cfg = synthetic_config(maker, k)
            series = run_trial(cfg).series
            write_trial_log(path, log_from_series(series), comments=(f"synthetic: twin at {HIDDEN}, specimen {k}",))
        paths.append(str(path))
    t_logs = time.perf_counter() - t0
    # 2. calibrate on them
    spec = CalibrationSpec(name="identifiability", unknowns=tuple(HIDDEN), target="logs", tissues=("gelatin",),
                           logs=tuple(paths), bins=a.bins, population=a.population, generations=a.generations,
                           seed=a.seed, fidelity=a.fidelity, workers=a.workers, predict_draws=0,
                           base=base)
    res = run_calibration(spec, out)
    wall = time.perf_counter() - t0
    # 3. the table
    us = get_unknowns(tuple(HIDDEN))
    truth_u = [u.to_unit(HIDDEN[u.name]) for u in us]
    bounds = list(spec.bounds().values())
    plot_marginals(res.posterior, [u.name + (" (log10)" if u.log else "") + f" [{u.unit}]" for u in us], bounds,
                   out / "posterior.png", title="identifiability (gelatin logs)", truth=truth_u)
    lines = [f"{a.logs} synthetic gelatin logs ({a.ramp_s:g} s ramp + {a.hold_s:g} s hold, {a.fidelity} level) at the "
             f"hidden values; ABC-SMC population {a.population}, {res.posterior.generations} generations, "
             f"{res.posterior.simulations} model runs, final epsilon {res.posterior.epsilon:.3g}; "
             f"{res.simulated_trials + a.logs} simulated trials in {wall / 60:.1f} min wall (logs {t_logs:.0f} s).", "",
             "| unknown | hidden | posterior median | 90 % credible interval | inside? | CI width / prior 90 % width |",
             "| --- | --- | --- | --- | --- | --- |"]
    for u, r in zip(us, res.summary):
        inside = r["q05"] <= HIDDEN[u.name] <= r["q95"]
        lines.append(f"| {u.name} | {HIDDEN[u.name]:.4g} {u.unit} | {r['median']:.4g} | {r['q05']:.4g}–{r['q95']:.4g} | "
                     f"{'yes' if inside else '**no**'} | {r['width_vs_prior']:.2f} |")
    p = res.posterior
    j_p, j_w = p.names.index("laser_power"), p.names.index("beam_waist")
    prod = p.samples[:, j_p] * (10 ** p.samples[:, j_w] if us[j_w].log else p.samples[:, j_w]) ** 2
    q = [weighted_quantile(prod, p.weights, x) for x in (0.05, 0.5, 0.95)]
    true_prod = HIDDEN["laser_power"] * HIDDEN["beam_waist"] ** 2
    lines += ["", f"P w0^2: hidden {true_prod:.3g} W m^2, posterior median {q[1]:.3g}, 90 % CI {q[0]:.3g}–{q[2]:.3g} "
              f"({'inside' if q[0] <= true_prod <= q[2] else 'outside'}); corr(P, w0) over the posterior "
              f"{_weighted_corr(p.samples[:, j_p], p.samples[:, j_w], p.weights):+.2f}."]
    text = "\n".join(lines)
    (out / "identifiability.md").write_text(text + "\n")
    print(text)


def _weighted_corr(x: np.ndarray, y: np.ndarray, w: np.ndarray) -> float:
    c = np.cov(np.vstack([x, y]), aweights=w)
    return float(c[0, 1] / np.sqrt(c[0, 0] * c[1, 1])) if c[0, 0] > 0 and c[1, 1] > 0 else float("nan")


def synthetic_config(maker: CalibrationSpec, k: int):
    """Trial ``k`` of the synthetic lab: a gelatin specimen drawn from its ranges, the hidden values."""
    from lasertwin.physics.tissue import sample_specimen
    from lasertwin.apps.unknowns import apply_unknowns

    seq = np.random.SeedSequence(maker.seed, spawn_key=(k,))
    spec_seq, cam_seq = seq.spawn(2)
    specimen = sample_specimen("gelatin", np.random.default_rng(spec_seq))
    return apply_unknowns(maker.template("gelatin", specimen, int(cam_seq.generate_state(1)[0])), HIDDEN)


if __name__ == "__main__":
    main()
