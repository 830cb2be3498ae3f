"""Predictive studies: many draws of the unknowns, each a study of a few specimens per tissue.

One draw is a set of values of the unknowns (natural units); for it, every tissue gets ``trials``
specimens drawn from the tissue's own ranges (as the paper's five), and the draw's study gives
each tissue's mean RMSE, the SD of its RMSE and the means of the error-structure figures
(:mod:`lasertwin.tasks.errors`).  Over the draws these are the twin's predictive distributions.

* :func:`prior_draws` draws the unknowns from their sourced priors (uniform in each unknown's
  sampling coordinate, :class:`lasertwin.apps.unknowns.Unknown`): the *prior* predictive check,
  which says what the twin can produce before it sees any data.
* :func:`lasertwin.apps.calibrate.smc.Posterior.resample` gives posterior draws: the
  posterior-predictive study of a calibration.

:func:`placement` puts the paper's values into these distributions: the quantile at which the
paper's mean falls, whether it is inside the 90 % predictive interval, and how far outside.
"""

from __future__ import annotations

import math
import sys
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from lasertwin.tasks.errors import ERROR_KEYS
from lasertwin.apps.unknowns import prior_draws
from .spec import PAPER_RMSE_K

__all__ = ["draw_means", "effusivity", "rmse_ratios", "prior_draws", "predictive_rows", "placement", "plot_effusivity", "plot_predictive", "plot_ranking"]


def predictive_rows(draws: Sequence[Mapping[str, float]] | Callable[[str], Sequence[Mapping[str, float]]],
                    tissues: Sequence[str], make_trials: Callable[[str, Mapping[str, float], np.random.SeedSequence], list[Any]],
                    seed: int, workers: int = 1, backend: str = "serial", progress: bool = True,
                    desc: str = "predictive",
                    seeds: Callable[[int, int], np.random.SeedSequence] | None = None) -> list[dict[str, Any]]:
    """One row per (draw, tissue): the draw's values, the study's mean and SD of the measured RMSE
    and the mean of each error-structure figure over its trials, and how many trials failed.

    Args:
        draws: the draws (the same for every tissue), or a function tissue -> its draws (for
            per-tissue priors).
        make_trials: (tissue, values, seed sequence) -> the trial configs of one draw's study.
        seed: the study seeds: draw i of a tissue uses SeedSequence(seed, spawn_key=(8, i, k)),
            k the tissue's place in the paper's table, unless ``seeds`` is given.
        workers, backend: the sweep's backends (lasertwin.apps.sweep.backends); "auto" with one
            worker runs in this process, "serial" always does.
        seeds: (draw index, the tissue's place in ``tissues``) -> the draw's seed sequence.
    """
    from tqdm import tqdm

    from lasertwin.apps.sweep import SweepTrial
    from lasertwin.apps.sweep.backends import RUNNERS, choose_backend

    trials, meta = [], {}
    for j, tissue in enumerate(tissues):
        tissue_draws = draws(tissue) if callable(draws) else draws
        for i, values in enumerate(tissue_draws):
            if seeds is not None:
                seq = seeds(i, j)
            else:
                seq = np.random.SeedSequence(seed, spawn_key=(8, i, list(PAPER_RMSE_K).index(tissue) if tissue in PAPER_RMSE_K else 9))
            for k, cfg in enumerate(make_trials(tissue, values, seq)):
                trials.append(SweepTrial(len(trials), tissue, i, 0, k, tuple(values.items()), cfg))
            meta[(i, tissue)] = dict(values)
    workers = workers if backend != "serial" else 1
    chosen = choose_backend(backend if workers > 1 or backend != "auto" else "serial", None)
    res: dict[tuple[int, str], list[dict[str, Any]]] = {}
    bar = tqdm(total=len(trials), desc=desc, unit="trial", disable=not progress, file=sys.stderr)
    for trial, outcome in RUNNERS[chosen](trials, workers, None):
        res.setdefault((trial.grid_index, trial.tissue), []).append(outcome)
        bar.update(1)
    bar.close()
    rows = []
    for (i, tissue), values in meta.items():
        outs = res.get((i, tissue), [])
        r = np.array([o.get("rmse_measured_k", math.nan) if o.get("status") != "error" else math.nan for o in outs], dtype=float)
        row: dict[str, Any] = {"draw": i, "tissue": tissue, **values}
        row["rmse_mean_k"] = float(np.nanmean(r)) if np.isfinite(r).any() else math.nan
        row["rmse_sd_k"] = float(np.nanstd(r, ddof=1)) if np.isfinite(r).sum() > 1 else math.nan
        for key in ERROR_KEYS:
            v = np.array([o.get(key, math.nan) for o in outs], dtype=float)
            row[key] = float(np.nanmean(v)) if np.isfinite(v).any() else math.nan
        row["failed"] = int((~np.isfinite(r)).sum())
        row["interlocks"] = int(sum(o.get("status") == "interlock" for o in outs))
        row["runaways"] = int(sum(o.get("status") == "runaway" for o in outs))
        rows.append(row)
    return rows


