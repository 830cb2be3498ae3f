"""Synthetic FLIR A655sc thermal camera, and the measurements of the paper's Eq. 3.

What it models
--------------
A pinhole camera at a pose (MuJoCo convention: rotation columns are the camera's x right, y up,
z backward; it looks along -z) watching the tissue plane.  Each detector pixel's ray meets the
plane; the pixel reads the solver's surface temperature there, interpolated on the solver's
graded cell-centre grid by a tensor-product 4-point (cubic) Lagrange rule (``interpolation=
"linear"``: bilinear; bilinear on the solver's 0.2 mm core cells reads a 4 mm spot 0.06 K low,
the cubic 0.001 K).  The pixel's aperture (0.24 mm x 0.32 mm on the plane at the default pose)
is part of the blur kernel below, which is equivalent for fields smooth on the pixel scale;
for grids with detail finer than a pixel, ``footprint_subsamples`` = s averages s x s
sub-pixel rays over the footprint instead.  Rays that meet the plane beyond the
grid's extent (half a spacing beyond the outer centres) see the table: ``background_c``.

The readings then pass through what a real radiometric camera adds, each configurable in
:class:`CameraConfig` and each drawn from the seeded ``numpy.random.Generator`` given to the
camera:

1. emissivity and reflected ambient, radiometrically: the detector sees the band radiance
   ``eps_true L(T) + (1 - eps_true) L(T_refl_true)`` (L = Planck's law integrated over a flat
   7.5-14 um band; tabulated once) and the camera converts back with its *settings*
   (``emissivity_setting``, ``reflected_temperature_c``).
2. optics blur: a Gaussian PSF of ``blur_sigma_px`` applied in radiance, integrated over the
   square pixel aperture (the erf kernel: variance sigma^2 + 1/12 px^2).
3. a fixed calibration bias (off by default, see below).
4. NETD noise: white Gaussian, SD ``netd_k`` per pixel and frame, drawn only for the pixels
   rendered (the region of interest for the controller).
5. quantisation to ``quantisation_k`` steps.
6. readout latency: a frame reaches the controller ``latency_s`` after its exposure.
7. dropped frames: each frame is lost with probability ``drop_probability``.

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
* Readings saturate at the ends of the radiance table (-60 and 800 degC).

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

Speed
-----
The ray-plane intersections and interpolation weights (cubic by default) of every detector pixel
are computed once per camera; the gather matrix and blur matrices of a region are cached, so a
frame of the controller's small region costs far less than a full window (``lasertwin bench
camera`` prints both; the README keeps the figures).
"""

from __future__ import annotations

import bisect

import math
import time as _time
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import sparse
from scipy.special import ndtr

try:  # the kernel behind csr_matrix @ vector, called without scipy's per-call dispatch
    from scipy.sparse._sparsetools import csr_matvec as _csr_matvec
except ImportError:  # pragma: no cover - a private name; fall back to the public product
    _csr_matvec = None

from . import _validate as check
from .exceptions import CameraError, ParameterError
from .layout import TissuePlane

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
    "band_radiance",
    "radiance_to_temperature",
    "sample_surface",
    "SurfaceProbe",
    "peak_temperature",
    "surface_laplacian",
    "measure_eq3",
]

#: Detector (rows, columns).
DETECTOR_SHAPE_PX = (480, 640)
#: Spectral band of the A655sc [m] (flat response assumed).
BAND_M = (7.5e-6, 14.0e-6)
#: FLIR A655sc lenses: name -> focal length [m].
LENS_FOCAL_LENGTHS_M = {"15deg": 41.3e-3, "25deg": 24.6e-3, "45deg": 13.1e-3}

_H = 6.62607015e-34  # Planck constant [J s]
_C = 299792458.0  # speed of light [m/s]
_KB = 1.380649e-23  # Boltzmann constant [J/K]
_KELVIN = 273.15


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


# ----------------------------------------------------------------------------------------------
# Radiometry
# ----------------------------------------------------------------------------------------------


def band_radiance(temperature_c: Any) -> np.ndarray:
    """Blackbody radiance in the 7.5-14 um band [W/(m^2 sr)] at ``temperature_c`` [degC].

    Planck's law integrated by 48-point Gauss-Legendre quadrature (the integrand is smooth over
    the band: relative error < 1e-12).  Exact but slow; the camera uses a table built from it.
    """
    t_k = np.asarray(temperature_c, dtype=np.float64) + _KELVIN
    if np.any(~np.isfinite(t_k)) or np.any(t_k <= 0.0):
        raise ParameterError("temperature_c", temperature_c, "finite values > -273.15 [degC]")
    nodes, weights = np.polynomial.legendre.leggauss(48)
    lo, hi = BAND_M
    lam = 0.5 * (hi - lo) * nodes + 0.5 * (hi + lo)
    w = 0.5 * (hi - lo) * weights
    x = (_H * _C / (lam * _KB))[None, :] / t_k.reshape(-1, 1)
    spectral = 2.0 * _H * _C**2 / lam**5 / np.expm1(x)
    return (spectral @ w).reshape(t_k.shape)


