"""The sweep file: its keys (dotted paths into TrialConfig), distributions and :class:`SweepSpec`.

Keys are dotted paths into :class:`lasertwin.apps.trial.TrialConfig`, in today's layout
(``bench.beam.power_w``, ``task.profile.ramp_s``, ``controller.adaptive.gains``,
``controller.spec``) or in the old flat one that earlier sweep files use (``beam.power_w``,
``profile.ramp_s``, ``adaptive.gains``, ``controller``; :data:`lasertwin.apps.trial.LEGACY_PATHS`).
Both name the same field, and a field named twice (in two spellings or two sections) is refused.

A sweep names each key as its file writes it: the table's columns, the summary, the
fingerprint and the draws' seeds all use the key as written, so a sweep file written for the old
layout gives the same trials, the same table and the same fingerprint as before (and its
folder resumes), and a file in today's layout prints today's paths.  The key is rewritten to
today's path only where it is applied to the config (:attr:`_Key.path`).
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import json
import math
import os
import tomllib
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lasertwin.common import validate as check
from lasertwin.common.files import read_text_file
from lasertwin.common.serial import canonical_path, coerce, dataclass_of, legacy_paths, strip_optional, type_hints
from lasertwin.exceptions import ParameterError
from lasertwin.physics.tissue import TISSUE_NAMES
from lasertwin.apps.trial import TrialConfig

__all__ = [
    "DISTRIBUTIONS", "SPECIMEN_FIELDS", "MAX_TRIALS", "Distribution", "SweepSpec", "resolve_key", "parse_sweep",
    "load_sweep",
]

DISTRIBUTIONS = ("uniform", "loguniform", "choice")
SPECIMEN_FIELDS = (
    "conductivity_w_per_m_k", "heat_capacity_j_per_m3_k", "absorption_per_m", "emissivity", "initial_temperature_c",
)
#: Keys a sweep may not set (today's paths; the sweep itself decides them).
_RESERVED = {
    "bench.seed": "the sweep's [sweep] seed decides every trial's seed",
    "bench.specimen.name": "set the tissue with [sweep] tissue / tissues",
    "bench.grid": "the solver grid holds arrays; it is not sweepable",
}
MAX_TRIALS = 10_000_000


# ----------------------------------------------------------------------------------------- keys
@dataclass(frozen=True)
class _Key:
    """A resolved dotted path: the field names in today's layout and the leaf's type hint."""

    path: tuple[str, ...]
    hint: Any

    @property
    def name(self) -> str:
        """Today's dotted path (the key as written may be an old one)."""
        return ".".join(self.path)


def _field_names(cls: type) -> list[str]:
    return [f.name for f in dataclasses.fields(cls)]


def _all_keys(cls: type = TrialConfig, prefix: str = "") -> list[str]:
    """Every sweepable dotted key in today's layout (for suggestions on a misspelt one)."""
    out = []
    for name in _field_names(cls):
        full = prefix + name
        if full in _RESERVED:
            continue
        sub = dataclass_of(type_hints(cls)[name])
        out += _all_keys(sub, full + ".") if sub is not None else [full]
    return out


def _suggestions() -> list[str]:
    """Today's keys and their old short spellings (LEGACY_PATHS), for suggestions."""
    keys = _all_keys()
    short = []
    for old, new in legacy_paths(TrialConfig).items():
        short += [old + k[len(new):] for k in keys if k == new or k.startswith(new + ".")]
    return keys + short


def resolve_key(key: str, where: str) -> _Key:
    """Check a dotted key against TrialConfig's fields; ParameterError naming it if it is not one."""
    label = f"[{where}] {key}"
    if not isinstance(key, str) or not key:
        raise ParameterError(label, key, "a dotted path into TrialConfig")
    path = canonical_path(TrialConfig, key)
    reason = next((why for k, why in _RESERVED.items() if path == k or path.startswith(k + ".")), None)
    if reason:
        raise ParameterError(label, key, "a sweepable TrialConfig field", reason)
    parts = tuple(path.split("."))
    cls: type = TrialConfig
    hint: Any = None
    for i, part in enumerate(parts):
        if cls is None or part not in _field_names(cls):
            near = difflib.get_close_matches(key, _suggestions(), n=3)
            hint_text = f"did you mean {', '.join(near)}?" if near else "e.g. beam.power_w, camera.netd_k, adaptive.gains"
            raise ParameterError(label, key, "a dotted path into TrialConfig", f"unknown field {part!r}; {hint_text}")
        hint = type_hints(cls)[part]
        sub = dataclass_of(hint)
        if i < len(parts) - 1:
            if sub is None:
                raise ParameterError(label, key, "a dotted path into TrialConfig", f"{'.'.join(parts[: i + 1])} has no fields")
            cls = sub
    if dataclass_of(hint) is not None:
        fields = ", ".join([k for k in _all_keys() if k.startswith(path + ".")][:4])
        raise ParameterError(label, key, "a field holding a value, not a whole dataclass", f"sweep its fields: {fields}, ...")
    return _Key(parts, hint)


