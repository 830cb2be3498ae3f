"""Region-heating trials and studies: a bench, the region task and a region controller composed.

* :mod:`.trial`: :class:`RegionConfig` -> :class:`RegionTrial` (bench + task + controller + runner);
* :mod:`.cli`: ``lasertwin region`` (the study over methods, tissues, drawn specimens) and
  ``lasertwin bench region``;
* :mod:`.scanner`: the scanner method's plan per process (:func:`scanner_plan`);
* :mod:`.pictures`: dose maps and comparison figures.
"""

from __future__ import annotations

from .cli import add_region_arguments, run_benchmark, run_region_from_args, run_region_study
from .pictures import write_comparison_png, write_dose_png
from .trial import (METHODS, REGION_BENCH, RegionConfig, RegionControllerConfig, RegionResult, RegionTaskConfig, RegionTrial,
                    planner_banks, region_grid, run_region_trial)

__all__ = ["METHODS", "REGION_BENCH", "RegionConfig", "RegionTaskConfig", "RegionControllerConfig", "RegionResult", "RegionTrial", "region_grid", "run_region_trial", "planner_banks",
           "run_region_study", "add_region_arguments", "run_region_from_args", "run_benchmark", "write_dose_png",
           "write_comparison_png"]
