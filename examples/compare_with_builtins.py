"""Your controller against the built-ins, through the whole study, in one table.

    python examples/compare_with_builtins.py                      # 4 controllers x 20 trials (full twin)
    python examples/compare_with_builtins.py --trials 1 --fidelity fast   # a quick look

Runs ``lasertwin study`` (:func:`lasertwin.apps.study.run_study`) once per controller on the same
specimens and camera seeds (the study's seed fixes them), writes each study to
``OUT/<name>/`` as the command would, and prints the measured RMSE (mean ± SD over the trials,
the paper's definition) per tissue and controller, beside the paper's adaptive figures.  The
plug-in is any ``path/to/file.py:ClassName`` with its parameters from a TOML file; the default is
this folder's gain-scheduled PI.  Each of its trials' metadata (``OUT/<name>/trials/*.json``)
records the spec, the parameters and the file's SHA-256, so ``lasertwin.apps.study.rerun_trial``
reproduces it, or refuses if the file has changed since.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main(argv: list[str] | None = None) -> int:
    from lasertwin.control.plugins import parse_params
    from lasertwin.apps.study import PAPER_RMSE_K, StudyConfig, run_study
    from lasertwin.physics.tissue import TISSUE_NAMES
    from lasertwin.apps.trial import TrialConfig
    from lasertwin.bench.config import BenchConfig

    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--controller", default=f"{HERE / 'gain_scheduled_pi.py'}:GainScheduledPI", help="your controller's spec")
    p.add_argument("--controller-params", nargs="*", default=[str(HERE / "gain_scheduled_pi.toml")],
                   help="its parameters: a TOML file and/or key=value pairs")
    p.add_argument("--name", default="gain-scheduled PI", help="its name in the table")
    p.add_argument("--trials", type=int, default=5)
    p.add_argument("--fidelity", choices=("full", "fast"), default="full")
    p.add_argument("--workers", type=int, default=None)
    p.add_argument("--out", default="results/compare")
    args = p.parse_args(argv)

    runs = [("adaptive", "adaptive", ()), ("pi", "pi", ()), ("fixed", "fixed", ()),
            (args.name, args.controller, parse_params(args.controller_params))]
    table: dict[str, dict[str, tuple[float, float, int]]] = {}
    t0 = time.perf_counter()
    for name, spec, params in runs:
        study = StudyConfig(trials=args.trials, controller=spec, controller_params=params,
                            template=TrialConfig(bench=BenchConfig(fidelity=args.fidelity)))
        folder = Path(args.out) / name.replace(" ", "_")
        outcome = run_study(study, folder, workers=args.workers, progress=False, record="none", fresh=True)
        s = outcome.summary
        table[name] = {t: (v["rmse_measured_k"]["mean"], v["rmse_measured_k"]["sd"], v["runaways"] + v["interlocks"])
                       for t, v in s["tissues"].items()}
        sha = s["study"].get("controller_sha256")
        print(f"{name}: done in {time.perf_counter() - t0:.0f} s{f' (source sha256 {sha[:12]}...)' if sha else ''}",
              file=sys.stderr, flush=True)
    names = [r[0] for r in runs]
    width = max(16, *(len(n) + 2 for n in names))
    head = f"{'tissue':<9} {'paper (adaptive)':>16} " + " ".join(f"{n:>{width}}" for n in names)
    print(head)
    print("-" * len(head))
    for tissue in TISSUE_NAMES:
        paper = PAPER_RMSE_K[tissue]
        cells = []
        for n in names:
            mean, sd, bad = table[n][tissue]
            cells.append(f"{f'{mean:.2f} ± {sd:.2f}' + (f' ({bad}!)' if bad else ''):>{width}}")
        print(f"{tissue:<9} {f'{paper[0]:.2f} ± {paper[1]:.2f}':>16} " + " ".join(cells))
    print(f"RMSE [K] of the camera's T_peak against r(t), mean ± SD over {args.trials} trial(s) per tissue "
          f"({args.fidelity} twin); (n!): trials that ran away or tripped the interlock.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
