"""A rig file with some of its values replaced: how a calibration's result becomes a rig.

:func:`set_rig_values` takes a rig file's text and values by their path into ``TrialConfig``
(``bench.beam.power_w``, ``controller.adaptive.gains``, ``bench.evaporation.enabled``), and gives
the text back with each value written under the section that holds it ([laser], [robot],
[camera], [controller.adaptive], or a quoted dotted key of [bench] for the rest of the bench),
with a comment saying where it came from.  A key the file already has is rewritten in place; a
new one replaces the file's note that it was left out ("# key left out: ..."), or goes after its
section's last key; a missing section is appended.  Everything else, the
comments and sources included, is kept line for line, so the shipped default rig is the nominal
rig with the calibrated lines marked.  The result is parsed back (:func:`parse_rig`) and must give
exactly the values asked for.
"""

from __future__ import annotations

import math
import re
import tomllib
from typing import Any, Mapping

from lasertwin.common.serial import with_overrides
from lasertwin.exceptions import ParameterError
from .rig import SECTIONS, parse_rig

__all__ = ["rig_key", "set_rig_values"]

_PLAIN = ("laser", "robot", "camera")


def rig_key(path: str) -> tuple[str, str]:
    """(section, key) of a rig file that sets ``path`` (a dotted path into TrialConfig)."""
    for section in _PLAIN:
        for target in SECTIONS[section]:
            rest = path[len(target) + 1:] if path.startswith(target + ".") else ""
            if rest and "." not in rest and target != "bench.robot.layout":
                return section, rest
    if path.startswith("controller."):
        parts = path.split(".")
        return ".".join(parts[:-1]), parts[-1]
    if path.startswith("bench."):
        return "bench", f'"{path[len("bench."):]}"'
    raise ParameterError("path", path, "a path into TrialConfig's bench or controller")


def _toml(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (tuple, list)):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, (int, float)):
        v = float(value)
        if not math.isfinite(v):
            return "inf" if v > 0 else ("-inf" if v < 0 else "nan")
        return repr(v)
    raise ParameterError("value", value, "a bool, a number or a list of numbers")


def set_rig_values(text: str, values: Mapping[str, Any], notes: Mapping[str, str] | None = None) -> str:
    """``text`` (a rig file) with each ``values[path]`` written at its section and key, and
    ``notes[path]`` as its comment.  Raises ParameterError when the result does not parse back to
    the values asked for."""
    notes = dict(notes or {})
    lines = text.splitlines()
    for path, value in values.items():
        section, key = rig_key(path)
        line = f"{key} = {_toml(value)}" + (f"  # {notes[path]}" if path in notes else "")
        bare = key.strip('"')
        pattern = re.compile(r'^\s*"?' + re.escape(bare) + r'"?\s*=')
        left_out = re.compile(r"^\s*#\s*" + re.escape(bare) + r"\s+left out")  # the nominal file's note of an unset key
        current, start, last_key, found = None, None, None, None
        for i, raw in enumerate(lines):
            head = re.match(r"^\s*\[([^\]]+)\]\s*(#.*)?$", raw)
            if head:
                current = head.group(1).strip()
                if current == section:
                    start = last_key = i
                continue
            if current == section and left_out.match(raw):
                found = i
            elif current == section and raw.strip() and not raw.lstrip().startswith("#"):
                last_key = i
                if pattern.match(raw):
                    found = i
        if found is not None:
            lines[found] = line
        elif start is not None:
            lines.insert(last_key + 1, line)
        else:
            lines += ["", f"[{section}]", line]
    out = "\n".join(lines) + "\n"
    _check(out, values)
    return out


def _check(text: str, values: Mapping[str, Any]) -> None:
    """The rig ``text`` sets every path of ``values`` to its value (read back through the parser)."""
    from lasertwin.apps.unknowns import config_value

    rig = parse_rig(tomllib.loads(text))
    for path, want in values.items():
        got = config_value(rig.template, path)
        expect = config_value(with_overrides(rig.template, {path: want}), path)
        if got != expect:
            raise ParameterError(path, got, f"{expect!r}, as written into the rig")
