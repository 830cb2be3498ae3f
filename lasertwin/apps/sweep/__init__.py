"""Parameter sweeps: thousands of closed-loop trials over tissues, gains, beams and camera faults.

A sweep is a TOML file (parsed with :mod:`tomllib`)::

    [sweep]
    name = "power_waist"          # names the output folder results/sweep/<name>
    seed = 0                      # every specimen, camera noise and random draw derives from it
    tissues = ["gelatin", "bone"] # or tissue = "liver"
    trials_per_point = 2          # replicates of every point (specimen + camera seed), default 1
    specimen = "sample"           # "sample": draw each replicate's specimen from the tissue's
                                  # ranges (lasertwin.physics.tissue); "nominal": the tissue's defaults

    [base]                        # fixed overrides of TrialConfig, applied to every point
    "profile.ramp_s" = 10.0

    [grid]                        # cartesian product of value lists
    "beam.power_w" = [0.6, 0.88, 1.2]
    "adaptive.gains" = [[2e-3, 2e-2, 2e-3], [4e-3, 4e-2, 4e-3]]

    [random]                      # `draws` independent draws, crossed with the grid
    draws = 20
    "beam.waist_m" = { loguniform = [1.2e-4, 2.5e-4] }
    "camera.netd_k" = { uniform = [0.0, 0.2] }
    controller = { choice = ["adaptive", "pi"] }

Keys are dotted paths into :class:`lasertwin.apps.trial.TrialConfig`, today's
(``bench.beam.power_w``, ``task.profile.ramp_s``, ``controller.spec``, ...) or the old short ones
(``beam.power_w``, ``specimen.conductivity_w_per_m_k``, ``camera.drop_probability``,
``robot.target_xy_m``, ``boundary.top.h_w_per_m2_k``, ``controller``, ...;
:data:`lasertwin.apps.trial.LEGACY_PATHS`); the tables name each key as the file writes it
(:mod:`lasertwin.apps.sweep.spec`).  Unquoted dotted TOML keys (nested tables) work too.  Every key is checked against the dataclass fields and their types when the file is
read, and every planned trial's config is built (so each dataclass validates its values) before
the first trial starts: a bad sweep fails at once, naming the key.

Points and seeds.  The sweep has ``len(tissues) x prod(len(grid lists)) x max(draws, 1)`` points,
each run ``trials_per_point`` times.  A trial is named ``<tissue>/g<grid index>/d<draw>/k<replicate>``
and is a pure function of the sweep file and that name (:func:`plan_trial`), so any trial can be
rerun alone (``lasertwin sweep CONFIG --rerun gelatin/g3/d0/k1`` writes its time series).  Seeds
come from ``numpy.random.SeedSequence(seed, spawn_key=...)``:

* replicate k of tissue t: ``spawn_key=(0, index of t in TISSUE_NAMES, k)``, spawned into the
  specimen draw and the camera seed.  Replicate k of *every* point sees the same specimen and the
  same camera noise (common random numbers): a difference between two points is the parameters'
  doing, not the noise's, which is what a sensitivity sweep wants.
* random draw d of key K: ``spawn_key=(1, d, crc32(K))``: a key's draws do not change when
  other keys are added to or removed from the sweep.

Execution.  ``backend="ray"`` sends one Ray task per trial (``num_cpus=1``; retried up to twice
only if its worker process dies) to a new local Ray (``ray.init(address="local",
num_cpus=workers)``), to the Ray the caller already initialised, or to an existing cluster
(``address``; every node needs lasertwin and its dependencies installed); ``"process"`` uses a
local process pool; ``"serial"`` runs in this process; ``"auto"`` is Ray when it is installed,
else the process pool.  Each worker process keeps one PandaTwin (:mod:`.backends`).
Ray is imported only when used: the core package needs no Ray.  Trials are submitted as others
finish, about two per worker in flight (enough to keep every worker busy while a row is written,
without handing a cluster's scheduler thousands of tasks at once): an interrupt (Ctrl-C, or
SIGTERM through the command line) stops at once and costs only the trials in flight, which the
next run does again.  Pool workers die with their parent, even a SIGKILLed one
(:mod:`.processes`); one sweep at a time writes into a folder, under a lock that dies with its
owner (:mod:`.lock`).

Size.  A sweep of up to :data:`.plan.FULL_CHECK_TRIALS` trials has every config built before
the first trial; a larger one is checked value by value (every tissue, every grid value, both
ends of every random range, each applied alone: :func:`check_plan`) and built as it runs
(:func:`iter_plan`), so neither ``--dry-run`` nor a resume of a large grid materialises it.

Modules: :mod:`.spec` (the file), :mod:`.plan`, :mod:`.backends`, :mod:`.processes`,
:mod:`.table` (trials.csv), :mod:`.lock`, :mod:`.run`, :mod:`.report`, :mod:`.command` (the
CLI), :mod:`.benchmark`.

Outputs (``out_dir``):

* ``trials.csv``: one row per finished trial, appended as each finishes (one ``write`` of the
  whole row, then fsync).  On restart a trailing partial line (an interrupted append) is cut
  off, every row is checked against the plan (OutputError naming the line if one is corrupted),
  the finished trials are skipped and only the rest run; a trial that raised is a row with
  status "error" and its message (rerun with ``retry_errors``).  Columns: trial, index, tissue,
  grid_index, draw_index, replicate, seed (the camera's), the specimen's properties, every swept
  key, the metrics of :func:`lasertwin.apps.trial.trial_metrics` and time_over_limit_s, wall_time_s
  (build + run in the worker), loop_time_s (the closed loop alone), host, status ("ok",
  "interlock", "runaway" as :class:`lasertwin.apps.trial.TrialResult`, or "error"), interlock (why and
  when the safety layer tripped), error.
* ``sweep.json``: the sweep as read and its fingerprint (a restart into a folder holding another
  sweep's results is refused); ``summary.json``: RMSE quantiles (5/25/50/75/95 %) by tissue over
  trials with status "ok" (the others are counted), the 10 worst points (mean measured RMSE over
  replicates; points with runaways, then interlock trips, rank first), the errors;
  ``rmse.png``: RMSE over the two leading swept keys; ``trials.parquet`` (when pyarrow is
  installed, once the sweep is complete): the table in plan order.
"""

from __future__ import annotations

from .backends import BACKENDS
from .benchmark import run_benchmark
from .command import add_sweep_arguments, run_sweep_from_args
from .plan import SweepTrial, check_plan, find_trial, iter_plan, plan_sweep, plan_trial
from .report import format_summary, plot_sweep, summarise_sweep
from .run import SweepOutcome, rerun_trial, run_sweep
from .spec import DISTRIBUTIONS, Distribution, SweepSpec, load_sweep, parse_sweep
from .table import METRIC_COLUMNS, STATUSES, read_table

__all__ = [
    "BACKENDS",
    "DISTRIBUTIONS",
    "METRIC_COLUMNS",
    "STATUSES",
    "Distribution",
    "SweepSpec",
    "SweepTrial",
    "SweepOutcome",
    "load_sweep",
    "parse_sweep",
    "plan_sweep",
    "iter_plan",
    "check_plan",
    "plan_trial",
    "find_trial",
    "run_sweep",
    "rerun_trial",
    "read_table",
    "summarise_sweep",
    "format_summary",
    "plot_sweep",
    "add_sweep_arguments",
    "run_sweep_from_args",
    "run_benchmark",
]
