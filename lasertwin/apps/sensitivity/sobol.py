"""Sobol indices by Saltelli's (2010) estimators on a scrambled Sobol sequence, via SALib: the
design (:func:`sobol_sample`), the first-order and total indices with bootstrap CIs
(:func:`sobol_analyse`), and both on a vectorised function (:func:`sobol_of_function`).  Nothing
here knows the twin; :mod:`lasertwin.apps.sensitivity` applies it to the study's trials."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

from lasertwin.common import validate as check
from lasertwin.exceptions import ParameterError

__all__ = ["SobolResult", "check_samples", "sobol_sample", "sobol_analyse", "sobol_of_function"]


@dataclass(frozen=True)
class SobolResult:
    """Indices of one output over D inputs: arrays (D,); ``*_conf`` are CI half-widths."""

    names: tuple[str, ...]
    s1: np.ndarray
    s1_conf: np.ndarray
    st: np.ndarray
    st_conf: np.ndarray
    variance: float


def _problem(names: Sequence[str], bounds: Sequence[tuple[float, float]]) -> dict[str, Any]:
    return {"num_vars": len(names), "names": list(names), "bounds": [list(map(float, b)) for b in bounds]}


def check_samples(n: int) -> int:
    """``n`` if it is a power of 2, >= 2 (the Sobol design's base size N)."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 2 or n & (n - 1):
        raise ParameterError("samples", n, "a power of 2, >= 2 (Sobol sequences balance on powers of 2)")
    return int(n)


def sobol_sample(names: Sequence[str], bounds: Sequence[tuple[float, float]], n: int, seed: int) -> np.ndarray:
    """Saltelli's design, (n (D + 2), D) points uniform in the box ``bounds`` (scrambled, seeded)."""
    from SALib.sample import sobol

    return sobol.sample(_problem(names, bounds), check_samples(n), calc_second_order=False, scramble=True,
                        seed=np.random.default_rng(seed))


def sobol_analyse(names: Sequence[str], bounds: Sequence[tuple[float, float]], y: np.ndarray, bootstrap: int = 200,
                  confidence: float = 0.95, seed: int = 0) -> SobolResult:
    """S1 and ST of outputs ``y`` (in :func:`sobol_sample`'s order), with bootstrap CIs."""
    from SALib.analyze import sobol

    y = np.asarray(y, dtype=float)
    if y.ndim != 1 or y.size % (len(names) + 2) or not np.all(np.isfinite(y)):
        raise ParameterError("y", f"array of {y.shape}", f"finite outputs, n (D + 2) = multiple of {len(names) + 2}")
    if int(bootstrap) < 10:
        raise ParameterError("bootstrap", bootstrap, "an integer >= 10")
    check.in_range("confidence", confidence, 0.5, 1.0, lo_open=False, hi_open=True)
    var = float(np.var(y))
    if var == 0.0:
        z = np.zeros(len(names))
        return SobolResult(tuple(names), z, z.copy(), z.copy(), z.copy(), 0.0)
    r = sobol.analyze(_problem(names, bounds), y, calc_second_order=False, num_resamples=int(bootstrap),
                      conf_level=float(confidence), print_to_console=False, seed=np.random.default_rng(seed))
    return SobolResult(tuple(names), np.asarray(r["S1"]), np.asarray(r["S1_conf"]), np.asarray(r["ST"]),
                       np.asarray(r["ST_conf"]), var)


def sobol_of_function(func: Callable[[np.ndarray], np.ndarray], names: Sequence[str],
                      bounds: Sequence[tuple[float, float]], n: int, seed: int = 0, bootstrap: int = 200,
                      confidence: float = 0.95) -> SobolResult:
    """Sobol indices of a vectorised ``func`` (rows of inputs -> outputs) over uniform inputs."""
    x = sobol_sample(names, bounds, n, seed)
    return sobol_analyse(names, bounds, np.asarray(func(x), dtype=float), bootstrap, confidence, seed)
