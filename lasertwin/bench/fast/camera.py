"""The thermal camera reduced to the pixels the controller reads, for the fast fidelity level.

What it is
----------
:class:`ReducedCamera` is a :class:`lasertwin.physics.camera.ThermalCamera` (same pose, detector window,
lens, pixel-to-plane geometry, radiometric tables, blur kernel, noise, bias, quantisation,
latency and drops: the camera model is not changed) that renders only the crop of the
controller's region of interest holding the T_peak / Laplacian fit stencil (the pixels within
``max(PEAK_RADIUS_M, LAPLACIAN_RADIUS_M)`` of the spot), from an axisymmetric surface (ring
temperatures of :class:`lasertwin.bench.fast.axisym.AxisymSolver`) instead of a 3-D solver's map.

* Scene: each source pixel (the crop plus the blur kernel's margin) reads the ring map at its
  plane point's distance from the beam axis (:class:`lasertwin.bench.fast.axisym.RadialSampler`); pixels that
  see beyond the specimen read ``background_c``.
* Radiometry and blur: the camera's own tables and kernel (:meth:`ThermalCamera.radiometry`), the
  blur applied in detector radiance with the camera's edge rule.
* Noise: the full region's draw (``roi_size_px`` squared normals per frame, in the same order) of
  which the crop keeps its pixels, so that the Generator's stream, and therefore every noise value
  and every dropped frame, is the one the full camera of the same seed would produce.
* Frames are :class:`lasertwin.physics.camera.Frame` crops with their true detector rows and columns, so
  :func:`lasertwin.physics.camera.peak_temperature` and :func:`lasertwin.physics.camera.surface_laplacian` read
  them as they read a full region: the fit selects the same pixels in the same order, with the
  same least-squares weights.

Not rendered: full frames (``full=True``) and frames around other points; ``receive`` queues
nothing (a bench keeps its own latency queue).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from lasertwin.common import validate as check
from .axisym import AxisymGrid, RadialSampler
from lasertwin.physics.camera.radiometry import table_value
from lasertwin.physics.camera.render import readout_value
from lasertwin.physics.camera import DETECTOR_SHAPE_PX, LAPLACIAN_RADIUS_M, PEAK_RADIUS_M, CameraConfig, Frame, ThermalCamera
from lasertwin.exceptions import ParameterError
from lasertwin.physics.layout import TissuePlane

try:  # numba fuses the scene, radiometry and blur of the few pixels into one call
    from numba import njit as _njit
except ImportError:  # pragma: no cover - numba is a declared dependency
    _njit = None

__all__ = ["ReducedCamera", "frame_kernel"]


def _table_args(table: Any) -> tuple[np.ndarray, list[float]]:
    """((values; slopes) as one (2, n) array, [x0, inv_dx, top, root4]) of one of the camera's
    uniform tables."""
    return (np.ascontiguousarray(np.vstack([table.values, table.slopes])),
            [float(table.x0), float(table.inv_dx), float(table.top), float(bool(table.root4))])


if _njit is not None:

    _lookup = table_value  # the camera's UniformTable law, one value
    _readout = readout_value  # the camera's readout law, one pixel

    @_njit(cache=True, nogil=True)
    def _frame(scene, ring, bg, br, bc, to_tab, from_tab, prm, noise, r0, c0):  # pragma: no cover - compiled
        """The crop's reading: scene -> detector radiance (the camera's table) -> blur -> reading
        (its inverse table), then the camera's readout law (noise, bias, quantisation).
        ``prm``: the two tables' (x0, inv_dx, top, root4), netd, bias, quantisation step.
        Returns (image, the noise-free image's sum: NaN or inf if a value was not finite)."""
        n_src, k = scene.shape
        rad = np.dot(scene, ring[:k])  # the scene through BLAS dgemv, as ThermalCamera's matrix product
        for p in range(n_src):
            rad[p] = _lookup(rad[p] + bg[p], prm[0], prm[1], to_tab[0], to_tab[1], prm[2], prm[3] != 0.0)
        out = (br @ rad.reshape((br.shape[1], bc.shape[0]))) @ bc
        netd, bias, quant = prm[8], prm[9], prm[10]
        total = 0.0
        for i in range(out.shape[0]):
            for j in range(out.shape[1]):
                v = _lookup(out[i, j], prm[4], prm[5], from_tab[0], from_tab[1], prm[6], prm[7] != 0.0)
                total += v
                out[i, j] = _readout(v, noise[r0 + i, c0 + j] if netd > 0.0 else 0.0, netd, bias, quant)
        return out, total

else:  # pragma: no cover
    _frame = None

#: The crop's compiled reading (None without numba): frame_kernel(scene, ring, bg, br, bc, to_tab,
#: from_tab, prm, noise, r0, c0) -> (image, sum), for loops compiled around it (lasertwin.loop.compiled.ticks).
frame_kernel = _frame


def _blur_matrix(kernel: np.ndarray, first: int, n_out: int, lo: int, hi: int) -> np.ndarray:
    """(n_out, hi - lo): the kernel along one axis, sources clipped to [lo, hi) (the camera's rule:
    the scene beyond the detector's last pixel equals that pixel)."""
    m = (kernel.size - 1) // 2
    mat = np.zeros((n_out, hi - lo))
    for i in range(n_out):
        src = np.clip(first + i - m + np.arange(kernel.size), lo, hi - 1) - lo
        np.add.at(mat[i], src, kernel)
    return mat


class ReducedCamera(ThermalCamera):
    """The camera rendering only the fit stencil's crop (module docstring).

    Args:
        config, position_m, rotation, plane, x_centres_m, y_centres_m, rng, emissivity_true,
            reflected_true_c: as :class:`ThermalCamera` (the x/y centres only set which rays
            see the specimen: pass the 3-D grid's).
        rings: the axisymmetric grid whose top-ring temperatures :meth:`expose` takes.
        axis_xy_m: where the rings' axis meets the specimen plane, specimen frame [m].
        spot_xy_m: the point the region of interest and the fits centre on [m].
        radius_m: stencil radius [m] (default: the larger of the two fit radii).
    """

    def __init__(self, config: CameraConfig, position_m: Any, rotation: Any, plane: TissuePlane, x_centres_m: Any,
                 y_centres_m: Any, rng: np.random.Generator, emissivity_true: float = 0.95,
                 reflected_true_c: float | None = None, *, rings: AxisymGrid, axis_xy_m: Any, spot_xy_m: Any,
                 radius_m: float | None = None) -> None:
        super().__init__(config, position_m, rotation, plane, x_centres_m, y_centres_m, rng, emissivity_true,
                         reflected_true_c)
        if config.footprint_subsamples != 1:
            raise ParameterError("footprint_subsamples", config.footprint_subsamples, "1 for the reduced camera")
        if not isinstance(rings, AxisymGrid):
            raise ParameterError("rings", rings, "an AxisymGrid")
        axis = check.array("axis_xy_m", axis_xy_m, (2,), unit="m")
        spot = check.array("spot_xy_m", spot_xy_m, (2,), unit="m")
        radius = check.positive("radius_m", max(PEAK_RADIUS_M, LAPLACIAN_RADIUS_M) if radius_m is None else radius_m, "m")
        self.spot_xy_m = spot
        self.n_rings = rings.shape[0]
        n = config.roi_size_px
        row0, col0 = self.roi_origin(spot)
        xy = self.plane_xy_m[row0:row0 + n, col0:col0 + n]
        on = self.on_specimen[row0:row0 + n, col0:col0 + n]
        sel = (np.hypot(xy[..., 0] - spot[0], xy[..., 1] - spot[1]) <= radius) & on
        rows, cols = np.nonzero(sel)
        if rows.size == 0:
            raise ParameterError("spot_xy_m", spot.tolist(), "a point with specimen pixels around it")
        r0, r1, c0, c1 = int(rows.min()), int(rows.max()) + 1, int(cols.min()), int(cols.max()) + 1
        self.noise_slice = (slice(r0, r1), slice(c0, c1))  # the crop inside the full region's draw
        self.crop_origin = (row0 + r0, col0 + c0)
        self.crop_shape = (r1 - r0, c1 - c0)
        to_det, from_det, reading, kernel = self.radiometry()
        self._to_det, self._from_det, self._read = to_det, from_det, reading
        (self._to_tab, p_to), (self._from_tab, p_from) = _table_args(to_det), _table_args(from_det)
        self._prm = np.array(p_to + p_from + [config.netd_k, self.bias_k, config.quantisation_k])
        m = (kernel.size - 1) // 2
        R0, C0 = self.crop_origin
        ra, rb = max(R0 - m, 0), min(R0 + self.crop_shape[0] + m, DETECTOR_SHAPE_PX[0])
        ca, cb = max(C0 - m, 0), min(C0 + self.crop_shape[1] + m, DETECTOR_SHAPE_PX[1])
        src_xy = self.plane_xy_m[ra:rb, ca:cb].reshape(-1, 2)
        src_on = self.on_specimen[ra:rb, ca:cb].ravel()
        dist = np.hypot(src_xy[:, 0] - axis[0], src_xy[:, 1] - axis[1])
        sampler = RadialSampler(rings, np.where(src_on, dist, 0.0))
        mat = sampler.matrix[:, :sampler.columns] * src_on[:, None]
        self._scene = np.ascontiguousarray(mat)
        self._cols = sampler.columns
        self._bg = np.where(src_on, 0.0, config.background_c)
        self._has_bg = bool(np.any(~src_on))
        self._src_shape = (rb - ra, cb - ca)
        self._blur = None
        if m > 0:
            self._blur = (_blur_matrix(kernel, R0, self.crop_shape[0], ra, rb),
                          np.ascontiguousarray(_blur_matrix(kernel, C0, self.crop_shape[1], ca, cb).T))
        else:  # no blur: the sources are the crop
            pass
        self._no_noise = np.zeros((1, 1))
        self._crop_xy = self.plane_xy_m[R0:R0 + self.crop_shape[0], C0:C0 + self.crop_shape[1]]
        self._crop_on = self.on_specimen[R0:R0 + self.crop_shape[0], C0:C0 + self.crop_shape[1]]

    def kernel_args(self) -> tuple | None:
        """The crop's reading as :data:`frame_kernel` takes it: (scene, bg, blur rows, blur
        columns, to-detector table, from-detector table, prm, noise origin (row, column) in the
        region's draw); None when there is no blur or no numba (then :meth:`expose` is numpy)."""
        if self._blur is None or frame_kernel is None:
            return None
        br, bc = self._blur
        origin = np.array([self.noise_slice[0].start, self.noise_slice[1].start], dtype=np.int64)
        return (self._scene, self._bg, br, bc, self._to_tab, self._from_tab, self._prm, origin)

    def fit_stencil(self, radius_m: float, degree: int = 4) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`ThermalCamera.fit_weights` of this camera's crop frames around its spot: (flat
        pixel indices into the crop, T_peak weights, Laplacian weights) for ``radius_m`` [m]."""
        blank = np.zeros(self.crop_shape)
        frame = Frame(image_c=blank, exposure_time_s=0.0, arrival_time_s=0.0, row0=self.crop_origin[0],
                      col0=self.crop_origin[1], plane_xy_m=self._crop_xy, on_specimen=self._crop_on)
        return self.fit_weights(frame, self.spot_xy_m, radius_m, degree)

    @property
    def rings_read(self) -> int:
        """How many inner rings the crop's pixels read (:meth:`expose` needs at least these)."""
        return self._cols

    def render(self, ring_surface_c: np.ndarray) -> np.ndarray:
        """Noise-free reading [degC] of the crop from top-ring temperatures (nr,) [degC]."""
        if self._blur is not None and _njit is not None:
            br, bc = self._blur
            prm = self._prm.copy()
            prm[8:] = 0.0  # no noise, bias or quantisation
            return _frame(self._scene, ring_surface_c, self._bg, br, bc, self._to_tab, self._from_tab, prm,
                          self._no_noise, 0, 0)[0]
        t = self._scene @ ring_surface_c[:self._cols]
        if self._has_bg:
            t += self._bg
        if self._blur is not None:
            br, bc = self._blur
            return self._from_det(br @ self._to_det(t).reshape(self._src_shape) @ bc)
        t = t.reshape(self._src_shape)
        return self._read(t) if self._read is not None else t

    def expose(self, time_s: float, surface_c: Any, spot_xy_m: Any = None, full: bool = False) -> Frame | None:
        """One exposure at ``time_s`` [s] of the top-ring temperatures ``surface_c`` [degC] (all
        rings, or the first :attr:`rings_read` or more):
        the crop's :class:`Frame`, or None when the frame is dropped (the same Generator draws,
        in the same order, as :meth:`ThermalCamera.expose` of the full region)."""
        if full:
            raise ParameterError("full", full, "False (the reduced camera renders the fit stencil only)")
        if spot_xy_m is not None and not np.array_equal(np.asarray(spot_xy_m, dtype=float), self.spot_xy_m):
            raise ParameterError("spot_xy_m", spot_xy_m, f"the construction spot {self.spot_xy_m.tolist()} (or None)")
        if type(surface_c) is not np.ndarray or surface_c.ndim != 1 or not self._cols <= surface_c.size <= self.n_rings:
            raise ParameterError("surface_c", f"array of shape {np.shape(surface_c)}",
                                 f"an ndarray of the first n top rings, {self._cols} <= n <= {self.n_rings}")
        if self.lag is not None:  # the pixels' lag, on the rings' scene (it commutes with the sampling)
            surface_c = self.lag(surface_c)
        cfg = self.config
        rng = self.rng
        # the drop is drawn first, as the full camera does (its render draws nothing)
        if cfg.drop_probability > 0.0 and rng.random() < cfg.drop_probability:
            return None
        if self._blur is not None and _njit is not None:
            noise = rng.standard_normal((cfg.roi_size_px,) * 2) if cfg.netd_k > 0.0 else self._no_noise
            br, bc = self._blur
            image, total = _frame(self._scene, surface_c, self._bg, br, bc, self._to_tab, self._from_tab, self._prm,
                                  noise, self.noise_slice[0].start, self.noise_slice[1].start)
            if not math.isfinite(total):
                raise ParameterError("surface_c", "array with non-finite values in view", "finite values [degC]")
        else:  # no blur (or no numba): numpy, the camera's own operations
            image = self.render(surface_c)
            if not np.isfinite(image.sum()):
                raise ParameterError("surface_c", "array with non-finite values in view", "finite values [degC]")
            self.apply_readout(image, rng.standard_normal((cfg.roi_size_px,) * 2)[self.noise_slice]
                               if cfg.netd_k > 0.0 else None)
        image.flags.writeable = False
        t_s = float(time_s)
        return Frame(image_c=image, exposure_time_s=t_s, arrival_time_s=t_s + cfg.latency_s, row0=self.crop_origin[0],
                     col0=self.crop_origin[1], plane_xy_m=self._crop_xy, on_specimen=self._crop_on)
