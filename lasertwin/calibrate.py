"""Likelihood-free Bayesian calibration of the unknowns: ABC-SMC (pyabc) against the paper or a lab.

The twin has no likelihood (camera noise, specimen spread, a closed loop), but it can be run: ABC
accepts the parameter draws whose simulated summary statistics lie close to the observed ones,
and SMC shrinks the acceptance threshold over generations (Toni et al. 2009; Klinger et al. 2018,
pyabc).  Priors are uniform over each unknown's range (in log10 for a log-scale one, see
:mod:`lasertwin.unknowns`); the distance is pyabc's adaptive weighted Euclidean one (each
statistic scaled by its spread), so that a K and a mm count alike.

Two targets (:class:`CalibrationSpec`):

* ``summary``: per-tissue RMSE mean and SD over ``trials`` specimens, as the paper reports them
  (:data:`PAPER_RMSE_K`, or the lab's own figures); one model run is a small study of
  ``trials`` specimens per tissue, each specimen drawn from the tissue's ranges;
* ``logs``: a lab's trial logs (:mod:`lasertwin.triallog`) of one tissue; the statistics are the
  mean over trials of T_peak and of d_f in ``bins`` equal time windows, and the RMSE of T_peak
  against r(t) when the logs carry r_c.

Every model run's seeds derive from the calibration seed and the parameter values, so a run is
reproducible with one worker (pyabc draws from numpy's global generator, which is seeded here).
pyabc keeps every finished generation in an sqlite history (``abc.db``): an interrupted
calibration, started again with the same config and folder, continues after the last finished
generation.  Progress is one line per generation on stderr.

:func:`run_abc` is the machinery alone (any model; tested on a Gaussian whose posterior is known);
:func:`run_calibration` calibrates the twin, then runs the posterior-predictive study (draws of the
posterior, each a small study per tissue, on the sweep's backends) and writes its table.
"""

from __future__ import annotations

import json
import logging
import math
import os
import sys
import time
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from .exceptions import LaserTwinError, ParameterError

__all__ = [
    "PAPER_RMSE_K", "TARGETS", "Posterior", "run_abc", "weighted_quantile", "log_statistics", "series_statistics",
    "CalibrationSpec", "CalibrationOutcome", "TwinModel", "observed_statistics", "run_calibration", "plot_marginals",
    "predictive_summary", "parse_calibration", "add_calibrate_arguments", "run_calibrate_from_args",
]

#: The paper's per-tissue RMSE (mean, SD) over 5 trials, in [K] (Pacheco et al., Table/Fig. 3).
PAPER_RMSE_K: Mapping[str, tuple[float, float]] = {
    "gelatin": (2.46, 0.20), "liver": (1.95, 0.09), "bone": (1.84, 0.25), "muscle": (2.07, 0.29),
}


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


