"""The twin's uncertain parameters: each with a range, a source, and its place in a TrialConfig.

Nobody knows the paper's adaptation gains, its surface losses, its camera's latency or its
specimens' exact properties.  Each of these is an :class:`Unknown`: a dotted path into
:class:`lasertwin.apps.trial.TrialConfig` (the paths of :func:`lasertwin.common.serial.with_overrides`), a
plausible range and where that range comes from (docs/parameters.md has the references).

Paths are today's (``bench.beam.power_w``, ``controller.adaptive.gains``); an old short one
(``beam.power_w``, ``adaptive.gains``; :data:`lasertwin.apps.trial.LEGACY_PATHS`) is accepted and
stored as today's, so that an unknown names one field one way.

Three kinds of range:

* absolute: the value itself, e.g. ``bench.beam.power_w`` in [0.70, 1.05] W;
* relative (``relative=True``): a factor on the base config's value, e.g. ``gain_scale`` multiplies
  all three adaptation gains of ``controller.adaptive.gains``;
* per tissue (``per_tissue=True``): the factors ``low``/``high`` multiply the low and high end of
  the tissue's own range in :data:`lasertwin.physics.tissue.TISSUE_RANGES` (1, 1: exactly that range).

``log=True`` means the range is sampled uniformly in log10 (a factor of 4 either way is as likely
as a factor of 1/4).  :meth:`Unknown.to_unit` / :meth:`Unknown.from_unit` map a value to the
coordinate that the samplers and priors are uniform in.

>>> from lasertwin.apps.trial import TrialConfig
>>> cfg = apply_unknowns(TrialConfig(), {"laser_power": 1.0, "gain_scale": 2.0})
>>> cfg.bench.beam.power_w, cfg.controller.adaptive.gains
(1.0, (0.004, 0.04, 0.004))
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Iterable, Mapping, Sequence

from lasertwin.common import validate as check
from lasertwin.common.serial import canonical_path, dataclass_of, type_hints, with_overrides
from lasertwin.exceptions import ParameterError
from lasertwin.physics.tissue import EXTRA_RANGES, TISSUE_NAMES, TISSUE_RANGES
from .trial import TrialConfig

__all__ = ["Unknown", "UNKNOWNS", "DEFAULT_UNKNOWNS", "get_unknowns", "apply_unknowns", "config_value", "prior_draws"]

#: Where a per-tissue unknown's property lives in a TrialConfig.
_SPECIMEN = "bench.specimen."


@dataclass(frozen=True)
class Unknown:
    """One uncertain parameter.

    Attributes:
        name: short label (a column of every table).
        path: dotted path into TrialConfig (``controller.adaptive.gains``,
            ``bench.boundary.top.h_w_per_m2_k``; an old short path is stored as today's).
        low, high: the range (absolute, a factor, or factors on the tissue's range; module docstring).
        unit: unit of the value ("1" for a factor).
        source: where the range comes from, in a few words (docs/parameters.md for the references).
        log: sample uniformly in log10 of the value.
        relative: the value is a factor on the base config's value (each element of a tuple).
        per_tissue: ``low``/``high`` are factors on the ends of the tissue's property range
            (:data:`lasertwin.physics.tissue.TISSUE_RANGES`, or ``EXTRA_RANGES`` for the properties
            a specimen draw leaves at their defaults).
        also: further paths set to the same value (one physical quantity in two places, e.g. the
            convective coefficient of the evaporation analogy and of the top face).
    """

    name: str
    path: str
    low: float
    high: float
    unit: str
    source: str
    log: bool = False
    relative: bool = False
    per_tissue: bool = False
    also: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.path, str) or not self.path:
            raise ParameterError(f"{self.name}.path", self.path, "a dotted path into TrialConfig")
        object.__setattr__(self, "path", canonical_path(TrialConfig, self.path))
        if isinstance(self.also, str) or not all(isinstance(p, str) and p for p in self.also):
            raise ParameterError(f"{self.name}.also", self.also, "a tuple of dotted paths into TrialConfig")
        object.__setattr__(self, "also", tuple(canonical_path(TrialConfig, p) for p in self.also))
        check.finite("low", self.low, self.unit)
        check.finite("high", self.high, self.unit)
        if not (self.low < self.high or (self.per_tissue and 0 < self.low <= self.high)):
            raise ParameterError(f"{self.name}.high", self.high, f"> low = {self.low:g}")
        if self.log and self.low <= 0:
            raise ParameterError(f"{self.name}.low", self.low, "> 0 for a log-uniform range")
        if self.per_tissue and not self.path.startswith(_SPECIMEN):
            raise ParameterError(f"{self.name}.path", self.path, f"a {_SPECIMEN}<property> path for a per-tissue range")
        if self.relative and self.per_tissue:
            raise ParameterError(f"{self.name}.relative", self.relative, "False for a per-tissue range")

    def bounds(self, tissue: str | None = None) -> tuple[float, float]:
        """(low, high) of the value, in its unit (a per-tissue range needs the tissue)."""
        if not self.per_tissue:
            return self.low, self.high
        if tissue is None:
            raise ParameterError("tissue", tissue, "one of " + ", ".join(TISSUE_NAMES) + f" (the range of {self.name} depends on it)")
        check.choice("tissue", tissue, TISSUE_NAMES)
        prop = self.path[len(_SPECIMEN):]
        rng = TISSUE_RANGES[tissue][prop] if prop in TISSUE_RANGES[tissue] else EXTRA_RANGES[tissue][prop]
        return self.low * rng.low, self.high * rng.high

    def to_unit(self, value: float, tissue: str | None = None) -> float:
        """The coordinate a uniform prior is uniform in: the value, or its log10."""
        lo, hi = self.bounds(tissue)
        if not lo <= value <= hi:
            raise ParameterError(self.name, value, f"[{lo:g}, {hi:g}] {self.unit}")
        return math.log10(value) if self.log else float(value)

    def from_unit(self, u: float, tissue: str | None = None) -> float:
        """Inverse of :meth:`to_unit`."""
        return 10.0 ** float(u) if self.log else float(u)

    def unit_bounds(self, tissue: str | None = None) -> tuple[float, float]:
        """Bounds of the sampling coordinate."""
        lo, hi = self.bounds(tissue)
        return (math.log10(lo), math.log10(hi)) if self.log else (lo, hi)

    def nominal(self, base: Any) -> float:
        """The value in ``base`` (a TrialConfig), as this unknown counts it (1 for a factor)."""
        return 1.0 if self.relative else float(config_value(base, self.path))


def config_value(config: Any, path: str) -> Any:
    """The value at dotted ``path`` of a (nested) dataclass (an old path of its
    ``__legacy_paths__`` too); an optional section left at None counts as its defaults (as
    :func:`lasertwin.common.serial.with_overrides` does)."""
    obj = config
    for part in canonical_path(type(config), path).split("."):
        if not dataclasses.is_dataclass(obj) or part not in {f.name for f in dataclasses.fields(obj)}:
            raise ParameterError("path", path, f"a dotted path into {type(config).__name__}", f"unknown field {part!r}")
        child = getattr(obj, part)
        if child is None:
            cls = dataclass_of(type_hints(type(obj))[part])
            child = cls() if cls is not None else None
        obj = child
    return obj


_GAIN_SRC = ("the paper gives neither its adaptation law nor its gains; ours were tuned in simulation "
             "(experiments/tune_controllers.py): x2 still stable, x4 destabilises a fast ramp; x1/20, where the "
             "nominal gelatin's RMSE is four times ours, is the slow end")
_TISSUE_SRC = "the tissue's range in lasertwin.physics.tissue (docs/parameters.md)"

_LIST = (
    Unknown("gain_scale", "controller.adaptive.gains", 0.05, 4.0, "1", _GAIN_SRC, log=True, relative=True),
    Unknown("surface_h", "bench.boundary.top.h_w_per_m2_k", 10.0, 500.0, "W/(m^2 K)",
            "free convection 5-25; the lab's FEM code uses effective 80-500 (evaporation)", log=True),
    Unknown("camera_latency", "bench.camera.latency_s", 0.005, 0.05, "s",
            "not documented for the lab's A655sc over GigE; assumed 0.5-5 frame periods at 100 Hz"),
    Unknown("camera_netd", "bench.camera.netd_k", 0.02, 0.08, "K",
            "datasheet class figure < 30 mK; assumed up to ~3x in a lab at the windowed rate"),
    Unknown("camera_emissivity", "bench.camera.emissivity_setting", 0.90, 0.99, "1",
            "the operator's setting, not reported; tissue settings are usually 0.95-0.98"),
    Unknown("specimen_emissivity", "bench.specimen.emissivity", 0.90, 0.98, "1",
            "water-rich tissue 0.92-0.98 (Steketee 1973); drier bone lower, unsourced"),
    Unknown("absorption", "bench.specimen.absorption_per_m", 0.4, 1.0, "1/m",
            _TISSUE_SRC + ", low end widened x0.4: the lab's FEM code uses 2-4e4 1/m for gelatin", per_tissue=True),
    Unknown("conductivity", "bench.specimen.conductivity_w_per_m_k", 1.0, 1.0, "W/(m K)", _TISSUE_SRC, per_tissue=True),
    Unknown("heat_capacity", "bench.specimen.heat_capacity_j_per_m3_k", 1.0, 1.0, "J/(m^3 K)", _TISSUE_SRC, per_tissue=True),
    Unknown("initial_temperature", "bench.specimen.initial_temperature_c", 19.0, 23.0, "degC",
            "assumed: an ex-vivo specimen at room temperature"),
    Unknown("arm_speed", "bench.robot.max_speed_m_per_s", 0.15, 0.6, "m/s",
            "the lab's own Panda controller applies 0.30 (Franka's limit is 1.7)"),
    Unknown("arm_accel", "bench.robot.max_accel_m_per_s2", 1.2, 4.8, "m/s^2",
            "the lab's own Panda controller applies 2.4 (Franka's limit is 13)"),
    Unknown("laser_power", "bench.beam.power_w", 0.70, 1.05, "W",
            "0.88 W in the same lab's later CO2 set-up; the paper does not state it (+-20 %)"),
    Unknown("power_drift", "bench.faults.power_drift_per_s", -1.0e-3, 1.0e-3, "1/s",
            "assumed: a CO2 laser's output drifts a few % over a minute (+-9 % over a 90 s trial)"),
    Unknown("beam_waist", "bench.beam.waist_m", 1.4e-4, 2.0e-4, "m",
            "168 um in the lab's later set-up; 170 um derived for a 530 um hollow waveguide"),
    Unknown("laser_noise", "bench.laser.power_noise_fraction", 0.0, 0.10, "1",
            "assumed, bounded by a source: a CO2 laser flags a fault outside +-20 % [SPIE17]; RMS of the fast process"),
    Unknown("laser_noise_time", "bench.laser.power_noise_time_s", 0.1, 10.0, "s",
            "assumed: the fast process's correlation time", log=True),
    Unknown("laser_wander", "bench.laser.power_wander_fraction", 0.0, 0.10, "1",
            "assumed, bounded by the same +-20 % [SPIE17]; RMS of the slow process (the tube's thermal drift)"),
    Unknown("laser_wander_time", "bench.laser.power_wander_time_s", 10.0, 120.0, "s",
            "assumed: the slow process's correlation time", log=True),
    Unknown("m_squared", "bench.beam.m_squared", 1.1, 2.0, "1",
            "a bent hollow waveguide couples into higher-order modes [HGW]; the range is our reading, not a measurement"),
    Unknown("detector_tau", "bench.camera.detector_time_constant_s", 0.008, 0.012, "s",
            "microbolometer time constants are 8-12 ms [IEN]"),
    Unknown("command_latency", "bench.robot.command_latency_s", 0.0, 0.05, "s",
            "20 ms reported waiting for the robot's state [PZ]; up to 50 ms assumed"),
    Unknown("command_jitter", "bench.robot.command_jitter_s", 0.0, 0.02, "s",
            "assumed: the phase of an independent receiving loop; a pose filter's lag of the same order [CIC]"),
    Unknown("convective_h", "bench.evaporation.convective_h_w_per_m2_k", 10.0, 25.0, "W/(m^2 K)",
            "free and mixed convection over a bench top [In]; with the evaporative sink on, the top face's plain coefficient",
            also=("bench.boundary.top.h_w_per_m2_k",)),
    Unknown("humidity", "bench.evaporation.relative_humidity", 0.3, 0.6, "1", "indoor relative humidity 30-60 % [A55]"),
    Unknown("air_h_rms", "bench.air.h_rms_w_per_m2_k", 0.5, 7.5, "W/(m^2 K)",
            "indoor air 0.05-0.4 m/s at 10-60 % turbulence [Fa]; h ~ U^1/2 [In], so sigma_h/h = Tu/2 on h = 10-25"),
    Unknown("air_time", "bench.air.time_scale_s", 0.3, 3.0, "s", "indoor turbulence's energy below ~1 Hz [Ha]", log=True),
    Unknown("wet_fraction", "bench.specimen.wet_fraction", 1.0, 1.0, "1",
            "the tissue's prior (lasertwin.physics.tissue.EXTRA_RANGES): agar stays wet; bone's cut face assumed", per_tissue=True),
    Unknown("conductivity_per_k", "bench.specimen.conductivity_per_k", 1.0, 1.0, "1/K",
            "the tissue's prior (EXTRA_RANGES): water +0.25 %/K, soft tissue +0.26 %/K [V]", per_tissue=True),
    Unknown("start_distance", "bench.robot.start_focus_distance_m", 0.10, 0.50, "m",
            "assumed: the paper does not say where the fibre waits before the laser opens; anywhere in the arm's reach"),
)

#: Every known unknown by name (read-only).
UNKNOWNS: Mapping[str, Unknown] = MappingProxyType({u.name: u for u in _LIST})
#: The unknowns a sensitivity study uses unless told otherwise: all but ``convective_h``, which
#: sets the top face's coefficient as ``surface_h`` does (the plain convection of a run with the
#: evaporative sink on, against the effective coefficient of one without).
DEFAULT_UNKNOWNS: tuple[str, ...] = tuple(n for n in UNKNOWNS if n != "convective_h")


def get_unknowns(names: Iterable[str] | None = None) -> tuple[Unknown, ...]:
    """The unknowns named (default :data:`DEFAULT_UNKNOWNS`), in the order given; ParameterError on
    a name not known, or on two that set the same field."""
    if names is None:
        names = DEFAULT_UNKNOWNS
    if isinstance(names, str):
        names = (names,)
    out = []
    for n in names:
        if n not in UNKNOWNS:
            raise ParameterError("unknown", n, "one of " + ", ".join(UNKNOWNS))
        out.append(UNKNOWNS[n])
    if len({u.name for u in out}) != len(out):
        raise ParameterError("unknowns", list(names), "distinct names")
    if not out:
        raise ParameterError("unknowns", list(names), "at least one name")
    owner: dict[str, str] = {}
    for u in out:
        for path in (u.path, *u.also):
            if path in owner:
                raise ParameterError("unknowns", list(names), "unknowns that set different fields",
                                     f"{owner[path]} and {u.name} both set {path}")
            owner[path] = u.name
    return tuple(out)


def apply_unknowns(base: Any, values: Mapping[str, float], unknowns: Mapping[str, Unknown] = UNKNOWNS) -> Any:
    """A copy of TrialConfig ``base`` with each named unknown set to its value.

    A relative unknown multiplies the base's value (every element of a tuple); the rest replace
    it.  Values are not clipped to the ranges (a posterior-predictive draw may sit on an edge);
    each dataclass still validates what it gets (ParameterError naming the path).
    """
    overrides: dict[str, Any] = {}
    for name, value in values.items():
        if name not in unknowns:
            raise ParameterError("unknown", name, "one of " + ", ".join(unknowns))
        u = unknowns[name]
        v = check.finite(name, value, u.unit)
        if u.relative:
            current = config_value(base, u.path)
            v = tuple(float(c) * v for c in current) if isinstance(current, tuple) else float(current) * v
        overrides[u.path] = v
        for path in u.also:
            overrides[path] = v
    return with_overrides(base, overrides)


def prior_draws(unknowns: Sequence[Any], n: int, rng: Any, tissue: str | None = None) -> list[dict[str, float]]:
    """``n`` draws of ``unknowns`` from their priors (uniform in each sampling coordinate; a
    per-tissue unknown's range is ``tissue``'s)."""
    out = []
    for _ in range(int(n)):
        values = {}
        for u in unknowns:
            lo, hi = u.unit_bounds(tissue if u.per_tissue else None)
            values[u.name] = u.from_unit(float(rng.uniform(lo, hi)))
        out.append(values)
    return out
