"""Default layouts of the recordings, for the question a user asks: does the spot follow the
reference, and where does the heat go?

Trial (:func:`trial_blueprint`), a 1600 x 1000 window in mind:

* left: a close-up of the specimen (its heat map, the beam and its footprint) beside the whole
  bench; under them the thermal camera cropped to the spot and the depth section through it;
  under those the legend (colour map, overlays, units, metrics) and the trial's config;
* right: the plots, the whole trial on the x-axis (not a window round the cursor), each legend
  in the corner the data leaves free, every series its own colour (:data:`SERIES_COLOURS`);
  the camera's diagnostics (Laplacian, frame age, saturation) in tabs at the bottom;
* the time panel collapsed to its bar, paused on ``sim_time``.

Region task (:func:`region_blueprint`): the scan over the specimen, the region's surface heat and
dose, the region's plots, the legend.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

__all__ = ["TIMELINE", "SERIES_COLOURS", "CROPPED_VIEW_ASPECT", "trial_blueprint", "region_blueprint", "closeup_eye"]

#: Timeline of every temporal entity: simulation time in [s].
TIMELINE = "sim_time"

#: Width / height of the camera and section views in the default trial layout in a 1600 x 1000
#: window (about 440 x 280 px), rounded down: a view's bounds no wider than this fill it by height.
CROPPED_VIEW_ASPECT = 1.5

#: One colour per series (Tableau 10 and its darker and lighter companions, all apart in hue
#: or in lightness).  ``*_band``: a wide translucent line drawn under a thin line of the same
#: quantity (actual under commanded), so that both stay visible where they coincide.
SERIES_COLOURS: dict[str, tuple[int, ...]] = {
    "reference": (90, 90, 90),
    "measured": (31, 119, 180),
    "true": (214, 39, 40),
    "command": (0, 110, 0),
    "actual_band": (255, 127, 14, 150),
    "request": (0, 110, 0),
    "delivered_band": (23, 190, 207, 170),
    "spot_radius": (148, 103, 189),
    "a_T": (31, 119, 180),
    "a_f": (255, 127, 14),
    "a_r": (44, 160, 44),
    "laplacian": (140, 86, 75),
    "frame_age": (227, 119, 194),
    "saturation": (188, 189, 34),
}


def _whole_trial(duration_s: float | None) -> dict[str, Any]:
    import rerun.blueprint as rrb

    if duration_s is None or not np.isfinite(duration_s) or duration_s <= 0:
        return {}
    return {"axis_x": rrb.TimeAxis(view_range=rrb.TimeRange(start=rrb.TimeRangeBoundary.absolute(seconds=0.0),
                                                            end=rrb.TimeRangeBoundary.absolute(seconds=float(duration_s))))}


def _plot(origin: str, name: str, duration_s: float | None, legend: str | None, y_max: float | None = None) -> Any:
    """A time-series view; ``y_max``: y-axis from 0 to this (a near-constant positive quantity
    then reads as constant, not as its jitter blown up to the plot's height)."""
    import rerun.blueprint as rrb

    corner = rrb.PlotLegend(visible=False) if legend is None else rrb.PlotLegend(corner=getattr(rrb.Corner2D, legend))
    y = {}
    if y_max is not None and np.isfinite(y_max) and y_max > 0:
        y = {"axis_y": rrb.ScalarAxis(range=(0.0, float(y_max)))}
    return rrb.TimeSeriesView(origin=origin, name=name, plot_legend=corner, **_whole_trial(duration_s), **y)


def closeup_eye(target_m: Sequence[float], normal: Sequence[float], distance_m: float = 0.12) -> tuple[np.ndarray, np.ndarray]:
    """(eye position, up vector) of the close-up: ``distance_m`` [m] from ``target_m``, 50 degrees
    above the tissue plane, from the -y side of the bench (the side away from the robot's base)."""
    n = np.asarray(normal, dtype=float)
    n = n / np.linalg.norm(n)
    v = np.array([0.0, -1.0, 0.0])
    side = v - (v @ n) * n
    side = side / np.linalg.norm(side)
    elev = np.deg2rad(50.0)
    eye = np.asarray(target_m, dtype=float) + distance_m * (np.sin(elev) * n + np.cos(elev) * side)
    return eye, n


def trial_blueprint(adaptive: bool = True, *, duration_s: float | None = None, specimen_centre_m: Sequence[float] | None = None,
                    specimen_normal: Sequence[float] = (0.0, 0.0, 1.0), closeup_distance_m: float = 0.12,
                    camera_bounds_px: tuple[float, float, float, float] | None = None,
                    section_bounds_px: tuple[float, float, float, float] | None = None) -> Any:
    """The default layout of a trial recording (module docstring).

    Args:
        adaptive: show the adaptive coefficients' plot (the adaptive controller's runs).
        duration_s: the trial's length [s]: the plots' x-axis spans [0, duration_s] (None: Rerun's
            default window round the time cursor).
        specimen_centre_m, specimen_normal: where the close-up looks (world [m]; None: Rerun's
            automatic view of the specimen's entities), from ``closeup_distance_m`` [m].
        camera_bounds_px, section_bounds_px: (x0, x1, y0, y1) of the thermal image and of the
            section image to show [px] (None: the whole image).
    """
    import rerun.blueprint as rrb

    eye = {}
    if specimen_centre_m is not None:
        pos, up = closeup_eye(specimen_centre_m, specimen_normal, closeup_distance_m)
        eye = {"eye_controls": rrb.EyeControls3D(kind=rrb.Eye3DKind.Orbital, position=pos, look_target=specimen_centre_m,
                                                 eye_up=up)}
    closeup = rrb.Spatial3DView(origin="world", name="specimen close-up: surface heat, beam, footprint",
                                contents=["+ /world/specimen/**", "+ /world/beam/**"], line_grid=rrb.LineGrid3D(visible=False),
                                **eye)
    bench = rrb.Spatial3DView(origin="world", name="bench", line_grid=rrb.LineGrid3D(visible=False))

    def bounds(b: tuple[float, float, float, float] | None) -> dict[str, Any]:
        if b is None:
            return {}
        return {"visual_bounds": rrb.VisualBounds2D(x_range=[float(b[0]), float(b[1])], y_range=[float(b[2]), float(b[3])])}

    camera = rrb.Spatial2DView(origin="world/camera/image", name="thermal camera at the spot (as the controller saw it)",
                               **bounds(camera_bounds_px))
    section = rrb.Spatial2DView(origin="section", name="depth section through the spot (surface at the top)",
                                **bounds(section_bounds_px))
    notes = rrb.Tabs(rrb.TextDocumentView(origin="notes/legend", name="legend"),
                     rrb.TextDocumentView(origin="notes/config", name="config"), active_tab=0)
    left = rrb.Vertical(rrb.Horizontal(closeup, bench), rrb.Horizontal(camera, section), notes, row_shares=[4, 3, 2])

    d = duration_s
    second_row = [_plot("series/intensity", "I_peak [W/m^2] green req, cyan out", d, None)]
    if adaptive:
        second_row.append(_plot("series/adaptive", "a_T blue, a_f orange, a_r green", d, None))
    right = rrb.Vertical(
        _plot("series/temperature", "T_peak measured, true and r(t) [degC]", d, "RightBottom"),
        _plot("series/error", "error T - r [K]", d, "RightTop"),
        rrb.Horizontal(_plot("series/focus", "d_f [m] green cmd, orange actual", d, None),
                       _plot("series/spot_radius", "spot radius w (1/e^2) [m]", d, None)),
        rrb.Horizontal(*second_row),
        rrb.Tabs(_plot("series/laplacian", "Laplacian [K/m^2]", d, None),
                 _plot("series/frame_age", "frame age [s]", d, None),
                 _plot("series/saturation", "saturation (-1, 0, +1)", d, None), active_tab=0),
        row_shares=[3, 2, 2, 2, 2],
    )
    return rrb.Blueprint(
        rrb.Horizontal(left, right, column_shares=[11, 9]),
        rrb.TimePanel(timeline=TIMELINE, state="collapsed", play_state="paused"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        collapse_panels=False,
    )


def region_blueprint(*, duration_s: float | None = None, specimen_centre_m: Sequence[float] | None = None,
                  specimen_normal: Sequence[float] = (0.0, 0.0, 1.0), closeup_distance_m: float = 0.05,
                  dwell: bool = True, spot_radius_max_m: float | None = None, focus_max_m: float | None = None) -> Any:
    """The default layout of a region-task recording: the scan (region, margin, path, spot) in 3-D,
    the region's surface heat and final dose, the region's plots over the whole trial, the legend.
    ``spot_radius_max_m``, ``focus_max_m``: tops of those plots' y-axes [m], which start at 0
    (None: Rerun's automatic range)."""
    import rerun.blueprint as rrb

    eye = {}
    if specimen_centre_m is not None:
        pos, up = closeup_eye(specimen_centre_m, specimen_normal, closeup_distance_m)
        eye = {"eye_controls": rrb.EyeControls3D(kind=rrb.Eye3DKind.Orbital, position=pos, look_target=specimen_centre_m,
                                                 eye_up=up)}
    d = duration_s
    left = rrb.Vertical(
        rrb.Spatial3DView(origin="world", name="scan: region (cyan), margin, path, spot", line_grid=rrb.LineGrid3D(visible=False),
                          **eye),
        rrb.Horizontal(rrb.Spatial2DView(origin="roi/surface", name="surface temperature over the region"),
                       rrb.Spatial2DView(origin="roi/cem43", name="final dose log10 CEM43 [min]")),
        rrb.TextDocumentView(origin="notes/legend", name="legend"),
        row_shares=[4, 3, 2],
    )
    plots = [
        _plot("series/roi/temperature", "region temperature: mean true, measured, min, max, r(t) [degC]", d, "RightBottom"),
        _plot("series/roi/spread", "spread over the region: SD true, measured [K]", d, "RightTop"),
        rrb.Horizontal(_plot("series/roi/spot_radius", "spot radius w [m]", d, None, spot_radius_max_m),
                       _plot("series/roi/focus", "focus distance d_f [m]", d, None, focus_max_m)),
    ]
    shares = [3, 2, 2]
    if dwell:
        plots.append(_plot("series/roi/dwell", "dwell share per ring", d, "RightTop"))
        shares.append(2)
    return rrb.Blueprint(
        rrb.Horizontal(left, rrb.Vertical(*plots, row_shares=shares), column_shares=[11, 9]),
        rrb.TimePanel(timeline=TIMELINE, state="collapsed", play_state="paused"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
    )
