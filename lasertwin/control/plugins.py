"""Controllers as plug-ins: a spec string names the controller, parameters configure it, and a
description (spec, parameters, SHA-256 of the source file) lets a rerun reproduce it.

Spec strings (the ``--controller`` of the command line, ``ControllerConfig.spec`` in Python):

* ``adaptive``, ``pi``, ``fixed``: the built-ins of :mod:`lasertwin.control.builtin`; parameters override
  fields of their config (``AdaptiveConfig``, ``PIConfig``; ``fixed`` takes
  ``intensity_w_per_m2``);
* ``path/to/file.py:ClassName``: a class in a Python file (relative paths from the working
  directory); the file is executed as a module of its own name, so code under
  ``if __name__ == "__main__":`` does not run;
* ``package.module:ClassName``: a class of an importable module.

A plug-in class is called with the parameters as keywords, ``ClassName(**params)``, and its
objects must satisfy :class:`lasertwin.tasks.spot.Controller` (``update(ControllerInput,
IntensityLimits) -> I_peak [W/m^2]``, ``state() -> dict``, ``reset()``) and be deep-copyable
(the twin asks a copy for the first request to pre-position the fibre).

Parameters come from a TOML file (its top-level keys) or ``key=value`` pairs whose values are
read as TOML values (``gain=2.5``, ``gains=[1, 2, 3]``, ``name="x"``; a value that is not TOML is
taken as a string).  They are kept as a sorted tuple of (key, value) pairs, lists as tuples, so a
frozen config that holds them stays hashable and its JSON form round-trips.

:func:`resolve` validates a spec before any trial starts (file, class, methods, parameters,
one probe call) and records the source file's SHA-256; :func:`build` makes the controller and
refuses it if the file's hash no longer matches the recorded one.  Every failure is a
:class:`lasertwin.exceptions.ControllerLoadError` with a one-line message and a ``reason``:
``spec``, ``file-missing``, ``import``, ``class-missing``, ``not-a-controller``, ``params``,
``probe`` or ``hash-mismatch``.
"""

from __future__ import annotations

import copy
import hashlib
import importlib
import importlib.util
import inspect
import math
import os
import re
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Mapping

from .builtin import AdaptiveConfig, AdaptiveController, Controller, ControllerInput, FixedIntensityController, IntensityLimits, PIConfig, PIController
from lasertwin.common.files import read_text_file
from lasertwin.exceptions import ControllerLoadError, ParameterError

__all__ = [
    "BUILTIN_CONTROLLERS",
    "MAX_SOURCE_BYTES",
    "REQUIRED_METHODS",
    "ControllerSpec",
    "parse_spec",
    "parse_params",
    "normalise_params",
    "params_dict",
    "spec_of",
    "source_sha256",
    "load_class",
    "resolve",
    "build",
    "describe",
    "from_description",
]

BUILTIN_CONTROLLERS = ("adaptive", "pi", "fixed")
#: Size cap of a plug-in's source file [bytes]: a controller is a few kB of Python; a file past
#: 16 MiB is data, not code, and would be hashed and compiled whole before any check.
MAX_SOURCE_BYTES = 16 << 20
#: Methods a plug-in class must have (the spot task's lasertwin.tasks.spot.Controller).
REQUIRED_METHODS = ("update", "reset", "state")
_SPEC_HELP = "'adaptive', 'pi', 'fixed', 'path/to/file.py:ClassName' or 'package.module:ClassName'"
_IDENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_MODULE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$")


@dataclass(frozen=True)
class ControllerSpec:
    """A controller as a trial records it.

    Attributes:
        spec: the spec string (module docstring).
        params: sorted (key, value) pairs (:func:`normalise_params`).
        sha256: hex SHA-256 of the plug-in's source file when it was resolved (None: a built-in,
            or not resolved yet).
    """

    spec: str
    params: tuple[tuple[str, Any], ...] = ()
    sha256: str | None = None

    def __post_init__(self) -> None:
        parse_spec(self.spec)
        object.__setattr__(self, "params", normalise_params(self.params))
        if self.sha256 is not None and not re.fullmatch(r"[0-9a-f]{64}", str(self.sha256)):
            raise ParameterError("controller_sha256", self.sha256, "None or 64 lower-case hex digits")

    @classmethod
    def of(cls, controller: Any, params: Any = (), sha256: str | None = None) -> "ControllerSpec":
        """The spec of a spec string or of a controller class (:func:`spec_of`), with its
        parameters normalised; validates the syntax only (nothing is imported)."""
        return cls(spec_of(controller) if inspect.isclass(controller) else controller, params, sha256)

    @property
    def kind(self) -> str:
        """"builtin", "file" or "module"."""
        return parse_spec(self.spec)[0]


