"""Controllers of the region task, and the planner on the linear twin.

* :mod:`.scan`: :class:`RingScan`, closed rings about the centroid visited out and back under the
  robot's limits; a ring's dwell share is a distribution knob;
* :mod:`.meanlaw`: :class:`RegionMeanLaw`, the paper's MRAC on the region mean through d_f at
  constant laser power, with per-ring dwell adaptation;
* :mod:`.planner`: :class:`RegionPlanner`, receding-horizon re-planning of the ring powers on the
  camera's band means; its pieces: :mod:`.planconfig` (:class:`PlannerConfig`), :mod:`.bank`
  (:class:`ResponseBank`: the linear model, superposed modal-solver responses), :mod:`.lsq` (the
  rows and the bounded least-squares solve), :mod:`.design` (:func:`design_plan`, the open-loop
  design on the nominal model), :mod:`.modelcheck` (a design run on the model with the moving
  spot), :mod:`.ripple` (the circling spot's swing in closed form);
* :mod:`.patterns`: scan patterns for a galvanometer scanner (rings, spiral, raster, Lissajous),
  their time averages and their swing in closed form; :mod:`.scanplan` (:func:`plan_scan`: the
  pattern, spot, rate and zone powers on the linear twin) and :mod:`.scancontrol`
  (:class:`ScannerController`, the planned pattern on the mirrors with the arm held still);
* :mod:`.controller`: :class:`PlannedController` (the planner's ring powers and dwell on the scan,
  power as the actuator) and :class:`DefocusController` (the ring scan under the defocus law).
"""

from __future__ import annotations

from .controller import DefocusController, PlannedController
from .meanlaw import RegionMeanConfig, RegionMeanLaw
from .planner import Design, PlannerConfig, RegionPlanner, ResponseBank, design_plan
from .scan import RingScan, ScanConfig
from .scancontrol import ScannerController
from .scanplan import ScanPlanConfig, plan_scan

__all__ = ["RingScan", "ScanConfig", "RegionMeanConfig", "RegionMeanLaw", "PlannerConfig", "ResponseBank", "Design",
           "design_plan", "RegionPlanner", "PlannedController", "DefocusController", "ScanPlanConfig", "plan_scan",
           "ScannerController"]
