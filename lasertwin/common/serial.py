"""Configurations to and from plain data (JSON, TOML): so that every output can carry the full
config that made it and any trial can be rerun exactly from its recorded metadata.

``to_dict`` turns a (nested) frozen dataclass into dicts, lists and numbers; ``from_dict`` builds
the dataclass back, field by field, from the type hints, through each dataclass's own
validation: a wrong key or value raises :class:`ParameterError` naming its dotted path.

>>> from lasertwin.apps.trial import TrialConfig
>>> cfg = TrialConfig()
>>> from_dict(TrialConfig, to_dict(cfg)) == cfg
True

Earlier layouts: a dataclass whose fields were regrouped declares ``__legacy_paths__``, a
mapping {old field name: its dotted path today} (e.g. TrialConfig's ``"beam": "bench.beam"``).
:func:`canonical_path` rewrites an old dotted path to today's, so :func:`with_overrides` (and the
sweep, calibration and sensitivity files built on it) take old and new paths alike, and
:func:`from_dict` reads a table of the old layout (a saved trial's metadata) as the config it
described.  An old name maps itself and every path below it; an old name that is also a field of
today's layout (its old value was a plain value, today's is a table) maps only itself, and only
a plain value, so that today's paths below it keep their meaning.  Paths that are neither are
left alone, and the caller's own check reports them.
"""

from __future__ import annotations

import dataclasses
import functools
import types
import typing
from typing import Any

import numpy as np

from . import validate as check
from lasertwin.exceptions import ParameterError

__all__ = [
    "OMIT_DEFAULT", "to_dict", "from_dict", "with_overrides", "coerce", "replace_path", "type_hints", "strip_optional", "dataclass_of",
    "legacy_paths", "canonical_path", "upgrade_layout",
]


#: Field metadata that leaves a field out of :func:`to_dict` while it holds its default: a
#: mechanism added later, off by default, keeps the plain data of every earlier config as it was
#: (``field(default=..., metadata=OMIT_DEFAULT)``); :func:`from_dict` fills it back with the default.
OMIT_DEFAULT = {"omit_default": True}


def _shown(f: dataclasses.Field, value: Any) -> bool:
    return f.init and not (f.metadata.get("omit_default") and value == f.default)


def to_dict(obj: Any) -> Any:
    """Plain-data form of a dataclass (recursively); arrays become lists.  A field marked
    :data:`OMIT_DEFAULT` is left out while it holds its default."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_dict(v) for f in dataclasses.fields(obj) if _shown(f, v := getattr(obj, f.name))}
    if isinstance(obj, (tuple, list)):
        return [to_dict(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, dict):
        return {k: to_dict(v) for k, v in obj.items()}
    return obj


@functools.lru_cache(maxsize=None)
def type_hints(cls: type) -> dict[str, Any]:
    """Resolved type hints of a dataclass's fields (cached)."""
    return typing.get_type_hints(cls)


def strip_optional(hint: Any) -> tuple[Any, bool]:
    """(the type inside ``X | None``, True) or (``hint``, False)."""
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        if len(args) == 1:
            return args[0], True
    return hint, False


def dataclass_of(hint: Any) -> type | None:
    """The dataclass a field holds (through ``| None``), or None."""
    inner, _ = strip_optional(hint)
    return inner if isinstance(inner, type) and dataclasses.is_dataclass(inner) else None


def legacy_paths(cls: Any) -> dict[str, str]:
    """{old field name: dotted path today} of a dataclass's earlier layouts (module docstring);
    empty for one that was never regrouped."""
    if not (isinstance(cls, type) and dataclasses.is_dataclass(cls)):
        return {}
    return dict(getattr(cls, "__legacy_paths__", {}))


def _is_table(value: Any) -> bool:
    return isinstance(value, dict) or (dataclasses.is_dataclass(value) and not isinstance(value, type))


def canonical_path(cls: type, path: str, plain: bool = True) -> str:
    """Dotted ``path`` into dataclass ``cls`` in today's layout: at every level, an old name of
    that level's ``__legacy_paths__`` is rewritten (module docstring).  ``plain``: the value the
    path is given is a plain value, not a table (an old name that is also today's field is
    rewritten only then).  A path that names no field is returned with what could be rewritten
    rewritten; the caller reports it."""
    parts = path.split(".")
    out: list[str] = []
    current: Any = cls
    while parts and current is not None:
        names = {f.name for f in dataclasses.fields(current)}
        table = legacy_paths(current)
        head = parts[0]
        if head in table and (head not in names or (len(parts) == 1 and plain)):
            parts = table[head].split(".") + parts[1:]
            head = parts[0]
        parts.pop(0)
        out.append(head)
        current = dataclass_of(type_hints(current)[head]) if head in names else None
    return ".".join(out + parts)


