"""The browser check's pixel tests (tools/screenshot_recording.py) on hand-made screenshots: an
empty layout fails every view, a drawn one passes, and hot colours are found only where drawn."""

from __future__ import annotations

import io
import sys
from pathlib import Path

import numpy as np
from PIL import Image

sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "tools"))
import screenshot_recording as sr  # noqa: E402

from lasertwin.apps.viz import colour  # noqa: E402


def _png(img: np.ndarray) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(img.astype(np.uint8)).save(buf, format="PNG")
    return buf.getvalue()


def _fill(img: np.ndarray, frac: tuple, value) -> None:
    h, w = img.shape[:2]
    x0, y0, x1, y1 = frac
    img[int(y0 * h):int(y1 * h), int(x0 * w):int(x1 * w)] = value


def test_empty_layout_fails_every_view_and_a_drawn_one_passes():
    views = sr.trial_views()
    blank = np.full((sr.HEIGHT, sr.WIDTH, 3), 255)
    res = sr.check(_png(blank), views, want_hot=True)
    assert not res["ok"] and all(any(f.startswith(name + ":") for f in res["failures"]) for name in views)

    drawn = blank.copy()
    lut = colour.lut()
    for name, frac in views.items():
        kind = name.split(":")[0]
        if kind == "closeup":
            _fill(drawn, frac, lut[20])  # a cold surface, hot in the middle
            x0, y0, x1, y1 = frac
            _fill(drawn, (x0 + 0.4 * (x1 - x0), y0 + 0.4 * (y1 - y0), x0 + 0.6 * (x1 - x0), y0 + 0.6 * (y1 - y0)), lut[230])
        elif kind == "image":
            _fill(drawn, frac, lut[120])
        elif kind == "text":
            _fill(drawn, frac, 30)
        elif kind == "bench":
            _fill(drawn, frac, (140, 110, 80))
        else:  # a plot: coloured lines over the axes
            x0, y0, x1, y1 = frac
            for k in range(5):
                y = y0 + (0.2 + 0.15 * k) * (y1 - y0)
                _fill(drawn, (x0, y, x1, y + 0.004), (31, 119, 180))
    res = sr.check(_png(drawn), views, want_hot=True)
    assert res["ok"], res["failures"]


def test_grey_placeholder_is_not_an_image_and_grey_is_not_hot():
    px = np.full((50, 50, 3), 190)  # the viewer's grey while an image decodes
    assert sr.drawn_fraction(px) == 0.0 and sr.hot(px) == 0
    inferno = colour.lut()[None, :, :].repeat(4, axis=0).astype(int)
    hot = sr.hot(inferno) / 4
    assert 40 <= hot <= 110  # the orange-to-yellow top of the map, not its dark half
    assert sr.hot(inferno[:, :128]) == 0


def test_region_layout_blank_fails_every_view_and_drawn_passes():
    views = sr.roi_views()
    blank = np.full((sr.HEIGHT, sr.WIDTH, 3), 255)
    res = sr.check(_png(blank), views, want_hot=True)
    assert all(any(f.startswith(name + ":") for f in res["failures"]) for name in views)
    lut = colour.lut()
    cold = blank.copy()
    for name, frac in views.items():
        kind = name.split(":")[0]
        if kind in ("image", "heatmap"):
            _fill(cold, frac, lut[40])
        elif kind == "scene":
            _fill(cold, frac, (0, 200, 255))
        elif kind == "text":
            _fill(cold, frac, 30)
        else:
            x0, y0, x1, y1 = frac
            _fill(cold, (x0, y0 + 0.5 * (y1 - y0), x1, y0 + 0.5 * (y1 - y0) + 0.004), (31, 119, 180))
    res = sr.check(_png(cold), views, want_hot=True)
    assert res["failures"] == ["heatmap:region surface: no hot colours in the heat map (0 px)"]
    hot = cold.copy()
    x0, y0, x1, y1 = views["heatmap:region surface"]
    _fill(hot, (x0 + 0.1 * (x1 - x0), y0 + 0.1 * (y1 - y0), x0 + 0.3 * (x1 - x0), y0 + 0.3 * (y1 - y0)), lut[235])
    assert sr.check(_png(hot), views, want_hot=True)["ok"]
