"""A rig as configuration: one TOML file describes one rig, and a study is built from it.

A rig file has sections; each maps onto the config tree of a study (:class:`StudyConfig`, its
:class:`lasertwin.apps.trial.TrialConfig` template), and a key of a section is a field's name
there, so any field those configs have (and any they gain) is set by its own name:

==============  ================================================  ===================================
section         its keys are the fields of                        and also
==============  ================================================  ===================================
``[laser]``     ``bench.beam`` (GaussianBeam), ``bench.laser``    ``delivery`` ("fibre": the waist at
                (LaserConfig)                                     the tip; "handpiece": a focusing
                                                                  handpiece, focal_distance_m > 0)
``[robot]``     ``bench.robot`` (RobotConfig), its ``layout``
                (lasertwin.physics.layout.Layout)
``[camera]``    ``bench.camera`` (CameraConfig)                   ``distance_m``, ``tilt_rad`` (the
                                                                  layout's camera), or
                                                                  ``footprint_px_per_cm``;
                                                                  ``frame_rate_hz`` (the window)
``[specimens]`` the drawn specimen (Tissue): set on every draw    ``tissues``, ``trials``, ``seed``;
                                                                  ``initial_temperature_c``: a value
                                                                  or a [low, high] range drawn per
                                                                  specimen
``[profile]``   ``task.profile`` (lasertwin.tasks.spot.Profile)
``[controller]`` ``controller`` (ControllerConfig)                ``law`` (or ``spec``: the study's
                                                                  controller), ``params`` (its
                                                                  parameters)
``[bench]``     ``bench`` (BenchConfig): what the sections above
                leave (safety, faults, grid, fidelity, ...)
==============  ================================================  ===================================

A key may be dotted (``adaptive.gains``) or a sub-table (``[controller.pi]``).  A key that is none
of these is refused with a :class:`ParameterError` naming ``section.key`` and the section's known
keys; a bad value is refused naming ``section.key``, its value and the allowed range.  The file is
read once (a regular UTF-8 file under :data:`lasertwin.common.files.MAX_INPUT_BYTES`), its
configs built and validated once, and its path and SHA-256 travel with the study
(``StudyConfig.rig``, recorded in the summary).

The paper's rig ships as :data:`PAPER_RIG` (``rigs/paper.toml`` in this package), the study's
default: it states today's defaults, so a study built from it is the default study.
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import tomllib
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from lasertwin.common.files import read_text_file
from lasertwin.common.serial import dataclass_of, from_dict, type_hints
from lasertwin.exceptions import ParameterError
from lasertwin.physics.tissue import Tissue
from ..trial import TrialConfig
from .plan import StudyConfig

__all__ = ["PAPER_NOMINAL_RIG", "PAPER_RIG", "SECTIONS", "Rig", "load_rig", "parse_rig", "camera_distance_for_footprint"]

#: The paper's rig, the default of ``lasertwin study``.
PAPER_RIG = Path(__file__).resolve().parent / "rigs" / "paper.toml"
#: The paper's rig with the twin's nominal, uncalibrated values: where the calibration on gelatin
#: starts (experiments/gelatin_to_all.py); :data:`PAPER_RIG` is it with the calibrated values.
PAPER_NOMINAL_RIG = PAPER_RIG.parent / "paper_nominal.toml"

#: Section -> the config paths (into TrialConfig) whose fields are its keys, in lookup order.
SECTIONS: dict[str, tuple[str, ...]] = {
    "laser": ("bench.beam", "bench.laser"),
    "robot": ("bench.robot", "bench.robot.layout"),
    "camera": ("bench.camera",),
    "specimens": (),
    "profile": ("task.profile",),
    "controller": ("controller",),
    "bench": ("bench",),
}
#: Section -> its keys that are not a field's name (module docstring).
_DERIVED: dict[str, tuple[str, ...]] = {
    "laser": ("delivery",),
    "camera": ("distance_m", "tilt_rad", "footprint_px_per_cm", "frame_rate_hz"),
    "specimens": ("tissues", "trials", "seed", "initial_temperature_c"),
    "controller": ("law", "spec", "params"),
}
_DELIVERIES = ("fibre", "handpiece")
_LAYOUT = "bench.robot.layout"


def camera_distance_for_footprint(px_per_cm: float, focal_length_m: float, pixel_pitch_m: float) -> float:
    """The camera distance [m] at which one centimetre of the specimen spans ``px_per_cm`` pixels
    across the image (the pinhole lens: a pixel covers pitch x distance / f; along the tilt it
    covers 1 / cos(tilt) more)."""
    if isinstance(px_per_cm, bool) or not isinstance(px_per_cm, (int, float)) or not 1.0 <= px_per_cm <= 1000.0:
        raise ParameterError("camera.footprint_px_per_cm", px_per_cm, "a number in [1, 1000] px/cm")
    return 0.01 * focal_length_m / (pixel_pitch_m * float(px_per_cm))


def _fields(cls: type) -> list[str]:
    return [f.name for f in dataclasses.fields(cls) if f.init]


def _class_at(path: str) -> type | None:
    """The dataclass at a dotted path into TrialConfig (None: no such dataclass)."""
    cls: Any = TrialConfig
    for part in path.split("."):
        if cls is None or part not in _fields(cls):
            return None
        cls = dataclass_of(type_hints(cls)[part])
    return cls


def _known(section: str) -> list[str]:
    names = set(_DERIVED.get(section, ()))
    for target in SECTIONS[section]:
        names.update(_fields(_class_at(target)))  # type: ignore[arg-type]
    if section == "specimens":
        names.update(_fields(Tissue))
    return sorted(names)


def _spread(path: str, value: Any) -> list[tuple[str, Any]]:
    """(path, plain value) pairs of a value given at ``path``: a table given for a field that
    holds a dataclass is spread into its fields (so it changes only what it names)."""
    if isinstance(value, dict) and _class_at(path) is not None:
        return [pair for k, v in value.items() for pair in _spread(f"{path}.{k}", v)]
    return [(path, value)]


def _resolve(section: str, key: str) -> str | None:
    """The path into TrialConfig of ``section``'s ``key``, or None."""
    head = key.split(".")[0]
    for target in SECTIONS[section]:
        if head in _fields(_class_at(target)):  # type: ignore[arg-type]
            return f"{target}.{key}"
    return None


