"""The 2-D views of a trial's recording: what the camera image and the depth section show at each
snapshot (the frame and its overlays, the section and the spot), where their crops sit, the keys
of the overlays, the layout (blueprint) and the notes (legend, config).

:class:`TrialViews` follows the snapshots a :class:`lasertwin.apps.viz.recorder.TrialRecorder`
logs (each spot's centre and radius, the camera frame's geometry) so that the crops frame the
trial's heat: 3 spot radii of the median spot around the spots seen.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from . import blueprint as bp
from . import colour, geometry
from .result import config_text, fmt

__all__ = ["TrialViews", "CROP_MIN_HALF_WIDTH_M", "KEY_BAND_SHARE"]

#: Smallest half-width of the cropped camera and section views [m]; otherwise 3 spot radii.
CROP_MIN_HALF_WIDTH_M = 4e-3
#: Least share of the camera view's height given to the overlays' key, above the crop [-]: 4 rows
#: of labels (~22 px each) and a margin in the default layout's ~280 px tall view.
KEY_BAND_SHARE = 0.4
# Keys of the overlays: label text in a darker shade of each overlay's colour (the viewer draws a
# label in its point's colour on a light pill, where white or yellow text would not read).
_OVERLAYS = (("white ring: 1/e^2 radius", (90, 90, 90)), ("green: T_peak fit disc", (0, 140, 0)),
             ("cyan: Laplacian fit disc", (0, 130, 170)), ("yellow box: controller ROI", (150, 120, 0)))
# The section's key lies on the cold (black) depth: light text.
_SECTION_KEY = (("white line: beam axis", (235, 235, 235)), ("white bar: 1/e^2 spot", (235, 235, 235)))



class TrialViews:
    """The views of one recording (module docstring).

    Args:
        config: the trial's config (specimen, controller, seed, profile are read).
        plane: the tissue plane.
        camera: the recording's :class:`lasertwin.apps.viz.geometry.PinholeCamera`.
        window: (first row, height, width) of the camera's window [px].
        section: the depth section's geometry (:func:`lasertwin.apps.viz.geometry.section_geometry`).
        temperature_range_c: the colour range (lo, hi) [degC] of the images, written in the legend.
        x_centres_m: the solver grid's x cell centres [m] (the section is sampled from them).
        roi: the controller's region of interest, roi x roi [px].
        fit_radii_m: the radii of the T_peak and the Laplacian fit discs [m].
        quality: the images' JPEG quality.

    Attributes:
        widths, spots: the 1/e^2 radius [m] and the centre (specimen x, y) [m] of each snapshot's spot.
        frame_geometry: (row0, col0, shape) of the last camera frame logged, or None.
    """

    def __init__(self, config: Any, plane: Any, camera: Any, window: tuple, section: tuple,
                 temperature_range_c: tuple[float, float], x_centres_m: np.ndarray, roi: int,
                 fit_radii_m: tuple[float, float], quality: int) -> None:
        self.config = config
        self.plane = plane
        self.camera = camera
        self.window = window
        self.section = section
        self.temperature_range_c = temperature_range_c
        self.x_centres_m = x_centres_m
        self.roi = roi
        self.peak_r, self.lap_r = fit_radii_m
        self.quality = quality
        self.widths: list[float] = []
        self.spots: list[np.ndarray] = []
        self.frame_geometry: tuple | None = None

    def crop_half_m(self) -> float:
        """Half-width of the cropped views [m]: 3 spot radii of the median spot (a brief wide spot
        at the start would otherwise shrink the hold's heat to a dot), at least CROP_MIN_HALF_WIDTH_M."""
        w = float(np.median(self.widths)) if self.widths else 0.0
        return max(3.0 * w, CROP_MIN_HALF_WIDTH_M)

    def camera_bounds(self) -> tuple[float, float, float, float] | None:
        if self.frame_geometry is None and not self.spots:
            centres = [np.zeros(2)]
        else:
            centres = self.spots or [np.zeros(2)]
        first_row, win_h, win_w = self.window
        row0, col0, shape = self.frame_geometry or (first_row, 0, (win_h, win_w))
        half = self.crop_half_m()
        c = np.array(centres)
        lo, hi = c.min(axis=0) - half, c.max(axis=0) + half
        corners = np.array([[lo[0], lo[1], 0], [lo[0], hi[1], 0], [hi[0], lo[1], 0], [hi[0], hi[1], 0]])
        px = self.camera.project(self.plane.to_world(corners)) - np.array([col0, row0])
        if not np.all(np.isfinite(px)):
            return None
        u0, v0 = np.clip(px.min(axis=0), 0, None)
        u1, v1 = np.minimum(px.max(axis=0), [shape[1], shape[0]])
        if u1 - u0 < 4 or v1 - v0 < 4:
            return None
        return float(u0), float(u1), float(v0), float(v1)

    def section_bounds(self) -> tuple[float, float, float, float]:
        _, _, pixel, n_x, n_z, _, _ = self.section
        half_px = min(self.crop_half_m() / pixel, n_x / 2)
        return float(n_x / 2 - half_px), float(n_x / 2 + half_px), 0.0, float(min(n_z, 1.2 * half_px))

    def blueprint(self, duration_s: float | None) -> Any:
        profile = getattr(getattr(self.config, "task", None), "profile", None)
        if duration_s is None and profile is not None:
            duration_s = getattr(profile, "duration_s", None)
            if duration_s is None and hasattr(profile, "ramp_s"):
                duration_s = float(profile.ramp_s) + float(getattr(profile, "hold_s", 0.0))
        spot = self.plane.to_world(np.append(np.mean(self.spots, axis=0) if self.spots else np.zeros(2), 0.0))
        return bp.trial_blueprint(getattr(getattr(self.config, "controller", None), "spec", "adaptive") == "adaptive",
                                  duration_s=duration_s,
                                  specimen_centre_m=spot, specimen_normal=self.plane.normal,
                                  closeup_distance_m=min(0.12, max(0.05, 4.0 * self.crop_half_m())),
                                  camera_bounds_px=self.camera_view_bounds(), section_bounds_px=self.section_bounds())

    def camera_view_bounds(self) -> tuple[float, float, float, float] | None:
        """(u0, u1, v0, v1) of the camera view [px]: the crop round the spot with a band above it
        for the key (:data:`KEY_BAND_SHARE` of the view's height at least, more when the crop is
        wide, so that the view is filled by height and the key's rows keep their screen spacing)."""
        b = self.camera_bounds()
        if b is None:
            return None
        u0, u1, v0, v1 = b
        h = v1 - v0
        band = max(KEY_BAND_SHARE / (1.0 - KEY_BAND_SHARE) * h, (u1 - u0) / bp.CROPPED_VIEW_ASPECT - h)
        return u0, u1, v0 - band, v1

    def camera_key(self) -> tuple | None:
        """Key of the camera overlays: one labelled point per overlay (the viewer centres a label
        on its point), centred across the view, stacked in the band above the crop, so that no
        label covers the spot or a ring however wide the spot grows within the crop."""
        view, crop = self.camera_view_bounds(), self.camera_bounds()
        if view is None or crop is None:
            return None
        u0, u1, top, v0 = view[0], view[1], view[2], crop[2]
        step = (v0 - top) / (len(_OVERLAYS) + 0.5)  # half a row of margin above the crop
        points = [[0.5 * (u0 + u1), top + step * (k + 0.5)] for k in range(len(_OVERLAYS))]
        return points, [e[0] for e in _OVERLAYS], [e[1] for e in _OVERLAYS]

    def section_key(self) -> tuple:
        """Key of the section overlays: side by side near the bottom (the cold depth), at 1/4 and
        3/4 of the width (clear of the beam axis in the middle)."""
        u0, u1, v0, v1 = self.section_bounds()
        n = len(_SECTION_KEY)
        points = [[u0 + (u1 - u0) * (2 * k + 1) / (2 * n), v1 - 0.08 * (v1 - v0)] for k in range(n)]
        return points, [e[0] for e in _SECTION_KEY], [e[1] for e in _SECTION_KEY]

    def log_notes(self, rec: Any, result: Any) -> None:
        import rerun as rr

        cfg = self.config
        lo, hi = self.temperature_range_c
        status = f", status {result.status}" if result is not None and hasattr(result, "status") else ""
        legend = [
            f"# lasertwin trial: {getattr(cfg.bench.specimen, 'name', 'specimen')}, controller "
            f"{getattr(getattr(cfg, 'controller', None), 'spec', '?')}, seed {getattr(cfg.bench, 'seed', '?')}{status}",
            f"**Colour map** inferno over [{lo:g}, {hi:g}] degC (black = {lo:g} degC, yellow-white = {hi:g} degC) on the "
            "camera image, the depth section and the specimen surface.",
            "**Close-up**: the specimen's surface temperature, the beam (red lines from the fibre tip) and its 1/e^2 "
            "footprint (white ellipse).",
            "**Camera image** (cropped to the spot): spot centre (dot), 1/e^2 radius (white), T_peak fit disc (green), "
            "Laplacian fit disc (cyan), controller region of interest (yellow box).",
            f"**Section**: 1 px = {self.section[2] * 1e6:.4g} um, surface at the top row, beam axis (vertical line) "
            "and 1/e^2 spot (bar on the surface).",
            "**Plots** (SI units): temperatures degC, errors K, d_f and w in m, I_peak in W/m^2; wide pale lines are "
            "the actual value under the commanded one.",
        ]
        if result is not None:
            legend.append("**Metrics**\n\n" + "".join(f"* {k}: {fmt(v)}\n" for k, v in getattr(result, "metrics", {}).items()))
        rec.log("notes/legend", rr.TextDocument("\n\n".join(legend), media_type="text/markdown"), static=True)
        text = config_text(cfg)
        if text is not None:
            # The recording carries what made it: version and full config (rerun it with
            # lasertwin.common.serial.from_dict(TrialConfig, json.loads(text)["config"])).
            rec.log("notes/config", rr.TextDocument(text, media_type="text/plain"), static=True)
        key = self.camera_key()
        if key is not None:
            rec.log("world/camera/image/key", rr.Points2D(key[0], labels=key[1], colors=key[2], radii=[0.01],
                                                          show_labels=True, draw_order=30), static=True)
        key = self.section_key()
        rec.log("section/key", rr.Points2D(key[0], labels=key[1], colors=key[2], radii=[0.01], show_labels=True,
                                           draw_order=30), static=True)

    def frame_items(self, frame: Any, image: np.ndarray, spot: np.ndarray, w: float) -> list[tuple[str, Any]]:
        import rerun as rr

        camera = self.camera
        first_row, win_h, win_w = self.window
        row0 = int(getattr(frame, "row0", first_row))
        col0 = int(getattr(frame, "col0", 0))
        items: list[tuple[str, Any]] = []
        geometry_now = (row0, col0, image.shape)
        if geometry_now != self.frame_geometry:
            # A pixel centre at integer (u, v) is the Rerun pixel (u + 0.5, v + 0.5).
            items.append(("world/camera/image", rr.Pinhole(
                focal_length=camera.focal_px, width=image.shape[1], height=image.shape[0],
                principal_point=[camera.principal_px[0] - col0 + 0.5, camera.principal_px[1] - row0 + 0.5],
                camera_xyz=rr.ViewCoordinates.RUB, image_plane_distance=0.08)))
            self.frame_geometry = geometry_now
        items.append(("world/camera/image", rr.EncodedImage(
            contents=colour.jpeg(image, self.temperature_range_c, self.quality), media_type="image/jpeg")))

        def to_image(xy: np.ndarray) -> np.ndarray:
            world = self.plane.to_world(np.column_stack([xy, np.zeros(len(xy))]))
            return camera.project(world) - np.array([col0, row0]) + 0.5

        centre_px = to_image(spot[None, :])[0]
        items.append(("world/camera/image/spot", rr.Points2D([centre_px], radii=[0.8], colors=[(255, 255, 255)],
                                                             draw_order=20)))
        circles = [to_image(geometry.circle_on_plane(spot, r)) for r in (w, self.peak_r, self.lap_r)]
        items.append(("world/camera/image/stencil", rr.LineStrips2D(
            circles, colors=[(255, 255, 255), (0, 220, 0), (0, 200, 255)], radii=[0.3, 0.3, 0.3], draw_order=15)))
        # The controller's region: roi x roi pixels around the spot, kept inside the window
        # (the rule of camera.ThermalCamera.roi_origin).
        roi = self.roi
        u, v = centre_px - 0.5 + np.array([col0, row0])
        r0 = min(max(int(round(v)) - roi // 2, first_row), first_row + win_h - roi)
        c0 = min(max(int(round(u)) - roi // 2, 0), win_w - roi)
        items.append(("world/camera/image/roi", rr.Boxes2D(mins=[[c0 - col0, r0 - row0]], sizes=[[roi, roi]],
                                                           colors=[(255, 230, 0)], radii=[0.3], draw_order=10)))
        return items

    def section_items(self, section: np.ndarray, spot: np.ndarray, w: float) -> list[tuple[str, Any]]:
        import rerun as rr

        half, depth, pixel, n_x, n_z, kz, fz = self.section
        xc = self.x_centres_m
        x_px = spot[0] - 0.5 * n_x * pixel + (np.arange(n_x) + 0.5) * pixel
        kx, fx = geometry.interp_weights(xc, x_px)
        img = geometry.interp(geometry.interp(section, kz, fz, axis=1), kx, fx, axis=0).T  # (n_z, n_x), surface on top
        w_px = w / pixel
        line = max(0.3, 0.004 * n_x)
        return [
            ("section/temperature", rr.EncodedImage(contents=colour.jpeg(img, self.temperature_range_c, self.quality),
                                                    media_type="image/jpeg")),
            ("section/spot", rr.LineStrips2D(
                [[[n_x / 2, 0.0], [n_x / 2, n_z]], [[n_x / 2 - w_px, 0.5], [n_x / 2 + w_px, 0.5]]],
                colors=[(255, 255, 255, 110), (255, 255, 255)], radii=[line * 0.5, line], draw_order=10)),
        ]
