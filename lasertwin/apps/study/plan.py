"""The study's plan: :class:`StudyConfig` (which trials) and :func:`plan_trials` (each trial's
config, its specimen drawn and its camera seed fixed from the study's seed)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from lasertwin.common import validate as check
from lasertwin.control import plugins
from lasertwin.exceptions import ParameterError
from lasertwin.common.serial import with_overrides
from lasertwin.physics.tissue import TISSUE_NAMES, get_tissue
from ..specimens import TrialSpec, plan_specimens
from ..trial import TrialConfig

__all__ = ["StudyConfig", "TrialSpec", "plan_trials"]


@dataclass(frozen=True)
class StudyConfig:
    """Which trials to run.

    Attributes:
        tissues: tissue names (subset of TISSUE_NAMES).
        trials: specimens per tissue.
        controller: "adaptive", "pi", "fixed" or a plug-in spec ("path/to/file.py:Class",
            "package.module:Class"; lasertwin.control.plugins), or a controller class.
        controller_params: its parameters ((key, value) pairs or a dict; lasertwin.control.plugins).  The
            controller is loaded and checked once, before any trial starts, and every trial
            records its source file's SHA-256.
        seed: the study's seed; trial (tissue i, k) uses SeedSequence(seed).spawn(...)[i][k].
        template: every other trial setting (the bench's beam, camera, ...; the task's profile;
            the controller's gains); each trial replaces its specimen, its seed and its
            controller's spec and parameters.
        specimen_fields: (Tissue field, value) pairs set on every drawn specimen (e.g.
            ("initial_temperature_c", 15.0)); () keeps the draws as they are.
        initial_temperature_range_c: (low, high) [degC]: each specimen's initial temperature is
            drawn uniformly in it from the study's seed (refrigerated tissue; low == high: that
            value); None: the tissue's own draw (lasertwin.apps.specimens).
        rig: (path, SHA-256) of the rig file the study was built from (lasertwin.apps.rig), or
            None; recorded, it changes no trial.
    """

    tissues: tuple[str, ...] = TISSUE_NAMES
    trials: int = 5
    controller: str = "adaptive"
    controller_params: tuple[tuple[str, Any], ...] = ()
    seed: int = 0
    template: TrialConfig = TrialConfig()
    specimen_fields: tuple[tuple[str, Any], ...] = ()
    initial_temperature_range_c: tuple[float, float] | None = None
    rig: tuple[str, str] | None = None

    def __post_init__(self) -> None:
        if isinstance(self.tissues, str):
            object.__setattr__(self, "tissues", (self.tissues,))
        if not self.tissues:
            raise ParameterError("tissues", self.tissues, "one or more of " + ", ".join(TISSUE_NAMES))
        for name in self.tissues:
            check.choice("tissue", name, TISSUE_NAMES)
        if isinstance(self.trials, bool) or not isinstance(self.trials, (int, np.integer)) or not 1 <= self.trials <= 1000:
            raise ParameterError("trials", self.trials, "an integer in [1, 1000]")
        ctrl = plugins.ControllerSpec.of(self.controller, self.controller_params)
        object.__setattr__(self, "controller", ctrl.spec)
        object.__setattr__(self, "controller_params", ctrl.params)
        check.seed("seed", self.seed)
        fields = tuple((str(k), v) for k, v in (dict(self.specimen_fields).items()))
        if fields:
            with_overrides(get_tissue(self.tissues[0]), dict(fields))  # names and values checked once, here
        object.__setattr__(self, "specimen_fields", fields)
        if self.initial_temperature_range_c is not None:
            span = check.array("initial_temperature_range_c", self.initial_temperature_range_c, (2,), unit="degC")
            lo, hi = float(span[0]), float(span[1])
            check.in_range("initial_temperature_range_c[0]", lo, -50.0, 100.0, "degC")
            check.in_range("initial_temperature_range_c[1]", hi, lo, 100.0, "degC")
            object.__setattr__(self, "initial_temperature_range_c", (lo, hi))
        if self.rig is not None and not (isinstance(self.rig, (tuple, list)) and len(self.rig) == 2
                                         and all(isinstance(v, str) for v in self.rig)):
            raise ParameterError("rig", self.rig, "None or (path, SHA-256) strings")
        if self.rig is not None:
            object.__setattr__(self, "rig", tuple(self.rig))


def plan_trials(study: StudyConfig) -> list[TrialSpec]:
    """The trials of a study, each with its specimen drawn and its camera seed fixed
    (:func:`lasertwin.apps.specimens.plan_specimens`)."""
    return plan_specimens(study.tissues, study.trials, study.seed, study.template, study.controller,
                          study.controller_params, study.specimen_fields, study.initial_temperature_range_c)
