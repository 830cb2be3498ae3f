"""Heating a region of interest (the paper's future work): the goal, what the camera reads of it,
and the clinician's figures.

* :mod:`.geometry`: :class:`Region`, a disc or a star-shaped polygon, specimen frame [m];
* :mod:`.measurement`: :class:`RegionCamera`, the camera's region, annulus and margin masks, and
  :class:`RegionZones`, the bands the planner closes on;
* :mod:`.task`: :class:`RegionTask`, the region task on the shared bench (interlock, faults);
* :mod:`.metrics`: the goal's figures.

The controllers and the planner are :mod:`lasertwin.control.region`; a whole trial is
:mod:`lasertwin.apps.region`.
"""

from __future__ import annotations

from .geometry import Region
from .measurement import RegionCamera, RegionMeasurement, RegionZones
from .metrics import goal_met, region_goal, region_metrics, summary
from .task import HISTOGRAM_EDGES_C, REGION_COLUMNS, RegionTask

__all__ = ["Region", "RegionCamera", "RegionMeasurement", "RegionZones", "RegionTask", "REGION_COLUMNS",
           "HISTOGRAM_EDGES_C", "goal_met", "region_goal", "region_metrics", "summary"]