class _RadianceTable:
    """L(T) on a uniform T grid and its inverse on a uniform grid in q = L^(1/4) (T(q) is nearly
    linear, so linear interpolation in q is accurate to ~1e-6 K)."""

    T_MIN_C = -60.0
    T_MAX_C = 800.0

    def __init__(self) -> None:
        step = 0.05
        self.t0 = self.T_MIN_C
        self.t_grid = np.arange(self.T_MIN_C, self.T_MAX_C + 0.5 * step, step)
        self.inv_dt = 1.0 / step
        self.l_grid = band_radiance(self.t_grid)
        q = np.sqrt(np.sqrt(self.l_grid))
        self.q0 = float(q[0])
        n_q = 40001
        q_grid = np.linspace(q[0], q[-1], n_q)
        self.inv_dq = (n_q - 1) / (q[-1] - q[0])
        t_of_q = np.interp(q_grid, q, self.t_grid)
        # One Newton step on the exact L removes the piecewise-linear error of the T table.
        l_target = q_grid**4
        lt = band_radiance(t_of_q)
        dldt = (band_radiance(t_of_q + 1e-3) - band_radiance(t_of_q - 1e-3)) / 2e-3
        self.t_of_q = t_of_q - (lt - l_target) / dldt
        self.t_of_q[0], self.t_of_q[-1] = self.T_MIN_C, self.T_MAX_C
        self.dt_of_q = np.diff(self.t_of_q)
        self.n_t = self.t_grid.size
        self.n_q = n_q

    def temperature(self, l: np.ndarray) -> np.ndarray:
        pos = np.sqrt(np.sqrt(np.maximum(l, 0.0)))
        pos -= self.q0
        pos *= self.inv_dq
        np.clip(pos, 0.0, self.n_q - 1.000001, out=pos)
        i = pos.astype(np.intp)
        pos -= i
        return self.t_of_q[i] + pos * self.dt_of_q[i]


class _UniformTable:
    """Piecewise-linear y(x) on a uniform grid in x (or in x^(1/4) if ``root4``), held flat beyond
    its ends (saturation)."""

    def __init__(self, x0: float, inv_dx: float, values: np.ndarray, root4: bool = False) -> None:
        self.x0 = x0
        self.inv_dx = inv_dx
        self.values = np.ascontiguousarray(values, dtype=np.float64)
        self.slopes = np.append(np.diff(self.values), 0.0)
        self.top = values.size - 1.000001
        self.root4 = root4

    def __call__(self, x: np.ndarray) -> np.ndarray:
        if self.root4:
            x = np.sqrt(np.sqrt(np.maximum(x, 0.0)))
        pos = x * self.inv_dx
        pos -= self.x0 * self.inv_dx
        np.maximum(pos, 0.0, out=pos)
        np.minimum(pos, self.top, out=pos)
        i = pos.astype(np.intp)
        pos -= i
        pos *= self.slopes.take(i)
        pos += self.values.take(i)
        return pos


_TABLE: _RadianceTable | None = None


def _table() -> _RadianceTable:
    global _TABLE
    if _TABLE is None:
        _TABLE = _RadianceTable()
    return _TABLE


def radiance_to_temperature(radiance_w_per_m2_sr: Any) -> np.ndarray:
    """Inverse of :func:`band_radiance` [degC] (tabulated; saturates at -60 and 800 degC)."""
    return _table().temperature(np.array(radiance_w_per_m2_sr, dtype=np.float64, ndmin=1)).reshape(
        np.shape(radiance_w_per_m2_sr)
    )


# ----------------------------------------------------------------------------------------------
# Surface sampling
# ----------------------------------------------------------------------------------------------


def _grid_extent(centres: np.ndarray) -> tuple[float, float]:
    # Cell edges are not passed; half the first/last centre spacing beyond the outer centres.
    return (
        float(centres[0] - 0.5 * (centres[1] - centres[0])),
        float(centres[-1] + 0.5 * (centres[-1] - centres[-2])),
    )


INTERPOLATIONS = ("cubic", "linear")


def _gather(mat: sparse.csr_matrix, v: np.ndarray) -> np.ndarray:
    """``mat @ v`` for a float64 CSR matrix and a contiguous float64 vector: the same kernel that
    scipy's product calls (so the same numbers), without its dispatch (~10 us per frame)."""
    m, n = mat.shape
    if (
        _csr_matvec is None or mat.format != "csr" or mat.dtype != np.float64 or v.dtype != np.float64
        or v.shape != (n,) or not v.flags.c_contiguous
    ):
        return mat @ v
    out = np.zeros(m)
    _csr_matvec(m, n, mat.indptr, mat.indices, mat.data, v, out)
    return out


