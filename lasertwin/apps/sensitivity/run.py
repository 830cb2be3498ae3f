"""Running a sensitivity study: the trials of each tissue's design (:func:`plan_points`) on the
sweep's backends, resumable; the indices, the spot check of the top unknowns on the full level,
the tables and the plot (:func:`run_sensitivity`); and the ``lasertwin sensitivity`` command."""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Callable

import numpy as np

from lasertwin.common.files import atomic_write, check_output_dir, write_json
from lasertwin.exceptions import LaserTwinError, OutputError
from lasertwin.physics.tissue import TISSUE_NAMES
from lasertwin.apps.unknowns import Unknown, apply_unknowns, get_unknowns
from .sobol import sobol_analyse, sobol_sample
from .spec import FIDELITIES, SensitivitySpec, load_sensitivity

__all__ = ["SensitivityOutcome", "plan_points", "run_sensitivity", "plot_indices", "add_sensitivity_arguments",
           "run_sensitivity_from_args"]


def _unit_design(spec: SensitivitySpec, tissue: str) -> tuple[tuple[Unknown, ...], list[tuple[float, float]], np.ndarray]:
    us = get_unknowns(spec.unknowns)
    bounds = [u.unit_bounds(tissue) for u in us]
    # A per-tissue range can be a single value for some tissue; keep SALib's box non-empty.
    bounds = [(lo, hi if hi > lo else lo + 1e-12 * max(1.0, abs(lo))) for lo, hi in bounds]
    seed = int(np.random.SeedSequence(spec.seed, spawn_key=(100, TISSUE_NAMES.index(tissue))).generate_state(1)[0])
    return us, bounds, sobol_sample([u.name for u in us], bounds, spec.samples, seed)


def plan_points(spec: SensitivitySpec) -> list[Any]:
    """Every trial of the study as a :class:`lasertwin.apps.sweep.SweepTrial` (grid_index = row of the
    design, draw_index 0), each config built (so validated) before anything runs."""
    from lasertwin.apps.sweep import SweepTrial

    trials = []
    for tissue in spec.tissues:
        us, _, x = _unit_design(spec, tissue)
        base = spec.template(tissue)
        for i, row in enumerate(x):
            values = {u.name: u.from_unit(v) for u, v in zip(us, row)}
            trials.append(SweepTrial(len(trials), tissue, i, 0, 0, tuple(values.items()), apply_unknowns(base, values)))
    return trials


def _run(trials: list[Any], out: Path, name: str, columns: list[str], backend: str, workers: int | None,
         address: str | None, progress: bool) -> dict[str, dict[str, Any]]:
    """Run the trials not yet in ``out/name`` on the sweep's backends; every row by trial id."""
    from tqdm import tqdm

    from lasertwin.apps.sweep.backends import RUNNERS, choose_backend
    from lasertwin.apps.sweep.table import Table, make_row, read_table

    table = Table(out / name, columns, trial_id_of=lambda i: trials[i].trial_id, n_trials=len(trials))
    finished = table.open()  # every row checked against this plan; {index: status}
    done: dict[str, dict[str, Any]] = {}
    if finished:  # resume: the rows already written, by trial id (the last row of a trial wins)
        done = {row["trial"]: row for row in read_table(out / name) if row["index"] in finished}
    todo = [t for t in trials if t.trial_id not in done]
    chosen = choose_backend(backend, address)
    bar = tqdm(total=len(trials), initial=len(trials) - len(todo), desc=name, unit="trial", disable=not progress,
               file=sys.stderr, dynamic_ncols=True)
    outcomes = RUNNERS[chosen](todo, int(workers or os.cpu_count() or 1), address) if todo else iter(())
    try:
        for trial, outcome in outcomes:
            row = make_row(trial, outcome, columns)
            table.append(row)
            done[trial.trial_id] = row
            bar.update(1)
    finally:
        close = getattr(outcomes, "close", None)
        if close is not None:
            close()
        bar.close()
    return done


