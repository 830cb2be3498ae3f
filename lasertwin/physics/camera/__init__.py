"""Synthetic FLIR A655sc thermal camera, and the measurements of the paper's Eq. 3.

One concept per module:

* :mod:`lasertwin.physics.camera.radiometry` - band Planck radiance and its tables (emissivity and
  reflected ambient are applied in radiance);
* :mod:`lasertwin.physics.camera.sampling`   - interpolation of the solver's cell-centre surface map
  (:func:`sample_surface`, :class:`SurfaceProbe`);
* :mod:`lasertwin.physics.camera.config`     - detector, window modes, lens, imperfections
  (:class:`CameraConfig`, with the source of every value) and :class:`Frame`;
* :mod:`lasertwin.physics.camera.pixelmap`   - where each pixel looks: the rays' plane hits and the
  interpolation weights of the pixel-to-grid map, shared by cameras of the same geometry;
* :mod:`lasertwin.physics.camera.blur`       - the optics' PSF integrated over the pixel aperture;
* :mod:`lasertwin.physics.camera.model`      - :class:`ThermalCamera`: pose, rendering, noise,
  quantisation, latency, dropped frames;
* :mod:`lasertwin.physics.camera.render`     - a frame's compiled passes: the gather, the readout law;
* :mod:`lasertwin.physics.camera.lag`        - the microbolometer pixels' thermal lag (:class:`DetectorLag`);
* :mod:`lasertwin.physics.camera.fit`        - the local polynomial fit of Eq. 3 as pixel weights;
* :mod:`lasertwin.physics.camera.measure`    - T_peak and the surface Laplacian of Eq. 3 from a frame.

Every name of the former single module is re-exported here (``from lasertwin.physics.camera import X``).
"""

from __future__ import annotations

from .config import DETECTOR_SHAPE_PX, LENS_FOCAL_LENGTHS_M, PEAK_ESTIMATORS, WINDOW_MODES, CameraConfig, Frame, WindowMode
from .measure import LAPLACIAN_RADIUS_M, PEAK_RADIUS_M, hottest_pixel, measure_eq3, peak_temperature, surface_laplacian
from .lag import DetectorLag, lag_coefficients, lag_step
from .model import ThermalCamera
from .radiometry import BAND_M, band_radiance, radiance_to_temperature
from .sampling import INTERPOLATIONS, SurfaceProbe, sample_surface

__all__ = [
    "WINDOW_MODES",
    "LENS_FOCAL_LENGTHS_M",
    "DETECTOR_SHAPE_PX",
    "BAND_M",
    "INTERPOLATIONS",
    "PEAK_RADIUS_M",
    "LAPLACIAN_RADIUS_M",
    "WindowMode",
    "CameraConfig",
    "Frame",
    "ThermalCamera",
    "DetectorLag",
    "lag_coefficients",
    "lag_step",
    "band_radiance",
    "radiance_to_temperature",
    "sample_surface",
    "SurfaceProbe",
    "peak_temperature",
    "hottest_pixel",
    "PEAK_ESTIMATORS",
    "surface_laplacian",
    "measure_eq3",
]

