"""Global sensitivity of the study's metrics to the unknowns: Sobol indices with bootstrap CIs.

For each tissue and each output (the measured RMSE, the overshoot and the hold error of one trial),
the first-order index S1 of an unknown is the share of the output's variance that the unknown
explains alone, and the total index ST the share it has a hand in (alone or with others).  The
estimators are Saltelli's (2010) on a scrambled Sobol sequence, via SALib: ``N (D + 2)`` trials per
tissue for D unknowns, without the second-order indices.  Confidence intervals come from SALib's
bootstrap over the N base rows.

A study is a TOML file::

    [sensitivity]
    name = "gap"              # results/sensitivity/<name>
    tissues = ["gelatin", "liver", "bone", "muscle"]
    unknowns = ["gain_scale", "surface_h", "laser_power"]   # default: all of lasertwin.apps.unknowns
    samples = 32              # N, a power of 2
    seed = 0
    fidelity = "fast"         # "fast" (default) or "full"
    bootstrap = 200           # resamples for the CIs
    confidence = 0.95
    spot_check = 2            # the top-k unknowns (by ST of the RMSE) rerun on the full level
    [base]                    # fixed TrialConfig overrides (lasertwin.common.serial.with_overrides paths)
    "profile.hold_s" = 70.0

Every trial is the tissue's nominal specimen with the unknowns set (the specimen's properties are
unknowns themselves), and the same camera seed for every point of a tissue (common random numbers:
differences between points are the unknowns' doing).  Trials run on the sweep's backends (serial,
process pool, Ray) and are appended to ``points.csv`` as they finish: an interrupted study
resumes where it stopped.  Outputs (atomic): ``sobol.csv``/``sobol.json`` (the indices),
``sobol.png`` (bars with CIs), ``spot_check.csv`` (fast against full on the top unknowns).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import sys
import time
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from lasertwin.common import validate as check
from lasertwin.common.files import atomic_write, write_json
from lasertwin.common.serial import to_dict, with_overrides
from lasertwin.exceptions import LaserTwinError, ParameterError
from lasertwin.physics.tissue import TISSUE_NAMES, get_tissue
from .unknowns import DEFAULT_UNKNOWNS, Unknown, apply_unknowns, get_unknowns

__all__ = [
    "OUTPUTS", "SobolResult", "SensitivitySpec", "SensitivityOutcome", "sobol_sample", "sobol_analyse",
    "sobol_of_function", "load_sensitivity", "parse_sensitivity", "plan_points", "run_sensitivity",
    "plot_indices", "add_sensitivity_arguments", "run_sensitivity_from_args",
]

#: Outputs analysed: a trial's measured RMSE [K], overshoot [K] and true hold RMSE [K].
OUTPUTS = ("rmse_measured_k", "overshoot_k", "hold_rmse_true_k")
_FIDELITIES = ("fast", "full")


# ------------------------------------------------------------------------------ the machinery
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


def _check_n(n: int) -> int:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 2 or n & (n - 1):
        raise ParameterError("samples", n, "a power of 2, >= 2 (Sobol sequences balance on powers of 2)")
    return int(n)


def sobol_sample(names: Sequence[str], bounds: Sequence[tuple[float, float]], n: int, seed: int) -> np.ndarray:
    """Saltelli's design, (n (D + 2), D) points uniform in the box ``bounds`` (scrambled, seeded)."""
    from SALib.sample import sobol

    return sobol.sample(_problem(names, bounds), _check_n(n), calc_second_order=False, scramble=True,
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


# --------------------------------------------------------------------------------- the study
@dataclass(frozen=True)
class SensitivitySpec:
    """A sensitivity study (module docstring for the fields); validated on construction."""

    name: str = "sensitivity"
    tissues: tuple[str, ...] = TISSUE_NAMES
    unknowns: tuple[str, ...] = DEFAULT_UNKNOWNS
    samples: int = 32
    seed: int = 0
    fidelity: str = "fast"
    outputs: tuple[str, ...] = OUTPUTS
    bootstrap: int = 200
    confidence: float = 0.95
    spot_check: int = 2
    base: tuple[tuple[str, Any], ...] = field(default=())

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name or not all(c.isalnum() or c in "-_." for c in self.name):
            raise ParameterError("[sensitivity] name", self.name, "a non-empty name of letters, digits, '-', '_', '.'")
        for t in self.tissues:
            check.choice("[sensitivity] tissues", t, TISSUE_NAMES)
        if not self.tissues or len(set(self.tissues)) != len(self.tissues):
            raise ParameterError("[sensitivity] tissues", self.tissues, "one or more distinct tissue names")
        get_unknowns(self.unknowns)
        _check_n(self.samples)
        for o in self.outputs:
            check.choice("[sensitivity] outputs", o, OUTPUTS)
        check.choice("[sensitivity] fidelity", self.fidelity, _FIDELITIES)
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ParameterError("[sensitivity] seed", self.seed, "an integer >= 0")
        if isinstance(self.spot_check, bool) or not isinstance(self.spot_check, int) or not 0 <= self.spot_check <= len(self.unknowns):
            raise ParameterError("[sensitivity] spot_check", self.spot_check, f"an integer in [0, {len(self.unknowns)}]")
        self.template("gelatin" if "gelatin" in self.tissues else self.tissues[0])  # [base] keys checked now

    def template(self, tissue: str, fidelity: str | None = None) -> Any:
        """The TrialConfig of ``tissue`` before the unknowns are set: nominal specimen, the
        tissue's camera seed, [base] applied."""
        from lasertwin.bench.config import BenchConfig
        from .trial import TrialConfig

        seed = int(np.random.SeedSequence(self.seed, spawn_key=(TISSUE_NAMES.index(tissue),)).generate_state(1)[0])
        cfg = TrialConfig(bench=BenchConfig(specimen=get_tissue(tissue), seed=seed, fidelity=fidelity or self.fidelity))
        try:
            return with_overrides(cfg, dict(self.base))
        except ParameterError as err:
            raise ParameterError(f"[base] {err.name}", err.value, err.allowed) from None

    def to_dict(self) -> dict[str, Any]:
        d = to_dict(self)
        d["base"] = {k: to_dict(v) for k, v in self.base}
        return d

    @property
    def fingerprint(self) -> str:
        """Hash of everything that decides each tissue's trials (not the name, the analysis settings
        or the list of tissues: each tissue's design depends on its own name only, so tissues can be
        added to a finished study's folder and only theirs run)."""
        d = self.to_dict()
        for k in ("name", "bootstrap", "confidence", "outputs", "spot_check", "tissues"):
            d.pop(k)
        return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]


