"""Gaussian beam optics: spot size versus distance (paper Eq. 2) and the footprint of a fibre-tip
pose on the tissue plane.

One concept per module:

* :mod:`lasertwin.physics.optics.beam`    - the Gaussian beam and Eq. 2 (:class:`FocusSetting`);
* :mod:`lasertwin.physics.optics.footprint` - the footprint of a pose on the tissue plane
  (:class:`Footprint`, :class:`BeamMissError`; :class:`PoseFootprints`, one beam's footprints
  on one plane, pose after pose);
* :mod:`lasertwin.physics.optics.cells`   - cell averages of a spot on the solver's grid (:class:`CellEdges`,
  :func:`gaussian_cell_average`, the quadrature panels of tilted spots);
* :mod:`lasertwin.physics.optics.separable` - a cell-averaged map kept as a sum of outer products
  (:class:`SeparableIrradiance`), the solver's cheap form of a circular spot;
* :mod:`lasertwin.physics.optics.fresnel` - the Fresnel reflectance of the tissue surface.

Every name of the former single module is re-exported here (``from lasertwin.physics.optics import X``).
"""

from __future__ import annotations

from .beam import DEFAULT_FOCAL_DISTANCE_M, DEFAULT_POWER_W, DEFAULT_WAIST_M, FAST_PATH_TOLERANCE, MAX_INCIDENCE_ANGLE_RAD, WAVELENGTH_M, BeamMissError, FocusSetting, Footprint, GaussianBeam, default_beam, footprint
from .cells import CellEdges, gaussian_cell_average
from .footprint import PoseFootprints
from .separable import SeparableIrradiance
from .fresnel import REFLECTION_MODES, WATER_REFRACTIVE_INDEX, fresnel_reflectance, normal_reflectance

__all__ = [
    "WAVELENGTH_M",
    "DEFAULT_POWER_W",
    "DEFAULT_WAIST_M",
    "DEFAULT_FOCAL_DISTANCE_M",
    "WATER_REFRACTIVE_INDEX",
    "REFLECTION_MODES",
    "MAX_INCIDENCE_ANGLE_RAD",
    "FAST_PATH_TOLERANCE",
    "BeamMissError",
    "FocusSetting",
    "GaussianBeam",
    "Footprint",
    "PoseFootprints",
    "CellEdges",
    "SeparableIrradiance",
    "default_beam",
    "footprint",
    "gaussian_cell_average",
    "fresnel_reflectance",
    "normal_reflectance",
]