def _columns(spec: SensitivitySpec) -> list[str]:
    from lasertwin.apps.sweep.table import METRIC_COLUMNS

    return (["trial", "index", "tissue", "grid_index", "draw_index", "seed"] + list(spec.unknowns)
            + list(METRIC_COLUMNS) + ["wall_time_s", "status", "error"])


@dataclass(frozen=True)
class SensitivityOutcome:
    """What :func:`run_sensitivity` did and wrote."""

    indices: list[dict[str, Any]]
    spot_check: list[dict[str, Any]]
    trials_run: int
    trials_total: int
    errors: int
    fidelity_used: str
    wall_time_s: float
    out_dir: Path


def _prepare(spec: SensitivitySpec, out: Path) -> None:
    manifest = out / "sensitivity.json"
    if manifest.exists():
        try:
            old = json.loads(manifest.read_text(encoding="utf-8"))
            if not isinstance(old, dict):
                raise ValueError("not a table")
        except (OSError, ValueError, UnicodeDecodeError) as err:
            raise OutputError(f"{manifest} is unreadable ({type(err).__name__}): the folder is corrupted; "
                              "remove it or use another output folder") from None
        if old.get("fingerprint") != spec.fingerprint:
            raise LaserTwinError(f"{out} holds another sensitivity study (fingerprint {old.get('fingerprint')}, "
                                 f"this one {spec.fingerprint}): use another output folder")
    write_json(manifest, {"fingerprint": spec.fingerprint, "spec": spec.to_dict()})


def run_sensitivity(spec: SensitivitySpec, out_dir: str | os.PathLike, backend: str = "auto", workers: int | None = None,
                    address: str | None = None, progress: bool = True) -> SensitivityOutcome:
    """Run (or resume) the study into ``out_dir`` and write the tables and the plot."""
    from lasertwin.apps.sweep.lock import folder_lock

    t0 = time.perf_counter()
    out = check_output_dir(out_dir, "out")
    trials = plan_points(spec)
    out.mkdir(parents=True, exist_ok=True)
    with folder_lock(out, "sensitivity study"):
        return _run_locked(spec, trials, out, backend, workers, address, progress, t0)


def _run_locked(spec: SensitivitySpec, trials: list[Any], out: Path, backend: str, workers: int | None,
                address: str | None, progress: bool, t0: float) -> SensitivityOutcome:
    _prepare(spec, out)
    columns = _columns(spec)
    before = _count_rows(out / "points.csv")
    rows = _run(trials, out, "points.csv", columns, backend, workers, address, progress)
    indices, errors = [], 0
    for tissue in spec.tissues:
        us, bounds, _ = _unit_design(spec, tissue)
        rs = [rows[t.trial_id] for t in trials if t.tissue == tissue]
        errors += sum(r["status"] == "error" for r in rs)
        for o in spec.outputs:
            y = np.array([r[o] if isinstance(r[o], (int, float)) else math.nan for r in rs], dtype=float)
            bad = ~np.isfinite(y)
            if bad.all():
                continue
            y[bad] = np.nanmedian(y)  # a failed trial (counted below) must not poison the estimator
            res = sobol_analyse([u.name for u in us], bounds, y, spec.bootstrap, spec.confidence, spec.seed)
            for j, u in enumerate(us):
                indices.append({"tissue": tissue, "output": o, "unknown": u.name, "S1": float(res.s1[j]),
                                "S1_conf": float(res.s1_conf[j]), "ST": float(res.st[j]), "ST_conf": float(res.st_conf[j]),
                                "output_mean": float(np.mean(y)), "output_sd": float(np.sqrt(res.variance)),
                                "failed_trials": int(bad.sum())})
    spot = _spot_check(spec, indices, out, backend, workers, address, progress) if spec.spot_check else []
    _write_tables(out, indices, spot)
    if indices:
        plot_indices(indices, out / "sobol.png", title=f"{spec.name}: Sobol indices ({spec.fidelity} level, "
                     f"N = {spec.samples}, {len(trials)} trials, {int(100 * spec.confidence)} % CI)")
    ran = _count_rows(out / "points.csv") - before
    return SensitivityOutcome(indices, spot, ran, len(trials), errors, spec.fidelity, time.perf_counter() - t0, out)


