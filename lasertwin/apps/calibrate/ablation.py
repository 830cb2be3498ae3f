"""An ablation: each mechanism of a real rig switched off in turn, on the same specimens.

The twin with every mechanism on (the calibrated default) is the reference; each row switches one
mechanism off (its overrides in :data:`lasertwin.bench.mechanisms.MECHANISMS`), reruns the same
specimens with the same seeds, and gives the change of each tissue's mean RMSE and of its error
structure.  A mechanism whose removal changes nothing is not what makes the twin's error; one
whose removal moves a tissue by more than the paper's SD is.
"""

from __future__ import annotations

from typing import Any, Callable, Mapping, Sequence

import numpy as np

from lasertwin.common.serial import with_overrides
from .predictive import predictive_rows

__all__ = ["ablation_rows"]


def ablation_rows(mechanisms: Mapping[str, Mapping[str, Any]], tissues: Sequence[str],
                  make_trials: Callable[[str, Mapping[str, float], np.random.SeedSequence], list[Any]], seed: int,
                  workers: int = 1, backend: str = "serial", progress: bool = True) -> list[dict[str, Any]]:
    """One row per (variant, tissue): "all on" and then each mechanism off; the study's mean RMSE,
    its SD, the error-structure means and the change of the mean RMSE from "all on".

    Args:
        mechanisms: name -> dotted overrides into the trial's BenchConfig that switch it off.
        make_trials: (tissue, {}, seed sequence) -> the reference's trial configs of a tissue.
    """
    variants: dict[str, Mapping[str, Any]] = {"all on": {}, **mechanisms}
    rows: list[dict[str, Any]] = []
    reference: dict[str, float] = {}
    for name, off in variants.items():
        bench_off = {f"bench.{k}": v for k, v in off.items()}

        def trials(tissue: str, values: Mapping[str, float], seq: np.random.SeedSequence, _off=bench_off) -> list[Any]:
            return [with_overrides(cfg, _off) if _off else cfg for cfg in make_trials(tissue, values, seq)]

        for row in predictive_rows([{}], tissues, trials, seed, workers, backend, progress, desc=f"ablation: {name}"):
            row = {"variant": name if name == "all on" else f"{name} off", **row}
            if name == "all on":
                reference[row["tissue"]] = row["rmse_mean_k"]
            row["delta_rmse_mean_k"] = row["rmse_mean_k"] - reference[row["tissue"]]
            rows.append(row)
    return rows
