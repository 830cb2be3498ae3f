"""The study's report: the summary (summary.json), the RMSE table and the paper-style Fig. 3.

RMSE is computed as the paper does, from the temperature the camera measured at the spot against
r(t) over the whole trial (ramp and hold); the twin also reports the RMSE of the *true* surface
temperature at the spot, which no experiment can give.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from lasertwin import __version__
from lasertwin.control import plugins
from lasertwin.tasks.errors import summarise_structure
from ..trial import TrialResult
from .plan import StudyConfig, TrialSpec

__all__ = ["FAILED_STATUSES", "PAPER_RMSE_K", "median_trial", "config_dict", "summarise", "format_table", "format_structure", "plot_fig3"]

#: The paper's RMSE per tissue, (mean, SD) over 5 trials, in [K].
PAPER_RMSE_K = {"gelatin": (2.46, 0.20), "liver": (1.95, 0.09), "bone": (1.84, 0.25), "muscle": (2.07, 0.29)}


#: The statuses of a trial that did not finish its run: its controller failed, its watchdog fired or
#: its worker died.  Its rows up to the failure are kept, but its RMSE is not a trial's result.
FAILED_STATUSES = ("failed", "timeout", "died")


def median_trial(results: list[tuple[TrialSpec, TrialResult]]) -> tuple[TrialSpec, TrialResult]:
    """The trial with the median measured RMSE (the lower median for an even count)."""
    order = sorted(results, key=lambda sr: sr[1].metrics["rmse_measured_k"])
    return order[(len(order) - 1) // 2]


def config_dict(obj: Any) -> Any:
    """A config as plain data for the summary (arrays of more than 64 values as their shape)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: config_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, (tuple, list)):
        return [config_dict(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist() if obj.size <= 64 else f"array{obj.shape}"
    return obj


def summarise(study: StudyConfig, results: list[tuple[TrialSpec, TrialResult]], wall_s: float) -> dict[str, Any]:
    """summary.json's content: per tissue the RMSE's mean and SD and each trial's figures.

    The means, SDs, error structure and median trial are over the trials that finished
    (a status not in :data:`FAILED_STATUSES`); the failed ones are counted and listed with
    their status, but their partial RMSE is no trial's result.  A tissue with no finished trial
    has NaN means."""
    tissues: dict[str, Any] = {}
    for tissue in study.tissues:
        rows = [(s, r) for s, r in results if s.tissue == tissue]
        done = [(s, r) for s, r in rows if r.status not in FAILED_STATUSES]
        rmse = np.array([r.metrics["rmse_measured_k"] for _, r in done])
        rmse_true = np.array([r.metrics["rmse_true_k"] for _, r in done])

        def stats(x: np.ndarray) -> dict[str, float]:
            return {"mean": float(np.mean(x)) if len(x) else float("nan"),
                    "sd": float(np.std(x, ddof=1)) if len(x) > 1 else 0.0}

        med_spec, _ = median_trial(done) if done else (None, None)
        tissues[tissue] = {
            "rmse_measured_k": stats(rmse),
            "rmse_true_k": stats(rmse_true),
            "paper_rmse_k": {"mean": PAPER_RMSE_K[tissue][0], "sd": PAPER_RMSE_K[tissue][1]},
            "error_structure": summarise_structure([r.metrics for _, r in done]),
            "median_trial": med_spec.label if med_spec is not None else None,
            "runaways": int(sum(r.status == "runaway" for _, r in rows)),
            "interlocks": int(sum(r.status == "interlock" for _, r in rows)),
            "failed": int(len(rows) - len(done)),
            "trials": [
                {
                    "label": s.label,
                    "seed": s.config.bench.seed,
                    "status": r.status,
                    "interlock": r.interlock,
                    "wall_time_s": r.wall_time_s,
                    "specimen": config_dict(s.config.bench.specimen),
                    **r.metrics,
                }
                for s, r in rows
            ],
        }
    extra: dict[str, Any] = {}  # the study's options that are set (a default study's summary keeps today's keys)
    if study.specimen_fields:
        extra["specimen_fields"] = dict(study.specimen_fields)
    if study.initial_temperature_range_c is not None:
        extra["initial_temperature_range_c"] = list(study.initial_temperature_range_c)
    if study.rig is not None:
        extra["rig"] = {"path": study.rig[0], "sha256": study.rig[1]}
    return {
        "lasertwin_version": __version__,
        "python": sys.version.split()[0],
        "study": {"tissues": list(study.tissues), "trials": study.trials, "controller": study.controller, "seed": study.seed,
                  "controller_params": plugins.params_dict(study.controller_params),
                  "controller_sha256": results[0][0].config.controller.sha256 if results else None, **extra},
        "template": config_dict(study.template),
        "rmse_definition": "RMSE of the camera-measured spot temperature against r(t) over every frame the controller used, ramp and hold (as the paper); rmse_true_k uses the true surface temperature at the spot centre",
        "wall_time_s": wall_s,
        "tissues": tissues,
    }


def format_table(summary: dict[str, Any]) -> str:
    """The summary as the RMSE table the command line prints (paper beside twin, per tissue)."""
    head = f"{'tissue':<9} {'paper RMSE':>12} {'twin RMSE':>12} {'true RMSE':>12} {'overshoot':>10} {'settle':>8} {'d_f range':>15} {'runaway':>7}"
    lines = [head, "-" * len(head)]
    for tissue, t in summary["tissues"].items():
        trials = [x for x in t["trials"] if x.get("status") not in FAILED_STATUSES]
        if not trials:
            lines.append(f"{tissue:<9} {t['paper_rmse_k']['mean']:>5.2f} ± {t['paper_rmse_k']['sd']:<4.2f} (every trial failed)")
            continue
        over = np.mean([x["overshoot_k"] for x in trials])
        settle = np.nanmean([x["settling_time_s"] for x in trials]) if any(np.isfinite(x["settling_time_s"]) for x in trials) else float("nan")
        dmin = min(x["d_f_min_m"] for x in trials) * 100
        dmax = max(x["d_f_max_m"] for x in trials) * 100
        lines.append(
            f"{tissue:<9} {t['paper_rmse_k']['mean']:>5.2f} ± {t['paper_rmse_k']['sd']:<4.2f} "
            f"{t['rmse_measured_k']['mean']:>5.2f} ± {t['rmse_measured_k']['sd']:<4.2f} "
            f"{t['rmse_true_k']['mean']:>5.2f} ± {t['rmse_true_k']['sd']:<4.2f} "
            f"{over:>8.2f} K {settle:>6.1f} s {dmin:>6.1f}-{dmax:<5.1f} cm {t['runaways']:>7d}"
        )
    lines.append("RMSE in K (= degC differences), mean ± SD over trials; settle: time into the hold until the true error stays within ±1 K.")
    if all("error_structure" in t for t in summary["tissues"].values()):
        lines += ["", format_structure(summary)]
    return "\n".join(lines)


def format_structure(summary: dict[str, Any]) -> str:
    """The error structure per tissue (means over trials; lasertwin.tasks.errors)."""
    head = (f"{'tissue':<9} {'ramp RMSE':>10} {'hold RMSE':>10} {'hold SD':>8} {'hold f':>8} {'chatter':>9} "
            f"{'overshoot0':>10} {'first 5 s':>9}")
    lines = [head, "-" * len(head)]
    for tissue, t in summary["tissues"].items():
        e = {k: v["mean"] for k, v in t["error_structure"].items()}
        lines.append(
            f"{tissue:<9} {e['rmse_ramp_k']:>8.2f} K {e['rmse_hold_k']:>8.2f} K {e['hold_sd_k']:>6.3f} K "
            f"{e['hold_frequency_hz']:>5.2f} Hz {e['d_f_chatter_m'] * 1e3:>6.2f} mm {e['initial_overshoot_k']:>8.2f} K "
            f"{100 * e['early_error_share']:>8.0f} %"
        )
    lines.append("Measured (camera) error T_peak - r, means over trials: RMSE over the ramp and the hold; the hold's SD and "
                 "dominant frequency; RMS frame-to-frame d_f step in the hold; largest T_peak - r in the ramp; share of "
                 "the squared error in the first 5 s.")
    return "\n".join(lines)


def plot_fig3(results: list[tuple[TrialSpec, TrialResult]], tissues: Iterable[str], path: Path) -> Path:
    """Paper-style Fig. 3: per tissue, the median-RMSE trial's T_peak and r, with d_f below."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from lasertwin.common.files import atomic_write

    tissues = list(tissues)
    fig, axes = plt.subplots(2, len(tissues), figsize=(4.2 * len(tissues), 5.6), sharex=True,
                             gridspec_kw={"height_ratios": [2.2, 1]}, squeeze=False)
    for j, tissue in enumerate(tissues):
        spec, res = median_trial([(s, r) for s, r in results if s.tissue == tissue])
        s = res.series
        t = s["time_s"]
        ok = np.isfinite(s["t_measured_c"])
        ax = axes[0, j]
        ax.plot(t, s["reference_c"], "k--", lw=1.2, label="r(t)")
        ax.plot(t[ok], s["t_measured_c"][ok], color="tab:red", lw=1.0, label="T_peak (camera)")
        ax.plot(t, s["t_true_c"], color="tab:orange", lw=0.8, alpha=0.8, label="T_peak (true)")
        ax.set_title(f"{tissue}: RMSE {res.metrics['rmse_measured_k']:.2f} K")
        ax.set_ylabel("temperature [°C]")
        ax.grid(alpha=0.3)
        if j == 0:
            ax.legend(loc="lower right", fontsize=8)
        ax2 = axes[1, j]
        ax2.plot(t, s["d_f_actual_m"] * 100, color="tab:blue", lw=1.0, label="d_f actual")
        ax2.plot(t, s["d_f_command_m"] * 100, color="tab:blue", lw=0.6, ls=":", label="d_f command")
        ax2.set_xlabel("time [s]")
        ax2.set_ylabel("d_f [cm]")
        ax2.grid(alpha=0.3)
        if j == 0:
            ax2.legend(loc="lower right", fontsize=8)
    fig.suptitle("lasertwin: median-RMSE trial per tissue (ramp to 50 °C, 70 s hold)")
    fig.tight_layout()

    def write(tmp: str) -> None:
        fig.savefig(tmp, dpi=110, format="png")

    atomic_write(path, write)
    plt.close(fig)
    return path