def _nest(paths: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for path, value in paths.items():
        node = out
        *parents, leaf = path.split(".")
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = value
    return out


@dataclass(frozen=True)
class Rig:
    """One rig: its file (``path``, ``sha256``) and the study it describes (``study``)."""

    path: str
    sha256: str
    study: StudyConfig

    @property
    def template(self) -> TrialConfig:
        """Every trial's settings (the bench, the profile, the controller's gains)."""
        return self.study.template

    def study_config(self, tissues: Any = None, trials: int | None = None, seed: int | None = None,
                     controller: Any = None, controller_params: Any = None, fidelity: str | None = None) -> StudyConfig:
        """The rig's study, with each argument that is not None in place of the rig's value (the
        command line's options)."""
        study = self.study
        changes = {k: v for k, v in (("tissues", tissues), ("trials", trials), ("seed", seed)) if v is not None}
        if controller is not None:
            changes["controller"] = controller
            changes["controller_params"] = () if controller_params is None else controller_params
        elif controller_params is not None:
            changes["controller_params"] = controller_params
        if fidelity is not None:
            template = study.template
            changes["template"] = replace(template, bench=replace(template.bench, fidelity=fidelity))
        return replace(study, **changes) if changes else study


def parse_rig(data: dict[str, Any], path: str = "<rig>", sha256: str = "") -> Rig:
    """The rig of a parsed rig file (module docstring); ParameterError naming ``section.key``."""
    if not isinstance(data, dict):
        raise ParameterError("rig", type(data).__name__, "a table of sections")
    paths: dict[str, Any] = {}  # path into TrialConfig -> value
    names: dict[str, str] = {}  # path -> "section.key", to name an error
    study: dict[str, Any] = {}
    specimen_fields: list[tuple[str, Any]] = []
    camera: dict[str, Any] = {}
    for section, table in data.items():
        if section not in SECTIONS:
            raise ParameterError(section, table, f"a section: one of {', '.join(f'[{s}]' for s in SECTIONS)}")
        if not isinstance(table, dict):
            raise ParameterError(section, table, f"a [{section}] table")
        for key, value in table.items():
            name = f"{section}.{key}"
            if section == "laser" and key == "delivery":
                if value not in _DELIVERIES:
                    raise ParameterError(name, value, " or ".join(repr(d) for d in _DELIVERIES))
                study["delivery"] = value
            elif section == "camera" and key in _DERIVED["camera"]:
                camera[key] = value
            elif section == "specimens" and key in _DERIVED["specimens"]:
                study[key] = value
            elif section == "specimens" and key in _fields(Tissue):
                specimen_fields.append((key, value))
            elif section == "controller" and key in ("law", "spec"):
                study["controller"] = value
            elif section == "controller" and key == "params":
                if not isinstance(value, dict):
                    raise ParameterError(name, value, "a table of the controller's parameters")
                study["controller_params"] = tuple(value.items())
            elif section == "bench" and key.split(".")[0] in ("specimen", "seed"):
                raise ParameterError(name, value, "a key of [specimens] (each trial draws its specimen and its "
                                     "camera seed from the study's seed)")
            else:
                target = _resolve(section, key)
                if target is None:
                    raise ParameterError(name, value, f"a key of [{section}]: one of {', '.join(_known(section))}")
                prefix = target[: len(target) - len(key)]
                for full, leaf in _spread(target, value):
                    if full in paths:
                        raise ParameterError(f"{section}.{full[len(prefix):]}", leaf, "one value",
                                             f"{names[full]} sets it as well")
                    paths[full], names[full] = leaf, f"{section}.{full[len(prefix):]}"
    _camera_layout(camera, paths, names)
    try:
        template = from_dict(TrialConfig, _nest(paths), base=TrialConfig())
    except ParameterError as err:
        raise _renamed(err, names) from None
    _check_delivery(study.get("delivery"), template)
    return Rig(path, sha256, _study(study, specimen_fields, template, (path, sha256)))


def _camera_layout(camera: dict[str, Any], paths: dict[str, Any], names: dict[str, str]) -> None:
    """The [camera] keys that are not CameraConfig's: the layout's camera, the window's rate."""
    from lasertwin.physics.camera import WINDOW_MODES, CameraConfig

    if "distance_m" in camera and "footprint_px_per_cm" in camera:
        raise ParameterError("camera.footprint_px_per_cm", camera["footprint_px_per_cm"],
                             "camera.distance_m or camera.footprint_px_per_cm, not both")
    def put(path: str, value: Any, name: str) -> None:
        if path in paths:
            raise ParameterError(name, value, "one value", f"{names[path]} sets it as well")
        paths[path], names[path] = value, name

    for key, field in (("distance_m", "camera_distance_m"), ("tilt_rad", "camera_tilt_rad")):
        if key in camera:
            put(f"{_LAYOUT}.{field}", camera[key], f"camera.{key}")
    if "footprint_px_per_cm" in camera:
        lens = CameraConfig(**{k: paths[f"bench.camera.{k}"] for k in ("focal_length_m", "pixel_pitch_m")
                               if f"bench.camera.{k}" in paths})
        d = camera_distance_for_footprint(camera["footprint_px_per_cm"], lens.focal_length_m, lens.pixel_pitch_m)
        put(f"{_LAYOUT}.camera_distance_m", d, "camera.footprint_px_per_cm")
    if "frame_rate_hz" in camera:
        rate = camera["frame_rate_hz"]
        modes = [name for name, mode in WINDOW_MODES.items() if mode.frame_rate_hz == rate]
        rates = ", ".join(f"{m.frame_rate_hz:g} ({name})" for name, m in WINDOW_MODES.items())
        window = paths.get("bench.camera.window")
        if not modes or (window is not None and window not in modes):
            raise ParameterError("camera.frame_rate_hz", rate, f"a window mode's rate [Hz]: {rates}"
                                 + (f"; camera.window = {window!r} runs at its own" if window is not None else ""))
        if window is None:
            put("bench.camera.window", modes[0], "camera.frame_rate_hz")


def _check_delivery(delivery: str | None, template: TrialConfig) -> None:
    f = template.bench.beam.focal_distance_m
    if delivery == "fibre" and f != 0.0:
        raise ParameterError("laser.focal_distance_m", f, "0 for delivery = 'fibre' (the waist at the tip)")
    if delivery == "handpiece" and not f > 0.0:
        raise ParameterError("laser.focal_distance_m", f, "> 0 m for delivery = 'handpiece' (the waist at its focus)")


def _renamed(err: ParameterError, names: dict[str, str]) -> ParameterError:
    """``err`` naming the rig's ``section.key`` of the path it names (or of the longest path
    that contains it)."""
    for path in sorted(names, key=len, reverse=True):
        if err.name == path or err.name.startswith(path + ".") or err.name.startswith(path + "["):
            return ParameterError(names[path] + err.name[len(path):], err.value, err.allowed, err.detail)
    for path in sorted(names, key=len, reverse=True):  # a check across fields, named by its own path
        if path.endswith("." + err.name) or path.split(".", 1)[-1] == err.name:
            return ParameterError(names[path], err.value, err.allowed, err.detail)
    return err


def _study(study: dict[str, Any], specimen_fields: list[tuple[str, Any]], template: TrialConfig,
           rig: tuple[str, str]) -> StudyConfig:
    kwargs: dict[str, Any] = {"template": template, "rig": rig, "specimen_fields": tuple(specimen_fields)}
    for key in ("tissues", "trials", "seed", "controller", "controller_params"):
        if key in study:
            kwargs[key] = tuple(study[key]) if key == "tissues" and isinstance(study[key], list) else study[key]
    temp = study.get("initial_temperature_c")
    if isinstance(temp, list):
        kwargs["initial_temperature_range_c"] = tuple(temp)
    elif temp is not None:
        kwargs["specimen_fields"] += (("initial_temperature_c", temp),)
    try:
        return StudyConfig(**kwargs)
    except ParameterError as err:
        section = {"controller": "controller.law", "controller_params": "controller.params",
                   "initial_temperature_range_c": "specimens.initial_temperature_c",
                   "tissue": "specimens.tissues", "tissues": "specimens.tissues"}
        head = err.name.split("[")[0]
        name = section.get(head) or (f"specimens.{err.name}" if head in _fields(Tissue) or head in ("trials", "seed")
                                     else err.name)
        raise ParameterError(name, err.value, err.allowed, err.detail) from None


def load_rig(path: str | os.PathLike = PAPER_RIG) -> Rig:
    """The rig of a rig file (module docstring); ParameterError naming the file or ``section.key``."""
    text = read_text_file(path, "rig", what="a UTF-8 TOML rig file")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ParameterError("rig", os.fspath(path), "a valid TOML rig file", str(err)) from None
    resolved = Path(path).resolve()
    # recorded as the package's own name for a shipped rig, else the absolute path (either is
    # the same wherever the study is started from)
    name = (f"lasertwin/apps/study/rigs/{resolved.name}" if resolved.parent == PAPER_RIG.parent else str(resolved))
    return parse_rig(data, name, hashlib.sha256(text.encode("utf-8")).hexdigest())