def upgrade_layout(cls: type, data: dict[str, Any], path: str = "") -> dict[str, Any]:
    """Table ``data`` of dataclass ``cls`` with the keys of an earlier layout moved to where they
    live today (its own level only: :func:`from_dict` upgrades the nested tables as it reads
    them); ParameterError if an old key and its new place are both given."""
    table = legacy_paths(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    old = [k for k in data if k in table and (k not in names or not _is_table(data[k]))]
    if not old:
        return data
    out = {k: v for k, v in data.items() if k not in old}
    for key in old:
        node = out
        parts = table[key].split(".")
        for part in parts[:-1]:
            child = node.get(part)
            if child is None:
                child = node[part] = {}
            elif isinstance(child, dict):
                child = node[part] = dict(child)
            else:
                raise ParameterError(f"{path}.{key}" if path else key, data[key],
                                     f"one value: {table[key]} is given as a whole as well")
            node = child
        if parts[-1] in node:
            raise ParameterError(f"{path}.{key}" if path else key, data[key],
                                 f"one value: {key} is the old name of {table[key]}, given as well")
        node[parts[-1]] = data[key]
    return out


def replace_path(obj: Any, path: tuple[str, ...], value: Any) -> Any:
    """A copy of dataclass ``obj`` with the field at ``path`` set (validated by each dataclass);
    an optional nested config left at None starts from its defaults."""
    if len(path) == 1:
        return dataclasses.replace(obj, **{path[0]: value})
    child = getattr(obj, path[0])
    if child is None:
        child = dataclass_of(type_hints(type(obj))[path[0]])()
    return dataclasses.replace(obj, **{path[0]: replace_path(child, path[1:], value)})


def coerce(hint: Any, value: Any, path: str, *, finite: bool = False) -> Any:
    """``value`` (plain data) as a field of type ``hint``, or ParameterError naming ``path``.

    Numbers, strings, booleans and tuples are converted here; a table becomes its dataclass
    through :func:`from_dict`; anything else (arrays) is left for the dataclass to validate.
    ``finite`` also rejects inf and NaN (configs themselves allow inf: "never" in FaultConfig).
    """
    inner, optional = strip_optional(hint)
    if value is None and optional:
        return None
    if dataclasses.is_dataclass(inner):
        if isinstance(value, inner):
            return value
        if not isinstance(value, dict):
            raise ParameterError(path, value, f"a table of {inner.__name__} fields")
        return from_dict(inner, value, path)
    if typing.get_origin(inner) is tuple:
        args = typing.get_args(inner)
        variadic = len(args) == 2 and args[1] is Ellipsis
        if not isinstance(value, (list, tuple)) or (not variadic and len(args) != len(value)):
            raise ParameterError(path, value, "a list" if variadic else f"a list of {len(args)} values", "wrong type or length")
        types_ = [args[0]] * len(value) if variadic else list(args)
        return tuple(coerce(a, v, f"{path}[{i}]", finite=finite) for i, (a, v) in enumerate(zip(types_, value)))
    if inner is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(path, value, "a number", "wrong type")
        return check.finite(path, value) if finite else float(value)
    for kind, text in ((int, "an integer"), (str, "a string"), (bool, "true or false")):
        if inner is kind:
            if not isinstance(value, kind) or (kind is int and isinstance(value, bool)):
                raise ParameterError(path, value, text, "wrong type")
            return value
    return value


def _default(field: dataclasses.Field) -> Any:
    if field.default is not dataclasses.MISSING:
        return field.default
    if field.default_factory is not dataclasses.MISSING:
        return field.default_factory()
    return None


def from_dict(cls: type, data: dict[str, Any], path: str = "", base: Any = None) -> Any:
    """Build ``cls`` from plain data; unknown keys and bad values raise ParameterError.

    A key left out takes its value from ``base`` (an instance of ``cls``), or else the field's
    default; a nested table likewise starts from the field's value there, so a partial table
    changes only what it names (a field whose default is not its class's defaults, such as
    RegionConfig's bench, keeps the rest of that default)."""
    if not isinstance(data, dict):
        raise ParameterError(path or cls.__name__, data, f"a table of {cls.__name__} fields")
    data = upgrade_layout(cls, data, path)
    hints = type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        where = f"{path}.{unknown[0]}" if path else unknown[0]
        raise ParameterError(where, data[unknown[0]], f"a field of {cls.__name__}: one of {', '.join(sorted(fields))}")
    kwargs = {} if base is None else {name: getattr(base, name) for name in fields}
    for k, v in data.items():
        where = f"{path}.{k}" if path else k
        sub = dataclass_of(hints[k])
        start = (getattr(base, k) if base is not None else _default(fields[k])) if sub is not None and isinstance(v, dict) else None
        kwargs[k] = from_dict(sub, v, where, start) if isinstance(start, sub or ()) else coerce(hints[k], v, where)
    try:
        return cls(**kwargs)
    except ParameterError as err:
        if path and not err.name.startswith(path):
            raise ParameterError(f"{path}.{err.name}", err.value, err.allowed) from None
        raise


def with_overrides(obj: Any, overrides: dict[str, Any]) -> Any:
    """A copy of dataclass ``obj`` with dotted-path overrides, e.g. {"bench.beam.power_w": 1.2}
    (old paths of ``__legacy_paths__`` too: {"beam.power_w": 1.2}); ParameterError naming the
    path as given if it names no field or its value does not fit."""
    for key, value in overrides.items():
        parts = tuple(canonical_path(type(obj), key, plain=not _is_table(value)).split("."))
        cls, hint = type(obj), None
        for i, part in enumerate(parts):
            names = [f.name for f in dataclasses.fields(cls)] if cls is not None else []
            if part not in names:
                raise ParameterError(key, value, f"a dotted path into {type(obj).__name__}",
                                     f"unknown field {'.'.join(parts[: i + 1])!r}")
            hint = type_hints(cls)[part]
            cls = dataclass_of(hint)
        try:
            obj = replace_path(obj, parts, coerce(hint, to_dict(value), key))
        except ParameterError as err:
            if err.name.startswith(key):
                raise
            raise ParameterError(key, value, err.allowed, str(err)) from None
    return obj
