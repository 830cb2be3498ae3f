"""Likelihood-free Bayesian calibration of the unknowns: ABC-SMC (pyabc) against the paper or a lab.

The twin has no likelihood (camera noise, specimen spread, a closed loop), but it can be run: ABC
accepts the parameter draws whose simulated summary statistics lie close to the observed ones,
and SMC shrinks the acceptance threshold over generations (Toni et al. 2009; Klinger et al. 2018,
pyabc).  Priors are uniform over each unknown's range (in log10 for a log-scale one, see
:mod:`lasertwin.apps.unknowns`); the distance is pyabc's adaptive weighted Euclidean one (each
statistic scaled by its spread), so that a K and a mm count alike.

Two targets (:class:`CalibrationSpec`):

* ``summary``: per-tissue RMSE mean and SD over ``trials`` specimens, as the paper reports them
  (:data:`PAPER_RMSE_K`, or the lab's own figures); one model run is a small study of
  ``trials`` specimens per tissue, each specimen drawn from the tissue's ranges;
* ``logs``: a lab's trial logs (:mod:`lasertwin.apps.calibrate.triallog`) of one tissue; the statistics are the
  mean over trials of T_peak and of d_f in ``bins`` equal time windows, and the RMSE of T_peak
  against r(t) when the logs carry r_c.

Every model run's seeds derive from the calibration seed and the parameter values, so a run is
reproducible with one worker (pyabc draws from numpy's global generator, which is seeded here).
pyabc keeps every finished generation in an sqlite history (``abc.db``): an interrupted
calibration, started again with the same config and folder, continues after the last finished
generation.  Progress is one line per generation on stderr.

Modules: :mod:`.smc` (:func:`run_abc`), :mod:`.statistics`, :mod:`.spec` (the config and the
model), :mod:`.run` (:func:`run_calibration`), :mod:`.command` (the CLI).  :func:`run_abc` is the machinery alone (any model; tested on a Gaussian whose posterior is known);
:func:`run_calibration` calibrates the twin, then runs the posterior-predictive study (draws of the
posterior, each a small study per tissue, on the sweep's backends) and writes its table.
"""

from .command import add_calibrate_arguments, run_calibrate_from_args
from .run import CalibrationOutcome, plot_marginals, predictive_summary, run_calibration
from .smc import Posterior, run_abc, weighted_quantile
from .spec import FIDELITIES, PAPER_RMSE_K, TARGETS, CalibrationSpec, TwinModel, draw_trials, observed_statistics, parse_calibration
from .statistics import log_statistics, particle_seed, series_statistics

__all__ = [
    "PAPER_RMSE_K", "TARGETS", "FIDELITIES", "Posterior", "run_abc", "weighted_quantile", "log_statistics",
    "series_statistics", "particle_seed", "CalibrationSpec", "CalibrationOutcome", "TwinModel", "draw_trials",
    "observed_statistics", "run_calibration", "plot_marginals", "predictive_summary", "parse_calibration",
    "add_calibrate_arguments", "run_calibrate_from_args",
]
