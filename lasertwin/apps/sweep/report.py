"""What a sweep found: summary.json, the printed table, rmse.png and trials.parquet."""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from lasertwin import __version__
from lasertwin.common.files import atomic_write
from .spec import SweepSpec
from .table import STATUSES, format_value

__all__ = ["summarise_sweep", "format_summary", "plot_sweep", "write_parquet"]

# -------------------------------------------------------------------------------------- summary
_QUANTILES = (0.05, 0.25, 0.5, 0.75, 0.95)


def _quantiles(values: list[float]) -> dict[str, float]:
    v = np.array([x for x in values if x is not None and math.isfinite(x)], dtype=float)
    if not v.size:
        return {}
    out = {f"q{int(q * 100):02d}": float(np.quantile(v, q)) for q in _QUANTILES}
    out.update(mean=float(v.mean()), max=float(v.max()), n=int(v.size))
    return out


def summarise_sweep(spec: SweepSpec, rows: list[dict[str, Any]], worst: int = 10) -> dict[str, Any]:
    """RMSE quantiles by tissue, counts by status, the worst points and the errors."""
    by_tissue: dict[str, Any] = {}
    for tissue in spec.tissues:
        rs = [r for r in rows if r["tissue"] == tissue]
        ok = [r for r in rs if r["status"] == "ok"]
        by_tissue[tissue] = {
            "trials": len(rs),
            **{s: sum(r["status"] == s for r in rs) for s in STATUSES},
            "rmse_measured_k": _quantiles([r["rmse_measured_k"] for r in ok]),
            "rmse_true_k": _quantiles([r["rmse_true_k"] for r in ok]),
            "overshoot_k": _quantiles([r["overshoot_k"] for r in ok]),
            "max_true_c": _quantiles([r["max_true_c"] for r in ok]),
        }
    points: dict[str, list[dict[str, Any]]] = {}
    for r in rows:
        if r["status"] != "error":
            points.setdefault(f"{r['tissue']}/g{r['grid_index']}/d{r['draw_index']}", []).append(r)
    ranked = []
    for pid, rs in points.items():
        ranked.append({
            "point": pid,
            "tissue": rs[0]["tissue"],
            "values": {k: _jsonable(rs[0][k]) for k in spec.swept_keys},
            "trials": len(rs),
            "runaways": sum(r["status"] == "runaway" for r in rs),
            "interlocks": sum(r["status"] == "interlock" for r in rs),
            "rmse_measured_k_mean": _mean([r["rmse_measured_k"] for r in rs]),
            "rmse_true_k_mean": _mean([r["rmse_true_k"] for r in rs]),
            "max_true_c": max((r["max_true_c"] for r in rs if math.isfinite(r["max_true_c"])), default=math.nan),
        })
    ranked.sort(key=lambda p: (-p["runaways"], -p["interlocks"], -(p["rmse_measured_k_mean"] if math.isfinite(p["rmse_measured_k_mean"]) else math.inf)))
    errors = [{"trial": r["trial"], "error": r["error"]} for r in rows if r["status"] == "error"]
    status = {s: sum(r["status"] == s for r in rows) for s in STATUSES}
    compute = [r["wall_time_s"] for r in rows if isinstance(r["wall_time_s"], float) and math.isfinite(r["wall_time_s"])]
    return {
        "lasertwin_version": __version__,
        "name": spec.name,
        "fingerprint": spec.fingerprint,
        "trials_planned": spec.n_trials,
        "trials_done": len(rows),
        "complete": len(rows) == spec.n_trials,
        "status": status,
        "swept_keys": list(spec.swept_keys),
        "rmse_definition": "quantiles over trials with status ok; RMSE of the camera-measured (and of the true) "
                           "spot temperature against r(t), ramp and hold, as lasertwin.apps.study",
        "by_tissue": by_tissue,
        "worst_points": ranked[:worst],
        "errors": errors[:worst],
        "errors_total": len(errors),
        "trial_compute_s": float(sum(compute)),
    }


def _mean(values: list[float]) -> float:
    v = [x for x in values if x is not None and math.isfinite(x)]
    return float(np.mean(v)) if v else math.nan


