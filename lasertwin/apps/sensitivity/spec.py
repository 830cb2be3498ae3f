"""A sensitivity study as data: :class:`SensitivitySpec` (the TOML file's fields, validated on
construction), read from parsed TOML (:func:`parse_sensitivity`) or a file
(:func:`load_sensitivity`); the file's format is in :mod:`lasertwin.apps.sensitivity`."""

from __future__ import annotations

import hashlib
import json
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lasertwin.common import validate as check
from lasertwin.common.serial import to_dict, with_overrides
from lasertwin.exceptions import ParameterError
from lasertwin.physics.tissue import TISSUE_NAMES, get_tissue
from lasertwin.apps.unknowns import DEFAULT_UNKNOWNS, get_unknowns
from .sobol import check_samples

__all__ = ["OUTPUTS", "FIDELITIES", "SensitivitySpec", "parse_sensitivity", "load_sensitivity"]

#: Outputs analysed: a trial's measured RMSE [K], overshoot [K] and true hold RMSE [K].
OUTPUTS = ("rmse_measured_k", "overshoot_k", "hold_rmse_true_k")
#: The levels a study may run on.
FIDELITIES = ("fast", "full")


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
        check_samples(self.samples)
        for o in self.outputs:
            check.choice("[sensitivity] outputs", o, OUTPUTS)
        check.choice("[sensitivity] fidelity", self.fidelity, FIDELITIES)
        object.__setattr__(self, "seed", check.seed("[sensitivity] seed", self.seed))
        if isinstance(self.spot_check, bool) or not isinstance(self.spot_check, int) or not 0 <= self.spot_check <= len(self.unknowns):
            raise ParameterError("[sensitivity] spot_check", self.spot_check, f"an integer in [0, {len(self.unknowns)}]")
        self.template("gelatin" if "gelatin" in self.tissues else self.tissues[0])  # [base] keys checked now

    def template(self, tissue: str, fidelity: str | None = None) -> Any:
        """The TrialConfig of ``tissue`` before the unknowns are set: nominal specimen, the
        tissue's camera seed, [base] applied."""
        from lasertwin.apps.trial import TrialConfig
        from lasertwin.bench.config import BenchConfig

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
    from lasertwin.common.files import read_text_file

    p = Path(path)
    text = read_text_file(p, "config", what="a sensitivity TOML file (UTF-8 text)")  # a regular file under the cap
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ParameterError("config", str(p), "a valid TOML file", str(err)) from None
    return parse_sensitivity(data, default_name=p.stem)
