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
  (``record="all"``): Rerun recordings.  Median trials are known only once all have run, so every
  trial keeps light snapshots (true surface, depth section, pose; 5 Hz) and the medians'
  recordings are made from them afterwards, their camera pictures rendered then in the order a
  live recorder would have rendered them (the same frames, without running the trial again);
* ``study.json``: which study the folder holds.

Each trial's CSV and JSON are written (atomically) as soon as it finishes, so an interrupted
study loses only the trials in flight; running the same study into the same folder again
resumes: a trial whose files are there, with the same config, is read back instead of run.  A
folder that holds another study's results is refused (``fresh=True`` cleans it first).

RMSE is computed as the paper does, from the temperature the camera measured at the spot against
r(t) over the whole trial (ramp and hold); the twin also reports the RMSE of the *true* surface
temperature at the spot, which no experiment can give.
"""

from __future__ import annotations

import dataclasses
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from lasertwin import __version__
from lasertwin.common import validate as check
from lasertwin.control import plugins
from lasertwin.common.files import check_output_dir, write_csv, write_json
from lasertwin.common.pool import run_pool
from lasertwin.exceptions import OutputError, ParameterError
from lasertwin.physics.tissue import TISSUE_NAMES
from .specimens import TrialSpec, plan_specimens
from .trial import Trial, TrialConfig, TrialResult, run_trial, warm_up

__all__ = ["PAPER_RMSE_K", "RECORD_MODES", "StudyConfig", "StudyOutcome", "rerun_trial", "run_recorded", "record_from_snapshots", "trial_metadata", "TrialSpec", "plan_trials", "run_study", "format_table", "median_trial"]

#: Which trials get a Rerun recording.
RECORD_MODES = ("none", "median", "all")
#: The paper's RMSE per tissue, (mean, SD) over 5 trials, in [K].
PAPER_RMSE_K = {"gelatin": (2.46, 0.20), "liver": (1.95, 0.09), "bone": (1.84, 0.25), "muscle": (2.07, 0.29)}


@dataclass(frozen=True)
class StudyConfig:
    """Which trials to run.

    Attributes:
        tissues: tissue names (subset of TISSUE_NAMES).
        trials: specimens per tissue.
        controller: "adaptive", "pi", "fixed" or a plug-in spec ("path/to/file.py:Class",
            "package.module:Class"; lasertwin.control.plugins), or a controller class.
        controller_params: its parameters ((key, value) pairs or a dict; lasertwin.control.plugins).  The
            controller is loaded and checked once, before any trial starts, and every trial
            records its source file's SHA-256.
        seed: the study's seed; trial (tissue i, k) uses SeedSequence(seed).spawn(...)[i][k].
        template: every other trial setting (profile, beam, camera, gains, ...).
    """

    tissues: tuple[str, ...] = TISSUE_NAMES
    trials: int = 5
    controller: str = "adaptive"
    controller_params: tuple[tuple[str, Any], ...] = ()
    seed: int = 0
    template: TrialConfig = TrialConfig()

    def __post_init__(self) -> None:
        if isinstance(self.tissues, str):
            object.__setattr__(self, "tissues", (self.tissues,))
        if not self.tissues:
            raise ParameterError("tissues", self.tissues, "one or more of " + ", ".join(TISSUE_NAMES))
        for name in self.tissues:
            check.choice("tissue", name, TISSUE_NAMES)
        if isinstance(self.trials, bool) or not isinstance(self.trials, (int, np.integer)) or not 1 <= self.trials <= 1000:
            raise ParameterError("trials", self.trials, "an integer in [1, 1000]")
        ctrl = plugins.ControllerSpec.of(self.controller, self.controller_params)
        object.__setattr__(self, "controller", ctrl.spec)
        object.__setattr__(self, "controller_params", ctrl.params)
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise ParameterError("seed", self.seed, "an integer >= 0")


def plan_trials(study: StudyConfig) -> list[TrialSpec]:
    """The trials of a study, each with its specimen drawn and its camera seed fixed
    (:func:`lasertwin.apps.specimens.plan_specimens`)."""
    return plan_specimens(study.tissues, study.trials, study.seed, study.template, study.controller,
                          study.controller_params)


_ROBOT = None
#: Snapshot period of the study's recordings [s]: 5 Hz.  The heat changes over seconds, so 5 Hz
#: plays smoothly, and it halves what a recording costs against the 10 Hz of `lasertwin run`.
STUDY_SNAPSHOT_PERIOD_S = 0.2


def _robot_for(config: TrialConfig) -> Any:
    """One Panda per process: building the MuJoCo and Pinocchio models costs more than a reset,
    and each trial resets it to `home` (the fast level has no Panda)."""
    global _ROBOT
    if config.fidelity != "full":
        return None
    from lasertwin.physics.robot import PandaTwin

    if _ROBOT is None or _ROBOT.config != config.robot:
        _ROBOT = PandaTwin(config.robot)
    return _ROBOT


def _trial_worker(spec: TrialSpec, light: bool, out_dir: str | None = None) -> tuple[TrialSpec, TrialResult]:
    """Run one trial; ``light``: keep light snapshots (no camera frames) for a later recording;
    ``out_dir``: write its CSV and JSON there (in the worker: formatting a CSV costs about as
    much as a fast trial, so the workers share it)."""
    trial = Trial(spec.config, _robot_for(spec.config))
    period = STUDY_SNAPSHOT_PERIOD_S if light else None
    result = trial.run(snapshot_period_s=period, snapshot_frames=False)
    if out_dir is not None:
        write_trial(Path(out_dir), spec, result)
    return spec, result


def write_trial(out: Path, spec: TrialSpec, result: TrialResult) -> None:
    """A finished trial's files in a study folder ``out``: trials/<label>.csv and .json (atomic)."""
    write_csv(out / "trials" / f"{spec.label}.csv", result.series)
    write_json(out / "trials" / f"{spec.label}.json", trial_metadata(spec, result))


