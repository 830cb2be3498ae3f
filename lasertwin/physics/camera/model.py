"""Synthetic FLIR A655sc thermal camera: a pinhole camera imaging the solver's surface map.

What it models
--------------
A pinhole camera at a pose (MuJoCo convention: rotation columns are the camera's x right, y up,
z backward; it looks along -z) watching the tissue plane.  Each detector pixel's ray meets the
plane; the pixel reads the solver's surface temperature there, interpolated on the solver's
graded cell-centre grid by a tensor-product 4-point (cubic) Lagrange rule
(:mod:`lasertwin.physics.camera.sampling`; ``interpolation="linear"``: bilinear; bilinear on the
solver's 0.2 mm core cells reads a 4 mm spot 0.06 K low, the cubic 0.001 K).  The pixel's aperture (0.24 mm x 0.32 mm on the plane at the default pose)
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
3. a fixed calibration bias (off by default, see :mod:`lasertwin.physics.camera.config`).
4. NETD noise: white Gaussian, SD ``netd_k`` per pixel and frame, drawn only for the pixels
   rendered (the region of interest for the controller).
5. quantisation to ``quantisation_k`` steps.
6. readout latency: a frame reaches the controller ``latency_s`` after its exposure.
7. dropped frames: each frame is lost with probability ``drop_probability``.

The values and their sources are in :mod:`lasertwin.physics.camera.config`; the radiometry in
:mod:`lasertwin.physics.camera.radiometry`; the pixel-to-grid map in
:mod:`lasertwin.physics.camera.pixelmap`; the blur kernel in :mod:`lasertwin.physics.camera.blur`;
the measurements of Eq. 3 on the frames in
:mod:`lasertwin.physics.camera.measure`.

Speed
-----
The ray-plane intersections and interpolation weights (cubic by default) of every detector pixel
are computed once per camera; a region's gather stencils, blur matrices and render buffers are
cached, and a frame is a few compiled passes over them (:mod:`lasertwin.physics.camera.render`),
so a frame of the controller's small region costs far less than a full window (``lasertwin bench
camera`` prints both; the README keeps the figures).
"""

from __future__ import annotations

import math
from collections import OrderedDict
from typing import Any

import numpy as np
from lasertwin.common import validate as check
from lasertwin.exceptions import CameraError, ParameterError
from lasertwin.physics.layout import TissuePlane
from .config import DETECTOR_SHAPE_PX, WINDOW_MODES, CameraConfig, Frame
from .lag import DetectorLag
from .blur import blur_kernel, blur_matrix, convolve_separable
from .fit import fit_stencil
from .pixelmap import PRINCIPAL_POINT_PX, shared_pixel_map
from .radiometry import UniformTable, band_radiance, radiance_table
from .render import EMPTY as _EMPTY, gather_pass, readout_pass, table_args as _table_args
from .sampling import check_grid

__all__ = ["ThermalCamera"]


