"""Colour mapping of temperatures: the "inferno" map (perceptually uniform, dark = cold) over one
colour range per recording, as 8-bit RGB or as a JPEG of a 2-D field."""

from __future__ import annotations

import io
import math
from functools import lru_cache
from typing import Any

import numpy as np

from lasertwin.common import validate as check
from lasertwin.exceptions import ParameterError

__all__ = ["JPEG_QUALITY", "lut", "lut_index", "colormap_rgb", "temperature_range_c", "jpeg", "check_range",
           "check_quality", "rgba_u32"]

#: JPEG quality of the colour-mapped images (85: no visible banding on smooth fields).
JPEG_QUALITY = 85


@lru_cache(maxsize=1)
def lut() -> np.ndarray:
    """The 256 x 3 uint8 table of matplotlib's "inferno" map."""
    from matplotlib import colormaps

    return (colormaps["inferno"](np.linspace(0.0, 1.0, 256))[:, :3] * 255.0 + 0.5).astype(np.uint8)


def lut_index(temperature_c: Any, range_c: tuple[float, float]) -> np.ndarray:
    """Index (uint8) into the 256-entry colour map of temperatures [degC] over ``range_c``."""
    lo, hi = float(range_c[0]), float(range_c[1])
    if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
        raise ParameterError("range_c", range_c, "(lo, hi) finite with hi > lo [degC]")
    idx = np.array(temperature_c, dtype=np.float32) - np.float32(lo)  # a new array: no aliasing
    idx *= np.float32(255.0 / (hi - lo))
    idx += np.float32(0.5)  # round to the nearest of the 256 entries
    np.clip(idx, 0.0, 255.0, out=idx)
    idx[np.isnan(idx)] = 0.0
    return idx.astype(np.uint8)


def colormap_rgb(temperature_c: Any, range_c: tuple[float, float]) -> np.ndarray:
    """8-bit RGB (..., 3) of temperatures [degC] on the "inferno" map over ``range_c`` (clipped;
    NaN maps to the cold end)."""
    return lut()[lut_index(temperature_c, range_c)]


def rgba_u32(rgb: np.ndarray) -> np.ndarray:
    """Rerun's packed 0xRRGGBBAA colours (opaque) of an (n, 3) uint8 array."""
    c = np.asarray(rgb).astype(np.uint32)
    return (c[:, 0] << 24) | (c[:, 1] << 16) | (c[:, 2] << 8) | np.uint32(255)


def temperature_range_c(result: Any) -> tuple[float, float]:
    """Default colour range [degC]: the specimen's initial temperature (or the coldest surface
    reading, if colder) to the hottest of the true spot temperature, the target and the snapshot
    surfaces, rounded outward to whole degrees."""
    cfg = result.config
    lo = float(cfg.bench.specimen.initial_temperature_c)
    his = [lo + 1.0]
    profile = getattr(getattr(cfg, "task", None), "profile", None)
    if profile is not None:
        his.append(float(profile.target_c))
    t_true = np.asarray(result.series.get("t_true_c", []), dtype=float)
    if np.isfinite(t_true).any():
        his.append(float(np.nanmax(t_true)))
    for s in result.snapshots:
        surf = np.asarray(s.surface_c, dtype=float)
        if np.isfinite(surf).any():
            his.append(float(np.nanmax(surf)))
            lo = min(lo, float(np.nanmin(surf)))
    return float(math.floor(lo)), float(math.ceil(max(his)))


def jpeg(temperature_c: np.ndarray, range_c: tuple[float, float], quality: int = JPEG_QUALITY) -> bytes:
    """JPEG of a colour-mapped 2-D temperature map [degC] (the palette is applied by Pillow, in C;
    the same field always gives the same bytes)."""
    from PIL import Image

    img = Image.fromarray(np.ascontiguousarray(lut_index(temperature_c, range_c)), "P")
    img.putpalette(lut().ravel().tolist())
    buf = io.BytesIO()
    img.convert("RGB").save(buf, format="JPEG", quality=quality)
    return buf.getvalue()


def check_range(temperature_range: Any) -> tuple[float, float]:
    """``temperature_range`` as a (lo, hi) pair of floats [degC] with hi > lo."""
    try:
        lo_in, hi_in = temperature_range
    except (TypeError, ValueError):
        raise ParameterError("temperature_range", temperature_range, "(lo, hi) with hi > lo [degC]") from None
    lo = check.finite("temperature_range[0]", lo_in, "degC")
    hi = check.finite("temperature_range[1]", hi_in, "degC")
    if hi <= lo:
        raise ParameterError("temperature_range", temperature_range, "(lo, hi) with hi > lo [degC]")
    return lo, hi


def check_quality(jpeg_quality: Any) -> int:
    """``jpeg_quality`` as an int in [1, 100]."""
    if isinstance(jpeg_quality, bool) or not isinstance(jpeg_quality, (int, np.integer)) or not 1 <= jpeg_quality <= 100:
        raise ParameterError("jpeg_quality", jpeg_quality, "an integer in [1, 100]")
    return int(jpeg_quality)