def _record_worker(spec: TrialSpec, result: TrialResult, rrd_path: str) -> tuple[TrialSpec, str | None]:
    path = record_from_snapshots(spec.config, result, Path(rrd_path), robot=_robot_for(spec.config))
    return spec, None if path is None else str(path)


def record_from_snapshots(config: TrialConfig, result: TrialResult, path: Path, robot: Any = None) -> Path | None:
    """Write the Rerun recording of a finished trial from its light snapshots: the pictures'
    camera frames are rendered now, in order, from the stored surfaces, by a bench of the same
    config (so they are the frames a live recorder would have had).  Atomic: a failure leaves no
    file.  Returns the path written."""
    from dataclasses import replace as _replace

    from . import viz
    from lasertwin.bench.signals import Command

    options = viz.ViewerOptions(save=Path(path), snapshot_period_s=STUDY_SNAPSHOT_PERIOD_S)
    trial = Trial(config, robot)
    bench = trial.bench
    bench.reset(Command(float(result.series["d_f_command_m"][0])))
    recorder = viz.open_recorder(config, options)
    try:
        for snap in result.snapshots:
            recorder.snapshot(_replace(snap, frame=bench.picture_frame(snap.time_s, snap.surface_c)))
    except BaseException:
        recorder.abort()
        raise
    return recorder.close(result)


def run_recorded(config: TrialConfig, options: Any, robot: Any = None,
                 progress: Any = None) -> tuple[TrialResult, Path | None]:
    """Run one trial into a Rerun recording (``options``: a :class:`lasertwin.apps.viz.ViewerOptions`;
    a disabled one records nothing).  Snapshots stream into the recorder one at a time, so a 90 s
    trial's frames never sit in memory at once, and a live viewer gets the series as they grow;
    a failed trial leaves no half-written file.

    Returns:
        the result and the path of the written .rrd (None if nothing was saved).
    """
    from . import viz

    recorder = viz.open_recorder(config, options)
    try:
        result = Trial(config, robot).run(
            progress=progress, snapshot_period_s=options.snapshot_period_s if options.enabled else None,
            on_snapshot=recorder.snapshot, keep_snapshots=False, on_series=recorder.stream_series,
        )
    except BaseException:
        recorder.abort()
        raise
    return result, recorder.close(result)