def run_abc(model: Callable[[dict[str, float]], dict[str, float]], bounds: Mapping[str, tuple[float, float]],
            observed: Mapping[str, float], db_path: str | os.PathLike, population: int = 100, generations: int = 6,
            seed: int = 0, workers: int = 1, min_epsilon: float = 0.0, adaptive_distance: bool = True,
            progress: bool = True, label: str = "abc") -> Posterior:
    """ABC-SMC of ``model`` (parameters -> summary statistics) against ``observed``.

    Args:
        bounds: name -> (low, high) of each parameter's uniform prior.
        db_path: the pyabc sqlite history: a run already in it continues (resume) up to
            ``generations`` finished generations in all.
        population: particles per generation.
        workers: 1 runs in this process (reproducible); more use pyabc's forked multicore sampler.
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
    prior = pyabc.Distribution(**{n: pyabc.RV("uniform", lo, hi - lo) for n, (lo, hi) in bounds.items()})
    distance = pyabc.AdaptivePNormDistance(p=2) if adaptive_distance else pyabc.PNormDistance(p=2)
    sampler = pyabc.SingleCoreSampler() if workers == 1 else pyabc.MulticoreEvalParallelSampler(n_procs=int(workers))
    abc = pyabc.ABCSMC(model, prior, distance, population_size=int(population), sampler=sampler)
    db = Path(db_path).resolve()
    db.parent.mkdir(parents=True, exist_ok=True)
    url = f"sqlite:///{db}"
    done = 0
    if db.exists():
        try:
            finished = pyabc.History(url).max_t + 1  # generations of run 1 that completed
        except Exception:  # noqa: BLE001 - an empty or foreign file: start afresh
            finished = 0
        if finished > 0:
            abc.load(url, 1)
            done = finished
    if done == 0:
        if db.exists():
            db.unlink()
        abc.new(url, dict(observed))
    # pyabc logs to its own stream handlers; for the run, ours replaces them (one line per event)
    loggers = [logging.getLogger(n) for n in ("ABC", "ABC.History", "ABC.Distance", "ABC.Epsilon", "ABC.Sampler")]
    saved = [(lg, lg.level, list(lg.handlers), lg.propagate) for lg in loggers]
    for lg in loggers:
        lg.handlers, lg.propagate = [], False
        lg.setLevel(logging.WARNING)
    if progress:
        loggers[0].handlers = [_ProgressHandler(label)]
        loggers[0].setLevel(logging.INFO)
    try:
        if done < generations:
            np.random.seed(np.random.SeedSequence(seed, spawn_key=(done,)).generate_state(1)[0])
            abc.run(minimum_epsilon=min_epsilon, max_nr_populations=generations - done)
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


# ---------------------------------------------------------------------------------- statistics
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
    """(statistics, duration [s]) of lab trial logs (:class:`lasertwin.triallog.TrialLog`)."""
    if not logs:
        raise ParameterError("logs", logs, "one or more trial logs")
    duration = float(min(log.time_s[-1] for log in logs))
    series = [(log.time_s - log.time_s[0], log.t_peak_c, log.d_f_m, log.r_c) for log in logs]
    return series_statistics(series, bins, duration), duration


def _particle_seed(seed: int, params: Mapping[str, float]) -> np.random.SeedSequence:
    key = json.dumps({k: float(v) for k, v in sorted(params.items())}).encode()
    return np.random.SeedSequence(seed, spawn_key=(zlib.crc32(key),))


# --------------------------------------------------------------------------------- the twin
_FIDELITIES = ("fast", "full")
TARGETS = ("summary", "logs")
_ROBOT: Any = None  # one PandaTwin per process (full level), as the study's workers keep one


@dataclass(frozen=True)
class CalibrationSpec:
    """A calibration of the twin (module docstring; TOML layout in :func:`parse_calibration`).

    Attributes:
        unknowns: names from :data:`lasertwin.unknowns.UNKNOWNS` to calibrate; the rest stay at
            the base config's values (specimens: drawn from the tissue's ranges).
        target: "summary" or "logs".
        tissues: the summary target's tissues (logs: the one tissue the logs are of).
        rmse_k: (tissue, mean, SD) of the summary target [K]; default the paper's.
        logs: trial-log files of the logs target.
        bins: time windows of the log statistics.
        trials: specimens per tissue in one model run of the summary target (the paper: 5).
        population, generations, min_epsilon: ABC-SMC size and stop.
        predict_tissues, predict_draws: the posterior-predictive study (default: the target tissues;
            0 draws: none).
    """

    name: str = "calibration"
    unknowns: tuple[str, ...] = ("laser_power", "surface_h", "gain_scale", "camera_netd")
    target: str = "summary"
    tissues: tuple[str, ...] = ("gelatin",)
    rmse_k: tuple[tuple[str, float, float], ...] = ()
    logs: tuple[str, ...] = ()
    bins: int = 10
    trials: int = 5
    population: int = 40
    generations: int = 5
    min_epsilon: float = 0.0
    seed: int = 0
    fidelity: str = "fast"
    workers: int = 1
    predict_tissues: tuple[str, ...] = ()
    predict_draws: int = 20
    base: tuple[tuple[str, Any], ...] = field(default=())

    def __post_init__(self) -> None:
        from . import _validate as check
        from .tissue import TISSUE_NAMES
        from .unknowns import get_unknowns

        if not isinstance(self.name, str) or not self.name or not all(c.isalnum() or c in "-_." for c in self.name):
            raise ParameterError("[calibrate] name", self.name, "a non-empty name of letters, digits, '-', '_', '.'")
        us = get_unknowns(self.unknowns)
        check.choice("[target] kind", self.target, TARGETS)
        check.choice("[calibrate] fidelity", self.fidelity, _FIDELITIES)
        for t in self.tissues + self.predict_tissues:
            check.choice("tissue", t, TISSUE_NAMES)
        if not self.tissues or (self.target == "logs" and len(self.tissues) != 1):
            raise ParameterError("[target] tissues", self.tissues, "one tissue for logs, one or more for summary")
        if len(self.tissues) > 1 and any(u.per_tissue for u in us):
            raise ParameterError("[calibrate] unknowns", self.unknowns, "no per-tissue unknown when calibrating on several tissues")
        if self.target == "logs" and not self.logs:
            raise ParameterError("[target] files", self.logs, "one or more trial-log files for kind = 'logs'")
        for name, least in (("bins", 1), ("trials", 2), ("population", 1), ("generations", 1), ("workers", 1),
                            ("predict_draws", 0)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < least:
                raise ParameterError(name, v, f"an integer >= {least}")
        check.non_negative("min_epsilon", self.min_epsilon)
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ParameterError("[calibrate] seed", self.seed, "an integer >= 0")
        self.template(self.tissues[0], None, 0)  # [base] checked now

    @property
    def observed_rmse(self) -> dict[str, tuple[float, float]]:
        given = {t: (m, s) for t, m, s in self.rmse_k}
        missing = [t for t in self.tissues if t not in given and t not in PAPER_RMSE_K]
        if missing:
            raise ParameterError("[target] rmse_mean_k", missing, "a value for every target tissue")
        return {t: given.get(t, PAPER_RMSE_K.get(t)) for t in self.tissues}

    def template(self, tissue: str, specimen: Any, seed: int) -> Any:
        """The trial config of one specimen before the unknowns are set ([base] applied)."""
        from .config import with_overrides
        from .tissue import get_tissue
        from .twin import TrialConfig

        cfg = TrialConfig(specimen=specimen or get_tissue(tissue), seed=int(seed), fidelity=self.fidelity)
        try:
            return with_overrides(cfg, dict(self.base))
        except ParameterError as err:
            raise ParameterError(f"[base] {err.name}", err.value, err.allowed) from None

    def bounds(self) -> dict[str, tuple[float, float]]:
        """Prior bounds in the unknowns' sampling coordinates."""
        from .unknowns import get_unknowns

        return {u.name: u.unit_bounds(self.tissues[0]) for u in get_unknowns(self.unknowns)}

    @property
    def fingerprint(self) -> str:
        """Hash of what decides the ABC run (not the name, workers or the predictive study)."""
        import hashlib

        from .config import to_dict

        d = to_dict(self)
        for k in ("name", "workers", "predict_tissues", "predict_draws"):
            d.pop(k)
        d["logs"] = [_file_digest(p) for p in self.logs]
        return hashlib.sha256(json.dumps(d, sort_keys=True, default=str).encode()).hexdigest()[:16]


