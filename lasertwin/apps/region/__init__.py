"""Region-heating trials and studies: a bench, the region task and a region controller composed.

* :mod:`.trial`: :class:`RoiConfig` -> :class:`RoiTrial` (bench + task + controller + runner);
* :mod:`.cli`: ``lasertwin roi`` (the study over methods, tissues, drawn specimens) and
  ``lasertwin bench roi``;
* :mod:`.pictures`: dose maps and comparison figures.
"""

from __future__ import annotations

from .cli import add_roi_arguments, run_benchmark, run_roi_from_args, run_roi_study
from .pictures import write_comparison_png, write_dose_png
from .trial import METHODS, RoiConfig, RoiResult, RoiTrial, planner_banks, roi_grid, run_roi_trial

__all__ = ["METHODS", "RoiConfig", "RoiResult", "RoiTrial", "roi_grid", "run_roi_trial", "planner_banks",
           "run_roi_study", "add_roi_arguments", "run_roi_from_args", "run_benchmark", "write_dose_png",
           "write_comparison_png"]
