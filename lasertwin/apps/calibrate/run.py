"""Running a calibration into its folder: ABC-SMC, the posterior files, the posterior-predictive study."""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from lasertwin.exceptions import LaserTwinError, OutputError
from .triallog import check_log_file
from .smc import Posterior, check_history, run_abc, weighted_quantile
from .spec import PAPER_RMSE_K, CalibrationSpec, TwinModel, draw_trials, observed_statistics

__all__ = ["CALIBRATION_FILES", "CalibrationOutcome", "run_calibration", "plot_marginals", "predictive_summary",
           "write_posterior", "write_rows_csv"]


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
                    backend: str = "auto", fresh: bool = False) -> CalibrationOutcome:
    """ABC-SMC of the spec's unknowns (resumed from ``out_dir/abc.db``), then the posterior-
    predictive study; writes posterior.csv/json/png, predictive.csv and predictive_summary.csv.
    The logs are checked before anything is written, the folder is locked for the run (one
    writer), and ``fresh`` removes an earlier calibration's files first."""
    from lasertwin.apps.sweep.lock import folder_lock
    from lasertwin.common.files import check_output_dir

    t0 = time.perf_counter()
    for log in spec.logs:
        check_log_file(log)  # before the fingerprint hashes them: a device or a 1 GB file is refused unread
    observed, duration, with_r = observed_statistics(spec)  # every log checked before a byte is written
    out = check_output_dir(out_dir, "out")
    out.mkdir(parents=True, exist_ok=True)
    with folder_lock(out, "calibration"):
        return _run_locked(spec, out, progress, backend, fresh, t0, observed, duration, with_r)


#: What a calibration writes into its folder (all that ``fresh`` removes).
CALIBRATION_FILES = ("calibration.json", "abc.db", "posterior.csv", "posterior.json", "posterior.png",
                     "posterior_summary.csv", "predictive.csv", "predictive_summary.csv", "result.json")


def _run_locked(spec: CalibrationSpec, out: Path, progress: bool, backend: str, fresh: bool, t0: float,
                observed: dict[str, float], duration: float | None, with_r: bool) -> CalibrationOutcome:
    from lasertwin.common.files import write_json
    from lasertwin.common.serial import to_dict

    manifest = out / "calibration.json"
    if fresh:
        for name in CALIBRATION_FILES:
            if (out / name).is_file():
                (out / name).unlink()
    if manifest.exists():
        try:
            old = json.loads(manifest.read_text(encoding="utf-8"))
            theirs = old.get("fingerprint") if isinstance(old, dict) else None
        except (OSError, ValueError, UnicodeDecodeError):
            raise OutputError(f"{manifest} is unreadable: the folder is corrupted; use --fresh to start it again, "
                              "or another output folder") from None
        if theirs != spec.fingerprint:
            raise OutputError(f"{out} holds another calibration (different config or logs): use another output "
                              "folder, or --fresh to clean it first")
    check_history(out / "abc.db")  # a corrupt history is refused before the folder is touched
    write_json(manifest, {"fingerprint": spec.fingerprint, "spec": to_dict(spec)})
    model = TwinModel(spec, duration, with_r)
    post = run_abc(model, spec.bounds(), observed, out / "abc.db", spec.population, spec.generations, spec.seed,
                   spec.workers, spec.min_epsilon, progress=progress, label=spec.name)
    per_run = spec.trials * len(spec.tissues) if spec.target == "summary" else len(spec.logs)
    summary = write_posterior(spec, post, model, out)
    predictive = _predictive(spec, post, model, out, progress, backend)
    n_pred = len(predictive) * spec.trials
    write_json(out / "result.json", {"posterior": summary, "predictive": predictive_summary(spec, predictive),
                                     "observed": observed, "generations": post.generations,
                                     "simulations": post.simulations, "simulated_trials_abc": post.simulations * per_run,
                                     "simulated_trials_predictive": n_pred, "epsilon": post.epsilon})
    return CalibrationOutcome(post, summary, predictive, post.simulations * per_run + n_pred, time.perf_counter() - t0, out)


