"""Which unknowns a calibration target can see: partial rank correlation coefficients (PRCC).

A target of a few statistics (one tissue's RMSE mean and SD) identifies only a few of many
unknowns; ABC-SMC over all of them spends its particles on directions the data cannot move, and its
importance weights degenerate (docs/calibration.md).  The screen draws every unknown from its prior,
runs the model, and measures each unknown's monotone effect on each statistic with the others held
out: rank-transform every input and output, regress each unknown's ranks and the output's ranks on
the ranks of all the other unknowns, and correlate the two residuals (Marino et al. 2008, J. Theor.
Biol. 254:178, "A methodology for performing global uncertainty and sensitivity analysis in
systems biology").  Under no effect the coefficient is distributed about 0 with a standard
deviation of about 1 / sqrt(N - p - 1) for N draws of p unknowns (the partial correlation's
large-sample distribution), which gives :func:`significant` its threshold.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from scipy.stats import rankdata

from lasertwin.exceptions import ParameterError

__all__ = ["prcc", "prcc_threshold", "significant"]


def prcc(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The PRCC of each column of ``x`` ((N, p) draws) with ``y`` ((N,) outputs): (p,) in [-1, 1].

    Raises:
        ParameterError: shapes that do not match, fewer than p + 3 draws, or non-finite values.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if x.ndim != 2 or y.shape != (x.shape[0],):
        raise ParameterError("x, y", (x.shape, y.shape), "(N, p) draws and (N,) outputs")
    n, p = x.shape
    if n < p + 3:
        raise ParameterError("draws", n, f"at least p + 3 = {p + 3} for {p} unknowns")
    if not (np.isfinite(x).all() and np.isfinite(y).all()):
        raise ParameterError("x, y", "non-finite values", "finite draws and outputs")
    rx = np.column_stack([rankdata(x[:, j]) for j in range(p)])
    ry = rankdata(y)
    out = np.empty(p)
    for j in range(p):
        others = np.column_stack([np.ones(n), np.delete(rx, j, axis=1)])
        res_x = rx[:, j] - others @ np.linalg.lstsq(others, rx[:, j], rcond=None)[0]
        res_y = ry - others @ np.linalg.lstsq(others, ry, rcond=None)[0]
        denom = math.sqrt(float(res_x @ res_x) * float(res_y @ res_y))
        out[j] = float(res_x @ res_y) / denom if denom > 0 else 0.0
    return out


def prcc_threshold(n: int, p: int, sigmas: float = 3.0) -> float:
    """|PRCC| above which an effect is told from none: ``sigmas`` times 1 / sqrt(N - p - 1)."""
    if n - p - 1 < 1:
        raise ParameterError("draws", n, f"more than p + 1 = {p + 1}")
    return float(sigmas) / math.sqrt(n - p - 1)


def significant(names: Sequence[str], coefficients: Sequence[np.ndarray], n: int, sigmas: float = 3.0) -> tuple[str, ...]:
    """The names whose |PRCC| with any of the outputs exceeds :func:`prcc_threshold`, in the
    order of ``names``."""
    thr = prcc_threshold(n, len(names), sigmas)
    worst = np.max(np.abs(np.vstack([np.asarray(c, dtype=float) for c in coefficients])), axis=0)
    return tuple(nm for nm, c in zip(names, worst) if c > thr)