def placement(rows: Sequence[Mapping[str, Any]], paper: Mapping[str, tuple[float, float]] = PAPER_RMSE_K) -> list[dict[str, Any]]:
    """Per tissue: the predictive distribution of the mean RMSE and of the RMSE's SD over a
    study (median, 90 % interval), and where the paper's values fall in them (the share of draws
    below the paper's value, inside the 90 % interval or not, and by how many K outside); the
    error-structure figures' median and 90 % interval."""
    out = []
    for tissue in dict.fromkeys(r["tissue"] for r in rows):
        sub = [r for r in rows if r["tissue"] == tissue]
        item: dict[str, Any] = {"tissue": tissue, "draws": len(sub)}
        p_mean, p_sd = paper.get(tissue, (math.nan, math.nan))
        for key, pv in (("rmse_mean_k", p_mean), ("rmse_sd_k", p_sd)):
            v = np.array([r[key] for r in sub], dtype=float)
            v = v[np.isfinite(v)]
            lo, med, hi = np.quantile(v, [0.05, 0.5, 0.95]) if v.size else (math.nan,) * 3
            item[f"{key}_median"], item[f"{key}_q05"], item[f"{key}_q95"] = float(med), float(lo), float(hi)
            item[f"paper_{key}"] = pv
            item[f"paper_{key}_quantile"] = float(np.mean(v < pv)) if v.size and math.isfinite(pv) else math.nan
            item[f"paper_{key}_inside_pi90"] = bool(lo <= pv <= hi) if math.isfinite(pv) and v.size else None
            item[f"paper_{key}_outside_by_k"] = float(max(0.0, lo - pv, pv - hi)) if math.isfinite(pv) and v.size else math.nan
        for key in ERROR_KEYS:
            v = np.array([r[key] for r in sub], dtype=float)
            v = v[np.isfinite(v)]
            lo, med, hi = np.quantile(v, [0.05, 0.5, 0.95]) if v.size else (math.nan,) * 3
            item[f"{key}_median"], item[f"{key}_q05"], item[f"{key}_q95"] = float(med), float(lo), float(hi)
        out.append(item)
    return out