def _jsonable(v: Any) -> Any:
    return list(v) if isinstance(v, tuple) else v


def format_summary(summary: dict[str, Any]) -> str:
    """A printable table of :func:`summarise_sweep`'s output."""
    head = (f"{'tissue':<8} {'trials':>6} {'ok':>5} {'interlock':>9} {'runaway':>7} {'error':>5}   "
            f"RMSE measured [K] of ok trials: q05   q50   q95   max")
    lines = [f"sweep {summary['name']}: {summary['trials_done']}/{summary['trials_planned']} trials done", head, "-" * len(head)]
    for tissue, t in summary["by_tissue"].items():
        q = t["rmse_measured_k"]
        qs = f"{q['q05']:5.2f} {q['q50']:5.2f} {q['q95']:5.2f} {q['max']:5.2f}" if q else "    -     -     -     -"
        lines.append(f"{tissue:<8} {t['trials']:>6} {t['ok']:>5} {t['interlock']:>9} {t['runaway']:>7} {t['error']:>5}"
                     f"{'':>33}{qs}")
    if summary["worst_points"]:
        lines.append("worst points (mean measured RMSE over replicates; runaways, then interlock trips first):")
        for p in summary["worst_points"][:5]:
            vals = ", ".join(f"{k}={_short(v)}" for k, v in p["values"].items())
            run = (f", {p['runaways']} runaway" if p["runaways"] else "") + (
                f", {p['interlocks']} interlock" if p["interlocks"] else "")
            lines.append(f"  {p['point']:<22} RMSE {p['rmse_measured_k_mean']:6.2f} K, max {p['max_true_c']:6.1f} degC{run}  {vals}")
    if summary["errors_total"]:
        lines.append(f"{summary['errors_total']} trial(s) failed, e.g. {summary['errors'][0]['trial']}: {summary['errors'][0]['error'][:160]}")
    return "\n".join(lines)


def _short(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_short(x) for x in v) + "]"
    return str(v)


# ----------------------------------------------------------------------------------------- plot
def _axis(spec: SweepSpec, key: str, values: list[Any]) -> tuple[np.ndarray, list[str] | None, bool]:
    """Plot coordinates of a swept key: numbers as they are, anything else by category index."""
    dist = dict(spec.random).get(key)
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        arr = np.array(values, dtype=float)
        log = (dist is not None and dist.kind == "loguniform") or (
            dist is None and arr.size and arr.min() > 0 and arr.max() / arr.min() >= 10)
        return arr, None, bool(log)
    cats: list[Any] = list(dict(spec.grid).get(key, ())) or (list(dist.args) if dist is not None else [])
    for v in values:
        if v not in cats:
            cats.append(v)
    return np.array([cats.index(v) for v in values], dtype=float), [_short(c) for c in cats], False