def _is_group(path: str) -> bool:
    """True if ``path`` names a nested dataclass of TrialConfig (so a TOML sub-table is a group of keys)."""
    cls: Any = TrialConfig
    for part in canonical_path(TrialConfig, path, plain=False).split("."):
        if cls is None or part not in _field_names(cls):
            return False
        cls = dataclass_of(type_hints(cls)[part])
    return cls is not None


def _type_text(hint: Any) -> str:
    inner, optional = strip_optional(hint)
    if typing.get_origin(inner) is tuple:
        args = typing.get_args(inner)
        text = f"a list of {len(args)} numbers" if Ellipsis not in args else "a list of numbers"
    else:
        text = {float: "a number", int: "an integer", str: "a string", bool: "true or false"}.get(inner, str(inner))
    return text


def _coerce(label: str, hint: Any, value: Any) -> Any:
    """``value`` (from TOML) as the field's type, or ParameterError naming the key."""
    inner, _ = strip_optional(hint)
    if not (inner in (float, int, str, bool) or typing.get_origin(inner) is tuple):
        raise ParameterError(label, value, "a sweepable field", f"fields of type {inner} are not sweepable")
    return coerce(hint, value, label, finite=True)


def _is_scalar_number(hint: Any) -> bool:
    return strip_optional(hint)[0] in (float, int)


# -------------------------------------------------------------------------------- distributions
@dataclass(frozen=True)
class Distribution:
    """One [random] entry: ``uniform`` [lo, hi], ``loguniform`` [lo, hi] (lo > 0) or ``choice`` [values].

    Integer keys draw integers: uniform over lo..hi inclusive, loguniform rounded.
    """

    kind: str
    args: tuple[Any, ...]

    def __post_init__(self) -> None:
        check.choice("distribution", self.kind, DISTRIBUTIONS)

    def sample(self, rng: np.random.Generator, integer: bool = False) -> Any:
        if self.kind == "choice":
            return self.args[int(rng.integers(len(self.args)))]
        lo, hi = self.args
        if self.kind == "uniform":
            return int(rng.integers(lo, hi + 1)) if integer else float(rng.uniform(lo, hi))
        value = float(np.exp(rng.uniform(math.log(lo), math.log(hi))))
        return int(round(value)) if integer else value

    def to_toml(self) -> dict[str, list[Any]]:
        return {self.kind: [list(a) if isinstance(a, tuple) else a for a in self.args]}


def _parse_distribution(label: str, key: _Key, spec: Any) -> Distribution:
    if not isinstance(spec, dict) or len(spec) != 1:
        raise ParameterError(label, spec, "one of {uniform = [lo, hi]}, {loguniform = [lo, hi]}, {choice = [...]}")
    (kind, args), = spec.items()
    if kind not in DISTRIBUTIONS:
        raise ParameterError(label, kind, "a distribution: one of " + ", ".join(DISTRIBUTIONS), "unknown distribution")
    if kind == "choice":
        if not isinstance(args, list) or not args:
            raise ParameterError(label, args, "a non-empty list of values for choice", "empty choice")
        return Distribution(kind, tuple(_coerce(f"{label} choice[{i}]", key.hint, v) for i, v in enumerate(args)))
    if not _is_scalar_number(key.hint):
        raise ParameterError(label, spec, f"choice = [...] (a {kind} draw needs a numeric field; this one is {_type_text(key.hint)})")
    if not isinstance(args, list) or len(args) != 2:
        raise ParameterError(label, args, f"{kind} = [lo, hi]")
    integer = strip_optional(key.hint)[0] is int
    lo, hi = (_coerce(f"{label} {kind}[{i}]", key.hint, v) for i, v in enumerate(args))
    if lo > hi:
        raise ParameterError(label, args, f"{kind} = [lo, hi] with lo <= hi", "lo > hi")
    if lo == hi:
        raise ParameterError(label, args, f"{kind} = [lo, hi] with lo < hi", "empty range: put a fixed value in [base]")
    if kind == "loguniform" and lo <= 0:
        raise ParameterError(label, args, "loguniform = [lo, hi] with 0 < lo < hi")
    return Distribution(kind, (int(lo), int(hi)) if integer else (float(lo), float(hi)))


