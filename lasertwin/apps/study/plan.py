"""The study's plan: :class:`StudyConfig` (which trials) and :func:`plan_trials` (each trial's
config, its specimen drawn and its camera seed fixed from the study's seed)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from lasertwin.common import validate as check
from lasertwin.control import plugins
from lasertwin.exceptions import ParameterError
from lasertwin.physics.tissue import TISSUE_NAMES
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
    """

    tissues: tuple[str, ...] = TISSUE_NAMES
    trials: int = 5
    controller: str = "adaptive"
    controller_params: tuple[tuple[str, Any], ...] = ()
    seed: int = 0
    template: TrialConfig = TrialConfig()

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


def plan_trials(study: StudyConfig) -> list[TrialSpec]:
    """The trials of a study, each with its specimen drawn and its camera seed fixed
    (:func:`lasertwin.apps.specimens.plan_specimens`)."""
    return plan_specimens(study.tissues, study.trials, study.seed, study.template, study.controller,
                          study.controller_params)
