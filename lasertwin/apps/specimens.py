"""The specimen plan: which specimen and which camera seed each trial of a study gets.

A study with seed ``s`` draws, for trial ``k`` of tissue ``T``, its specimen and its camera seed
from ``numpy.random.SeedSequence(s)``: one child per tissue of
:data:`lasertwin.physics.tissue.TISSUE_NAMES` (not of the tissues asked for, so a tissue's trials
do not depend on which others are run), ``trials`` children of that, and two of each (specimen,
camera).  A study that sets its specimens' initial temperature to a range (refrigerated tissue,
say 13-20 degC) draws it uniformly for each trial from a third child of the trial's sequence,
after the two, so the specimen's other properties and the camera seed do not change with it;
a study that sets specimen fields (``specimen_fields``) sets them on every drawn specimen.
The study (:mod:`lasertwin.apps.study`) runs these plans; the Gymnasium environments
(:mod:`lasertwin.apps.envs`) start their episodes on trial ``<tissue>_0`` of a study's plan, so an
episode with seed ``s`` is that trial, specimen and noise alike.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from lasertwin.common import validate as check
from lasertwin.common.serial import with_overrides
from lasertwin.physics.tissue import TISSUE_NAMES, sample_specimen
from .trial import TrialConfig

__all__ = ["TrialSpec", "plan_specimens"]


@dataclass(frozen=True)
class TrialSpec:
    """One planned trial: ``index`` of ``tissue``, its whole config (specimen and seed drawn)."""

    tissue: str
    index: int
    config: TrialConfig

    @property
    def label(self) -> str:
        return f"{self.tissue}_{self.index}"


def plan_specimens(tissues: tuple[str, ...], trials: int, seed: int, template: TrialConfig,
                   controller: Any = "adaptive", controller_params: Any = (),
                   specimen_fields: tuple[tuple[str, Any], ...] = (),
                   initial_temperature_range_c: tuple[float, float] | None = None) -> list[TrialSpec]:
    """``trials`` trials of each of ``tissues``, each ``template`` with its specimen drawn and its
    camera seed fixed (module docstring), and the controller (a spec string with its parameters,
    :mod:`lasertwin.control.plugins`) loaded and checked once, before any trial runs.

    ``specimen_fields``: (Tissue field, value) pairs set on every drawn specimen;
    ``initial_temperature_range_c``: (low, high) [degC], each specimen's initial temperature drawn
    uniformly in it (None: the tissue's own draw)."""
    for name in tissues:
        check.choice("tissue", name, TISSUE_NAMES)
    check.integer("trials", trials, 1)
    check.seed("seed", seed)
    root = np.random.SeedSequence(seed)
    per_tissue = dict(zip(TISSUE_NAMES, root.spawn(len(TISSUE_NAMES))))
    ctrl = replace(template.controller, spec=controller, params=controller_params, sha256=None).resolve()
    specs = []
    for tissue in tissues:
        for k, child in enumerate(per_tissue[tissue].spawn(trials)):
            specimen_seq, camera_seq = child.spawn(2)
            specimen = sample_specimen(tissue, np.random.default_rng(specimen_seq))
            if specimen_fields:
                specimen = with_overrides(specimen, dict(specimen_fields))
            if initial_temperature_range_c is not None:
                lo, hi = initial_temperature_range_c
                drawn = float(np.random.default_rng(child.spawn(1)[0]).uniform(lo, hi)) if hi > lo else float(lo)
                specimen = replace(specimen, initial_temperature_c=drawn)
            camera_seed = int(camera_seq.generate_state(1, dtype=np.uint32)[0])
            cfg = replace(template, bench=replace(template.bench, specimen=specimen, seed=camera_seed), controller=ctrl)
            specs.append(TrialSpec(tissue, k, cfg))
    return specs
