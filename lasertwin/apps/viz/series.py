"""The time series of a trial as Rerun scalars: one entity per quantity under ``series/``, each
sent in one ``send_columns`` call over its finite rows (ticks without a frame are left out),
with its name, colour and line width logged once (static)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .blueprint import SERIES_COLOURS, TIMELINE

__all__ = ["Series", "trial_series", "roi_series", "send_series", "slice_rows", "ns"]

_THIN_PX = 1.5
_BAND_PX = 5.0


@dataclass(frozen=True)
class Series:
    """One plotted quantity: entity path, legend name, colour (RGB or RGBA), line width [px],
    and its samples (times [s], values in SI units)."""

    path: str
    name: str
    colour: tuple[int, ...]
    width_px: float
    time_s: np.ndarray
    values: np.ndarray


def ns(time_s: Any) -> np.ndarray:
    """Simulation times [s] as numpy nanosecond durations, rounded (Rerun truncates float seconds,
    which would put 2.05 s at 2.049999999 s)."""
    return np.rint(np.asarray(time_s, dtype=np.float64) * 1e9).astype(np.int64).astype("timedelta64[ns]")


def _make(path: str, t: np.ndarray, values: Any, name: str, colour_key: str, width: float = _THIN_PX) -> list[Series]:
    v = np.asarray(values, dtype=np.float64)
    ok = np.isfinite(v)
    if not ok.any():
        return []
    return [Series(path, name, SERIES_COLOURS[colour_key], width, t[ok], v[ok])]


def trial_series(s: dict[str, np.ndarray]) -> list[Series]:
    """The plotted series of a trial's ``result.series`` columns (missing columns are skipped)."""
    t = s["time_s"]
    nan = np.full(t.size, np.nan)
    g = lambda key: s.get(key, nan)  # noqa: E731
    out: list[Series] = []
    out += _make("series/temperature/reference", t, g("reference_c"), "r(t)", "reference")
    out += _make("series/temperature/true", t, g("t_true_c"), "T_peak true", "true")
    out += _make("series/temperature/measured", t, g("t_measured_c"), "T_peak measured", "measured")
    out += _make("series/error/true", t, g("t_true_c") - g("reference_c"), "true - r", "true")
    out += _make("series/error/measured", t, g("t_measured_c") - g("reference_measured_c"), "measured - r(exposure)",
                 "measured")
    out += _make("series/focus/actual", t, g("d_f_actual_m"), "d_f actual (band)", "actual_band", _BAND_PX)
    out += _make("series/focus/command", t, g("d_f_command_m"), "d_f commanded", "command")
    out += _make("series/spot_radius", t, g("spot_radius_m"), "spot radius w", "spot_radius")
    out += _make("series/intensity/delivered", t, g("i_delivered_w_per_m2"), "I_peak delivered (band)", "delivered_band",
                 _BAND_PX)
    out += _make("series/intensity/request", t, g("i_request_w_per_m2"), "I_peak requested", "request")
    for key in ("a_T", "a_f", "a_r"):
        out += _make(f"series/adaptive/{key}", t, g(key), key, key)
    out += _make("series/laplacian", t, g("laplacian_k_per_m2"), "surface Laplacian [K/m^2]", "laplacian")
    out += _make("series/frame_age", t, g("frame_age_s"), "frame age [s]", "frame_age")
    out += _make("series/saturation", t, g("saturation"), "saturation (-1, 0, +1)", "saturation")
    return out


def roi_series(s: dict[str, np.ndarray]) -> list[Series]:
    """The plotted series of a region trial's ``result.series`` columns."""
    t = s["time_s"]
    out: list[Series] = []

    def add(name: str, key: str, colour: str, width: float = _THIN_PX) -> None:
        if key in s:
            out.extend(_make(f"series/roi/{name}", t, s[key], key, colour, width))

    add("temperature/reference", "reference_c", "reference")
    add("temperature/min_true", "min_true_c", "a_T")
    add("temperature/max_true", "max_true_c", "a_f")
    add("temperature/margin_peak", "margin_peak_c", "laplacian")
    add("temperature/mean_true", "mean_true_c", "true")
    add("temperature/mean_measured", "mean_measured_c", "measured")
    add("spread/sd_true", "sd_true_c", "true")
    add("spread/sd_measured", "sd_measured_c", "measured")
    add("spot_radius", "spot_radius_m", "spot_radius")
    add("focus/actual", "d_f_actual_m", "command")
    palette = ["a_T", "a_f", "a_r", "true", "spot_radius", "laplacian", "frame_age", "reference", "saturation"]
    for i, key in enumerate(sorted(k for k in s if k.startswith("dwell_"))):
        add(f"dwell/{key}", key, palette[i % len(palette)])
    return out


def slice_rows(s: dict[str, np.ndarray], start: int, stop: int) -> dict[str, np.ndarray]:
    """Rows ``start:stop`` of every column of a series dict (what a live viewer has not had yet)."""
    return {key: np.asarray(col)[start:stop] for key, col in s.items()}


def send_series(rec: Any, series: list[Series], styled: set[str] | None = None) -> None:
    """Log each series' style (static, flushed first: the viewer meets the style before the
    samples) and send its samples in one column.  ``styled``: paths whose style was sent
    already (skipped; the new ones are added), for a stream that gets a series piece by piece."""
    import rerun as rr

    new = [item for item in series if styled is None or item.path not in styled]
    for item in new:
        rec.log(item.path, rr.SeriesLines(names=[item.name], colors=[item.colour], widths=[item.width_px]), static=True)
    if styled is not None:
        styled.update(item.path for item in new)
    if new:
        rec.flush()
    for item in series:
        rec.send_columns(item.path, indexes=[rr.TimeColumn(TIMELINE, duration=ns(item.time_s))],
                         columns=rr.Scalars.columns(scalars=item.values))