def parse_spec(spec: Any) -> tuple[str, str, str]:
    """(kind, target, class name) of a spec string: ("builtin", name, ""), ("file", path,
    class) or ("module", dotted name, class); ParameterError on anything else."""
    if not isinstance(spec, str) or not spec.strip():
        raise ParameterError("controller", spec, _SPEC_HELP)
    spec = spec.strip()
    if spec in BUILTIN_CONTROLLERS:
        return "builtin", spec, ""
    target, sep, cls = spec.rpartition(":")
    if not sep or not target or not _IDENT.match(cls):
        raise ParameterError("controller", spec, _SPEC_HELP)
    if target.endswith(".py") or "/" in target or os.sep in target:
        return "file", target, cls
    if _MODULE.match(target):
        return "module", target, cls
    raise ParameterError("controller", spec, _SPEC_HELP)


# ----------------------------------------------------------------------------- parameters
def _freeze(key: str, value: Any) -> Any:
    if isinstance(value, (list, tuple)):
        return tuple(_freeze(key, v) for v in value)
    if isinstance(value, bool) or isinstance(value, (int, str)):
        return value
    if isinstance(value, float):
        return value
    if hasattr(value, "item") and getattr(value, "ndim", 1) == 0:  # numpy scalar
        return _freeze(key, value.item())
    raise ParameterError(f"controller_params.{key}", value, "a number, string, boolean or list of them (JSON/TOML data)")


def normalise_params(params: Mapping[str, Any] | Iterable[tuple[str, Any]] | None) -> tuple[tuple[str, Any], ...]:
    """Parameters as sorted (key, value) pairs with lists turned into tuples (hashable, JSON-able)."""
    if params is None:
        return ()
    items = list(params.items()) if isinstance(params, Mapping) else list(params)
    out: dict[str, Any] = {}
    for item in items:
        if not isinstance(item, (tuple, list)) or len(item) != 2:
            raise ParameterError("controller_params", item, "(key, value) pairs or a mapping")
        key, value = item
        if not isinstance(key, str) or not _IDENT.match(key):
            raise ParameterError("controller_params", key, "keys that are Python identifiers")
        if key in out:
            raise ParameterError(f"controller_params.{key}", value, "each key once")
        out[key] = _freeze(key, value)
    return tuple(sorted(out.items()))


def params_dict(params: Iterable[tuple[str, Any]]) -> dict[str, Any]:
    """Parameters as a plain dict with tuples as lists (for JSON and for keywords)."""

    def thaw(v: Any) -> Any:
        return [thaw(x) for x in v] if isinstance(v, tuple) else v

    return {k: thaw(v) for k, v in params}


def _toml_value(key: str, text: str) -> Any:
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text  # a bare word: a string


def parse_params(values: str | os.PathLike | Iterable[str] | Mapping[str, Any] | None) -> tuple[tuple[str, Any], ...]:
    """Parameters from a TOML file, ``key=value`` strings, or both (later items override earlier
    ones), or a mapping; returns :func:`normalise_params` of them."""
    if values is None:
        return ()
    if isinstance(values, Mapping):
        return normalise_params(values)
    if isinstance(values, (str, os.PathLike)):
        values = [os.fspath(values)]
    merged: dict[str, Any] = {}
    for item in values:
        item = os.fspath(item)
        key, eq, text = item.partition("=")
        if eq and _IDENT.match(key.strip()):
            merged[key.strip()] = _toml_value(key, text.strip())
            continue
        path = Path(item)
        if not path.is_file():
            raise ControllerLoadError(f"controller parameters {item!r}: neither key=value nor an existing TOML file", "params")
        try:
            text = read_text_file(path, "--controller-params", what="a TOML file")  # under the config cap
        except ParameterError as err:
            raise ControllerLoadError(str(err), "params") from None
        try:
            data = tomllib.loads(text)
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
            raise ControllerLoadError(f"controller parameters file {path}: not valid TOML ({err})", "params") from None
        nested = [k for k, v in data.items() if isinstance(v, dict)]
        if nested:
            raise ControllerLoadError(f"controller parameters file {path}: tables are not allowed ([{nested[0]}]); "
                                      "give the parameters as top-level keys", "params")
        merged.update(data)
    return normalise_params(merged)