def _count_rows(path: Path) -> int:
    return max(0, len(path.read_text().splitlines()) - 1) if path.exists() else 0


def _spot_check(spec: SensitivitySpec, indices: list[dict[str, Any]], out: Path, backend: str, workers: int | None,
                address: str | None, progress: bool) -> list[dict[str, Any]]:
    """For each tissue's top-k unknowns (ST of the first output), the one-at-a-time effect
    f(high) - f(low) (others nominal) on the study's level and on the full level."""
    from lasertwin.apps.sweep import SweepTrial

    levels = (spec.fidelity, "full") if spec.fidelity != "full" else ("full",)
    trials, plan = [], []
    for tissue in spec.tissues:
        top = sorted((r for r in indices if r["tissue"] == tissue and r["output"] == spec.outputs[0]),
                     key=lambda r: -r["ST"])[: spec.spot_check]
        for rank, r in enumerate(top):
            u = get_unknowns([r["unknown"]])[0]
            lo, hi = u.bounds(tissue)
            for li, level in enumerate(levels):
                base = spec.template(tissue, level)
                for side, value in enumerate((lo, hi)):
                    cfg = apply_unknowns(base, {u.name: value})
                    trials.append(SweepTrial(len(trials), tissue, rank, li, side, ((u.name, value),), cfg))
            plan.append((tissue, rank, u.name, lo, hi))
    if not trials:
        return []
    columns = ["trial", "index", "tissue", "grid_index", "draw_index", "replicate", "seed"] + list(spec.unknowns) + list(
        spec.outputs) + ["wall_time_s", "status", "error"]
    rows = _run(trials, out, "spot_points.csv", columns, backend, workers, address, progress)
    result = []
    for tissue, rank, name, lo, hi in plan:
        entry: dict[str, Any] = {"tissue": tissue, "unknown": name, "low": lo, "high": hi}
        for o in spec.outputs:
            for li, level in enumerate(levels):
                f = [rows[f"{tissue}/g{rank}/d{li}/k{side}"][o] for side in (0, 1)]
                entry[f"{o}_effect_{level}"] = float(f[1] - f[0]) if all(isinstance(v, float) for v in f) else math.nan
        result.append(entry)
    return result


def _write_tables(out: Path, indices: list[dict[str, Any]], spot: list[dict[str, Any]]) -> None:
    import csv

    def writer(rows: list[dict[str, Any]]) -> Callable[[str], None]:
        def write(tmp: str) -> None:
            with open(tmp, "w", newline="", encoding="utf-8") as fh:
                if rows:
                    w = csv.DictWriter(fh, fieldnames=list(rows[0]), lineterminator="\n")
                    w.writeheader()
                    w.writerows({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()} for r in rows)
        return write

    atomic_write(out / "sobol.csv", writer(indices))
    write_json(out / "sobol.json", {"indices": indices, "spot_check": spot})
    if spot:
        atomic_write(out / "spot_check.csv", writer(spot))