def parse_sensitivity(data: dict[str, Any], default_name: str = "sensitivity") -> SensitivitySpec:
    """A :class:`SensitivitySpec` from parsed TOML; ParameterError naming the bad key."""
    unknown = set(data) - {"sensitivity", "base"}
    if unknown:
        raise ParameterError(f"[{sorted(unknown)[0]}]", sorted(unknown)[0], "sections [sensitivity], [base]", "unknown section")
    head = dict(data.get("sensitivity", {}))
    allowed = {"name", "tissues", "unknowns", "samples", "seed", "fidelity", "outputs", "bootstrap", "confidence", "spot_check"}
    for k in head:
        if k not in allowed:
            raise ParameterError(f"[sensitivity] {k}", head[k], "keys " + ", ".join(sorted(allowed)), "unknown key")
    for k in ("tissues", "unknowns", "outputs"):
        if k in head:
            if isinstance(head[k], str):
                head[k] = [head[k]]
            if not isinstance(head[k], list):
                raise ParameterError(f"[sensitivity] {k}", head[k], "a list of names")
            head[k] = tuple(head[k])
    head.setdefault("name", default_name)
    base = data.get("base", {})
    if not isinstance(base, dict):
        raise ParameterError("[base]", base, "a table of dotted TrialConfig keys")
    return SensitivitySpec(**head, base=tuple(_flatten(base)))


def _flatten(table: dict[str, Any], prefix: str = "") -> list[tuple[str, Any]]:
    out = []
    for k, v in table.items():
        if isinstance(v, dict):
            out += _flatten(v, f"{prefix}{k}.")
        else:
            out.append((prefix + k, tuple(v) if isinstance(v, list) else v))
    return out


def load_sensitivity(path: str | os.PathLike) -> SensitivitySpec:
    """Read and validate a sensitivity TOML file (its name defaults to the file's stem)."""
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ParameterError("config", str(p), "an existing TOML file") from None
    except tomllib.TOMLDecodeError as err:
        raise ParameterError("config", str(p), "a valid TOML file", str(err)) from None
    return parse_sensitivity(data, default_name=p.stem)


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
    from .sweep import SweepTrial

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

    from .sweep.backends import RUNNERS, choose_backend
    from .sweep.table import Table, make_row

    table = Table(out / name, columns)
    done = table.open()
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
    from .sweep.table import METRIC_COLUMNS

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
        old = json.loads(manifest.read_text())
        if old.get("fingerprint") != spec.fingerprint:
            raise LaserTwinError(f"{out} holds another sensitivity study (fingerprint {old.get('fingerprint')}, "
                                 f"this one {spec.fingerprint}): use another output folder")
    write_json(manifest, {"fingerprint": spec.fingerprint, "spec": spec.to_dict()})


def run_sensitivity(spec: SensitivitySpec, out_dir: str | os.PathLike, backend: str = "auto", workers: int | None = None,
                    address: str | None = None, progress: bool = True) -> SensitivityOutcome:
    """Run (or resume) the study into ``out_dir`` and write the tables and the plot."""
    t0 = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    trials = plan_points(spec)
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
    from .sweep import SweepTrial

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
    parser.add_argument("--fidelity", choices=_FIDELITIES, default=None, help="override the file's level")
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