# ---------------------------------------------------------------------------------------- spec
@dataclass(frozen=True)
class SweepSpec:
    """A sweep as read from its TOML file (see the module docstring); validated on construction.

    Attributes:
        name: the sweep's name (letters, digits, ``-_.``).
        seed: root seed (integer >= 0).
        tissues: tissue names (from TISSUE_NAMES).
        trials_per_point: replicates of every point.
        specimen: "sample" (a draw per replicate) or "nominal" (the tissue's defaults).
        base: (key, value) overrides applied to every trial.
        grid: (key, values) crossed into a cartesian product.
        random: (key, Distribution), each drawn ``draws`` times.
        draws: random draws (0 when there are no random keys).
    """

    name: str
    seed: int = 0
    tissues: tuple[str, ...] = ("gelatin",)
    trials_per_point: int = 1
    specimen: str = "sample"
    base: tuple[tuple[str, Any], ...] = ()
    grid: tuple[tuple[str, tuple[Any, ...]], ...] = ()
    random: tuple[tuple[str, Distribution], ...] = ()
    draws: int = 0

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name or not all(c.isalnum() or c in "-_." for c in self.name):
            raise ParameterError("[sweep] name", self.name, "a non-empty name of letters, digits, '-', '_', '.'")
        check.seed("[sweep] seed", self.seed)
        if isinstance(self.tissues, str):
            object.__setattr__(self, "tissues", (self.tissues,))
        if not isinstance(self.tissues, (tuple, list)) or not self.tissues:
            raise ParameterError("[sweep] tissues", self.tissues, "one or more of " + ", ".join(TISSUE_NAMES))
        for t in self.tissues:
            check.choice("[sweep] tissues", t, TISSUE_NAMES)
        if len(set(self.tissues)) != len(self.tissues):
            raise ParameterError("[sweep] tissues", self.tissues, "distinct tissue names")
        object.__setattr__(self, "tissues", tuple(self.tissues))
        if _non_negative_int("[sweep] trials_per_point", self.trials_per_point) < 1:
            raise ParameterError("[sweep] trials_per_point", self.trials_per_point, "an integer >= 1")
        check.choice("[sweep] specimen", self.specimen, ("sample", "nominal"))
        seen: dict[str, tuple[str, str]] = {}
        for section, entries in (("base", self.base), ("grid", self.grid), ("random", self.random)):
            for key, _ in entries:
                name = resolve_key(key, section).name
                if name in seen:
                    where, first = seen[name]
                    also = f"also in [{where}]" if first == key else f"also in [{where}] as {first}"
                    raise ParameterError(f"[{section}] {key}", key, "a key set in one section only", also)
                seen[name] = (section, key)
        for key, values in self.grid:
            if not isinstance(values, tuple) or not values:
                raise ParameterError(f"[grid] {key}", values, "a non-empty list of values", "empty grid")
        for key, dist in self.random:
            if not isinstance(dist, Distribution):
                raise ParameterError(f"[random] {key}", dist, "a Distribution")
        _non_negative_int("[random] draws", self.draws)
        if self.random and self.draws < 1:
            raise ParameterError("[random] draws", self.draws, "an integer >= 1 when [random] has keys")
        if not self.random and self.draws:
            raise ParameterError("[random] draws", self.draws, "0 (or absent) when [random] has no keys")
        if self.n_trials > MAX_TRIALS:
            raise ParameterError("sweep size", self.n_trials, f"at most {MAX_TRIALS} trials")

    @property
    def swept_keys(self) -> tuple[str, ...]:
        """Grid keys then random keys, in file order: the table's input columns."""
        return tuple(k for k, _ in self.grid) + tuple(k for k, _ in self.random)

    @property
    def grid_shape(self) -> tuple[int, ...]:
        return tuple(len(v) for _, v in self.grid)

    @property
    def n_grid(self) -> int:
        return math.prod(self.grid_shape)

    @property
    def n_points(self) -> int:
        return len(self.tissues) * self.n_grid * max(self.draws, 1)

    @property
    def n_trials(self) -> int:
        return self.n_points * self.trials_per_point

    def to_dict(self) -> dict[str, Any]:
        """The sweep in the TOML file's layout (JSON-able)."""
        def plain(v: Any) -> Any:
            return [plain(x) for x in v] if isinstance(v, (tuple, list)) else v

        out: dict[str, Any] = {
            "sweep": {"name": self.name, "seed": self.seed, "tissues": list(self.tissues),
                      "trials_per_point": self.trials_per_point, "specimen": self.specimen},
            "base": {k: plain(v) for k, v in self.base},
            "grid": {k: plain(v) for k, v in self.grid},
            "random": {k: d.to_toml() for k, d in self.random},
        }
        if self.random:
            out["random"]["draws"] = self.draws
        return out

    @property
    def fingerprint(self) -> str:
        """Hash of everything that decides the trials (not of the name)."""
        d = self.to_dict()
        d["sweep"].pop("name")
        text = json.dumps(d, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def _non_negative_int(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise ParameterError(name, value, "an integer >= 0")
    return int(value)


def _flatten(section: str, table: Any, prefix: str = "") -> list[tuple[str, Any]]:
    if not isinstance(table, dict):
        raise ParameterError(f"[{section}]", table, "a table of dotted keys")
    out = []
    for k, v in table.items():
        path = prefix + k
        # in [random], a one-entry table of a distribution is the key's draw, not a group of keys
        draw = section == "random" and isinstance(v, dict) and len(v) == 1 and next(iter(v)) in DISTRIBUTIONS
        if isinstance(v, dict) and not draw and _is_group(path):
            out += _flatten(section, v, path + ".")
        else:
            out.append((path, v))
    return out


def parse_sweep(data: dict[str, Any], default_name: str = "sweep") -> SweepSpec:
    """A :class:`SweepSpec` from the parsed TOML (a dict); ParameterError naming the bad key."""
    if not isinstance(data, dict):
        raise ParameterError("sweep file", data, "a TOML document")
    unknown = set(data) - {"sweep", "base", "grid", "random"}
    if unknown:
        raise ParameterError(f"[{sorted(unknown)[0]}]", sorted(unknown)[0], "sections [sweep], [base], [grid], [random]", "unknown section")
    head = data.get("sweep", {})
    if not isinstance(head, dict):
        raise ParameterError("[sweep]", head, "a table")
    allowed_head = {"name", "seed", "tissue", "tissues", "trials_per_point", "specimen"}
    for k in head:
        if k not in allowed_head:
            raise ParameterError(f"[sweep] {k}", head[k], "keys " + ", ".join(sorted(allowed_head)), "unknown key")
    if "tissue" in head and "tissues" in head:
        raise ParameterError("[sweep] tissue", head["tissue"], "either tissue or tissues, not both")
    tissues = head.get("tissues", head.get("tissue", "gelatin"))
    if isinstance(tissues, list):
        tissues = tuple(tissues)

    base = []
    for key, value in _flatten("base", data.get("base", {})):
        k = resolve_key(key, "base")
        base.append((key, _coerce(f"[base] {key}", k.hint, value)))
    grid = []
    for key, values in _flatten("grid", data.get("grid", {})):
        k = resolve_key(key, "grid")
        if not isinstance(values, list):
            raise ParameterError(f"[grid] {key}", values, "a list of values (the grid's points)")
        if not values:
            raise ParameterError(f"[grid] {key}", values, "a non-empty list of values", "empty grid")
        grid.append((key, tuple(_coerce(f"[grid] {key}[{i}]", k.hint, v) for i, v in enumerate(values))))
    rnd_table = dict(data.get("random", {})) if isinstance(data.get("random", {}), dict) else data.get("random")
    draws = rnd_table.pop("draws", 0) if isinstance(rnd_table, dict) else 0
    random = []
    for key, spec in _flatten("random", rnd_table):
        k = resolve_key(key, "random")
        random.append((key, _parse_distribution(f"[random] {key}", k, spec)))
    return SweepSpec(
        name=head.get("name", default_name), seed=head.get("seed", 0), tissues=tissues,
        trials_per_point=head.get("trials_per_point", 1), specimen=head.get("specimen", "sample"),
        base=tuple(base), grid=tuple(grid), random=tuple(random), draws=draws,
    )


def load_sweep(path: str | os.PathLike) -> SweepSpec:
    """Read and validate a sweep TOML file (its name defaults to the file's stem).

    The file must be a regular UTF-8 file of at most :data:`lasertwin.common.files.MAX_INPUT_BYTES`
    bytes (:func:`lasertwin.common.files.read_text_file`) holding at least one section: an empty file is
    refused rather than run as a one-trial sweep of defaults."""
    p = Path(path)
    text = read_text_file(p, "config", what="a sweep TOML file (UTF-8 text)")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ParameterError("config", str(p), "a valid TOML file", str(err)) from None
    if not data:
        raise ParameterError("config", str(p), "a sweep TOML file with at least one of [sweep], [base], [grid], "
                             "[random]", "the file is empty (or only comments)")
    return parse_sweep(data, default_name=p.stem)