def plot_predictive(rows: Sequence[Mapping[str, Any]], path: Any, title: str,
                    paper: Mapping[str, tuple[float, float]] = PAPER_RMSE_K) -> Any:
    """Per tissue, the histogram of the draws' mean RMSE, the 90 % predictive interval dotted and
    the paper's mean +- SD as a red band."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from lasertwin.common.files import atomic_write

    tissues = list(dict.fromkeys(r["tissue"] for r in rows))
    fig, axes = plt.subplots(1, len(tissues), figsize=(3.4 * len(tissues), 2.9), squeeze=False, layout="constrained")
    every = np.array([r["rmse_mean_k"] for r in rows], dtype=float)
    every = every[np.isfinite(every)]
    # a window around the bulk and the paper (a few unstable draws run to tens of K: counted, not drawn)
    top = max(2.0 * float(np.median(every)) if every.size else 3.0, 2.0 * max(m + s for m, s in paper.values()))
    for ax, tissue in zip(axes[0], tissues):
        v = np.array([r["rmse_mean_k"] for r in rows if r["tissue"] == tissue], dtype=float)
        v = v[np.isfinite(v)]
        ax.hist(np.minimum(v, top), bins=30, range=(0.0, top), color="tab:blue", alpha=0.75)
        if v.size:
            for q in np.quantile(v, [0.05, 0.95]):
                if q <= top:
                    ax.axvline(q, color="tab:blue", ls=":", lw=1.2)
        if tissue in paper:
            m, s = paper[tissue]
            ax.axvspan(m - s, m + s, color="tab:red", alpha=0.25, lw=0)
            ax.axvline(m, color="tab:red", lw=1.5, label="paper mean ± SD")
        beyond = int(np.sum(v > top))
        ax.set_title(f"{tissue} ({v.size} draws" + (f"; {beyond} beyond {top:.1f} K)" if beyond else ")"), fontsize=9)
        ax.set_xlabel("study mean RMSE [K]", fontsize=8)
        ax.set_yticks([])
    axes[0][0].legend(fontsize=7, loc="upper right")
    fig.suptitle(title, fontsize=9)
    atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=110))
    plt.close(fig)
    return path


def plot_ranking(sets: Mapping[str, Sequence[Mapping[str, Any]]], path: Any, against: str = "bone", tissue: str = "gelatin",
                 paper: Mapping[str, tuple[float, float]] = PAPER_RMSE_K) -> Any:
    """Each draw's study mean RMSE of ``tissue`` against ``against`` (one colour per set of draws,
    e.g. prior and posterior), the diagonal (equal RMSE) and the paper's point with its SDs: where
    the twin puts the two tissues' order, beside where the paper found it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from lasertwin.common.files import atomic_write

    fig, ax = plt.subplots(figsize=(4.6, 4.2), layout="constrained")
    top = max(m + s for m, s in paper.values()) * 1.6
    for (label, rows), colour in zip(sets.items(), ("tab:grey", "tab:blue", "tab:green")):
        by = draw_means(rows)
        pts = np.array([(d[against], d[tissue]) for d in by.values() if against in d and tissue in d])
        if pts.size:
            inside = np.all(pts <= top, axis=1)
            ax.scatter(pts[inside, 0], pts[inside, 1], s=14, color=colour, alpha=0.7,
                       label=f"{label} ({inside.sum()} of {len(pts)} draws in view)")
    ax.plot([0, top], [0, top], "k:", lw=1, label="equal RMSE")
    if tissue in paper and against in paper:
        (mt, st), (ma, sa) = paper[tissue], paper[against]
        ax.errorbar([ma], [mt], xerr=[sa], yerr=[st], fmt="o", color="tab:red", label="paper (mean ± SD)")
    ax.set_xlim(0, top)
    ax.set_ylim(0, top)
    ax.set_xlabel(f"{against}: study mean RMSE [K]")
    ax.set_ylabel(f"{tissue}: study mean RMSE [K]")
    ax.legend(fontsize=7, loc="upper left")
    ax.set_title(f"{tissue} above the diagonal: {tissue} worse than {against}", fontsize=8)
    atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=110))
    plt.close(fig)
    return path


def draw_means(rows: Sequence[Mapping[str, Any]]) -> dict[int, dict[str, float]]:
    """Predictive rows regrouped: draw -> tissue -> the study's mean RMSE [K]."""
    by: dict[int, dict[str, float]] = {}
    for r in rows:
        by.setdefault(int(r["draw"]), {})[r["tissue"]] = float(r["rmse_mean_k"])
    return by


def rmse_ratios(rows: Sequence[Mapping[str, Any]], tissue: str, reference: str = "gelatin") -> np.ndarray:
    """Each draw's mean RMSE of ``tissue`` over ``reference``'s (draws with both, and a positive
    reference): the shared unknowns scale every tissue's error together and drop out of it."""
    return np.array([d[tissue] / d[reference] for d in draw_means(rows).values()
                     if tissue in d and reference in d and d[reference] > 0])