class ThermalCamera:
    """The A655sc at a fixed pose, looking at a fixed solver grid.

    Args:
        config: a :class:`CameraConfig`.
        position_m: optical centre in the world (3,) [m].
        rotation: (3, 3), columns camera x (right), y (up), z (backward) in the world.
        plane: the tissue plane (:func:`lasertwin.physics.layout.default_tissue_plane`).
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
            raise ParameterError("plane", plane, "a lasertwin.physics.layout.TissuePlane")
        x_c, y_c = check_grid(x_centres_m, y_centres_m)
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
        tau = config.detector_time_constant_s
        #: the pixels' thermal lag (None when off), applied to the surface map each exposure
        self.lag = DetectorLag(tau, 1.0 / self.mode.frame_rate_hz) if tau > 0.0 else None
        self.bias_k = config.calibration_bias_k + (
            float(rng.normal(0.0, config.calibration_bias_sd_k)) if config.calibration_bias_sd_k > 0 else 0.0
        )

        table = radiance_table()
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
        self._to_detector = UniformTable(table.t0, table.inv_dt, l_det)
        q = np.linspace(l_det[0] ** 0.25, l_det[-1] ** 0.25, table.n_q)
        t_read = table.temperature((q**4 - (1.0 - eps_s) * l_refl_set) / eps_s)
        self._from_detector = UniformTable(float(q[0]), (q.size - 1) / (q[-1] - q[0]), t_read, root4=True)
        if radiometric:
            g = table.temperature((l_det - (1.0 - eps_s) * l_refl_set) / eps_s)
            self._reading: UniformTable | None = UniformTable(table.t0, table.inv_dt, g)
        else:
            self._reading = None

        s = config.footprint_subsamples
        self._kernel = blur_kernel(config.blur_sigma_px, box=(s == 1))
        self._margin = (self._kernel.size - 1) // 2
        pm = shared_pixel_map(config, pos, rot, plane, x_c, y_c, self.window_rows, self._margin, s)
        self.plane_xy_m, self.on_specimen = pm.plane_xy_m, pm.on_specimen
        self._map_row0, self._idx, self._w, self._bg_w = pm.row0, pm.idx, pm.w, pm.bg_w
        # the tables' fields as the passes take them (no blur: the gather passes T, the readout reads g(T))
        self._gather_table = _table_args(self._to_detector if self._margin > 0 else None)
        self._readout_table = _table_args(self._from_detector if self._margin > 0 else self._reading)
        self._grid_shape = (x_c.size, y_c.size)
        self._roi_cache: OrderedDict[tuple, tuple] = OrderedDict()
        self._last_block: tuple = ((), ())  # (key, entry) of the last block rendered
        self._fit_cache: OrderedDict[tuple, tuple] = OrderedDict()
        self._pending: list[Frame] = []
        self._noise: dict[tuple, np.ndarray] = {}  # a buffer per frame shape the noise is drawn into
        self._spot_key: tuple[float, float] | None = None
        self._spot_value: tuple[np.ndarray, float, float] = (np.zeros(2), 0.0, 0.0)
        self._roi_uv: tuple[float, float] | None = None
        self._roi_rc = (0, 0)

    def radiometry(self) -> tuple[Any, Any, Any, np.ndarray]:
        """The camera's own tables, for renderers of a few pixels (lasertwin.bench.fast.camera): (T [degC] -> detector radiance, detector radiance -> reading [degC], T -> reading without blur or None if the reading is T, the 1-D blur kernel)."""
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
        return PRINCIPAL_POINT_PX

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
        if (u, v) == self._roi_uv:  # the spot rarely moves: the last origin
            return self._roi_rc
        n = self.config.roi_size_px
        r_lo, r_hi = self.window_rows
        row0 = min(max(int(round(v)) - n // 2, r_lo), r_hi - n)
        col0 = min(max(int(round(u)) - n // 2, 0), DETECTOR_SHAPE_PX[1] - n)
        self._roi_uv, self._roi_rc = (u, v), (row0, col0)
        return row0, col0

    # -- rendering -----------------------------------------------------------------------------

    def _block(self, row0: int, col0: int, n_rows: int, n_cols: int) -> tuple:
        """Cached gather arrays of a block plus the blur margin (clipped to the detector), its
        blur and the buffers its frames are rendered in."""
        key = (row0, col0, n_rows, n_cols)
        if key == self._last_block[0]:  # the loop's frames share one region
            return self._last_block[1]
        hit = self._roi_cache.get(key)
        if hit is not None:
            self._roi_cache.move_to_end(key)
            self._last_block = (key, hit)
            return hit
        m = self._margin
        rows, cols = DETECTOR_SHAPE_PX
        ra, rb = max(row0 - m, 0), min(row0 + n_rows + m, rows)
        ca, cb = max(col0 - m, 0), min(col0 + n_cols + m, cols)
        k = self._idx.shape[0]
        ma, mb = ra - self._map_row0, rb - self._map_row0
        small = n_rows * n_cols <= 64 * 64
        # Each pixel's k stencil entries, pixel by pixel (a full 640 x 240 window with the cubic
        # rule: 2.5 M entries, 15 MB); render.gather_pass sums them as a CSR product would.  The
        # map's float32 weights stay float32 (the pass widens each exactly) and the indices take
        # 16 bits when the grid allows: half the bytes a frame reads, the same sums.
        small_grid = self.x_centres_m.size * self.y_centres_m.size <= 1 << 16
        indices = np.ascontiguousarray(self._idx[:, ma:mb, ca:cb].reshape(k, -1).T,
                                       dtype=np.uint16 if small_grid else np.uint32).ravel()
        weights = np.ascontiguousarray(self._w[:, ma:mb, ca:cb].reshape(k, -1).T, dtype=np.float32).ravel()
        bg = np.ascontiguousarray(self._bg_w[ma:mb, ca:cb].ravel())
        bg_term = bg * self.config.background_c if np.any(bg > 0) else _EMPTY
        shape = (rb - ra, cb - ca)
        scene = np.empty(shape)
        if m == 0:
            blur = None
        elif small:  # small blocks: two tiny matrix products (into kept buffers) are fastest
            br = blur_matrix(self._kernel, row0, n_rows, ra, rb)
            bc = blur_matrix(self._kernel, col0, n_cols, ca, cb).T.copy()
            blur = (br, bc, np.empty((n_rows, shape[1])), np.empty((n_rows, n_cols)))
        else:  # large blocks: separable convolution, edge-replicated beyond the detector
            pad = ((ra - (row0 - m), (row0 + n_rows + m) - rb), (ca - (col0 - m), (col0 + n_cols + m) - cb))
            blur = (pad, n_rows, n_cols)
        views = (self.plane_xy_m[row0 : row0 + n_rows, col0 : col0 + n_cols],
                 self.on_specimen[row0 : row0 + n_rows, col0 : col0 + n_cols])
        entry = (indices, weights, k, bg_term, scene, blur, views)
        self._roi_cache[key] = entry
        self._last_block = (key, entry)
        if len(self._roi_cache) > 8:
            self._roi_cache.popitem(last=False)
        return entry

    def _prepare(self, surf_flat: np.ndarray, row0: int, col0: int, n_rows: int, n_cols: int) -> tuple:
        """A block's values before the last table and the readout: (values (n_rows, n_cols), the
        block's plane views); :attr:`_readout_table` turns the values into the noise-free reading
        [degC].  The values may be a buffer the next frame overwrites."""
        indices, weights, k, bg_term, scene, blur, views = self._block(row0, col0, n_rows, n_cols)
        total = gather_pass(indices, weights, k, surf_flat, bg_term, *self._gather_table, scene.reshape(-1))
        if not math.isfinite(total):
            raise ParameterError("surface_c", "array with non-finite values in view", "finite values [degC]")
        if blur is None:
            return scene, views
        # the PSF spreads radiance, not temperature
        if len(blur) == 4:
            br, bc, tmp, out = blur
            np.dot(br, scene, out=tmp)  # BLAS, as br @ scene @ bc (bit for bit), with less overhead
            np.dot(tmp, bc, out=out)
            return out, views
        return convolve_separable(self._kernel, scene, *blur), views

    def apply_readout(self, image: np.ndarray, noise: np.ndarray | None) -> None:
        """The detector's readout on a noise-free reading [degC], in place: + NETD x ``noise``
        (standard normals of the image's shape; None when NETD is 0), + the bias, then the
        quantisation step (:func:`lasertwin.physics.camera.render.readout_value`)."""
        flat = image.reshape(-1)
        self._readout(flat, _table_args(None), noise, flat)

    def _readout(self, values: np.ndarray, table: tuple, noise: np.ndarray | None, out: np.ndarray) -> None:
        """``values`` through the table of ``table`` (:func:`render.table_args`), then the readout
        with ``noise`` (None or NETD 0: none), into ``out`` (flat arrays): the one call of the
        readout pass."""
        cfg = self.config
        noisy = noise is not None and cfg.netd_k > 0.0
        readout_pass(values, *table, noise.reshape(-1) if noisy else _EMPTY, cfg.netd_k if noisy else 0.0,
                     self.bias_k, cfg.quantisation_k, out)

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
        t_s = time_s if type(time_s) is float and math.isfinite(time_s) else check.finite("time_s", time_s, "s")
        if not isinstance(surface_c, np.ndarray) or surface_c.shape != self._grid_shape:
            raise ParameterError("surface_c", f"array of shape {np.shape(surface_c)}", f"an ndarray of shape {self._grid_shape}")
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
        if self.lag is not None:
            surface_c = self.lag.step(surface_c)
        surf_flat = np.ascontiguousarray(surface_c, dtype=np.float64).reshape(-1)
        values, (plane_xy, on_specimen) = self._prepare(surf_flat, row0, col0, n_rows, n_cols)  # validates

        cfg = self.config
        rng = self.rng
        if cfg.drop_probability > 0.0 and rng.random() < cfg.drop_probability:
            return None
        image = np.empty((n_rows, n_cols))
        noise = None
        if cfg.netd_k > 0.0:
            noise = self._noise.get(image.shape)
            if noise is None:
                noise = self._noise[image.shape] = np.empty(image.shape)
            rng.standard_normal(out=noise)
        self._readout(values.reshape(-1), self._readout_table, noise, image.reshape(-1))
        image.flags.writeable = False
        frame = Frame(
            image_c=image,
            exposure_time_s=t_s,
            arrival_time_s=t_s + cfg.latency_s,
            row0=row0,
            col0=col0,
            plane_xy_m=plane_xy,
            on_specimen=on_specimen,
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
        entry = fit_stencil(frame.plane_xy_m, frame.on_specimen, spot, radius, degree)
        if key is None:
            return entry
        self._fit_cache[key] = entry
        if len(self._fit_cache) > 16:
            self._fit_cache.popitem(last=False)
        return entry