def run_trials(
    specs: list[TrialSpec], workers: int | None = None, progress: bool = True, light_snapshots: bool = False,
    on_done: Any = None, out_dir: str | os.PathLike | None = None,
) -> list[tuple[TrialSpec, TrialResult]]:
    """Run trials over ``workers`` processes (default: the machine's cores), in plan order;
    ``on_done((spec, result))`` as each finishes; ``out_dir``: each trial's files are written
    there (:func:`write_trial`) by the worker that ran it, before ``on_done``."""
    workers = _workers(workers)
    bar = _progress(len(specs), progress)

    def done(item: tuple[TrialSpec, TrialResult]) -> None:
        spec, result = item
        bar.set_postfix_str(f"{spec.label} RMSE {result.metrics['rmse_measured_k']:.2f} K")
        bar.update(1)
        if on_done is not None:
            on_done(item)

    if workers > 1 and len(specs) > 1:
        for level in sorted({spec.config.fidelity for spec in specs}):
            warm_up(level)  # before the workers fork, so that they share it
    try:
        out = None if out_dir is None else os.fspath(out_dir)
        return run_pool(_trial_worker, [(spec, light_snapshots, out) for spec in specs], workers, done)
    finally:
        bar.close()


def _workers(workers: int | None) -> int:
    if workers is None:
        return os.cpu_count() or 1
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or not 1 <= workers <= 1024:
        raise ParameterError("workers", workers, "an integer in [1, 1024] (None: all cores)")
    return int(workers)


def _progress(total: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, desc="trials", unit="trial", disable=not enabled, file=sys.stderr)


