"""Global sensitivity of the study's metrics to the unknowns: Sobol indices with bootstrap CIs.

For each tissue and each output (the measured RMSE, the overshoot and the hold error of one trial),
the first-order index S1 of an unknown is the share of the output's variance that the unknown
explains alone, and the total index ST the share it has a hand in (alone or with others).  The
estimators are Saltelli's (2010) on a scrambled Sobol sequence, via SALib: ``N (D + 2)`` trials per
tissue for D unknowns, without the second-order indices.  Confidence intervals come from SALib's
bootstrap over the N base rows.

A study is a TOML file::

    [sensitivity]
    name = "gap"              # results/sensitivity/<name>
    tissues = ["gelatin", "liver", "bone", "muscle"]
    unknowns = ["gain_scale", "surface_h", "laser_power"]   # default: all of lasertwin.apps.unknowns
    samples = 32              # N, a power of 2
    seed = 0
    fidelity = "fast"         # "fast" (default) or "full"
    bootstrap = 200           # resamples for the CIs
    confidence = 0.95
    spot_check = 2            # the top-k unknowns (by ST of the RMSE) rerun on the full level
    [base]                    # fixed TrialConfig overrides (lasertwin.common.serial.with_overrides paths)
    "profile.hold_s" = 70.0

Every trial is the tissue's nominal specimen with the unknowns set (the specimen's properties are
unknowns themselves), and the same camera seed for every point of a tissue (common random numbers:
differences between points are the unknowns' doing).  Trials run on the sweep's backends (serial,
process pool, Ray) and are appended to ``points.csv`` as they finish: an interrupted study
resumes where it stopped.  Outputs (atomic): ``sobol.csv``/``sobol.json`` (the indices),
``sobol.png`` (bars with CIs), ``spot_check.csv`` (fast against full on the top unknowns).
"""

from __future__ import annotations

from .run import SensitivityOutcome, add_sensitivity_arguments, plan_points, plot_indices, run_sensitivity, run_sensitivity_from_args
from .sobol import SobolResult, sobol_analyse, sobol_of_function, sobol_sample
from .spec import OUTPUTS, SensitivitySpec, load_sensitivity, parse_sensitivity

__all__ = [
    "OUTPUTS", "SobolResult", "SensitivitySpec", "SensitivityOutcome", "sobol_sample", "sobol_analyse",
    "sobol_of_function", "load_sensitivity", "parse_sensitivity", "plan_points", "run_sensitivity",
    "plot_indices", "add_sensitivity_arguments", "run_sensitivity_from_args",
]