def _file_digest(path: str) -> str:
    import hashlib

    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]
    except OSError:
        return f"missing:{path}"


def _draw_trials(spec: CalibrationSpec, tissue: str, values: Mapping[str, float], seq: np.random.SeedSequence,
                 n: int) -> list[Any]:
    """``n`` trial configs of ``tissue``: a specimen drawn from its ranges and a camera seed each,
    the unknowns set to ``values`` (natural units)."""
    from .tissue import sample_specimen
    from .unknowns import apply_unknowns

    out = []
    for child in seq.spawn(n):
        spec_seq, cam_seq = child.spawn(2)
        specimen = sample_specimen(tissue, np.random.default_rng(spec_seq))
        cfg = spec.template(tissue, specimen, int(cam_seq.generate_state(1)[0]))
        out.append(apply_unknowns(cfg, values))
    return out


def _run_trial(cfg: Any) -> Any:
    global _ROBOT
    from .twin import run_trial

    if cfg.fidelity != "full":
        return run_trial(cfg)
    from .robot import PandaTwin

    if _ROBOT is None or _ROBOT.config != cfg.robot:
        _ROBOT = PandaTwin(cfg.robot)
    return run_trial(cfg, robot=_ROBOT)


class TwinModel:
    """The ABC model: prior coordinates of the unknowns -> the target's summary statistics."""

    def __init__(self, spec: CalibrationSpec, duration_s: float | None = None, with_r: bool = False) -> None:
        from .unknowns import get_unknowns

        self.spec, self.duration_s, self.with_r = spec, duration_s, with_r
        self.unknowns = get_unknowns(spec.unknowns)

    def values(self, params: Mapping[str, float]) -> dict[str, float]:
        return {u.name: u.from_unit(float(params[u.name])) for u in self.unknowns}

    def __call__(self, params: Mapping[str, float]) -> dict[str, float]:
        spec = self.spec
        values = self.values(params)
        seq = _particle_seed(spec.seed, {k: float(params[k]) for k in spec.unknowns})
        if spec.target == "summary":
            out: dict[str, float] = {}
            for tissue, tseq in zip(spec.tissues, seq.spawn(len(spec.tissues))):
                rmse = []
                for cfg in _draw_trials(spec, tissue, values, tseq, spec.trials):
                    try:
                        rmse.append(float(_run_trial(cfg).metrics["rmse_measured_k"]))
                    except LaserTwinError:
                        rmse.append(math.nan)
                r = np.array(rmse)
                ok = np.isfinite(r).all()
                out[f"{tissue}_rmse_mean"] = float(r.mean()) if ok else 1e3
                out[f"{tissue}_rmse_sd"] = float(r.std(ddof=1)) if ok else 1e3
            return out
        series = []
        for cfg in _draw_trials(spec, spec.tissues[0], values, seq, len(spec.logs)):
            s = _run_trial(cfg).series
            series.append((s["time_s"], s["t_measured_c"], s["d_f_actual_m"], s["reference_c"] if self.with_r else None))
        return series_statistics(series, spec.bins, self.duration_s)


