"""Configuration of the synthetic FLIR A655sc: detector, window modes, lens, imperfections; frames.

Where the values come from
--------------------------
* Detector 640 x 480, 17 um pitch; window modes 640x480 at 50 Hz, 640x240 at 100 Hz (the
  paper's rate, the default), 640x120 at 200 Hz: FLIR A655sc/SC655 datasheet and the lab's
  driver (docs/parameters.md).  The window is a band of detector rows centred on
  the optical axis (rows 120-359 for 640x240, 180-299 for 640x120), as the A655sc's windowing
  centres the readout band.
* Lens: the standard 25 deg lens, f = 24.6 mm (FLIR also sells 15 deg, f = 41.3 mm, and
  45 deg, f = 13.1 mm: :data:`LENS_FOCAL_LENGTHS_M`).  Principal point at the detector centre.
* NETD 30 mK (parameters.md: "< 30 mK"); 10 mK output steps ("TemperatureLinear10mK").
* Emissivity setting 0.95, as an operator would set for wet tissue (parameters.md 0.92-0.98);
  reflected temperature 21 degC (the room of tissue.py).
* Blur 0.5 px: an estimate, not a datasheet figure.  Diffraction at f/1.0 and 10 um gives a
  Gaussian-equivalent sigma ~0.42 lambda N = 4.2 um = 0.25 px; lens aberrations and thermal
  cross-talk of a microbolometer roughly double it.  The pixel aperture (1/12 px^2) is added.
* Calibration bias: FLIR's accuracy class is +-2 degC or +-2 %.  It is OFF by default because
  the paper's RMSE is measured with the same camera that closes the loop: a constant offset of
  the camera is invisible to that metric and would only shift the true temperature.  Set
  ``calibration_bias_sd_k`` (e.g. 1.0: +-2 degC as a 2-sigma bound) to draw one bias per
  camera from the Generator at construction, or ``calibration_bias_k`` for a fixed one.
* Latency 15 ms = 1.5 frame periods at 100 Hz: the frame is read out during the next period,
  then crosses GigE Vision and the driver (a few ms).  An assumption for a GigE camera.
* Drop probability 1e-3: an assumption (an occasional lost GigE frame).
* Detector time constant: 0 (off) by default; a microbolometer's is 8-12 ms (ien.eu, "high-speed
  thermal cameras"; :mod:`lasertwin.physics.camera.lag`).  Off by default so that today's numbers
  stay as they are; 10 ms is the typical value.
* Readings saturate at the ends of the radiance table (-60 and 800 degC).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from lasertwin.common import validate as check
from lasertwin.exceptions import ParameterError
from .sampling import INTERPOLATIONS

__all__ = [
    "DETECTOR_SHAPE_PX",
    "LENS_FOCAL_LENGTHS_M",
    "WindowMode",
    "WINDOW_MODES",
    "PEAK_ESTIMATORS",
    "CameraConfig",
    "Frame",
]

#: The bench's T_peak estimators (:attr:`CameraConfig.peak_estimator`).
PEAK_ESTIMATORS = ("fit", "hottest")
#: Detector (rows, columns).
DETECTOR_SHAPE_PX = (480, 640)
#: FLIR A655sc lenses: name -> focal length [m].
LENS_FOCAL_LENGTHS_M = {"15deg": 41.3e-3, "25deg": 24.6e-3, "45deg": 13.1e-3}


@dataclass(frozen=True)
class WindowMode:
    """A readout window: ``height_px`` detector rows centred on the optical axis, full width."""

    width_px: int
    height_px: int
    frame_rate_hz: float

    @property
    def first_row(self) -> int:
        return (DETECTOR_SHAPE_PX[0] - self.height_px) // 2


#: The A655sc's window modes: name -> WindowMode.
WINDOW_MODES: dict[str, WindowMode] = {
    "640x480": WindowMode(640, 480, 50.0),
    "640x240": WindowMode(640, 240, 100.0),
    "640x120": WindowMode(640, 120, 200.0),
}


@dataclass(frozen=True)
class CameraConfig:
    """Settings of the synthetic A655sc (SI units; the module docstring gives each source).

    Set any imperfection to 0 (``blur_sigma_px``, ``netd_k``, ``quantisation_k``, ``latency_s``,
    ``drop_probability``) to turn it off; :meth:`ideal` turns them all off.
    """

    window: str = "640x240"
    focal_length_m: float = 24.6e-3
    pixel_pitch_m: float = 17e-6
    #: NETD: SD of the white temporal noise of each pixel [K].
    netd_k: float = 0.03
    #: The camera's emissivity setting (the operator's choice for tissue).
    emissivity_setting: float = 0.95
    #: The camera's reflected-temperature setting [degC].
    reflected_temperature_c: float = 21.0
    #: Gaussian PSF of the optics, SD in pixels (the pixel aperture is added to it).
    blur_sigma_px: float = 0.5
    #: Output step [K].
    quantisation_k: float = 0.01
    #: Delay from exposure to arrival at the controller [s].
    latency_s: float = 0.015
    #: Probability that a frame is lost.
    drop_probability: float = 1e-3
    #: Fixed calibration offset added to every reading [K].
    calibration_bias_k: float = 0.0
    #: SD of a per-camera calibration offset drawn once at construction [K] (0: none).
    calibration_bias_sd_k: float = 0.0
    #: Reading of pixels that see beyond the specimen: the table at room temperature [degC].
    background_c: float = 21.0
    #: Side of the square region rendered for the controller [px].
    roi_size_px: int = 24
    #: Sub-pixel rays per pixel side (1: the pixel-centre ray; s > 1 averages s x s rays over
    #: the footprint, for grids with detail finer than a pixel; memory grows as s^2).
    footprint_subsamples: int = 1
    #: How a ray's plane point reads the solver's cell-centre map: "cubic" (4-point Lagrange per
    #: axis; the solver's 0.2 mm core cells make bilinear read a 4 mm spot ~0.06 K low) or
    #: "linear" (bilinear).
    interpolation: str = "cubic"
    #: Thermal time constant of the microbolometer pixels [s] (0: the reading is the scene now).
    detector_time_constant_s: float = 0.0
    #: How the bench reads T_peak from a fresh frame: "fit" (the local polynomial fit at the spot,
    #: :func:`lasertwin.physics.camera.peak_temperature`) or "hottest" (the hottest pixel of the
    #: window rendered for the controller, :func:`lasertwin.physics.camera.hottest_pixel`).
    peak_estimator: str = "fit"

    def __post_init__(self) -> None:
        check.choice("window", self.window, tuple(WINDOW_MODES))
        check.choice("interpolation", self.interpolation, INTERPOLATIONS)
        check.choice("peak_estimator", self.peak_estimator, PEAK_ESTIMATORS)
        check.positive("focal_length_m", self.focal_length_m, "m")
        check.positive("pixel_pitch_m", self.pixel_pitch_m, "m")
        check.non_negative("netd_k", self.netd_k, "K")
        check.in_range("emissivity_setting", self.emissivity_setting, 0.0, 1.0, lo_open=True)
        check.in_range("reflected_temperature_c", self.reflected_temperature_c, -60.0, 800.0, "degC")
        check.in_range("blur_sigma_px", self.blur_sigma_px, 0.0, 5.0, "px")
        check.in_range("quantisation_k", self.quantisation_k, 0.0, 1.0, "K")
        check.in_range("latency_s", self.latency_s, 0.0, 1.0, "s")
        check.in_range("drop_probability", self.drop_probability, 0.0, 1.0, hi_open=True)
        check.in_range("calibration_bias_k", self.calibration_bias_k, -10.0, 10.0, "K")
        check.in_range("calibration_bias_sd_k", self.calibration_bias_sd_k, 0.0, 10.0, "K")
        check.in_range("background_c", self.background_c, -60.0, 800.0, "degC")
        check.in_range("detector_time_constant_s", self.detector_time_constant_s, 0.0, 0.1, "s")
        for name in ("roi_size_px", "footprint_subsamples"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
                raise ParameterError(name, value, "an integer")
        mode = WINDOW_MODES[self.window]
        if not 8 <= self.roi_size_px <= mode.height_px:
            raise ParameterError("roi_size_px", self.roi_size_px, f"[8, {mode.height_px}] px for window {self.window}")
        if not 1 <= self.footprint_subsamples <= 3:
            raise ParameterError("footprint_subsamples", self.footprint_subsamples, "[1, 3]")

    @classmethod
    def ideal(cls, **overrides: Any) -> "CameraConfig":
        """A camera with every imperfection off (emissivity still radiometric: pass
        ``emissivity_true`` equal to ``emissivity_setting`` for a perfect reading)."""
        base: dict[str, Any] = dict(
            netd_k=0.0, blur_sigma_px=0.0, quantisation_k=0.0, latency_s=0.0, drop_probability=0.0,
            detector_time_constant_s=0.0,
        )
        base.update(overrides)
        return cls(**base)


@dataclass(frozen=True)
class Frame:
    """One image as delivered to the controller.

    ``image_c[i, j]`` is detector pixel (row ``row0 + i``, column ``col0 + j``); its ray meets the
    specimen plane at ``plane_xy_m[i, j]`` (specimen frame, [m]); ``on_specimen[i, j]`` is False
    where it sees the table (background).
    """

    image_c: np.ndarray
    exposure_time_s: float
    arrival_time_s: float
    row0: int
    col0: int
    plane_xy_m: np.ndarray
    on_specimen: np.ndarray

    @property
    def shape(self) -> tuple[int, int]:
        return self.image_c.shape  # type: ignore[return-value]
