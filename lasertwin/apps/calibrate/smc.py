"""ABC-SMC through pyabc: any model (parameters -> summary statistics), uniform priors, an sqlite
history that an interrupted run continues from, one progress line per generation."""

from __future__ import annotations

import logging
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from lasertwin.exceptions import ParameterError

__all__ = ["Posterior", "run_abc", "check_history", "weighted_quantile"]


@dataclass(frozen=True)
class Posterior:
    """The last ABC-SMC population.

    Attributes:
        names: parameter names (columns of ``samples``).
        samples: (n, D) accepted particles, in the prior's coordinates.
        weights: (n,) importance weights, summing to 1.
        generations: generations finished (all runs of this history).
        simulations: model runs spent (all runs of this history).
        epsilon: acceptance threshold of the last generation.
    """

    names: tuple[str, ...]
    samples: np.ndarray
    weights: np.ndarray
    generations: int
    simulations: int
    epsilon: float

    def mean(self) -> np.ndarray:
        return self.weights @ self.samples

    def sd(self) -> np.ndarray:
        return np.sqrt(self.weights @ (self.samples - self.mean()) ** 2)

    def quantile(self, q: float) -> np.ndarray:
        return np.array([weighted_quantile(self.samples[:, j], self.weights, q) for j in range(len(self.names))])

    def resample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` particles drawn with replacement in proportion to their weights."""
        return self.samples[rng.choice(len(self.weights), size=int(n), p=self.weights)]


def weighted_quantile(values: np.ndarray, weights: np.ndarray, q: float) -> float:
    """Quantile ``q`` of a weighted sample (inverse of the weighted empirical CDF, midpoint rule)."""
    w = np.asarray(weights, dtype=float)
    keep = w > 0
    order = np.argsort(np.asarray(values, dtype=float)[keep])
    v, w = np.asarray(values, dtype=float)[keep][order], w[keep][order]
    cdf = (np.cumsum(w) - 0.5 * w) / w.sum()
    return float(np.interp(q, cdf, v))


class _ProgressHandler(logging.Handler):
    """pyabc's per-generation log lines, as one line each on stderr with the elapsed time."""

    def __init__(self, label: str) -> None:
        super().__init__(logging.INFO)
        self.label, self.t0 = label, time.perf_counter()

    def emit(self, record: logging.LogRecord) -> None:
        msg = record.getMessage()
        if msg.startswith(("t: ", "Accepted", "Stop")):
            print(f"[{self.label} {time.perf_counter() - self.t0:7.1f} s] {msg}", file=sys.stderr, flush=True)


def _FlooredTransition(floor: float):  # noqa: N802 - a class made on first use (pyabc is imported lazily)
    """pyabc's multivariate normal kernel with ``floor**2`` added to its covariance's diagonal.

    With many unknowns and unequal weights the population's effective size can fall below the
    number of unknowns; its weighted covariance is then singular, scipy's density is 0 off its
    subspace, and pyabc's importance weights (prior / kernel density) become NaN.  A floor on the
    kernel's spread in every direction (in the units of the parameters; on the unit cube, a
    share of each prior's width) keeps the kernel a density over the whole prior."""
    import pyabc
    import scipy.stats as st

    class Floored(pyabc.MultivariateNormalTransition):
        def fit(self, X, w):  # noqa: N803 - pyabc's signature
            super().fit(X, w)
            self.cov = self.cov + floor**2 * np.eye(self.cov.shape[0])
            self.normal = st.multivariate_normal(cov=self.cov, allow_singular=True)

    return Floored()


def run_abc(model: Callable[[dict[str, float]], dict[str, float]], bounds: Mapping[str, tuple[float, float]],
            observed: Mapping[str, float], db_path: str | os.PathLike, population: int = 100, generations: int = 6,
            seed: int = 0, workers: int = 1, min_epsilon: float = 0.0, adaptive_distance: bool = True,
            progress: bool = True, label: str = "abc", kernel_floor: float = 0.0) -> Posterior:
    """ABC-SMC of ``model`` (parameters -> summary statistics) against ``observed``.

    Args:
        bounds: name -> (low, high) of each parameter's uniform prior.
        db_path: the pyabc sqlite history: a run already in it continues (resume) up to
            ``generations`` finished generations in all.
        population: particles per generation.
        workers: 1 runs in this process (reproducible); more use pyabc's forked multicore sampler.
        kernel_floor: > 0 adds kernel_floor**2 to the diagonal of the transition kernel's covariance
            (:func:`_FlooredTransition`); 0: pyabc's kernel as it is.
        adaptive_distance: pyabc's AdaptivePNormDistance (statistics scaled by their spread),
            else the plain Euclidean distance.
    """
    import pyabc

    for name, (lo, hi) in bounds.items():
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ParameterError(f"bounds[{name}]", (lo, hi), "finite low < high")
    for name, value in (("population", population), ("generations", generations), ("workers", workers)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
            raise ParameterError(name, value, "an integer >= 1")

    def make_abc() -> Any:
        prior = pyabc.Distribution(**{n: pyabc.RV("uniform", lo, hi - lo) for n, (lo, hi) in bounds.items()})
        distance = pyabc.AdaptivePNormDistance(p=2) if adaptive_distance else pyabc.PNormDistance(p=2)
        sampler = (pyabc.SingleCoreSampler() if workers == 1
                   else pyabc.MulticoreEvalParallelSampler(n_procs=int(workers)))
        transition = _FlooredTransition(kernel_floor) if kernel_floor > 0.0 else None
        return pyabc.ABCSMC(model, prior, distance, population_size=int(population), sampler=sampler,
                            transitions=transition)

    db = Path(db_path).resolve()
    db.parent.mkdir(parents=True, exist_ok=True)
    url = f"sqlite:///{db}"
    done = 0
    # pyabc logs to its own stream handlers; for the run, ours replaces them (one line per event),
    # from before the history is opened (pyabc logs as it opens or starts one)
    loggers = [logging.getLogger(n) for n in ("ABC", "ABC.History", "ABC.Distance", "ABC.Epsilon", "ABC.Sampler")]
    saved = [(lg, lg.level, list(lg.handlers), lg.propagate) for lg in loggers]
    for lg in loggers:
        lg.handlers, lg.propagate = [], False
        lg.setLevel(logging.WARNING)
    if progress:
        loggers[0].handlers = [_ProgressHandler(label)]
        loggers[0].setLevel(logging.INFO)
    try:
        if db.exists() and db.stat().st_size > 0:
            done = _finished_generations(pyabc, db, url)
        if done == 0 and db.exists():
            db.unlink()  # empty, or a history with no finished generation: nothing to keep
        # One generation at a time, each from the history on disk (generation 0 from nothing):
        # a fresh ABCSMC loads the history, numpy's global generator (the only one pyabc draws
        # from: it takes no generator of its own) is seeded from (seed, t), and generation t
        # runs.  A run resumed from its history so takes the very path an uninterrupted one
        # takes, and draws the same numbers.
        abc = make_abc()
        if done == 0:
            abc.new(url, dict(observed))
        while done < generations:
            if done > 0:
                abc = make_abc()
                abc.load(url, 1)
            np.random.seed(np.random.SeedSequence(seed, spawn_key=(done,)).generate_state(1)[0])
            abc.run(minimum_epsilon=min_epsilon, max_nr_populations=1)
            now = abc.history.max_t + 1
            if now <= done or _stopped(abc, min_epsilon):
                break  # pyabc stopped on its own criterion (epsilon reached)
            done = now
        if getattr(abc, "history", None) is None:  # nothing to run: the history as it is
            abc.load(url, 1)
    finally:
        for lg, level, handlers, propagate in saved:
            lg.setLevel(level)
            lg.handlers, lg.propagate = handlers, propagate
    h = abc.history
    frame, w = h.get_distribution(m=0, t=h.max_t)
    names = tuple(bounds)
    pops = h.get_all_populations()
    eps = float(pops["epsilon"].iloc[-1]) if len(pops) else math.nan
    return Posterior(names, frame[list(names)].to_numpy(dtype=float), np.asarray(w, dtype=float) / np.sum(w),
                     int(h.max_t + 1), int(h.total_nr_simulations), eps)


def _stopped(abc: Any, min_epsilon: float) -> bool:
    """Whether the last generation's epsilon is at or below ``min_epsilon`` (pyabc's own stop)."""
    pops = abc.history.get_all_populations()
    return bool(len(pops)) and min_epsilon > 0 and float(pops["epsilon"].iloc[-1]) <= min_epsilon


def check_history(db_path: str | os.PathLike) -> int:
    """Generations finished in the pyabc history ``db_path`` (0 if it is missing or empty);
    OutputError if it is there and not a readable history (checked before a run writes)."""
    db = Path(db_path).resolve()
    if not db.exists() or (db.is_file() and db.stat().st_size == 0):
        return 0
    if not db.is_file():
        from lasertwin.exceptions import OutputError

        raise OutputError(f"{db} is not a regular file: remove it or use another output folder")
    import pyabc

    return _finished_generations(pyabc, db, f"sqlite:///{db}")


def _finished_generations(pyabc: Any, db: Path, url: str) -> int:
    """Generations of run 1 that completed in the sqlite history ``db``; OutputError if the file
    is not a pyabc history (corrupt, truncated, another program's): a resume must not silently
    start again from generation 0 over what it holds."""
    from lasertwin.exceptions import OutputError

    try:
        with open(db, "rb") as fh:
            head = fh.read(16)
        if head != b"SQLite format 3\x00":
            raise ValueError("not an SQLite file")
        max_t = pyabc.History(url).max_t
        return 0 if max_t is None else int(max_t) + 1
    except Exception as err:  # noqa: BLE001 - whatever pyabc or sqlite make of a damaged file
        raise OutputError(f"{db} is not a readable pyabc history ({type(err).__name__}: {str(err)[:120]}); "
                          "remove it (the calibration starts again) or use --fresh") from None