def write_rows_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    """``rows`` (dicts with the same keys) as a CSV at ``path``, written atomically; floats to 6 digits."""
    import csv

    from lasertwin.common.files import atomic_write

    def write(tmp: str) -> None:
        with open(tmp, "w", newline="", encoding="utf-8") as fh:
            if rows:
                w = csv.DictWriter(fh, fieldnames=list(rows[0]), lineterminator="\n")
                w.writeheader()
                w.writerows({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()} for r in rows)

    atomic_write(path, write)


def write_posterior(spec: CalibrationSpec, post: Posterior, model: TwinModel, out: Path) -> list[dict[str, Any]]:
    """posterior.csv (particles in natural units, weights), posterior.png; the per-unknown rows."""
    natural = np.array([[u.from_unit(x) for u, x in zip(model.unknowns, row)] for row in post.samples])
    write_rows_csv(out / "posterior.csv", [dict(zip(spec.unknowns, map(float, row)), weight=float(w))
                                      for row, w in zip(natural, post.weights)])
    rows = []
    bounds = spec.bounds()
    for j, u in enumerate(model.unknowns):
        lo, hi = bounds[u.name]
        q05, q50, q95 = (weighted_quantile(post.samples[:, j], post.weights, q) for q in (0.05, 0.5, 0.95))
        rows.append({"unknown": u.name, "unit": u.unit, "prior_low": u.from_unit(lo), "prior_high": u.from_unit(hi),
                     "mean": float(post.weights @ natural[:, j]), "q05": u.from_unit(q05), "median": u.from_unit(q50),
                     "q95": u.from_unit(q95), "width_vs_prior": float((q95 - q05) / (0.9 * (hi - lo))), "log_scale": u.log})
    write_rows_csv(out / "posterior_summary.csv", rows)
    plot_marginals(post, [u.name + (" (log10)" if u.log else "") + f" [{u.unit}]" for u in model.unknowns],
                   [bounds[u.name] for u in model.unknowns], out / "posterior.png", title=f"{spec.name}: ABC-SMC posterior")
    return rows


def plot_marginals(post: Posterior, labels: Sequence[str], bounds: Sequence[tuple[float, float]], path: Path,
                   title: str = "", truth: Sequence[float] | None = None) -> Path:
    """Weighted histograms of each parameter (prior range as the x axis; ``truth`` as a line)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from lasertwin.common.files import atomic_write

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
    specimens per tissue (:func:`lasertwin.apps.calibrate.predictive.predictive_rows`, on the
    sweep's backends); one row per (draw, tissue).  A per-tissue unknown is calibrated for the
    target tissue only: the other tissues keep their own ranges."""
    from .predictive import predictive_rows

    tissues = spec.predict_tissues or spec.tissues
    if spec.predict_draws == 0:
        return []
    rng = np.random.default_rng(np.random.SeedSequence(spec.seed, spawn_key=(7,)))
    draws = [model.values(dict(zip(post.names, row))) for row in post.resample(spec.predict_draws, rng)]
    per_tissue = {u.name for u in model.unknowns if u.per_tissue}

    def make_trials(tissue: str, values: dict[str, float], seq: np.random.SeedSequence) -> list[Any]:
        if per_tissue and tissue != spec.tissues[0]:
            values = {k: v for k, v in values.items() if k not in per_tissue}
        return draw_trials(spec, tissue, values, seq, spec.trials)

    def seeds(i: int, j: int) -> np.random.SeedSequence:
        return np.random.SeedSequence(spec.seed, spawn_key=(8, i)).spawn(len(tissues))[j]

    found = predictive_rows(draws, tissues, make_trials, spec.seed, spec.workers, backend, progress,
                            desc="posterior predictive", seeds=seeds)
    by = {(r["draw"], r["tissue"]): r for r in found}
    keys = ("rmse_mean_k", "rmse_sd_k", "failed")
    rows = [{"draw": i, "tissue": t, **draws[i], **{k: by[(i, t)][k] for k in keys}}
            for i in range(len(draws)) for t in tissues]
    write_rows_csv(out / "predictive.csv", rows)
    write_rows_csv(out / "predictive_summary.csv", predictive_summary(spec, rows))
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