def effusivity(tissue: str) -> tuple[float, float, float]:
    """(nominal, lowest, highest) thermal effusivity sqrt(kappa c_v) [J/(m^2 K s^0.5)] of
    ``tissue`` over its property ranges: how much flux its surface needs for a given rise
    (a semi-infinite solid's surface rises as 2 q sqrt(t / pi) / effusivity)."""
    from lasertwin.physics.tissue import TISSUE_RANGES

    r = TISSUE_RANGES[tissue]
    k, c = r["conductivity_w_per_m_k"], r["heat_capacity_j_per_m3_k"]
    return (math.sqrt(k.default * c.default), math.sqrt(k.low * c.low), math.sqrt(k.high * c.high))


def plot_effusivity(sets: Mapping[str, Sequence[Mapping[str, Any]]], path: Any, reference: str = "gelatin",
                    paper: Mapping[str, tuple[float, float]] = PAPER_RMSE_K) -> Any:
    """Each tissue's mean RMSE over ``reference``'s, draw by draw (median and 90 % interval over the
    draws of each set), and the paper's ratio (its SD propagated from both tissues' SDs), against
    the tissue's thermal effusivity: the shared unknowns scale every tissue's error together and
    drop out of the ratio, which shows how the error depends on the tissue alone."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from lasertwin.common.files import atomic_write

    tissues = sorted(paper, key=lambda t: effusivity(t)[0])
    fig, ax = plt.subplots(figsize=(5.2, 4.0), layout="constrained")
    offsets = np.linspace(-12.0, 12.0, len(sets)) if len(sets) > 1 else [0.0]
    for (label, rows), colour, dx in zip(sets.items(), ("tab:grey", "tab:blue", "tab:green"), offsets):
        xs, mid, lo, hi = [], [], [], []
        for t in tissues:
            ratio = rmse_ratios(rows, t, reference)
            ratio = ratio[np.isfinite(ratio)]
            if ratio.size:
                xs.append(effusivity(t)[0] + dx)
                q = np.quantile(ratio, (0.05, 0.5, 0.95))
                mid.append(q[1]), lo.append(q[1] - q[0]), hi.append(q[2] - q[1])
        ax.errorbar(xs, mid, yerr=[lo, hi], fmt="s-", color=colour, ms=5, capsize=3, label=f"twin, {label} (median, 90 %)")
    mr, sr = paper[reference]
    px = [effusivity(t)[0] for t in tissues]
    pm = [paper[t][0] / mr for t in tissues]
    ps = [paper[t][0] / mr * math.hypot(paper[t][1] / paper[t][0], sr / mr) if t != reference else 0.0 for t in tissues]
    pxerr = [[effusivity(t)[0] - effusivity(t)[1] for t in tissues], [effusivity(t)[2] - effusivity(t)[0] for t in tissues]]
    ax.errorbar(px, pm, yerr=ps, xerr=pxerr, fmt="o-", color="tab:red", ms=6, capsize=3,
                label="paper (mean ± SD; bars across: the tissue's range)")
    for i, (t, x) in enumerate(zip(tissues, px)):
        ax.annotate(t, (x, 0.03 + 0.05 * (i % 2)), xycoords=("data", "axes fraction"), ha="center", fontsize=8)
    ax.axhline(1.0, color="k", ls=":", lw=0.8)
    ax.set_ylim(0.4, 1.7)  # an unstable prior draw's ratio runs off the scale: its interval is clipped
    ax.set_xlabel("thermal effusivity sqrt(κ c_v) of the nominal tissue [J/(m² K s^½)]")
    ax.set_ylabel(f"mean RMSE / {reference}'s, draw by draw")
    ax.set_title("how the error depends on the tissue: the twin against the paper", fontsize=9)
    ax.legend(fontsize=7)
    atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=110))
    plt.close(fig)
    return path