def observed_statistics(spec: CalibrationSpec) -> tuple[dict[str, float], float | None, bool]:
    """(observed statistics, log duration [s] or None, logs carry r_c) of the spec's target."""
    if spec.target == "summary":
        return ({k: v for t, (m, s) in spec.observed_rmse.items() for k, v in ((f"{t}_rmse_mean", m), (f"{t}_rmse_sd", s))},
                None, False)
    from .triallog import read_trial_log

    logs = [read_trial_log(p) for p in spec.logs]
    with_r = all(log.r_c is not None for log in logs)
    if not with_r:
        logs = [type(log)(log.time_s, log.t_peak_c, log.d_f_m, None, log.source) for log in logs]
    stats, duration = log_statistics(logs, spec.bins)
    profile = spec.template(spec.tissues[0], None, 0).profile
    if profile.duration_s + 1e-9 < duration:
        raise ParameterError("[base] profile", f"{profile.duration_s:g} s", f">= the logs' {duration:g} s",
                             "set profile.ramp_s / profile.hold_s in [base] to the lab's profile")
    return stats, duration, with_r


@dataclass(frozen=True)
class CalibrationOutcome:
    """What :func:`run_calibration` wrote: the posterior, its summary rows and the predictive rows."""

    posterior: Posterior
    summary: list[dict[str, Any]]
    predictive: list[dict[str, Any]]
    simulated_trials: int
    wall_time_s: float
    out_dir: Path