def _axis_weights(centres: np.ndarray, p: np.ndarray, order: int) -> tuple[np.ndarray, np.ndarray]:
    """Node indices (order, n) and Lagrange weights (order, n) of 1-D interpolation through the
    ``order`` centres around each point (2: linear; 4: cubic, the two nearest centres on each
    side, shifted inward at the ends); held flat beyond the outer centres."""
    n = centres.size
    order = min(order, n)
    q = np.clip(p, centres[0], centres[-1])
    i = np.searchsorted(centres, q, side="right") - 1
    start = np.clip(i - (order // 2 - 1), 0, n - order)
    idx = start[None, :] + np.arange(order)[:, None]
    nodes = centres[idx]
    w = np.ones_like(nodes)
    for j in range(order):
        for k in range(order):
            if k != j:
                w[j] *= (q - nodes[k]) / (nodes[j] - nodes[k])
    return idx, w


def _interpolation_weights(
    x_c: np.ndarray, y_c: np.ndarray, px: np.ndarray, py: np.ndarray, method: str = "cubic"
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Flat indices (K, n), weights (K, n) into an (nx, ny) C-order grid, and the inside mask."""
    order = 4 if method == "cubic" else 2
    ix, wx = _axis_weights(x_c, px, order)
    iy, wy = _axis_weights(y_c, py, order)
    ny = y_c.size
    idx = (ix[:, None, :] * ny + iy[None, :, :]).reshape(-1, px.size)
    w = (wx[:, None, :] * wy[None, :, :]).reshape(-1, px.size)
    x_lo, x_hi = _grid_extent(x_c)
    y_lo, y_hi = _grid_extent(y_c)
    inside = (px >= x_lo) & (px <= x_hi) & (py >= y_lo) & (py <= y_hi)
    return idx, w, inside


def _check_grid(x_centres_m: Any, y_centres_m: Any) -> tuple[np.ndarray, np.ndarray]:
    out = []
    for name, c in (("x_centres_m", x_centres_m), ("y_centres_m", y_centres_m)):
        arr = check.array(name, c, (None,), unit="m")
        if arr.size < 2 or np.any(np.diff(arr) <= 0.0):
            raise ParameterError(name, f"array of {arr.size} values", "at least 2 strictly increasing values [m]")
        out.append(arr)
    return out[0], out[1]


def sample_surface(
    x_centres_m: Any, y_centres_m: Any, surface_c: Any, points_xy_m: Any, method: str = "cubic"
) -> np.ndarray:
    """Value of a cell-centre surface map at specimen points, interpolated as the camera does.

    Args:
        x_centres_m, y_centres_m: cell centres (nx,), (ny,), strictly increasing [m].
        surface_c: (nx, ny) values (e.g. degC).
        points_xy_m: (2,) or (n, 2) specimen-plane points [m]; between the outer centres and the
            grid's edge the value is held flat.
        method: "cubic" (tensor-product 4-point Lagrange on the graded grid: exact for cubics
            per axis, error O(h^4)) or "linear" (bilinear, error h^2/8 |T''|).

    Returns:
        a float for a single point, else an (n,) array.

    Raises:
        ParameterError: a point lies outside the grid's extent.
    """
    x_c, y_c = _check_grid(x_centres_m, y_centres_m)
    surf = check.array("surface_c", surface_c, (x_c.size, y_c.size))
    pts = check.array("points_xy_m", points_xy_m, unit="m")
    single = pts.shape == (2,)
    pts = pts.reshape(-1, 2) if single or (pts.ndim == 2 and pts.shape[1] == 2) else None
    if pts is None:
        raise ParameterError("points_xy_m", f"array of shape {np.shape(points_xy_m)}", "shape (2,) or (n, 2)")
    check.choice("method", method, INTERPOLATIONS)
    idx, w, inside = _interpolation_weights(x_c, y_c, pts[:, 0], pts[:, 1], method)
    if not np.all(inside):
        bad = pts[~inside][0]
        x_lo, x_hi = _grid_extent(x_c)
        y_lo, y_hi = _grid_extent(y_c)
        raise ParameterError(
            "points_xy_m", bad.tolist(), f"points inside x [{x_lo:g}, {x_hi:g}], y [{y_lo:g}, {y_hi:g}] [m]"
        )
    vals = np.einsum("kn,kn->n", surf.ravel()[idx], w)
    return float(vals[0]) if single else vals


class SurfaceProbe:
    """:func:`sample_surface` at one moving point, cheap enough for every step of a trial (the
    twin reads the true spot temperature 100 times a second): the same Lagrange weights, computed
    for a single point without array overhead.

    Args:
        x_centres_m, y_centres_m: cell centres (nx,), (ny,), strictly increasing [m].
        method: "cubic" or "linear", as :func:`sample_surface`.
    """

    def __init__(self, x_centres_m: Any, y_centres_m: Any, method: str = "cubic") -> None:
        self._x, self._y = _check_grid(x_centres_m, y_centres_m)
        self._xl, self._yl = self._x.tolist(), self._y.tolist()
        self._method = check.choice("method", method, INTERPOLATIONS)
        self._order = 4 if method == "cubic" else 2
        self._extent = (_grid_extent(self._x), _grid_extent(self._y))

    def _axis(self, c: list[float], p: float) -> tuple[int, list[float]]:
        n = len(c)
        order = min(self._order, n)
        q = min(max(p, c[0]), c[-1])
        i = bisect.bisect_right(c, q) - 1
        start = min(max(i - (order // 2 - 1), 0), n - order)
        nodes = c[start : start + order]
        w = []
        for j in range(order):
            v = 1.0
            for k in range(order):
                if k != j:
                    v *= (q - nodes[k]) / (nodes[j] - nodes[k])
            w.append(v)
        return start, w

    def __call__(self, surface_c: np.ndarray, point_xy_m: Any) -> float:
        """Value of ``surface_c`` (nx, ny) at ``point_xy_m`` (2,) [m]."""
        if type(point_xy_m) is np.ndarray and point_xy_m.dtype == np.float64 and point_xy_m.shape == (2,):
            px, py = point_xy_m.tolist()  # the loop's case: a footprint's centre_m
        else:
            px, py = (float(v) for v in np.asarray(point_xy_m, dtype=np.float64).reshape(2))
        (x_lo, x_hi), (y_lo, y_hi) = self._extent
        if not (x_lo <= px <= x_hi and y_lo <= py <= y_hi):
            raise ParameterError(
                "points_xy_m", [px, py], f"points inside x [{x_lo:g}, {x_hi:g}], y [{y_lo:g}, {y_hi:g}] [m]"
            )
        if np.shape(surface_c) != (self._x.size, self._y.size):
            raise ParameterError("surface_c", f"array of shape {np.shape(surface_c)}", f"shape ({self._x.size}, {self._y.size})")
        i0, wx = self._axis(self._xl, px)
        j0, wy = self._axis(self._yl, py)
        block = surface_c[i0 : i0 + len(wx), j0 : j0 + len(wy)].tolist()
        # A fixed-order sum in Python floats: a BLAS product of these tiny arrays may pick its
        # kernel by memory alignment and differ in the last bits between processes, which would
        # make reruns of a trial differ in the true temperature.
        total = 0.0
        for a, row in zip(wx, block):
            acc = 0.0
            for b, v in zip(wy, row):
                acc += b * v
            total += a * acc
        return total


# ----------------------------------------------------------------------------------------------
# Configuration and frames
# ----------------------------------------------------------------------------------------------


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

    def __post_init__(self) -> None:
        check.choice("window", self.window, tuple(WINDOW_MODES))
        check.choice("interpolation", self.interpolation, INTERPOLATIONS)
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
            netd_k=0.0, blur_sigma_px=0.0, quantisation_k=0.0, latency_s=0.0, drop_probability=0.0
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


# ----------------------------------------------------------------------------------------------
# The camera
# ----------------------------------------------------------------------------------------------


def _blur_kernel(sigma_px: float, box: bool) -> np.ndarray:
    if sigma_px <= 0.0:
        return np.ones(1)
    radius = int(math.ceil(3.0 * sigma_px + 0.5))
    k = np.arange(-radius, radius + 1, dtype=np.float64)
    if box:  # Gaussian PSF integrated over the square pixel aperture
        w = ndtr((k + 0.5) / sigma_px) - ndtr((k - 0.5) / sigma_px)
    else:
        w = np.exp(-0.5 * (k / sigma_px) ** 2)
    return w / w.sum()


#: Pixel-to-grid maps of the last cameras built (ThermalCamera._cached_mapping).
_MAPPINGS: OrderedDict[tuple, tuple] = OrderedDict()


class ThermalCamera:
    """The A655sc at a fixed pose, looking at a fixed solver grid.

    Args:
        config: a :class:`CameraConfig`.
        position_m: optical centre in the world (3,) [m].
        rotation: (3, 3), columns camera x (right), y (up), z (backward) in the world.
        plane: the tissue plane (:func:`lasertwin.layout.default_tissue_plane`).
        x_centres_m, y_centres_m: the solver's surface cell centres, specimen frame [m].
        rng: the Generator every random draw comes from.
        emissivity_true: the specimen's LWIR emissivity (tissue.py), in (0, 1].
        reflected_true_c: the true temperature of the surroundings reflected by the tissue
            [degC]; None: equal to the camera's setting.

    The pixel-to-grid mapping (ray-plane intersections and interpolation weights) is computed
    once here for the whole detector.
    """

    def __init__(
        self,
        config: CameraConfig,
        position_m: Any,
        rotation: Any,
        plane: TissuePlane,
        x_centres_m: Any,
        y_centres_m: Any,
        rng: np.random.Generator,
        emissivity_true: float = 0.95,
        reflected_true_c: float | None = None,
    ) -> None:
        if not isinstance(config, CameraConfig):
            raise ParameterError("config", config, "a CameraConfig")
        pos = check.array("position_m", position_m, (3,), unit="m")
        rot = check.array("rotation", rotation, (3, 3))
        if not np.allclose(rot.T @ rot, np.eye(3), atol=1e-9) or np.linalg.det(rot) < 0:
            raise ParameterError("rotation", rot.tolist(), "a proper rotation matrix (R^T R = I, det +1)")
        if not isinstance(plane, TissuePlane):
            raise ParameterError("plane", plane, "a lasertwin.layout.TissuePlane")
        x_c, y_c = _check_grid(x_centres_m, y_centres_m)
        if not isinstance(rng, np.random.Generator):
            raise ParameterError("rng", rng, "a numpy.random.Generator")
        eps_true = check.in_range("emissivity_true", emissivity_true, 0.0, 1.0, lo_open=True)
        refl_true = (
            config.reflected_temperature_c
            if reflected_true_c is None
            else check.in_range("reflected_true_c", reflected_true_c, -60.0, 800.0, "degC")
        )
        height_c = float(np.dot(plane.normal, pos - plane.origin_m))
        if height_c <= 0.0:
            raise ParameterError("position_m", pos.tolist(), "a point above the tissue plane (on its normal's side)")

        self.config = config
        self.position_m = pos
        self.rotation = rot
        self.plane = plane
        self.x_centres_m = x_c
        self.y_centres_m = y_c
        self.rng = rng
        self.emissivity_true = eps_true
        self.reflected_true_c = float(refl_true)
        self.mode = WINDOW_MODES[config.window]
        self.window_rows = (self.mode.first_row, self.mode.first_row + self.mode.height_px)
        self.bias_k = config.calibration_bias_k + (
            float(rng.normal(0.0, config.calibration_bias_sd_k)) if config.calibration_bias_sd_k > 0 else 0.0
        )

        table = _table()
        l_refl_true = float(band_radiance(self.reflected_true_c))
        l_refl_set = float(band_radiance(config.reflected_temperature_c))
        radiometric = not (
            eps_true == config.emissivity_setting and self.reflected_true_c == config.reflected_temperature_c
        )
        # The detector sees L_det = eps_t L(T) + (1 - eps_t) L(T_refl_true); the camera inverts with
        # its settings: L(T_read) = (L_det - (1 - eps_s) L(T_refl_set)) / eps_s.  Tabulated once per
        # camera: T -> L_det on the uniform T grid, L_det -> T_read on a uniform grid in L_det^(1/4),
        # and their composition g(T) = T_read (used when there is no blur to apply in between).
        eps_s = config.emissivity_setting
        l_det = eps_true * table.l_grid + (1.0 - eps_true) * l_refl_true
        self._to_detector = _UniformTable(table.t0, table.inv_dt, l_det)
        q = np.linspace(l_det[0] ** 0.25, l_det[-1] ** 0.25, table.n_q)
        t_read = table.temperature((q**4 - (1.0 - eps_s) * l_refl_set) / eps_s)
        self._from_detector = _UniformTable(float(q[0]), (q.size - 1) / (q[-1] - q[0]), t_read, root4=True)
        if radiometric:
            g = table.temperature((l_det - (1.0 - eps_s) * l_refl_set) / eps_s)
            self._reading: _UniformTable | None = _UniformTable(table.t0, table.inv_dt, g)
        else:
            self._reading = None

        s = config.footprint_subsamples
        self._kernel = _blur_kernel(config.blur_sigma_px, box=(s == 1))
        self._margin = (self._kernel.size - 1) // 2
        self._cached_mapping(s)
        self._roi_cache: OrderedDict[tuple, tuple] = OrderedDict()
        self._fit_cache: OrderedDict[tuple, tuple] = OrderedDict()
        self._pending: list[Frame] = []
        self._spot_key: tuple[float, float] | None = None
        self._spot_value: tuple[np.ndarray, float, float] = (np.zeros(2), 0.0, 0.0)

    def radiometry(self) -> tuple[Any, Any, Any, np.ndarray]:
        """The camera's own tables, for renderers of a few pixels (lasertwin.reduced_camera): (T [degC] -> detector radiance, detector radiance -> reading [degC], T -> reading without blur or None if the reading is T, the 1-D blur kernel)."""
        return self._to_detector, self._from_detector, self._reading, self._kernel

    # -- geometry ------------------------------------------------------------------------------

    @property
    def frame_rate_hz(self) -> float:
        return self.mode.frame_rate_hz

    @property
    def frame_period_s(self) -> float:
        return 1.0 / self.mode.frame_rate_hz

    @property
    def principal_point_px(self) -> tuple[float, float]:
        """(u, v) of the optical axis: the detector centre."""
        return (0.5 * (DETECTOR_SHAPE_PX[1] - 1), 0.5 * (DETECTOR_SHAPE_PX[0] - 1))

    def _rays(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        cu, cv = self.principal_point_px
        p = self.config.pixel_pitch_m
        d_cam = np.stack([(u - cu) * p, -(v - cv) * p, np.full(np.shape(u), -self.config.focal_length_m)], -1)
        return d_cam @ self.rotation.T

    def _intersect(self, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Specimen (x, y) of each pixel ray's plane hit [m] and the mask of rays that hit it."""
        d = self._rays(u, v)
        n = self.plane.normal
        denom = d @ n
        t = np.dot(self.plane.origin_m - self.position_m, n) / np.where(denom < 0, denom, -1.0)
        hit = (denom < -1e-12) & (t > 0)
        pts = self.position_m + np.where(hit, t, 0.0)[..., None] * d
        xy = self.plane.to_specimen(pts)[..., :2]
        return xy, hit

    def _cached_mapping(self, s: int) -> None:
        """The pixel-to-grid map, shared (read-only) by cameras of the same geometry: a study or
        an environment builds the same camera for every trial, and the map is its costly part."""
        key = (self.config, s, self.position_m.tobytes(), self.rotation.tobytes(), self.plane.origin_m.tobytes(),
               self.plane.rotation.tobytes(), self.x_centres_m.tobytes(), self.y_centres_m.tobytes())
        names = ("plane_xy_m", "on_specimen", "_map_row0", "_idx", "_w", "_bg_w")
        if key not in _MAPPINGS:
            self._build_mapping(s)
            for name in ("_idx", "_w", "_bg_w"):
                getattr(self, name).flags.writeable = False
            _MAPPINGS[key] = tuple(getattr(self, n) for n in names)
            while len(_MAPPINGS) > 2:  # ~20 MB each
                _MAPPINGS.popitem(last=False)
        for name, value in zip(names, _MAPPINGS[key]):
            setattr(self, name, value)

    def _build_mapping(self, s: int) -> None:
        rows, cols = DETECTOR_SHAPE_PX
        v, u = np.meshgrid(np.arange(rows, dtype=np.float64), np.arange(cols, dtype=np.float64), indexing="ij")
        xy, hit = self._intersect(u, v)
        x_lo, x_hi = _grid_extent(self.x_centres_m)
        y_lo, y_hi = _grid_extent(self.y_centres_m)
        self.plane_xy_m = xy  # (rows, cols, 2), the whole detector
        self.on_specimen = hit & (xy[..., 0] >= x_lo) & (xy[..., 0] <= x_hi) & (xy[..., 1] >= y_lo) & (xy[..., 1] <= y_hi)
        # Interpolation weights only for the window's rows (and the blur margin): int32 indices
        # and float32 weights (1e-7 relative: < 1e-5 K) keep a cubic map at ~20 MB.
        m = self._margin
        ra, rb = max(self.window_rows[0] - m, 0), min(self.window_rows[1] + m, rows)
        self._map_row0 = ra
        u, v = u[ra:rb], v[ra:rb]
        idx_all, w_all, inside_all = [], [], []
        offsets = (np.arange(s) + 0.5) / s - 0.5
        for du in offsets:
            for dv in offsets:
                if s == 1:
                    sxy, shit = xy[ra:rb], hit[ra:rb]
                else:
                    sxy, shit = self._intersect(u + du, v + dv)
                idx, w, inside = _interpolation_weights(
                    self.x_centres_m, self.y_centres_m, sxy[..., 0].ravel(), sxy[..., 1].ravel(), self.config.interpolation
                )
                ok = inside & shit.ravel()
                idx_all.append(np.where(ok, idx, 0).astype(np.int32))
                w_all.append((np.where(ok, w, 0.0) / (s * s)).astype(np.float32))
                inside_all.append(ok)
        self._idx = np.concatenate(idx_all).reshape(-1, rb - ra, cols)  # (K, rows of the map, cols)
        self._w = np.concatenate(w_all).reshape(-1, rb - ra, cols)
        frac_in = np.mean(np.stack(inside_all), axis=0).reshape(rb - ra, cols)
        self._bg_w = 1.0 - frac_in
        # Frames hand out views of these maps: keep them read-only.
        self.plane_xy_m.flags.writeable = False
        self.on_specimen.flags.writeable = False

    def project(self, points_specimen_xy_m: Any) -> np.ndarray:
        """Pixel coordinates (u = column, v = row; pixel centres at integers) of specimen-plane
        points (2,) or (n, 2) [m]; NaN for points behind the camera."""
        pts = check.array("points_specimen_xy_m", points_specimen_xy_m, unit="m")
        single = pts.shape == (2,)
        if not (single or (pts.ndim == 2 and pts.shape[1] == 2)):
            raise ParameterError("points_specimen_xy_m", f"array of shape {pts.shape}", "shape (2,) or (n, 2)")
        pts = pts.reshape(-1, 2)
        world = self.plane.to_world(np.column_stack([pts, np.zeros(len(pts))]))
        cam = (world - self.position_m) @ self.rotation
        depth = -cam[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            f_px = self.config.focal_length_m / self.config.pixel_pitch_m
            cu, cv = self.principal_point_px
            u = np.where(depth > 0, cu + f_px * cam[:, 0] / depth, np.nan)
            v = np.where(depth > 0, cv - f_px * cam[:, 1] / depth, np.nan)
        out = np.column_stack([u, v])
        return out[0] if single else out

    def _spot_pixel(self, spot_xy_m: Any) -> tuple[np.ndarray, float, float]:
        # The spot rarely moves (the fibre moves along its axis): reuse the last checked projection.
        try:
            key = (float(spot_xy_m[0]), float(spot_xy_m[1])) if len(spot_xy_m) == 2 else None
        except (TypeError, ValueError, IndexError):
            key = None
        if key is not None and key == self._spot_key:
            return self._spot_value
        out = self._spot_pixel_checked(spot_xy_m)
        self._spot_key, self._spot_value = key, out
        return out

    def _spot_pixel_checked(self, spot_xy_m: Any) -> tuple[np.ndarray, float, float]:
        spot = check.array("spot_xy_m", spot_xy_m, (2,), unit="m")
        u, v = self.project(spot)
        r_lo, r_hi = self.window_rows
        if not (np.isfinite(u) and -0.5 <= u <= DETECTOR_SHAPE_PX[1] - 0.5 and -0.5 <= v <= DETECTOR_SHAPE_PX[0] - 0.5):
            raise CameraError(f"spot {spot.tolist()} m is outside the camera's field of view (pixel u={u:.1f}, v={v:.1f})")
        if not r_lo - 0.5 <= v <= r_hi - 0.5:
            raise CameraError(
                f"spot {spot.tolist()} m images at row {v:.1f}, outside the {self.config.window} window "
                f"(rows {r_lo}-{r_hi - 1})"
            )
        if not self.on_specimen[int(round(v)), int(round(u))]:
            raise CameraError(f"spot {spot.tolist()} m is outside the imaged specimen")
        return spot, float(u), float(v)

    def roi_origin(self, spot_xy_m: Any) -> tuple[int, int]:
        """(row0, col0) of the controller's region around the spot (kept inside the window)."""
        _, u, v = self._spot_pixel(spot_xy_m)
        return self._roi_origin_px(u, v)

    def _roi_origin_px(self, u: float, v: float) -> tuple[int, int]:
        n = self.config.roi_size_px
        r_lo, r_hi = self.window_rows
        row0 = min(max(int(round(v)) - n // 2, r_lo), r_hi - n)
        col0 = min(max(int(round(u)) - n // 2, 0), DETECTOR_SHAPE_PX[1] - n)
        return row0, col0

    # -- rendering -----------------------------------------------------------------------------

    def _blur_matrix(self, first: int, n_out: int, lo: int, hi: int) -> np.ndarray:
        """(n_out, hi - lo) matrix applying the kernel along one axis, edge-replicated at the
        detector's borders (the scene beyond the last pixel is taken equal to it)."""
        k = self._kernel
        m = self._margin
        mat = np.zeros((n_out, hi - lo))
        for i in range(n_out):
            src = np.clip(first + i - m + np.arange(k.size), lo, hi - 1) - lo
            np.add.at(mat[i], src, k)
        return mat

    def _block(self, row0: int, col0: int, n_rows: int, n_cols: int) -> tuple:
        """Cached gather arrays of a block plus the blur margin (clipped to the detector)."""
        key = (row0, col0, n_rows, n_cols)
        hit = self._roi_cache.get(key)
        if hit is not None:
            self._roi_cache.move_to_end(key)
            return hit
        m = self._margin
        rows, cols = DETECTOR_SHAPE_PX
        ra, rb = max(row0 - m, 0), min(row0 + n_rows + m, rows)
        ca, cb = max(col0 - m, 0), min(col0 + n_cols + m, cols)
        k = self._idx.shape[0]
        ma, mb = ra - self._map_row0, rb - self._map_row0
        small = n_rows * n_cols <= 64 * 64
        idx = self._idx[:, ma:mb, ca:cb].reshape(k, -1)
        w = self._w[:, ma:mb, ca:cb].reshape(k, -1)
        # A CSR matrix (pixels x cells) is the fastest gather, for a ROI and a full frame alike
        # (a full 640 x 240 window with the cubic rule: 2.5 M entries, 30 MB, ~1.5 ms per frame).
        n_px = idx.shape[1]
        gather = sparse.csr_matrix(
            (w.T.astype(np.float64).ravel(), idx.T.ravel(), np.arange(0, k * n_px + 1, k)),
            shape=(n_px, self.x_centres_m.size * self.y_centres_m.size),
        )
        bg = np.ascontiguousarray(self._bg_w[ma:mb, ca:cb].ravel())
        bg_term = bg * self.config.background_c if np.any(bg > 0) else None
        if m == 0:
            blur = None
        elif small:  # small blocks: two tiny matrix products are fastest
            blur = (self._blur_matrix(row0, n_rows, ra, rb), self._blur_matrix(col0, n_cols, ca, cb).T.copy())
        else:  # large blocks: separable convolution, edge-replicated beyond the detector
            pad = ((ra - (row0 - m), (row0 + n_rows + m) - rb), (ca - (col0 - m), (col0 + n_cols + m) - cb))
            blur = (pad, n_rows, n_cols)
        entry = (gather, bg_term, (rb - ra, cb - ca), blur)
        self._roi_cache[key] = entry
        if len(self._roi_cache) > 8:
            self._roi_cache.popitem(last=False)
        return entry

    def _convolve(self, l: np.ndarray, pad: tuple, n_rows: int, n_cols: int) -> np.ndarray:
        if pad != ((0, 0), (0, 0)):
            l = np.pad(l, pad, mode="edge")
        k = self._kernel
        acc = k[0] * l[0:n_rows]
        for j in range(1, k.size):
            acc += k[j] * l[j : j + n_rows]
        out = k[0] * acc[:, 0:n_cols]
        for j in range(1, k.size):
            out += k[j] * acc[:, j : j + n_cols]
        return out

    def _render(self, surf_flat: np.ndarray, row0: int, col0: int, n_rows: int, n_cols: int) -> np.ndarray:
        """Noise-free, unquantised reading [degC] of a block (blur and radiometry applied)."""
        gather, bg_term, shape, blur = self._block(row0, col0, n_rows, n_cols)
        t = _gather(gather, surf_flat)
        if bg_term is not None:
            t += bg_term
        if not np.isfinite(t.sum()):
            raise ParameterError("surface_c", "array with non-finite values in view", "finite values [degC]")
        t = t.reshape(shape)
        if blur is not None:  # the PSF spreads radiance, not temperature
            if len(blur) == 2:
                return self._from_detector(blur[0] @ self._to_detector(t) @ blur[1])
            return self._from_detector(self._convolve(self._to_detector(t), *blur))
        if self._reading is not None:
            return self._reading(t)
        return t

    def expose(
        self, time_s: float, surface_c: Any, spot_xy_m: Any = None, full: bool = False
    ) -> Frame | None:
        """Take one exposure at ``time_s`` of the surface map ``surface_c`` (nx, ny) [degC].

        Returns the region of ``roi_size_px`` around the projected spot (``spot_xy_m`` required),
        or the whole window if ``full``; None when the frame is dropped.  The frame is also queued
        for :meth:`receive`.

        Raises:
            CameraError: the spot is outside the field of view, the window or the specimen.
        """
        t_s = check.finite("time_s", time_s, "s")
        nx, ny = self.x_centres_m.size, self.y_centres_m.size
        if not isinstance(surface_c, np.ndarray) or surface_c.shape != (nx, ny):
            raise ParameterError("surface_c", f"array of shape {np.shape(surface_c)}", f"an ndarray of shape ({nx}, {ny})")
        if full:
            row0, col0 = self.window_rows[0], 0
            n_rows, n_cols = self.mode.height_px, DETECTOR_SHAPE_PX[1]
            if spot_xy_m is not None:
                self._spot_pixel(spot_xy_m)
        else:
            if spot_xy_m is None:
                raise ParameterError("spot_xy_m", None, "the spot's (x, y) [m] (or full=True)")
            _, u, v = self._spot_pixel(spot_xy_m)
            row0, col0 = self._roi_origin_px(u, v)
            n_rows = n_cols = self.config.roi_size_px
        surf_flat = np.ascontiguousarray(surface_c, dtype=np.float64).reshape(-1)
        image = self._render(surf_flat, row0, col0, n_rows, n_cols)  # validates the values it reads

        cfg = self.config
        rng = self.rng
        if cfg.drop_probability > 0.0 and rng.random() < cfg.drop_probability:
            return None
        if cfg.netd_k > 0.0:
            noise = rng.standard_normal(image.shape)
            noise *= cfg.netd_k
            image += noise
        if self.bias_k != 0.0:
            image += self.bias_k
        if cfg.quantisation_k > 0.0:
            image *= 1.0 / cfg.quantisation_k
            np.rint(image, out=image)
            image *= cfg.quantisation_k
        image.flags.writeable = False
        frame = Frame(
            image_c=image,
            exposure_time_s=t_s,
            arrival_time_s=t_s + cfg.latency_s,
            row0=row0,
            col0=col0,
            plane_xy_m=self.plane_xy_m[row0 : row0 + n_rows, col0 : col0 + n_cols],
            on_specimen=self.on_specimen[row0 : row0 + n_rows, col0 : col0 + n_cols],
        )
        self._pending.append(frame)
        if len(self._pending) > 64:
            del self._pending[0]
        return frame

    def receive(self, now_s: float) -> Frame | None:
        """The newest frame that has arrived by ``now_s`` and was not received yet, or None.

        Older arrived frames are discarded (a driver that keeps only the latest image).
        """
        now = check.finite("now_s", now_s, "s")
        newest = None
        keep = []
        for f in self._pending:
            if f.arrival_time_s <= now:
                newest = f
            else:
                keep.append(f)
        self._pending = keep
        return newest

    # -- measurement support -------------------------------------------------------------------

    def fit_weights(self, frame: Frame, spot_xy_m: Any, radius_m: float, degree: int) -> tuple:
        """The local least-squares fit of a frame around ``spot_xy_m`` as weights: (flat pixel
        indices of the stencil within ``radius_m`` [m], weights giving T_peak [degC], weights
        giving the Laplacian [K/m^2]) for a polynomial of ``degree`` in plane coordinates;
        cached per frame geometry and spot (the loop's frames share them)."""
        try:
            key: tuple | None = (frame.row0, frame.col0, frame.image_c.shape, float(spot_xy_m[0]), float(spot_xy_m[1]),
                                 len(spot_xy_m), float(radius_m), degree)
        except (TypeError, ValueError, IndexError):
            key = None
        hit = self._fit_cache.get(key) if key is not None else None
        if hit is not None:
            return hit
        spot = check.array("spot_xy_m", spot_xy_m, (2,), unit="m")
        radius = check.positive("radius_m", radius_m, "m")
        if degree not in (2, 4):
            raise ParameterError("degree", degree, "2 or 4")
        u, v = self.project(spot)
        n_rows, n_cols = frame.image_c.shape
        if not (np.isfinite(u) and frame.row0 - 0.5 <= v <= frame.row0 + n_rows - 0.5 and frame.col0 - 0.5 <= u <= frame.col0 + n_cols - 0.5):
            raise CameraError(f"spot {spot.tolist()} m is not inside this frame")
        d = frame.plane_xy_m - spot
        sel = (np.hypot(d[..., 0], d[..., 1]) <= radius) & frame.on_specimen
        flat = np.flatnonzero(sel)
        terms = [(i, j) for total in range(degree + 1) for i in range(total + 1) for j in [total - i]]
        if flat.size < 2 * len(terms):
            raise CameraError(
                f"only {flat.size} specimen pixels within {radius:g} m of the spot: need {2 * len(terms)} "
                f"for a degree-{degree} fit"
            )
        xi = d[..., 0].ravel()[flat] / radius
        eta = d[..., 1].ravel()[flat] / radius
        a = np.column_stack([xi**i * eta**j for i, j in terms])
        pinv = np.linalg.pinv(a)
        w_t = pinv[terms.index((0, 0))]
        w_lap = 2.0 * (pinv[terms.index((2, 0))] + pinv[terms.index((0, 2))]) / radius**2
        entry = (flat, w_t, w_lap)
        if key is None:
            return entry
        self._fit_cache[key] = entry
        if len(self._fit_cache) > 16:
            self._fit_cache.popitem(last=False)
        return entry


# ----------------------------------------------------------------------------------------------
# Measurements of Eq. 3
# ----------------------------------------------------------------------------------------------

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