def median_trial(results: list[tuple[TrialSpec, TrialResult]]) -> tuple[TrialSpec, TrialResult]:
    """The trial with the median measured RMSE (the lower median for an even count)."""
    order = sorted(results, key=lambda sr: sr[1].metrics["rmse_measured_k"])
    return order[(len(order) - 1) // 2]


def _config_dict(obj: Any) -> Any:
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: _config_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, (tuple, list)):
        return [_config_dict(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist() if obj.size <= 64 else f"array{obj.shape}"
    return obj


def summarise(study: StudyConfig, results: list[tuple[TrialSpec, TrialResult]], wall_s: float) -> dict[str, Any]:
    tissues: dict[str, Any] = {}
    for tissue in study.tissues:
        rows = [(s, r) for s, r in results if s.tissue == tissue]
        rmse = np.array([r.metrics["rmse_measured_k"] for _, r in rows])
        rmse_true = np.array([r.metrics["rmse_true_k"] for _, r in rows])
        med_spec, _ = median_trial(rows)
        tissues[tissue] = {
            "rmse_measured_k": {"mean": float(np.mean(rmse)), "sd": float(np.std(rmse, ddof=1)) if len(rmse) > 1 else 0.0},
            "rmse_true_k": {"mean": float(np.mean(rmse_true)), "sd": float(np.std(rmse_true, ddof=1)) if len(rmse) > 1 else 0.0},
            "paper_rmse_k": {"mean": PAPER_RMSE_K[tissue][0], "sd": PAPER_RMSE_K[tissue][1]},
            "median_trial": med_spec.label,
            "runaways": int(sum(r.status == "runaway" for _, r in rows)),
            "interlocks": int(sum(r.status == "interlock" for _, r in rows)),
            "trials": [
                {
                    "label": s.label,
                    "seed": s.config.seed,
                    "status": r.status,
                    "interlock": r.interlock,
                    "wall_time_s": r.wall_time_s,
                    "specimen": _config_dict(s.config.specimen),
                    **r.metrics,
                }
                for s, r in rows
            ],
        }
    return {
        "lasertwin_version": __version__,
        "python": sys.version.split()[0],
        "study": {"tissues": list(study.tissues), "trials": study.trials, "controller": study.controller, "seed": study.seed,
                  "controller_params": plugins.params_dict(study.controller_params),
                  "controller_sha256": results[0][0].config.controller_sha256 if results else None},
        "template": _config_dict(study.template),
        "rmse_definition": "RMSE of the camera-measured spot temperature against r(t) over every frame the controller used, ramp and hold (as the paper); rmse_true_k uses the true surface temperature at the spot centre",
        "wall_time_s": wall_s,
        "tissues": tissues,
    }


def trial_metadata(spec: TrialSpec, result: TrialResult) -> dict[str, Any]:
    """What a trial's JSON holds: enough to rerun it exactly (:func:`rerun_trial`)."""
    from lasertwin.common.serial import to_dict

    return {
        "lasertwin_version": __version__,
        "label": spec.label,
        "tissue": spec.tissue,
        "index": spec.index,
        "seed": spec.config.seed,
        "config": to_dict(spec.config),
        "controller": plugins.describe(plugins.ControllerSpec.of(spec.config.controller, spec.config.controller_params,
                                                                 spec.config.controller_sha256)),
        "status": result.status,
        "interlock": result.interlock,
        "metrics": result.metrics,
        "wall_time_s": result.wall_time_s,
    }


def rerun_trial(metadata: str | os.PathLike | dict[str, Any]) -> TrialResult:
    """Run a trial again from its metadata (a trials/<label>.json path or its parsed content).

    Raises:
        ParameterError: not a trial's metadata, one written by another minor version of the
            package (its physics may differ), or a config without its specimen.
    """
    import json

    from lasertwin.common.serial import from_dict

    data = metadata if isinstance(metadata, dict) else json.loads(Path(metadata).read_text(encoding="utf-8"))
    if not isinstance(data, dict) or "config" not in data or not isinstance(data["config"], dict):
        raise ParameterError("metadata", sorted(data)[:5] if isinstance(data, dict) else type(data).__name__,
                             "a trial metadata table with a 'config' entry")
    version = str(data.get("lasertwin_version", ""))
    if version.split(".")[:2] != __version__.split(".")[:2]:
        raise ParameterError("lasertwin_version", version or None,
                             f"metadata of lasertwin {'.'.join(__version__.split('.')[:2])}.x (this package is {__version__})")
    if "specimen" not in data["config"]:
        raise ParameterError("config.specimen", None, "the trial's specimen (a metadata table always records it)")
    return run_trial(from_dict(TrialConfig, data["config"]))


def format_table(summary: dict[str, Any]) -> str:
    head = f"{'tissue':<9} {'paper RMSE':>12} {'twin RMSE':>12} {'true RMSE':>12} {'overshoot':>10} {'settle':>8} {'d_f range':>15} {'runaway':>7}"
    lines = [head, "-" * len(head)]
    for tissue, t in summary["tissues"].items():
        trials = t["trials"]
        over = np.mean([x["overshoot_k"] for x in trials])
        settle = np.nanmean([x["settling_time_s"] for x in trials]) if any(np.isfinite(x["settling_time_s"]) for x in trials) else float("nan")
        dmin = min(x["d_f_min_m"] for x in trials) * 100
        dmax = max(x["d_f_max_m"] for x in trials) * 100
        lines.append(
            f"{tissue:<9} {t['paper_rmse_k']['mean']:>5.2f} ± {t['paper_rmse_k']['sd']:<4.2f} "
            f"{t['rmse_measured_k']['mean']:>5.2f} ± {t['rmse_measured_k']['sd']:<4.2f} "
            f"{t['rmse_true_k']['mean']:>5.2f} ± {t['rmse_true_k']['sd']:<4.2f} "
            f"{over:>8.2f} K {settle:>6.1f} s {dmin:>6.1f}-{dmax:<5.1f} cm {t['runaways']:>7d}"
        )
    lines.append("RMSE in K (= degC differences), mean ± SD over trials; settle: time into the hold until the true error stays within ±1 K.")
    return "\n".join(lines)


def plot_fig3(results: list[tuple[TrialSpec, TrialResult]], tissues: Iterable[str], path: Path) -> Path:
    """Paper-style Fig. 3: per tissue, the median-RMSE trial's T_peak and r, with d_f below."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from lasertwin.common.files import atomic_write

    tissues = list(tissues)
    fig, axes = plt.subplots(2, len(tissues), figsize=(4.2 * len(tissues), 5.6), sharex=True,
                             gridspec_kw={"height_ratios": [2.2, 1]}, squeeze=False)
    for j, tissue in enumerate(tissues):
        spec, res = median_trial([(s, r) for s, r in results if s.tissue == tissue])
        s = res.series
        t = s["time_s"]
        ok = np.isfinite(s["t_measured_c"])
        ax = axes[0, j]
        ax.plot(t, s["reference_c"], "k--", lw=1.2, label="r(t)")
        ax.plot(t[ok], s["t_measured_c"][ok], color="tab:red", lw=1.0, label="T_peak (camera)")
        ax.plot(t, s["t_true_c"], color="tab:orange", lw=0.8, alpha=0.8, label="T_peak (true)")
        ax.set_title(f"{tissue}: RMSE {res.metrics['rmse_measured_k']:.2f} K")
        ax.set_ylabel("temperature [°C]")
        ax.grid(alpha=0.3)
        if j == 0:
            ax.legend(loc="lower right", fontsize=8)
        ax2 = axes[1, j]
        ax2.plot(t, s["d_f_actual_m"] * 100, color="tab:blue", lw=1.0, label="d_f actual")
        ax2.plot(t, s["d_f_command_m"] * 100, color="tab:blue", lw=0.6, ls=":", label="d_f command")
        ax2.set_xlabel("time [s]")
        ax2.set_ylabel("d_f [cm]")
        ax2.grid(alpha=0.3)
        if j == 0:
            ax2.legend(loc="lower right", fontsize=8)
    fig.suptitle("lasertwin: median-RMSE trial per tissue (ramp to 50 °C, 70 s hold)")
    fig.tight_layout()

    def write(tmp: str) -> None:
        fig.savefig(tmp, dpi=110, format="png")

    atomic_write(path, write)
    plt.close(fig)
    return path


@dataclass(frozen=True)
class StudyOutcome:
    """What a study gives back: the summary written to summary.json and every trial's result."""

    summary: dict[str, Any]
    results: list[tuple[TrialSpec, TrialResult]]


#: What a study writes into its folder (all that ``fresh=True`` removes).
STUDY_FILES = ("study.json", "summary.json", "fig3.png")


def _manifest(study: StudyConfig) -> dict[str, Any]:
    from lasertwin.common.serial import to_dict

    return {"lasertwin_version": __version__, "study": to_dict(study)}


def _prepare_folder(out: Path, study: StudyConfig, fresh: bool) -> None:
    """Check ``out`` before any trial runs; refuse another study's folder unless ``fresh``."""
    import json
    import shutil

    check_output_dir(out, "out")
    manifest = out / "study.json"
    holds_results = (out / "trials").exists() or any((out / f).exists() for f in STUDY_FILES[1:])
    if manifest.exists() or holds_results:
        same = False
        if manifest.is_file():
            try:
                same = json.loads(manifest.read_text(encoding="utf-8")) == json.loads(json.dumps(_manifest(study)))
            except (OSError, ValueError, UnicodeDecodeError):
                same = False
        if not same and not fresh:
            raise OutputError(f"out={str(out)!r} holds another study's results (or unreadable ones); "
                              "use another folder, or --fresh to clean it first")
        if not same or fresh:
            for name in STUDY_FILES:
                if (out / name).is_file():
                    (out / name).unlink()
            for rrd in out.glob("*_median.rrd"):
                rrd.unlink()
            if (out / "trials").is_dir():
                shutil.rmtree(out / "trials")
    write_json(manifest, _manifest(study))


def _load_finished(out: Path, spec: TrialSpec) -> TrialResult | None:
    """The trial's result from its files if they are there and were made by this config."""
    import json

    from lasertwin.common.serial import to_dict

    csv_path, json_path = out / "trials" / f"{spec.label}.csv", out / "trials" / f"{spec.label}.json"
    if not (csv_path.is_file() and json_path.is_file()):
        return None
    try:
        meta = json.loads(json_path.read_text(encoding="utf-8"))
        if meta.get("config") != json.loads(json.dumps(to_dict(spec.config))):
            return None
        with open(csv_path, encoding="utf-8") as fh:
            names = fh.readline().strip().split(",")
        table = np.loadtxt(csv_path, delimiter=",", skiprows=1, ndmin=2)
        series = {n: table[:, i].copy() for i, n in enumerate(names)}
        metrics = {k: float(v) if v is not None else float("nan") for k, v in meta["metrics"].items()}
        return TrialResult(spec.config, series, metrics, float(meta.get("wall_time_s", 0.0)), meta["status"], {},
                           [], meta.get("interlock"))
    except (OSError, ValueError, KeyError, TypeError, IndexError):
        return None  # unreadable: run it again (its files are rewritten atomically)


def run_study(study: StudyConfig, out_dir: str | os.PathLike | None = None, workers: int | None = None,
              progress: bool = True, record: str = "median", fresh: bool = False) -> StudyOutcome:
    """Run the study; write its outputs to ``out_dir`` when given (module docstring: trials are
    written as they finish, and the same study into the same folder resumes); return the summary.

    Args:
        record: "median" (a Rerun recording of each tissue's median trial), "all" or "none";
            recordings are written only with an ``out_dir``.
        fresh: clean ``out_dir`` of an earlier study's files first (else another study's folder
            is refused with :class:`lasertwin.exceptions.OutputError`).
    """
    check.choice("record", record, RECORD_MODES)
    workers = _workers(workers)
    specs = plan_trials(study)
    out = Path(out_dir) if out_dir is not None else None
    wall0 = time.perf_counter()
    done: dict[str, TrialResult] = {}
    if out is not None:
        _prepare_folder(out, study, fresh)
        for spec in specs:
            res = _load_finished(out, spec)
            if res is not None:
                done[spec.label] = res

    todo = [spec for spec in specs if spec.label not in done]
    # Snapshots for the recordings: taken as the trials run at the full level (re-running its
    # median trials would cost more than the snapshots); at the fast level the median trials run
    # again with them (20 trials' snapshots, ~36 MB each, cost more to send back than 4 reruns).
    light = out is not None and (record == "all" or (record == "median" and study.template.fidelity == "full"))
    for spec, res in run_trials(todo, workers=workers, progress=progress, light_snapshots=light, out_dir=out):
        done[spec.label] = res
    results = [(spec, done[spec.label]) for spec in specs]
    recordings: dict[str, Any] = {}
    if out is not None and record != "none":
        if record == "median":
            chosen = [median_trial([(s, r) for s, r in results if s.tissue == t]) for t in study.tissues]
            paths = [out / f"{spec.tissue}_median.rrd" for spec, _ in chosen]
        else:
            chosen, paths = results, [out / "trials" / f"{spec.label}.rrd" for spec, _ in results]
        # a resumed trial has no snapshots: run it again for them (deterministic)
        again = [spec for spec, res in chosen if not res.snapshots]
        if again:
            rerun = dict((s.label, r) for s, r in run_trials(again, workers=workers, progress=False, light_snapshots=True))
            chosen = [(spec, rerun.get(spec.label, res)) for spec, res in chosen]
        run_pool(_record_worker, [(spec, res, str(p)) for (spec, res), p in zip(chosen, paths)], workers)
        for (spec, _), p in zip(chosen, paths):
            key = spec.tissue if record == "median" else spec.label
            recordings[key] = {"file": str(p.relative_to(out)), "trial": spec.label}
    wall = time.perf_counter() - wall0
    summary = summarise(study, results, wall)
    summary["recordings"] = recordings
    # the loop's parts (the fast level's compiled loop is one part, "compiled"; a resumed trial has none)
    parts = sorted({k for _, r in results for k in r.timings_s} or {"camera", "control", "robot", "optics", "solver"})
    cpu = {k: sum(r.timings_s.get(k, 0.0) for _, r in results) for k in parts}
    summary["cpu_time_by_part_s"] = cpu
    summary["resumed_trials"] = len(specs) - len(todo)
    if out is not None:
        plot_fig3(results, study.tissues, out / "fig3.png")
        write_json(out / "summary.json", summary)
    for _, res in results:
        res.snapshots = []  # the light snapshots served the recordings; do not hold them
    return StudyOutcome(summary, results)