def run_calibration(spec: CalibrationSpec, out_dir: str | os.PathLike, progress: bool = True,
                    backend: str = "auto") -> CalibrationOutcome:
    """ABC-SMC of the spec's unknowns (resumed from ``out_dir/abc.db``), then the posterior-
    predictive study; writes posterior.csv/json/png, predictive.csv and predictive_summary.csv."""
    from ._io import write_json

    t0 = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    manifest = out / "calibration.json"
    if manifest.exists() and json.loads(manifest.read_text()).get("fingerprint") != spec.fingerprint:
        raise LaserTwinError(f"{out} holds another calibration (different config or logs): use another output folder")
    from .config import to_dict

    write_json(manifest, {"fingerprint": spec.fingerprint, "spec": to_dict(spec)})
    observed, duration, with_r = observed_statistics(spec)
    model = TwinModel(spec, duration, with_r)
    post = run_abc(model, spec.bounds(), observed, out / "abc.db", spec.population, spec.generations, spec.seed,
                   spec.workers, spec.min_epsilon, progress=progress, label=spec.name)
    per_run = spec.trials * len(spec.tissues) if spec.target == "summary" else len(spec.logs)
    summary = _write_posterior(spec, post, model, out)
    predictive = _predictive(spec, post, model, out, progress, backend)
    n_pred = len(predictive) * spec.trials
    write_json(out / "result.json", {"posterior": summary, "predictive": predictive_summary(spec, predictive),
                                     "observed": observed, "generations": post.generations,
                                     "simulations": post.simulations, "simulated_trials_abc": post.simulations * per_run,
                                     "simulated_trials_predictive": n_pred, "epsilon": post.epsilon})
    return CalibrationOutcome(post, summary, predictive, post.simulations * per_run + n_pred, time.perf_counter() - t0, out)


def _rows_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    import csv

    from ._io import atomic_write

    def write(tmp: str) -> None:
        with open(tmp, "w", newline="", encoding="utf-8") as fh:
            if rows:
                w = csv.DictWriter(fh, fieldnames=list(rows[0]), lineterminator="\n")
                w.writeheader()
                w.writerows({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()} for r in rows)

    atomic_write(path, write)


def _write_posterior(spec: CalibrationSpec, post: Posterior, model: TwinModel, out: Path) -> list[dict[str, Any]]:
    """posterior.csv (particles in natural units, weights), posterior.png; the per-unknown rows."""
    natural = np.array([[u.from_unit(x) for u, x in zip(model.unknowns, row)] for row in post.samples])
    _rows_csv(out / "posterior.csv", [dict(zip(spec.unknowns, map(float, row)), weight=float(w))
                                      for row, w in zip(natural, post.weights)])
    rows = []
    bounds = spec.bounds()
    for j, u in enumerate(model.unknowns):
        lo, hi = bounds[u.name]
        q05, q50, q95 = (weighted_quantile(post.samples[:, j], post.weights, q) for q in (0.05, 0.5, 0.95))
        rows.append({"unknown": u.name, "unit": u.unit, "prior_low": u.from_unit(lo), "prior_high": u.from_unit(hi),
                     "mean": float(post.weights @ natural[:, j]), "q05": u.from_unit(q05), "median": u.from_unit(q50),
                     "q95": u.from_unit(q95), "width_vs_prior": float((q95 - q05) / (0.9 * (hi - lo))), "log_scale": u.log})
    _rows_csv(out / "posterior_summary.csv", rows)
    plot_marginals(post, [u.name + (" (log10)" if u.log else "") + f" [{u.unit}]" for u in model.unknowns],
                   [bounds[u.name] for u in model.unknowns], out / "posterior.png", title=f"{spec.name}: ABC-SMC posterior")
    return rows


