"""Compare the adaptive controller (Eq. 3), the PI and a fixed focus on the same specimens.

Run:

    python experiments/compare_controllers.py [--trials 5] [--seed 0] [--out results/compare]

The same study seed gives every controller the same specimens and the same camera noise streams,
so the differences are the controllers'.  Writes one study folder per controller and
``comparison.json``; prints a table of mean measured RMSE [K] per tissue and controller.
"""

import argparse
import sys
from pathlib import Path

from lasertwin.common.files import write_json
from lasertwin.apps.study import StudyConfig, run_study
from lasertwin.physics.tissue import TISSUE_NAMES
from lasertwin.apps.trial import CONTROLLERS


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="results/compare")
    args = parser.parse_args(argv)
    table = {}
    for controller in CONTROLLERS:
        study = StudyConfig(trials=args.trials, controller=controller, seed=args.seed)
        summary = run_study(study, Path(args.out) / controller).summary
        table[controller] = {
            t: {
                "rmse_measured_k": v["rmse_measured_k"]["mean"],
                "rmse_true_k": v["rmse_true_k"]["mean"],
                "max_true_c": max(x["max_true_c"] for x in v["trials"]),
            }
            for t, v in summary["tissues"].items()
        }
    write_json(Path(args.out) / "comparison.json", table)
    print(f"{'controller':<10} " + " ".join(f"{t:>16}" for t in TISSUE_NAMES))
    for controller, rows in table.items():
        cells = " ".join(f"{rows[t]['rmse_measured_k']:>7.2f} K ({rows[t]['max_true_c']:>4.1f}°C)" for t in TISSUE_NAMES)
        print(f"{controller:<10} {cells}")
    print("mean measured RMSE over trials; in brackets the hottest true spot temperature of any trial")
    return 0


if __name__ == "__main__":
    sys.exit(main())
