"""Summary statistics of trial series and lab logs, and the seeds of one model run."""

from __future__ import annotations

import json
import math
import zlib
from typing import Any, Mapping, Sequence

import numpy as np

from lasertwin.exceptions import ParameterError

__all__ = ["series_statistics", "log_statistics", "particle_seed"]


def _bin_means(t: np.ndarray, y: np.ndarray, edges: np.ndarray) -> np.ndarray:
    ok = np.isfinite(y)
    t, y = t[ok], y[ok]
    idx = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, len(edges) - 2)
    sums = np.bincount(idx, weights=y, minlength=len(edges) - 1)
    counts = np.bincount(idx, minlength=len(edges) - 1)
    fill = float(np.mean(y)) if y.size else math.nan
    return np.where(counts > 0, sums / np.maximum(counts, 1), fill)


def series_statistics(series: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]], bins: int,
                      duration_s: float) -> dict[str, float]:
    """Summary statistics of trials given as (time_s, t_peak_c, d_f_m, r_c or None): the mean over
    trials of T_peak [degC] and of d_f [mm] in ``bins`` windows of [0, duration_s], and the mean
    RMSE of T_peak against r [K] when every trial has r."""
    edges = np.linspace(0.0, float(duration_s), int(bins) + 1)
    temps = np.mean([_bin_means(t, y, edges) for t, y, _, _ in series], axis=0)
    dists = np.mean([_bin_means(t, d, edges) for t, _, d, _ in series], axis=0)
    out = {f"T_{i:02d}": float(v) for i, v in enumerate(temps)}
    out.update({f"d_{i:02d}": float(1e3 * v) for i, v in enumerate(dists)})
    if all(r is not None for *_, r in series):
        rm = []
        for _, y, _, r in series:
            ok = np.isfinite(y) & np.isfinite(r)
            rm.append(float(np.sqrt(np.mean((y[ok] - r[ok]) ** 2))) if ok.any() else math.nan)
        out["rmse"] = float(np.nanmean(rm))
    return out


def log_statistics(logs: Sequence[Any], bins: int = 10) -> tuple[dict[str, float], float]:
    """(statistics, duration [s]) of lab trial logs (:class:`lasertwin.apps.calibrate.triallog.TrialLog`)."""
    if not logs:
        raise ParameterError("logs", logs, "one or more trial logs")
    duration = float(min(log.time_s[-1] for log in logs))
    series = [(log.time_s - log.time_s[0], log.t_peak_c, log.d_f_m, log.r_c) for log in logs]
    return series_statistics(series, bins, duration), duration


def particle_seed(seed: int, params: Mapping[str, float]) -> np.random.SeedSequence:
    """Seeds of the model run at ``params``: a pure function of the seed and the values."""
    key = json.dumps({k: float(v) for k, v in sorted(params.items())}).encode()
    return np.random.SeedSequence(seed, spawn_key=(zlib.crc32(key),))