def plot_indices(indices: list[dict[str, Any]], path: str | os.PathLike, title: str = "") -> Path:
    """Bars of S1 and ST (with CIs), one panel per (output, tissue)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tissues = list(dict.fromkeys(r["tissue"] for r in indices))
    outputs = list(dict.fromkeys(r["output"] for r in indices))
    names = list(dict.fromkeys(r["unknown"] for r in indices))
    fig, axes = plt.subplots(len(outputs), len(tissues), figsize=(3.2 * len(tissues) + 1.6, 0.28 * len(names) * len(outputs) + 1.5),
                             squeeze=False, sharey=True, layout="constrained")
    ypos = np.arange(len(names))
    for i, o in enumerate(outputs):
        for j, t in enumerate(tissues):
            ax = axes[i][j]
            rs = {r["unknown"]: r for r in indices if r["tissue"] == t and r["output"] == o}
            get = lambda k: np.array([rs[n][k] if n in rs else np.nan for n in names])  # noqa: E731
            ax.barh(ypos - 0.2, get("ST"), 0.4, xerr=get("ST_conf"), color="tab:orange", label="total ST", capsize=2)
            ax.barh(ypos + 0.2, get("S1"), 0.4, xerr=get("S1_conf"), color="tab:blue", label="first-order S1", capsize=2)
            ax.set_xlim(-0.05, 1.05)
            ax.axvline(0.0, color="k", lw=0.5)
            ax.grid(axis="x", alpha=0.3)
            ax.set_title(f"{t}: {o}", fontsize=9)
            ax.set_yticks(ypos, names, fontsize=8)
            ax.invert_yaxis() if (i, j) == (0, 0) else None
    axes[0][-1].legend(fontsize=7, loc="lower right")
    if title:
        fig.suptitle(title, fontsize=10)

    def write(tmp: str) -> None:
        fig.savefig(tmp, format="png", dpi=110)

    atomic_write(path, write)
    plt.close(fig)
    return Path(path)


# ------------------------------------------------------------------------------------------ CLI
def add_sensitivity_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``lasertwin sensitivity``."""
    parser.add_argument("config", help="sensitivity TOML file (see lasertwin.apps.sensitivity)")
    parser.add_argument("--out", default=None, help="output folder (default results/sensitivity/<name>)")
    parser.add_argument("--backend", choices=("auto", "ray", "process", "serial"), default="auto")
    parser.add_argument("--address", default=None, help="an existing Ray cluster (as lasertwin sweep)")
    parser.add_argument("--workers", type=int, default=None, help="parallel trials (default: all cores)")
    parser.add_argument("--fidelity", choices=FIDELITIES, default=None, help="override the file's level")
    parser.add_argument("--dry-run", action="store_true", help="validate and plan only; print the size")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def run_sensitivity_from_args(args: argparse.Namespace) -> int:
    """``lasertwin sensitivity``: 0 when done; bad input raises ParameterError first."""
    spec = load_sensitivity(args.config)
    if args.fidelity:
        spec = replace(spec, fidelity=args.fidelity)
    out = Path(args.out) if args.out else Path("results") / "sensitivity" / spec.name
    n = len(spec.tissues) * spec.samples * (len(spec.unknowns) + 2)
    if args.dry_run:
        plan_points(spec)
        print(f"sensitivity {spec.name}: {len(spec.tissues)} tissues x {spec.samples} x ({len(spec.unknowns)} + 2) = {n} "
              f"trials on the {spec.fidelity} level (+ spot check {spec.spot_check} x 4 per tissue); config OK")
        return 0
    res = run_sensitivity(spec, out, backend=args.backend, workers=args.workers, address=args.address,
                          progress=not args.no_progress)
    for tissue in spec.tissues:
        top = sorted((r for r in res.indices if r["tissue"] == tissue and r["output"] == spec.outputs[0]), key=lambda r: -r["ST"])
        print(f"{tissue}: {spec.outputs[0]} mean {top[0]['output_mean']:.2f} sd {top[0]['output_sd']:.2f}; top ST "
              + ", ".join(f"{r['unknown']} {r['ST']:.2f}+-{r['ST_conf']:.2f}" for r in top[:4]) if top else f"{tissue}: no result")
    print(f"ran {res.trials_run} of {res.trials_total} trials ({res.errors} failed) in {res.wall_time_s:.1f} s; "
          f"wrote {out}/sobol.csv, sobol.json, sobol.png" + (", spot_check.csv" if res.spot_check else ""))
    return 0
