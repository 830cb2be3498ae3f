"""What a calibration is (:class:`CalibrationSpec`, from TOML) and the model ABC runs (:class:`TwinModel`)."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from lasertwin.exceptions import LaserTwinError, ParameterError
from .statistics import log_statistics, particle_seed, series_statistics

__all__ = ["PAPER_RMSE_K", "FIDELITIES", "TARGETS", "CalibrationSpec", "TwinModel", "draw_trials", "observed_statistics",
           "parse_calibration"]

#: The paper's per-tissue RMSE (mean, SD) over 5 trials, in [K] (Pacheco et al., Table/Fig. 3).
PAPER_RMSE_K: Mapping[str, tuple[float, float]] = {
    "gelatin": (2.46, 0.20), "liver": (1.95, 0.09), "bone": (1.84, 0.25), "muscle": (2.07, 0.29),
}

FIDELITIES = ("fast", "full")
TARGETS = ("summary", "logs")
_ROBOT: Any = None  # one PandaTwin per process (full level), as the study's workers keep one


@dataclass(frozen=True)
class CalibrationSpec:
    """A calibration of the twin (module docstring; TOML layout in :func:`parse_calibration`).

    Attributes:
        unknowns: names from :data:`lasertwin.apps.unknowns.UNKNOWNS` to calibrate; the rest stay at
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
    #: the rig's trial settings to start from (a rig's ``template``; None: the package defaults);
    #: each trial replaces its specimen, seed and fidelity, then ``base`` applies
    start: Any = None
    #: unknowns not calibrated but marginalised: each model run draws them from their priors (seeded
    #: from the particle), so the posterior of ``unknowns`` integrates over them.  Worth it when the
    #: target's few statistics identify only a few of many unknowns: importance weights over a
    #: population in every unknown's dimension degenerate (docs/calibration.md)
    marginal: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        from lasertwin.common import validate as check
        from lasertwin.physics.tissue import TISSUE_NAMES
        from lasertwin.apps.unknowns import get_unknowns

        if not isinstance(self.name, str) or not self.name or not all(c.isalnum() or c in "-_." for c in self.name):
            raise ParameterError("[calibrate] name", self.name, "a non-empty name of letters, digits, '-', '_', '.'")
        us = get_unknowns(self.unknowns)
        if set(self.marginal) & set(self.unknowns):
            raise ParameterError("[calibrate] marginal", sorted(set(self.marginal) & set(self.unknowns)),
                                 "unknowns not among [calibrate] unknowns")
        if self.marginal:
            get_unknowns(tuple(self.unknowns) + tuple(self.marginal))  # valid names, no two on one path
        if self.marginal and any(u.per_tissue for u in get_unknowns(self.marginal)) and len(self.tissues) > 1:
            raise ParameterError("[calibrate] marginal", self.marginal, "no per-tissue unknown when calibrating on several tissues")
        check.choice("[target] kind", self.target, TARGETS)
        check.choice("[calibrate] fidelity", self.fidelity, FIDELITIES)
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
        object.__setattr__(self, "seed", check.seed("[calibrate] seed", self.seed))
        if self.start is not None:
            from lasertwin.apps.trial import TrialConfig

            if not isinstance(self.start, TrialConfig):
                raise ParameterError("start", self.start, "None or a lasertwin.apps.trial.TrialConfig (a rig's template)")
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
        from lasertwin.common.serial import with_overrides
        from lasertwin.physics.tissue import get_tissue
        from lasertwin.apps.trial import TrialConfig
        from lasertwin.bench.config import BenchConfig

        if self.start is None:
            cfg = TrialConfig(bench=BenchConfig(specimen=specimen or get_tissue(tissue), seed=int(seed), fidelity=self.fidelity))
        else:
            from dataclasses import replace

            cfg = replace(self.start, bench=replace(self.start.bench, specimen=specimen or get_tissue(tissue), seed=int(seed),
                                                    fidelity=self.fidelity))
        try:
            return with_overrides(cfg, dict(self.base))
        except ParameterError as err:
            raise ParameterError(f"[base] {err.name}", err.value, err.allowed) from None

    def bounds(self) -> dict[str, tuple[float, float]]:
        """Prior bounds in the unknowns' sampling coordinates."""
        from lasertwin.apps.unknowns import get_unknowns

        return {u.name: u.unit_bounds(self.tissues[0]) for u in get_unknowns(self.unknowns)}

    @property
    def fingerprint(self) -> str:
        """Hash of what decides the ABC run (not the name, the workers, the predictive study, nor the
        number of generations: a run continues to more of them, or stops at fewer)."""
        import hashlib

        from lasertwin.common.serial import to_dict

        d = to_dict(self)
        for k in ("name", "workers", "predict_tissues", "predict_draws", "generations"):
            d.pop(k)
        if not d.get("marginal"):  # a spec without marginal unknowns keeps the fingerprint it had before they existed
            d.pop("marginal", None)
        d["logs"] = [_file_digest(p) for p in self.logs]
        return hashlib.sha256(json.dumps(d, sort_keys=True, default=str).encode()).hexdigest()[:16]


