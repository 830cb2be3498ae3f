"""The scanner method's pieces of a region trial: its plan, kept per process, and the stand-in
for a ring scan that the task and the result read (:mod:`lasertwin.apps.region.trial`)."""

from __future__ import annotations

from dataclasses import fields
from typing import Any

import numpy as np

from lasertwin.control.region.scancontrol import bench_feasible
from lasertwin.control.region.scanplan import ScanPlan, plan_scan
from lasertwin.physics.scanner import ScannerConfig
from lasertwin.physics.tissue import TISSUE_NAMES, Tissue, get_tissue
from lasertwin.tasks.region.measurement import RegionZones

__all__ = ["scanner_plan", "bench_feasible", "ScanFigures"]  # bench_feasible: lasertwin.control.region.scancontrol


_PLANS: dict[str, ScanPlan] = {}
#: the candidate each model's screen chose, (name, spot radius [m]), by the key without the start
_CHOICES: dict[str, tuple[str, float]] = {}

#: The start [degC] the candidates are screened from: a tissue's default start
#: (:attr:`lasertwin.physics.tissue.Tissue.initial_temperature_c`), so that the choice is the
#: model's and not the order in which a process meets its specimens.
SCREEN_START_C = float(next(f.default for f in fields(Tissue) if f.name == "initial_temperature_c"))


def scanner_plan(config: Any, zones: RegionZones, n_intervals: int, scanner: ScannerConfig,
                 transmission: float, max_power_w: float, frame_period_s: float) -> ScanPlan:
    """The scanner's plan (:func:`lasertwin.control.region.scanplan.plan_scan`) for ``config`` (a
    :class:`lasertwin.apps.region.trial.RegionConfig`), on
    its model tissue (the specimen type's nominal one), kept for the process.

    Two stages, since screening every candidate of a wide plan is the long part (minutes of CPU)
    and a specimen's start moves only the first seconds of its ramp: the pattern and spot are
    chosen once per model (tissue, region, profile, plan, scanner, beam) from
    :data:`SCREEN_START_C`, and each specimen's own start gets that candidate's design and rate
    (``plan_scan(..., only=)``).

    The mirrors are checked on the drive the bench gives them: ``samples_per_frame`` samples
    per ``frame_period_s`` [s], held as ``scanner.reference_hold`` says
    (:func:`lasertwin.control.region.scancontrol.scanner_feasible` with ``sample_period_s``), not
    the pattern at every servo step, which no bench feeds."""
    ctrl, task, bench = config.controller, config.task, config.bench
    specimen = bench.specimen
    tissue = ctrl.planner_tissue
    if tissue is None:
        tissue = get_tissue(specimen.name) if specimen.name in TISSUE_NAMES else specimen
    boundary = bench.boundary
    sample_period_s = float(frame_period_s) / ctrl.samples_per_frame
    model = repr((tissue, task.region.as_dict(), task.profile, ctrl.scan_plan, n_intervals, boundary, scanner, max_power_w,
                  bench.beam, sample_period_s))
    key = repr((model, specimen.initial_temperature_c))
    hit = _PLANS.get(key)
    if hit is None:
        from lasertwin.physics.bioheat import Boundary

        top = (boundary or Boundary()).top
        feasible = bench_feasible(scanner, bench.beam, sample_period_s)

        def plan(start_c: float, only: tuple[str, float] | None) -> ScanPlan:
            return plan_scan(ctrl.scan_plan, task.region, zones, tissue, n_intervals, boundary, task.profile, start_c,
                             max_power_w, transmission, top.h_w_per_m2_k, feasible, only=only)

        choice = _CHOICES.get(model)
        if choice is None:
            screen = plan(SCREEN_START_C, None)
            choice = (screen.name, screen.spot_radius_m)
            _remember(_CHOICES, model, choice)
            _remember(_PLANS, repr((model, SCREEN_START_C)), screen)
            if specimen.initial_temperature_c == SCREEN_START_C:
                return screen
        hit = plan(specimen.initial_temperature_c, choice)
        hit.notes["screened_from_c"] = SCREEN_START_C
        _remember(_PLANS, key, hit)
    return hit


def _remember(cache: dict, key: str, value: Any) -> None:
    """``cache[key] = value``, the oldest entry dropped past eight (a process meets few models)."""
    if len(cache) >= 8:
        cache.pop(next(iter(cache)))
    cache[key] = value


class ScanFigures:
    """The scanner's stand-in for a ring scan where the task and the result read one: the cycle
    of the figures [s], its one 'ring' at the disc's rim and a time share of 1."""

    def __init__(self, period_s: float) -> None:
        self.period_s = float(period_s)
        self.s_rings = np.array([1.0])
        self.n_rings = 1

    def time_shares(self) -> np.ndarray:
        return np.ones(1)
