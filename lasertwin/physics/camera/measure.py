"""The measurements of the paper's Eq. 3 on synthetic camera frames: T_peak and the surface Laplacian.

Measurements of Eq. 3
---------------------
:func:`peak_temperature` and :func:`surface_laplacian` fit a 2-D polynomial (degree 4 by
default: 15 terms) in *plane* coordinates, by least squares, to the pixels whose plane point
lies within ``radius_m`` of the laser spot centre, and read the fit's value at the spot centre
(T_peak) and 2 (a_xx + a_yy) (the Laplacian, K/m^2).  Plane coordinates handle the anisotropic
footprint (at 40 deg tilt a pixel covers 0.24 mm x 0.32 mm).  The spot centre is known to the
controller from the robot's kinematics: it is the point of incidence the paper defines, and a
linear estimator at a known point has no noise bias (the hottest pixel is biased upward by the
noise, and jumps between pixels).  The fit's weights depend only on the geometry, so they are
computed once per (spot, region) and a measurement is a dot product.

Bias of the fit on a Gaussian field T0 + A exp(-2 r^2/W^2) (projection of the omitted r^6 term
onto the fit on a disc of radius rho): T_peak is low by A (rho/W)^6 / 15 and the Laplacian by a
fraction 0.4 (rho/W)^4.  Noise grows as rho shrinks: with NETD 30 mK the SD is 16 mK for T_peak
(rho = 0.9 mm, 36 pixels) and 1.4e5 K/m^2 for the Laplacian (rho = 1.2 mm, 64 pixels; 1 % of
the Laplacian of a 30 K, 4 mm field).  A degree-4 fit needs 30 pixels, so rho >= 0.85 mm.
Measured at the default pose with every imperfection off, A = 30 K, on a solver-like graded
grid (0.2 mm core cells, as bioheat.Grid.graded):

=======  ==============  ==============  ==============================  ==================
W [mm]   T_peak err [K]  Laplacian err   with the default 0.5 px blur    bilinear, no blur
=======  ==============  ==============  ==============================  ==================
1.0      -0.57           -32 %           -3.1 K, -41 %                   -1.4 K, -35 %
1.5      -0.079          -11 %           -1.36 K, -18 %                  -0.49 K, -13 %
2.0      -0.018          -4.1 %          -0.76 K, -9 %                   -0.26 K, -6 %
2.5      -0.006          -1.9 %          -0.49 K, -5 %                   -0.16 K, -3.8 %
4.0      -0.0006         -0.3 %          -0.19 K, -1.7 %                 -0.063 K, -2.2 %
10       -0.0000         -0.01 %         -0.03 K, -0.2 %                 -0.010 K, -2.0 %
=======  ==============  ==============  ==============================  ==================

So T_peak is within 0.02 K and the Laplacian within 5 % for W >= 2 mm (8 px along x, 6 along
y); fields of a few pixels cannot be measured by this camera at 0.35 m.  The blur column is the
camera's own (physical) underestimate of a small hot spot, as a real A655sc shows it: the
controller regulates what the camera reads.
"""

from __future__ import annotations

from typing import Any

from lasertwin.exceptions import ParameterError
from .config import Frame
from .model import ThermalCamera

__all__ = ["PEAK_RADIUS_M", "LAPLACIAN_RADIUS_M", "peak_temperature", "hottest_pixel", "surface_laplacian",
           "measure_eq3"]

#: Default fit radii [m] (see the module docstring for the bias/noise trade).
PEAK_RADIUS_M = 0.9e-3
LAPLACIAN_RADIUS_M = 1.2e-3


def _check_frame(frame: Any, camera: Any) -> None:
    if not isinstance(frame, Frame):
        raise ParameterError("frame", frame, "a camera Frame (not None: a dropped frame has no reading)")
    if not isinstance(camera, ThermalCamera):
        raise ParameterError("camera", camera, "the ThermalCamera that took the frame")


def peak_temperature(
    frame: Frame, spot_xy_m: Any, camera: ThermalCamera, radius_m: float = PEAK_RADIUS_M, degree: int = 4
) -> float:
    """T_peak [degC]: the value at the spot centre of a least-squares 2-D polynomial fitted to
    the pixels whose plane point lies within ``radius_m`` of the spot.

    Raises:
        CameraError: the spot is not in the frame or too few specimen pixels surround it.
    """
    _check_frame(frame, camera)
    flat, w_t, _ = camera.fit_weights(frame, spot_xy_m, radius_m, degree)
    return float(w_t @ frame.image_c.ravel()[flat])


def hottest_pixel(frame: Frame) -> float:
    """T_peak [degC] as the hottest pixel of the frame (the window rendered for the controller):
    the estimator of a camera's own "max" spot meter.  It needs no spot position, but it is the
    largest of many noisy pixels, so it reads high by a few NETD, and it jumps between pixels
    (module docstring).  Only the pixels that see the specimen count (``frame.on_specimen``: the
    table around it is never the spot), and a NaN among them gives NaN (the interlock, which
    reads this too, trips on it)."""
    if not (hasattr(frame, "image_c") and hasattr(frame, "on_specimen")):
        raise ParameterError("frame", frame, "a camera Frame (not None: a dropped frame has no reading)")
    image, mask = frame.image_c, frame.on_specimen
    return float(image.max() if mask.all() else image[mask].max())


def surface_laplacian(
    frame: Frame, spot_xy_m: Any, camera: ThermalCamera, radius_m: float = LAPLACIAN_RADIUS_M, degree: int = 4
) -> float:
    """f(T_surf): the surface Laplacian d2T/dx2 + d2T/dy2 at the spot [K/m^2], as 2 (a_xx + a_yy)
    of a least-squares 2-D polynomial in plane coordinates fitted within ``radius_m``."""
    _check_frame(frame, camera)
    flat, _, w_lap = camera.fit_weights(frame, spot_xy_m, radius_m, degree)
    return float(w_lap @ frame.image_c.ravel()[flat])


def measure_eq3(frame: Frame, spot_xy_m: Any, camera: ThermalCamera) -> tuple[float, float]:
    """(T_peak [degC], f(T_surf) [K/m^2]) at the default radii."""
    return (peak_temperature(frame, spot_xy_m, camera), surface_laplacian(frame, spot_xy_m, camera))