def _file_digest(path: str) -> str:
    import hashlib

    digest = hashlib.sha256()
    try:
        with open(path, "rb") as fh:  # in blocks: a log is never held whole for its hash
            for block in iter(lambda: fh.read(1 << 20), b""):
                digest.update(block)
    except OSError:
        return f"missing:{path}"
    return digest.hexdigest()[:16]


def draw_trials(spec: CalibrationSpec, tissue: str, values: Mapping[str, float], seq: np.random.SeedSequence,
                 n: int) -> list[Any]:
    """``n`` trial configs of ``tissue``: a specimen drawn from its ranges and a camera seed each,
    the unknowns set to ``values`` (natural units)."""
    from lasertwin.physics.tissue import sample_specimen
    from lasertwin.apps.unknowns import apply_unknowns

    out = []
    for child in seq.spawn(n):
        spec_seq, cam_seq = child.spawn(2)
        specimen = sample_specimen(tissue, np.random.default_rng(spec_seq))
        cfg = spec.template(tissue, specimen, int(cam_seq.generate_state(1)[0]))
        out.append(apply_unknowns(cfg, values))
    return out


def _run_trial(cfg: Any) -> Any:
    global _ROBOT
    from lasertwin.apps.trial import run_trial

    if cfg.bench.fidelity != "full":
        return run_trial(cfg)
    from lasertwin.physics.robot import PandaTwin

    if _ROBOT is None or _ROBOT.config != cfg.bench.robot:
        _ROBOT = PandaTwin(cfg.bench.robot)
    return run_trial(cfg, robot=_ROBOT)


class TwinModel:
    """The ABC model: prior coordinates of the unknowns -> the target's summary statistics."""

    def __init__(self, spec: CalibrationSpec, duration_s: float | None = None, with_r: bool = False) -> None:
        from lasertwin.apps.unknowns import get_unknowns

        self.spec, self.duration_s, self.with_r = spec, duration_s, with_r
        self.unknowns = get_unknowns(spec.unknowns)
        self.marginal = get_unknowns(spec.marginal) if spec.marginal else ()

    def values(self, params: Mapping[str, float]) -> dict[str, float]:
        return {u.name: u.from_unit(float(params[u.name])) for u in self.unknowns}

    def __call__(self, params: Mapping[str, float]) -> dict[str, float]:
        spec = self.spec
        values = self.values(params)
        seq = particle_seed(spec.seed, {k: float(params[k]) for k in spec.unknowns})
        if spec.marginal:  # a stream of its own: the specimens' and cameras' seeds stay those of seq
            from lasertwin.apps.unknowns import prior_draws

            rng = np.random.default_rng(np.random.SeedSequence(seq.entropy, spawn_key=tuple(seq.spawn_key) + (2 ** 31,)))
            values.update(prior_draws(self.marginal, 1, rng, spec.tissues[0])[0])
        if spec.target == "summary":
            out: dict[str, float] = {}
            for tissue, tseq in zip(spec.tissues, seq.spawn(len(spec.tissues))):
                rmse = []
                for cfg in draw_trials(spec, tissue, values, tseq, spec.trials):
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
        for cfg in draw_trials(spec, spec.tissues[0], values, seq, len(spec.logs)):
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
    profile = spec.template(spec.tissues[0], None, 0).task.profile
    if profile.duration_s + 1e-9 < duration:
        raise ParameterError("[base] profile", f"{profile.duration_s:g} s", f">= the logs' {duration:g} s",
                             "set profile.ramp_s / profile.hold_s in [base] to the lab's profile")
    return stats, duration, with_r


def parse_calibration(data: dict[str, Any], default_name: str = "calibration", root: Path | None = None) -> CalibrationSpec:
    """A :class:`CalibrationSpec` from parsed TOML::

        [calibrate]   name, unknowns, marginal, population, generations, min_epsilon, seed, fidelity, workers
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
    allowed = {"calibrate": {"name", "unknowns", "marginal", "population", "generations", "min_epsilon", "seed", "fidelity", "workers"},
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