def plot_marginals(post: Posterior, labels: Sequence[str], bounds: Sequence[tuple[float, float]], path: Path,
                   title: str = "", truth: Sequence[float] | None = None) -> Path:
    """Weighted histograms of each parameter (prior range as the x axis; ``truth`` as a line)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ._io import atomic_write

    d = len(labels)
    cols = min(d, 4)
    fig, axes = plt.subplots((d + cols - 1) // cols, cols, figsize=(3.3 * cols, 2.6 * ((d + cols - 1) // cols) + 0.5),
                             squeeze=False, layout="constrained")
    for j in range(d):
        ax = axes[j // cols][j % cols]
        lo, hi = bounds[j]
        ax.hist(post.samples[:, j], bins=20, range=(lo, hi), weights=post.weights, density=True, color="tab:blue", alpha=0.7)
        ax.axhline(1.0 / (hi - lo), color="grey", ls="--", lw=1, label="prior")
        for q in (0.05, 0.95):
            ax.axvline(weighted_quantile(post.samples[:, j], post.weights, q), color="tab:blue", ls=":", lw=1)
        if truth is not None:
            ax.axvline(truth[j], color="tab:red", lw=1.5, label="hidden value")
        ax.set_xlim(lo, hi)
        ax.set_xlabel(labels[j], fontsize=8)
        ax.set_yticks([])
    for j in range(d, axes.size):
        axes[j // cols][j % cols].axis("off")
    axes[0][0].legend(fontsize=7)
    if title:
        fig.suptitle(title + f" ({post.generations} generations, {post.simulations} runs, 90 % CI dotted)", fontsize=9)
    atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=110))
    plt.close(fig)
    return path


def _predictive(spec: CalibrationSpec, post: Posterior, model: TwinModel, out: Path, progress: bool,
                backend: str) -> list[dict[str, Any]]:
    """Posterior-predictive study: ``predict_draws`` particles, each a study of ``trials``
    specimens per tissue, on the sweep's backends; one row per (draw, tissue)."""
    from tqdm import tqdm

    from .sweep import SweepTrial
    from .sweep.backends import RUNNERS, choose_backend

    tissues = spec.predict_tissues or spec.tissues
    if spec.predict_draws == 0:
        return []
    rng = np.random.default_rng(np.random.SeedSequence(spec.seed, spawn_key=(7,)))
    draws = post.resample(spec.predict_draws, rng)
    trials, meta = [], {}
    for i, row in enumerate(draws):
        values = model.values(dict(zip(post.names, row)))
        seq = np.random.SeedSequence(spec.seed, spawn_key=(8, i))
        for tissue, tseq in zip(tissues, seq.spawn(len(tissues))):
            if any(u.per_tissue for u in model.unknowns) and tissue != spec.tissues[0]:
                values_t = {k: v for k, v in values.items() if not dict((u.name, u) for u in model.unknowns)[k].per_tissue}
            else:
                values_t = values
            for k, cfg in enumerate(_draw_trials(spec, tissue, values_t, tseq, spec.trials)):
                trials.append(SweepTrial(len(trials), tissue, i, 0, k, tuple(values.items()), cfg))
            meta[(i, tissue)] = values
    workers = spec.workers if backend != "serial" else 1
    chosen = choose_backend(backend if spec.workers > 1 or backend != "auto" else "serial", None)
    res: dict[tuple[int, str], list[float]] = {}
    bar = tqdm(total=len(trials), desc="posterior predictive", unit="trial", disable=not progress, file=sys.stderr)
    for trial, outcome in RUNNERS[chosen](trials, workers, None):
        res.setdefault((trial.grid_index, trial.tissue), []).append(float(outcome["rmse_measured_k"]))
        bar.update(1)
    bar.close()
    rows = []
    for (i, tissue), values in meta.items():
        r = np.array(res[(i, tissue)])
        rows.append({"draw": i, "tissue": tissue, **values, "rmse_mean_k": float(np.nanmean(r)),
                     "rmse_sd_k": float(np.nanstd(r, ddof=1)), "failed": int(np.isnan(r).sum())})
    _rows_csv(out / "predictive.csv", rows)
    _rows_csv(out / "predictive_summary.csv", predictive_summary(spec, rows))
    return rows


