"""Writes the golden series of tests/apps/test_golden.py (run it only to update them, deliberately).

    python tests/golden/make_golden.py            # rewrites tests/golden/series_*.npz

Each golden trial is a short (3 s) closed-loop trial: the 2 s ramp and 1 s hold of SHORT_PROFILE,
on nominal gelatin (seed 0) and on the study's first drawn bone specimen (``plan_trials`` of the
default study seed 0, trial bone_0, its camera seed included).  The file holds every series
column, the metrics and the solver's energy ledger, and the version and git commit that made it.
tests/golden/README.md says when and how to update.

This module is also imported by tests/apps/test_golden.py for :func:`golden_configs`, so that the test
and the generator can never disagree on what the golden trials are.
"""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
#: the golden trials' reference profile: a 2 s ramp to 50 degC, then a 1 s hold (300 frames)
SHORT_PROFILE = dict(target_c=50.0, ramp_s=2.0, hold_s=1.0)
NAMES = ("gelatin_nominal", "bone_drawn")


def golden_configs() -> dict:
    """name -> TrialConfig of each golden trial (built through the public API only)."""
    from lasertwin.apps.study import StudyConfig, plan_trials
    from lasertwin.physics.tissue import get_tissue
    from lasertwin.tasks.spot import Profile
    from lasertwin.apps.trial import SpotTaskConfig, TrialConfig
    from lasertwin.bench.config import BenchConfig

    profile = Profile(**SHORT_PROFILE)
    bone = plan_trials(StudyConfig(tissues=("bone",), trials=1, seed=0))[0].config
    return {
        "gelatin_nominal": TrialConfig(bench=BenchConfig(specimen=get_tissue("gelatin"), seed=0),
                                       task=SpotTaskConfig(profile)),
        "bone_drawn": replace(bone, task=SpotTaskConfig(profile)),
    }


def golden_path(name: str) -> Path:
    return HERE / f"series_{name}.npz"


def _git_commit(src: Path) -> str:
    try:
        return subprocess.run(["git", "-C", str(src), "rev-parse", "HEAD"], capture_output=True, text=True,
                              check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def make(name: str, config) -> Path:
    """Run one golden trial and write its npz; returns the path."""
    import lasertwin
    from lasertwin.common.serial import to_dict
    from lasertwin.apps.trial import Trial

    trial = Trial(config)
    result = trial.run()
    ledger = trial.solver.energy
    meta = {
        "what": f"golden series of the 3 s trial {name!r} (tests/golden/make_golden.py)",
        "lasertwin_version": lasertwin.__version__,
        "git_commit": _git_commit(Path(lasertwin.__file__).resolve().parents[1]),
        "numpy": np.__version__,
        "python": sys.version.split()[0],
        "status": result.status,
        "metrics": result.metrics,
        "energy": {"absorbed_j": ledger.absorbed_j, "stored_j": ledger.stored_j, "lost_j": ledger.lost_j},
        "specimen": to_dict(config.bench.specimen),
        "seed": int(config.bench.seed),
        "columns": list(result.series),
    }
    arrays = {f"series/{k}": np.asarray(v, dtype=np.float64) for k, v in result.series.items()}
    path = golden_path(name)
    tmp = path.with_suffix(".tmp.npz")
    np.savez_compressed(tmp, meta=np.array(json.dumps(meta, sort_keys=True)), **arrays)
    tmp.replace(path)
    return path


def load(name: str) -> tuple[dict, dict[str, np.ndarray]]:
    """(metadata, series) of a golden file."""
    with np.load(golden_path(name), allow_pickle=False) as data:
        meta = json.loads(str(data["meta"]))
        series = {k.split("/", 1)[1]: data[k] for k in data.files if k.startswith("series/")}
    return meta, series


if __name__ == "__main__":
    for name, cfg in golden_configs().items():
        print("wrote", make(name, cfg))