def plot_sweep(spec: SweepSpec, rows: list[dict[str, Any]], path: str | os.PathLike) -> Path:
    """RMSE (measured) over the two leading swept keys: one panel per tissue, one marker per point
    (mean over replicates; x: a runaway, triangle: an interlock trip, grey: failed); with one key, RMSE against it; with none,
    a histogram."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = [k for k, v in spec.grid if len(v) > 1] + [k for k, _ in spec.random]
    keys = keys[:2]
    tissues = list(spec.tissues)
    fig, axes = plt.subplots(1, len(tissues), figsize=(4.6 * len(tissues) + 1.0, 4.2), squeeze=False, layout="constrained")
    finite = [r["rmse_measured_k"] for r in rows if r["status"] == "ok" and math.isfinite(r["rmse_measured_k"])]
    vmin, vmax = (min(finite), max(finite)) if finite else (0.0, 1.0)
    mappable = None
    for ax, tissue in zip(axes[0], tissues):
        rs = [r for r in rows if r["tissue"] == tissue]
        ax.set_title(f"{tissue} ({len(rs)} trials)")
        ax.grid(alpha=0.3)
        ax.margins(0.08)
        if not keys:
            ax.hist([r["rmse_measured_k"] for r in rs if r["status"] == "ok"], bins=20, color="tab:blue")
            ax.set_xlabel("RMSE measured [K]")
            ax.set_ylabel("trials")
            continue
        points: dict[tuple, list[dict[str, Any]]] = {}
        for r in rs:
            points.setdefault((r["grid_index"], r["draw_index"]), []).append(r)
        reps = [v[0] for v in points.values()]
        mean = np.array([_mean([x["rmse_measured_k"] for x in v if x["status"] != "error"]) for v in points.values()], dtype=float)
        runaway = np.array([any(x["status"] == "runaway" for x in v) for v in points.values()], dtype=bool)
        tripped = np.array([any(x["status"] == "interlock" for x in v) for v in points.values()], dtype=bool) & ~runaway
        failed = np.array([all(x["status"] == "error" for x in v) for v in points.values()], dtype=bool)
        xs, xt, xlog = _axis(spec, keys[0], [r[keys[0]] for r in reps])
        if len(keys) == 2:
            ys, yt, ylog = _axis(spec, keys[1], [r[keys[1]] for r in reps])
        else:
            ys, yt, ylog = mean, None, False
        if len(keys) == 2 and (xt is not None or yt is not None):
            # Points of the other swept keys share a category cell: spread them side by side.
            cells: dict[tuple[float, float], list[int]] = {}
            for i, cell in enumerate(zip(xs, ys)):
                cells.setdefault(cell, []).append(i)
            spread = xs if xt is not None else ys
            for members in cells.values():
                n = len(members)
                for rank, i in enumerate(members):
                    spread[i] += 0.5 * (rank - (n - 1) / 2) / n
        good = ~runaway & ~failed & ~tripped
        if len(keys) == 2:
            mappable = ax.scatter(xs[good], ys[good], c=mean[good], cmap="viridis", vmin=vmin, vmax=vmax, s=60, edgecolors="k", linewidths=0.3)
            ax.set_ylabel(keys[1])
        else:
            ax.scatter(xs[good], ys[good], color="tab:blue", s=30)
            ax.set_ylabel("RMSE measured [K]")
        yr = ys if len(keys) == 2 else np.where(np.isfinite(ys), ys, vmax)  # a runaway may have no RMSE
        if runaway.any():
            ax.scatter(xs[runaway], yr[runaway], marker="x", color="tab:red", s=60, label="runaway")
        if tripped.any():
            ax.scatter(xs[tripped], yr[tripped], marker="^", facecolors="none", edgecolors="tab:orange", s=60,
                       label="interlock")
        if failed.any():
            yf = ys[failed] if len(keys) == 2 else np.full(int(failed.sum()), vmin)
            ax.scatter(xs[failed], yf, marker="s", color="0.6", s=40, label="failed")
        ax.set_xlabel(keys[0])
        for setter, ticks, log, which in ((ax.set_xscale, xt, xlog, "x"), (ax.set_yscale, yt, ylog, "y")):
            if log:
                setter("log")
            if ticks is not None:
                getattr(ax, f"set_{which}ticks")(range(len(ticks)))
                getattr(ax, f"set_{which}ticklabels")(ticks, fontsize=7, rotation=20 if which == "x" else 0)
        if runaway.any() or failed.any() or tripped.any():
            ax.legend(fontsize=8, loc="best")
    if mappable is not None:
        fig.colorbar(mappable, ax=axes[0].tolist(), label="RMSE measured [K] (mean over replicates)")
    fig.suptitle(f"sweep {spec.name}: RMSE of the spot temperature")

    def write(tmp: str) -> None:
        fig.savefig(tmp, dpi=100, format="png")

    atomic_write(path, write)
    plt.close(fig)
    return Path(path)


def write_parquet(rows: list[dict[str, Any]], columns: list[str], path: Path) -> Path | None:
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return None
    data = {c: [format_value(r[c]) if isinstance(r[c], tuple) else r[c] for r in rows] for c in columns}
    table = pa.table(data)
    atomic_write(path, lambda tmp: pq.write_table(table, tmp))
    return path