def predictive_summary(spec: CalibrationSpec, rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per tissue: the predicted mean RMSE (mean over draws of each draw's study mean), its 90 %
    predictive interval (5-95 % quantiles over draws), the mean predicted SD, beside the paper."""
    out = []
    for tissue in dict.fromkeys(r["tissue"] for r in rows):
        m = np.array([r["rmse_mean_k"] for r in rows if r["tissue"] == tissue])
        s = np.array([r["rmse_sd_k"] for r in rows if r["tissue"] == tissue])
        paper = PAPER_RMSE_K.get(tissue, (math.nan, math.nan))
        lo, hi = np.nanquantile(m, [0.05, 0.95])
        out.append({"tissue": tissue, "calibrated_on": "+".join(spec.tissues), "paper_rmse_mean_k": paper[0],
                    "paper_rmse_sd_k": paper[1], "predicted_rmse_mean_k": float(np.nanmean(m)), "pi90_low_k": float(lo),
                    "pi90_high_k": float(hi), "predicted_rmse_sd_k": float(np.nanmean(s)),
                    "paper_inside_pi90": bool(lo <= paper[0] <= hi) if math.isfinite(paper[0]) else None,
                    "draws": int(m.size)})
    return out


# ------------------------------------------------------------------------------------------ CLI
def parse_calibration(data: dict[str, Any], default_name: str = "calibration", root: Path | None = None) -> CalibrationSpec:
    """A :class:`CalibrationSpec` from parsed TOML::

        [calibrate]   name, unknowns, population, generations, min_epsilon, seed, fidelity, workers
        [target]      kind = "summary": tissues, trials, rmse_mean_k = {gelatin = 2.46}, rmse_sd_k = {...}
                      kind = "logs": tissue, files = ["logs/*.csv"] (relative to the file), bins
        [predict]     tissues, draws
        [base]        TrialConfig overrides (dotted keys)
    """
    import glob

    unknown = set(data) - {"calibrate", "target", "predict", "base"}
    if unknown:
        raise ParameterError(f"[{sorted(unknown)[0]}]", sorted(unknown)[0], "sections [calibrate], [target], [predict], [base]")
    head, target, predict = (dict(data.get(k, {})) for k in ("calibrate", "target", "predict"))
    allowed = {"calibrate": {"name", "unknowns", "population", "generations", "min_epsilon", "seed", "fidelity", "workers"},
               "target": {"kind", "tissues", "tissue", "trials", "rmse_mean_k", "rmse_sd_k", "files", "bins"},
               "predict": {"tissues", "draws"}}
    for section, table in (("calibrate", head), ("target", target), ("predict", predict)):
        for k in table:
            if k not in allowed[section]:
                raise ParameterError(f"[{section}] {k}", table[k], "keys " + ", ".join(sorted(allowed[section])), "unknown key")
    kw: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v for k, v in head.items()}
    kw.setdefault("name", default_name)
    kw["target"] = target.get("kind", "summary")
    tissues = target.get("tissues", target.get("tissue", "gelatin"))
    kw["tissues"] = (tissues,) if isinstance(tissues, str) else tuple(tissues)
    for k in ("trials", "bins"):
        if k in target:
            kw[k] = target[k]
    means, sds = target.get("rmse_mean_k", {}), target.get("rmse_sd_k", {})
    if set(means) != set(sds):
        raise ParameterError("[target] rmse_sd_k", sds, f"a value for the same tissues as rmse_mean_k ({', '.join(means)})")
    kw["rmse_k"] = tuple((t, float(means[t]), float(sds[t])) for t in means)
    files = []
    for pattern in target.get("files", []):
        full = str((root or Path(".")) / pattern)
        found = sorted(glob.glob(full))
        if not found:
            raise ParameterError("[target] files", pattern, "a path or pattern that matches a trial-log file")
        files += found
    kw["logs"] = tuple(files)
    if "tissues" in predict:
        kw["predict_tissues"] = tuple(predict["tissues"])
    if "draws" in predict:
        kw["predict_draws"] = predict["draws"]
    base = data.get("base", {})
    kw["base"] = tuple((k, tuple(v) if isinstance(v, list) else v) for k, v in base.items())
    return CalibrationSpec(**kw)


def add_calibrate_arguments(parser: Any) -> None:
    """Arguments of ``lasertwin calibrate``."""
    parser.add_argument("config", help="calibration TOML file (see lasertwin.calibrate.parse_calibration)")
    parser.add_argument("--out", default=None, help="output folder (default results/calibrate/<name>); resumes there")
    parser.add_argument("--logs", nargs="+", default=None, help="calibrate on these trial logs instead (lasertwin.triallog)")
    parser.add_argument("--tissue", default=None, help="the tissue of the --logs")
    parser.add_argument("--workers", type=int, default=None, help="parallel model runs (pyabc multicore)")
    parser.add_argument("--fidelity", choices=_FIDELITIES, default=None, help="override the file's level")
    parser.add_argument("--generations", type=int, default=None, help="override the file's generations (extend a run)")
    parser.add_argument("--no-progress", action="store_true")


def run_calibrate_from_args(args: Any) -> int:
    """``lasertwin calibrate``: 0 when done; a bad file or log raises a LaserTwinError first."""
    import tomllib
    from dataclasses import replace

    p = Path(args.config)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ParameterError("config", str(p), "an existing TOML file") from None
    except tomllib.TOMLDecodeError as err:
        raise ParameterError("config", str(p), "a valid TOML file", str(err)) from None
    spec = parse_calibration(data, p.stem, p.parent)
    changes: dict[str, Any] = {}
    if args.logs:
        changes.update(target="logs", logs=tuple(args.logs), tissues=(args.tissue or spec.tissues[0],))
    for k in ("workers", "fidelity", "generations"):
        if getattr(args, k) is not None:
            changes[k] = getattr(args, k)
    spec = replace(spec, **changes) if changes else spec
    out = Path(args.out) if args.out else Path("results") / "calibrate" / spec.name
    res = run_calibration(spec, out, progress=not args.no_progress)
    print(f"posterior of {', '.join(spec.unknowns)} after {res.posterior.generations} generations, "
          f"{res.posterior.simulations} model runs (epsilon {res.posterior.epsilon:.3g}):")
    for r in res.summary:
        print(f"  {r['unknown']:<20} median {r['median']:.4g} {r['unit']}, 90 % CI [{r['q05']:.4g}, {r['q95']:.4g}] "
              f"(prior [{r['prior_low']:.4g}, {r['prior_high']:.4g}]; CI / prior width {r['width_vs_prior']:.2f})")
    for r in predictive_summary(spec, res.predictive):
        print(f"  {r['tissue']:<8} predicted mean RMSE {r['predicted_rmse_mean_k']:.2f} K, 90 % PI "
              f"[{r['pi90_low_k']:.2f}, {r['pi90_high_k']:.2f}]; paper {r['paper_rmse_mean_k']:.2f} K")
    print(f"{res.simulated_trials} simulated trials in {res.wall_time_s:.1f} s; wrote {out}/posterior.csv, "
          "posterior_summary.csv, posterior.png, predictive.csv, predictive_summary.csv, result.json")
    return 0
