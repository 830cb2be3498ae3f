"""Reproduce the paper's study: four tissues, five specimens each, the adaptive controller of
Eq. 3 with the paper's initial values, a ramp to 50 degC and a 70 s hold.

Run:

    python experiments/paper_study.py                # all defaults, writes results/paper_study/
    python experiments/paper_study.py --trials 2     # any `lasertwin study` flag works

It is `lasertwin study` with the output folder set; the printed table puts the paper's RMSE
beside the twin's.
"""

import sys

from lasertwin.apps.cli import main

if __name__ == "__main__":
    args = sys.argv[1:]
    if "--out" not in args:
        args += ["--out", "results/paper_study"]
    sys.exit(main(["study", *args]))
