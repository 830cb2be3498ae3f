"""The paper's study: four tissues, five specimens each, the same controller and initial values.

``run_study`` plans the trials (seeded: specimen draws and camera noise come from one
``numpy.random.SeedSequence`` per trial, spawned from the study seed, so any trial can be rerun
alone), runs them in parallel over the cores, and writes to the output folder:

* ``summary.json``: per tissue the mean and SD of RMSE over trials, each trial's RMSE, overshoot,
  settling time and d_f range, with the paper's figures beside ours, plus the config and version;
* ``trials/<tissue>_<k>.csv``: each trial's time series;
* ``trials/<tissue>_<k>.json``: each trial's metadata: the package version, the full config (with
  its seeds) and the metrics, enough to rerun it exactly (:func:`rerun_trial`);
* ``fig3.png``: for each tissue the trial with the median RMSE, T_peak and r against time with d_f
  below, in the manner of the paper's Fig. 3;
* ``<tissue>_median.rrd`` (``record="median"``, the default) or ``trials/<label>.rrd``
  (``record="all"``): Rerun recordings.  A tissue's median trial is known only once its trials
  have all run, so every trial keeps light snapshots (true surface, depth section, pose; 5 Hz;
  in a spool file of the worker's, not sent back) and a median's recording is made from them
  as soon as its tissue's trials are done, in the same pool, ahead of the trials still waiting,
  its camera pictures rendered then in the order a live recorder would have rendered them (the
  same frames, without running the trial again);
* ``study.json``: which study the folder holds.

Each trial's CSV and JSON are written (atomically) as soon as it finishes, so an interrupted
study loses only the trials in flight; running the same study into the same folder again
resumes: a trial whose files are there, with the same config, is read back instead of run.  A
folder that holds another study's results is refused (``fresh=True`` cleans it first).

RMSE is computed as the paper does, from the temperature the camera measured at the spot against
r(t) over the whole trial (ramp and hold); the twin also reports the RMSE of the *true* surface
temperature at the spot, which no experiment can give.

The package's modules, by concept: :mod:`.plan` (StudyConfig, the trials' configs), :mod:`.run`
(the pool, the study), :mod:`.folder` (study.json, each trial's files, resume, rerun),
:mod:`.record` (the Rerun recordings), :mod:`.report` (summary, table, Fig. 3) and :mod:`.rig` (a
rig file, ``rigs/paper.toml`` the paper's, to a StudyConfig).
"""

from __future__ import annotations

from .folder import STUDY_FILES, load_finished, prepare_folder, rerun_trial, trial_metadata, write_trial
from .plan import StudyConfig, TrialSpec, plan_trials
from .record import STUDY_SNAPSHOT_PERIOD_S, record_from_snapshots, run_recorded
from .report import PAPER_RMSE_K, format_table, median_trial, plot_fig3, summarise
from .run import RECORD_MODES, StudyOutcome, run_study, run_trials
from .rig import PAPER_NOMINAL_RIG, PAPER_RIG, Rig, load_rig, parse_rig

__all__ = [
    "PAPER_NOMINAL_RIG", "PAPER_RIG", "PAPER_RMSE_K", "RECORD_MODES", "Rig", "load_rig", "parse_rig", "STUDY_FILES", "STUDY_SNAPSHOT_PERIOD_S", "StudyConfig", "StudyOutcome",
    "TrialSpec", "format_table", "load_finished", "median_trial", "plan_trials", "plot_fig3", "prepare_folder",
    "record_from_snapshots", "rerun_trial", "run_recorded", "run_study", "run_trials", "summarise", "trial_metadata",
    "write_trial",
]