# ------------------------------------------------------------------------------- loading
def source_sha256(path: str | os.PathLike) -> str:
    """Hex SHA-256 of a file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


_LOADED: dict[tuple[str, str], Any] = {}  # (absolute path, sha256) -> module


def _file_module(path_text: str) -> tuple[Any, str]:
    path = Path(path_text).expanduser()
    full = path if path.is_absolute() else Path.cwd() / path
    if not full.is_file():
        raise ControllerLoadError(f"controller file {path_text!r} not found (looked at {full})", "file-missing")
    if full.stat().st_size > MAX_SOURCE_BYTES:
        raise ControllerLoadError(f"controller file {path_text!r} has {full.stat().st_size} bytes; a controller's "
                                  f"source has at most {MAX_SOURCE_BYTES} (load large data from a file of its own)",
                                  "import")
    digest = source_sha256(full)
    key = (str(full.resolve()), digest)
    if key not in _LOADED:
        name = f"lasertwin_plugin_{re.sub(r'[^A-Za-z0-9_]', '_', full.stem)}_{digest[:12]}"
        mod_spec = importlib.util.spec_from_file_location(name, full)
        if mod_spec is None or mod_spec.loader is None:
            raise ControllerLoadError(f"controller file {path_text!r} cannot be imported as Python", "import")
        module = importlib.util.module_from_spec(mod_spec)
        sys.modules[name] = module  # dataclasses and pickle look classes up here
        try:
            mod_spec.loader.exec_module(module)
        except Exception as err:  # noqa: BLE001 - any error in user code becomes one line
            sys.modules.pop(name, None)
            raise ControllerLoadError(f"controller file {path_text!r} failed to import: "
                                      f"{type(err).__name__}: {_one_line(err)}", "import") from None
        _LOADED[key] = module
    return _LOADED[key], digest


def _module(name: str) -> tuple[Any, str | None]:
    try:
        module = importlib.import_module(name)
    except Exception as err:  # noqa: BLE001
        reason = "file-missing" if isinstance(err, ModuleNotFoundError) else "import"
        raise ControllerLoadError(f"controller module {name!r} cannot be imported: "
                                  f"{type(err).__name__}: {_one_line(err)}", reason) from None
    file = getattr(module, "__file__", None)
    return module, (source_sha256(file) if file and Path(file).is_file() else None)


def load_class(spec: str) -> tuple[type, str | None]:
    """The class a plug-in spec names and its source file's SHA-256 (None for a module without
    a file); checks that the class has ``update``, ``reset`` and ``state``."""
    kind, target, cls_name = parse_spec(spec)
    if kind == "builtin":
        raise ParameterError("controller", spec, "a plug-in spec (built-ins are made by build)")
    module, digest = _file_module(target) if kind == "file" else _module(target)
    cls = getattr(module, cls_name, None)
    if cls is None:
        have = sorted(n for n, v in vars(module).items() if inspect.isclass(v) and not n.startswith("_"))
        raise ControllerLoadError(f"controller {spec!r}: no class {cls_name!r} in {target} "
                                  f"(classes there: {', '.join(have) or 'none'})", "class-missing")
    if not callable(cls):
        raise ControllerLoadError(f"controller {spec!r}: {cls_name!r} is a {type(cls).__name__}, not a class", "not-a-controller")
    missing = [m for m in REQUIRED_METHODS if not callable(getattr(cls, m, None))]
    if missing:
        lacking = ", ".join(m + "()" for m in missing)
        raise ControllerLoadError(f"controller {spec!r}: {cls_name} lacks {lacking} "
                                  "(a controller needs update(measurement, limits) -> I_peak [W/m^2], reset(), state())",
                                  "not-a-controller")
    return cls, digest


def _check_hash(spec: str, recorded: str | None, current: str | None) -> None:
    if recorded is not None and recorded != current:
        raise ControllerLoadError(f"controller {spec!r}: source file changed since it was recorded "
                                  f"(sha256 {recorded[:12]}... recorded, {str(current)[:12]}... now); "
                                  "restore that version to reproduce the trial", "hash-mismatch")


def build(spec: str | ControllerSpec, params: Iterable[tuple[str, Any]] | Mapping[str, Any] = (),
          sha256: str | None = None, *, adaptive: AdaptiveConfig = AdaptiveConfig(), pi: PIConfig = PIConfig(),
          fixed_intensity_w_per_m2: float = 12.1e3) -> Controller:
    """A new controller for ``spec`` with ``params``.

    Built-ins start from ``adaptive``, ``pi`` or ``fixed_intensity_w_per_m2`` (a trial's config)
    with ``params`` overriding fields; a plug-in class is called with ``params`` as keywords.
    A recorded ``sha256`` that the plug-in's source file no longer has is refused.
    """
    if isinstance(spec, ControllerSpec):
        spec, params, sha256 = spec.spec, spec.params, spec.sha256
    kind, name, _ = parse_spec(spec)
    kw = params_dict(normalise_params(params))
    if kind == "builtin":
        from lasertwin.common.serial import with_overrides

        try:
            if name == "adaptive":
                return AdaptiveController(with_overrides(adaptive, kw) if kw else adaptive)
            if name == "pi":
                return PIController(with_overrides(pi, kw) if kw else pi)
            unknown = sorted(set(kw) - {"intensity_w_per_m2"})
            if unknown:
                raise ParameterError(f"controller_params.{unknown[0]}", kw[unknown[0]], "intensity_w_per_m2 only (fixed)")
            return FixedIntensityController(kw.get("intensity_w_per_m2", fixed_intensity_w_per_m2))
        except ParameterError as err:
            raise ControllerLoadError(f"controller {name!r}: {err}", "params") from None
    cls, digest = load_class(spec)
    _check_hash(spec, sha256, digest)
    try:
        return cls(**kw)
    except Exception as err:  # noqa: BLE001 - the user's constructor, one line
        raise ControllerLoadError(f"controller {spec!r}: {cls.__name__}(**{kw}) failed: "
                                  f"{type(err).__name__}: {_one_line(err)}", "params") from None


def resolve(spec: str | ControllerSpec, params: Iterable[tuple[str, Any]] | Mapping[str, Any] = (),
            sha256: str | None = None, **build_kwargs: Any) -> ControllerSpec:
    """Validate a controller before any trial starts and return its description with the source
    hash filled in: the class loads and has the protocol's methods, the parameters are accepted,
    and a copy answers one probe frame (21 degC, f = 0, r = 21 degC, limits 1-100 kW/m^2) with a
    finite number.  ``build_kwargs`` as :func:`build`."""
    if isinstance(spec, ControllerSpec):
        spec, params, sha256 = spec.spec, spec.params, spec.sha256
    desc = ControllerSpec(spec, normalise_params(params), sha256)
    if desc.kind != "builtin":
        _, digest = load_class(desc.spec)
        _check_hash(desc.spec, sha256, digest)
        desc = ControllerSpec(desc.spec, desc.params, digest)
    controller = build(desc, **build_kwargs)
    try:
        probe = copy.deepcopy(controller)
        value = probe.update(ControllerInput(0.0, 21.0, 0.0, 21.0), IntensityLimits(1.0e3, 1.0e5))
        state = probe.state()
        probe.reset()
    except Exception as err:  # noqa: BLE001
        raise ControllerLoadError(f"controller {spec!r}: probe call failed: {type(err).__name__}: {_one_line(err)}", "probe") from None
    try:
        number = math.nan if isinstance(value, bool) else float(value)
    except (TypeError, ValueError):
        number = math.nan
    if not math.isfinite(number):
        raise ControllerLoadError(f"controller {spec!r}: update() returned {value!r}, not a finite I_peak [W/m^2]", "probe")
    if not isinstance(state, Mapping):
        raise ControllerLoadError(f"controller {spec!r}: state() returned a {type(state).__name__}, not a dict", "probe")
    return desc


def spec_of(cls: type) -> str:
    """The spec string of a class: ``module:Class``, or ``path/to/script.py:Class`` for a class of
    the running script (``__main__``); the class must be reachable by that name."""
    if not inspect.isclass(cls):
        raise ParameterError("controller", cls, "a class (give an object to the runner itself)")
    module = sys.modules.get(cls.__module__)
    name = cls.__qualname__
    if "." in name or module is None:
        raise ParameterError("controller", cls, "a class defined at the top level of a module or script")
    file = getattr(module, "__file__", None)
    if cls.__module__ == "__main__" or cls.__module__.startswith("lasertwin_plugin_"):
        if not file:
            raise ParameterError("controller", cls, "a class in a file (not typed into an interactive session)")
        return f"{os.path.relpath(file)}:{name}"
    return f"{cls.__module__}:{name}"


def describe(spec: ControllerSpec) -> dict[str, Any]:
    """The JSON-able description a trial's metadata records."""
    kind, target, cls = parse_spec(spec.spec)
    out: dict[str, Any] = {"spec": spec.spec, "kind": kind, "params": params_dict(spec.params), "sha256": spec.sha256}
    if kind == "file":
        full = Path(target).expanduser()
        out["source"] = str(full if full.is_absolute() else Path.cwd() / full)
    elif kind == "module":
        out["source"] = target
    return out


def from_description(data: Mapping[str, Any]) -> ControllerSpec:
    """The spec of a recorded description (:func:`describe`), checked against the source as it
    is now: a missing file or a changed hash raises ControllerLoadError saying so."""
    if not isinstance(data, Mapping) or "spec" not in data:
        raise ParameterError("controller description", data, "a table with spec, params, sha256")
    return resolve(data["spec"], normalise_params(data.get("params") or {}), data.get("sha256"))


def _one_line(err: BaseException) -> str:
    text = " ".join(str(err).split())
    return text if len(text) <= 200 else text[:197] + "..."
