"""The study's folder: its manifest (study.json), each trial's files as it finishes, the
resume of a study run into its own folder again, and the rerun of one trial from its metadata.

A trial's files are read back instead of run when its CSV and JSON are there and its recorded
config is this trial's; a config recorded in an older layout of :class:`lasertwin.apps.trial.TrialConfig`
(lasertwin.apps.trial.LEGACY_PATHS) counts as the config it describes, and so does an older
layout of the manifest's study.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from lasertwin import __version__
from lasertwin.common.files import check_output_dir, write_csv, write_json
from lasertwin.common.serial import from_dict, to_dict, upgrade_layout
from lasertwin.control import plugins
from lasertwin.exceptions import LaserTwinError, OutputError, ParameterError
from ..trial import TrialConfig, TrialResult, run_trial
from .plan import StudyConfig, TrialSpec

__all__ = ["STUDY_FILES", "manifest", "prepare_folder", "write_trial", "load_finished", "trial_metadata", "rerun_trial"]

#: What a study writes into its folder (all that ``fresh=True`` removes).
STUDY_FILES = ("study.json", "summary.json", "fig3.png")


def _plain(data: Any) -> Any:
    """``data`` as JSON would give it back (tuples as lists, inf kept)."""
    return json.loads(json.dumps(data))


def _same(cls: type, stored: Any, config: Any) -> bool:
    """True if plain data ``stored`` (today's layout or an older one) describes ``config``."""
    try:
        return _plain(to_dict(from_dict(cls, stored))) == _plain(to_dict(config))
    except (LaserTwinError, TypeError, ValueError, KeyError, AttributeError):
        return False


def manifest(study: StudyConfig) -> dict[str, Any]:
    """study.json's content: which study the folder holds."""
    return {"lasertwin_version": __version__, "study": to_dict(study)}


def prepare_folder(out: Path, study: StudyConfig, fresh: bool) -> None:
    """Check ``out`` before any trial runs; refuse another study's folder unless ``fresh``."""
    import shutil

    check_output_dir(out, "out")
    path = out / "study.json"
    holds_results = (out / "trials").exists() or any((out / f).exists() for f in STUDY_FILES[1:])
    if path.exists() or holds_results:
        same = False
        if path.is_file():
            try:
                stored = json.loads(path.read_text(encoding="utf-8"))
                same = (isinstance(stored, dict) and stored.get("lasertwin_version") == __version__
                        and _same(StudyConfig, stored.get("study"), study))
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
    write_json(path, manifest(study))


def write_trial(out: Path, spec: TrialSpec, result: TrialResult) -> None:
    """A finished trial's files in a study folder ``out``: trials/<label>.csv and .json (atomic)."""
    write_csv(out / "trials" / f"{spec.label}.csv", result.series)
    write_json(out / "trials" / f"{spec.label}.json", trial_metadata(spec, result))


def load_finished(out: Path, spec: TrialSpec) -> TrialResult | None:
    """The trial's result from its files if they are there and were made by this config."""
    csv_path, json_path = out / "trials" / f"{spec.label}.csv", out / "trials" / f"{spec.label}.json"
    if not (csv_path.is_file() and json_path.is_file()):
        return None
    try:
        meta = json.loads(json_path.read_text(encoding="utf-8"))
        if not _same(TrialConfig, meta.get("config"), spec.config):
            return None
        with open(csv_path, encoding="utf-8") as fh:
            names = fh.readline().strip().split(",")
        table = np.loadtxt(csv_path, delimiter=",", skiprows=1, ndmin=2)
        series = {n: table[:, i].copy() for i, n in enumerate(names)}
        metrics = {k: float(v) if v is not None else float("nan") for k, v in meta["metrics"].items()}
        return TrialResult(spec.config, series, metrics, float(meta.get("wall_time_s", 0.0)), meta["status"], {},
                           [], meta.get("interlock"))
    except (OSError, ValueError, KeyError, TypeError, IndexError, AttributeError):
        return None  # unreadable: run it again (its files are rewritten atomically)


def trial_metadata(spec: TrialSpec, result: TrialResult) -> dict[str, Any]:
    """What a trial's JSON holds: enough to rerun it exactly (:func:`rerun_trial`)."""
    return {
        "lasertwin_version": __version__,
        "label": spec.label,
        "tissue": spec.tissue,
        "index": spec.index,
        "seed": spec.config.bench.seed,
        "config": to_dict(spec.config),
        "controller": plugins.describe(spec.config.controller.description),
        "status": result.status,
        "interlock": result.interlock,
        "metrics": result.metrics,
        "wall_time_s": result.wall_time_s,
    }


def rerun_trial(metadata: str | os.PathLike | dict[str, Any]) -> TrialResult:
    """Run a trial again from its metadata (a trials/<label>.json path or its parsed content; its
    config in today's layout of TrialConfig or an older one, lasertwin.apps.trial.LEGACY_PATHS).

    Raises:
        ParameterError: not a trial's metadata, one written by another minor version of the
            package (its physics may differ), or a config without its specimen.
    """
    data = metadata if isinstance(metadata, dict) else json.loads(Path(metadata).read_text(encoding="utf-8"))
    if not isinstance(data, dict) or "config" not in data or not isinstance(data["config"], dict):
        raise ParameterError("metadata", sorted(data)[:5] if isinstance(data, dict) else type(data).__name__,
                             "a trial metadata table with a 'config' entry")
    version = str(data.get("lasertwin_version", ""))
    if version.split(".")[:2] != __version__.split(".")[:2]:
        raise ParameterError("lasertwin_version", version or None,
                             f"metadata of lasertwin {'.'.join(__version__.split('.')[:2])}.x (this package is {__version__})")
    config = upgrade_layout(TrialConfig, data["config"])
    bench = config.get("bench")
    if not isinstance(bench, dict) or "specimen" not in bench:
        raise ParameterError("config.bench.specimen", None, "the trial's specimen (a metadata table always records it)")
    return run_trial(from_dict(TrialConfig, config))
