"""Heating a region of interest by scanning the beam in 3-D (the paper's future work).

One concept per module:

* :mod:`.geometry`: :class:`Region`, a disc or a star-shaped polygon, specimen frame [m].
* :mod:`.scan`: :class:`RingScan`, closed rings about the centroid visited out and back under
  the robot's limits; a ring's dwell share is a distribution knob.
* :mod:`.measurement`: :class:`RegionCamera`, the camera's region, annulus and margin masks.
* :mod:`.defocus`: today's controller, :class:`RoiController`: the paper's MRAC on the region
  mean through d_f at constant laser power, and per-ring dwell adaptation.
* power as an actuator: the laser's limits and slew rate are the bench's
  :class:`lasertwin.bench.LaserConfig` (``RoiConfig.laser``: 30 W, 300 W/s).
* :mod:`.planner`: :class:`RegionPlanner`, receding-horizon re-planning of the ring powers on
  the camera's band means; its pieces: :mod:`.planconfig` (:class:`PlannerConfig`), :mod:`.bank`
  (:class:`ResponseBank`: the linear model, superposed modal-solver responses), :mod:`.lsq` (the
  rows and the bounded least-squares solve), :mod:`.design` (:func:`design_plan`, the open-loop
  design on the nominal model), :mod:`.modelcheck` (a design run on the model with the moving
  spot, for the goal's instantaneous figures).
* :mod:`.controller`: :class:`PlannedController` (the planner's ring powers and dwell on the
  scan, power as the actuator) and :class:`DefocusController` (today's ring scan).
* :mod:`.task`: :class:`RegionTask`, the region task on the shared bench (interlock, faults),
  driven by :func:`lasertwin.runner.run`.
* :mod:`.metrics`, :mod:`.pictures`: the clinician's figures, dose maps, comparison figures.
* :mod:`.trial`: :class:`RoiConfig` -> :class:`RoiTrial` (bench + task + controller + runner).
* :mod:`.cli`: ``lasertwin roi`` (the study over methods, tissues, drawn specimens) and
  ``lasertwin bench roi``.
"""

from __future__ import annotations

import importlib
from typing import Any

from .defocus import RoiControlConfig, RoiController
from .geometry import Region
from .measurement import RegionCamera, RegionMeasurement, RegionZones
from .metrics import goal_met, region_goal, roi_metrics, summary
from .pictures import write_dose_png
from .planner import Design, PlannerConfig, RegionPlanner, ResponseBank, design_plan
from .scan import RingScan, ScanConfig

# The bench-side names load the robot (MuJoCo, Pinocchio): imported on first use, so that the
# geometry, scan and planner import without them.
_LAZY = {
    "RoiConfig": "trial", "RoiResult": "trial", "RoiTrial": "trial", "roi_grid": "trial", "run_roi_trial": "trial",
    "METHODS": "trial", "RegionTask": "task", "PlannedController": "controller", "DefocusController": "controller",
    "run_roi_study": "cli", "add_roi_arguments": "cli", "run_roi_from_args": "cli", "run_benchmark": "cli",
}


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'lasertwin.region' has no attribute {name!r}")
    return getattr(importlib.import_module(f".{module}", __name__), name)


__all__ = [
    "Region",
    "ScanConfig",
    "RoiControlConfig",
    "RoiConfig",
    "RingScan",
    "RegionMeasurement",
    "RegionCamera",
    "RoiController",
    "RoiResult",
    "RoiTrial",
    "roi_grid",
    "roi_metrics",
    "goal_met",
    "summary",
    "run_roi_trial",
    "run_roi_study",
    "write_dose_png",
    "add_roi_arguments",
    "run_roi_from_args",
    "run_benchmark",
    "METHODS",
    "RegionTask",
    "PlannedController",
    "DefocusController",
    "RegionZones",
    "region_goal",
    "PlannerConfig",
    "ResponseBank",
    "Design",
    "design_plan",
    "RegionPlanner",
]
