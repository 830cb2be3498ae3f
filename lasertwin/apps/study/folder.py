"""The study's folder: its manifest (study.json), each trial's files as it finishes, the
resume of a study run into its own folder again, and the rerun of one trial from its metadata.

A trial's files are read back instead of run when its CSV and JSON are there, its recorded
config is this trial's, and its files pass a check (:func:`load_finished`): the CSV's SHA-256 is
the one its JSON records, and its row count is the one its profile implies (or, for a trial that
ended early, the count its JSON records).  A trial that timed out or whose worker died is run
again; one whose controller failed is kept (the same controller fails the same way).  A config
recorded in an older layout of :class:`lasertwin.apps.trial.TrialConfig`
(lasertwin.apps.trial.LEGACY_PATHS) counts as the config it describes, and so does an older
layout of the manifest's study; the JSON of an older version, which has no checksum, is checked
on its row count alone.
"""

from __future__ import annotations

import hashlib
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

__all__ = ["STUDY_FILES", "KEPT_STATUSES", "manifest", "prepare_folder", "write_trial", "load_finished", "expected_rows",
           "trial_metadata", "rerun_trial"]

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


#: Statuses a finished trial keeps on resume; any other (a timeout, a dead worker) runs again.
KEPT_STATUSES = ("ok", "interlock", "runaway", "failed")
#: Statuses whose rows end before the profile's end (the JSON's "rows" says where).
EARLY_STATUSES = ("runaway", "failed", "timeout", "died")


def expected_rows(config: TrialConfig) -> int:
    """Rows of a trial of ``config`` that runs to its profile's end: one per camera frame."""
    from lasertwin.physics.camera import WINDOW_MODES

    period_s = 1.0 / WINDOW_MODES[config.bench.camera.window].frame_rate_hz
    return int(round(config.task.profile.duration_s / period_s))


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def write_trial(out: Path, spec: TrialSpec, result: TrialResult) -> None:
    """A finished trial's files in a study folder ``out``: trials/<label>.csv and .json (atomic);
    the JSON records the CSV's row count and SHA-256, which a resume checks."""
    csv_path = write_csv(out / "trials" / f"{spec.label}.csv", result.series)
    meta = trial_metadata(spec, result)
    meta["rows"] = int(len(next(iter(result.series.values()), ())))
    meta["csv_sha256"] = _sha256(csv_path)
    write_json(out / "trials" / f"{spec.label}.json", meta)


def load_finished(out: Path, spec: TrialSpec) -> TrialResult | None:
    """The trial's result from its files if they are there, were made by this config and pass
    the check of the module docstring; None (run it again) otherwise."""
    csv_path, json_path = out / "trials" / f"{spec.label}.csv", out / "trials" / f"{spec.label}.json"
    if not (csv_path.is_file() and json_path.is_file()):
        return None
    try:
        meta = json.loads(json_path.read_text(encoding="utf-8"))
        if not _same(TrialConfig, meta.get("config"), spec.config) or meta.get("status") not in KEPT_STATUSES:
            return None
        if "csv_sha256" in meta and meta["csv_sha256"] != _sha256(csv_path):
            return None  # cut, emptied or edited since it was written
        with open(csv_path, encoding="utf-8") as fh:
            names = fh.readline().strip().split(",")
        table = np.loadtxt(csv_path, delimiter=",", skiprows=1, ndmin=2)
        full = expected_rows(spec.config)
        early = meta["status"] in EARLY_STATUSES
        wanted = int(meta["rows"]) if "rows" in meta else (len(table) if early else full)
        if len(table) != wanted or len(names) != table.shape[1] or (early and not 0 <= wanted <= full) or (
                not early and wanted != full):
            return None
        series = {n: table[:, i].copy() for i, n in enumerate(names)}
        metrics = {k: float(v) if v is not None else float("nan") for k, v in meta["metrics"].items()}
        return TrialResult(spec.config, series, metrics, float(meta.get("wall_time_s", 0.0)), meta["status"], {},
                           [], meta.get("interlock"), None, meta.get("failure"))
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
        **({"failure": result.failure} if result.failure is not None else {}),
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
