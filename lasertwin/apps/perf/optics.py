"""``lasertwin bench optics``: speed figures of :mod:`lasertwin.physics.optics` (never a pass/fail)."""

from __future__ import annotations

from lasertwin.physics.layout import default_tissue_plane
from typing import Any
import math
import numpy as np
import time
from lasertwin.physics.optics import default_beam


def run_benchmark(quick: bool = False) -> dict:
    """Microseconds per footprint + cell_average on an 80 x 80 grid (80 mm specimen), at normal
    incidence, at 1e-4 rad tilt (the robot's residual) and at 30 degrees; spot at the start of the
    ramp (d_f = 8 cm) and during the hold (d_f = 30 cm)."""
    beam = default_beam()
    plane = default_tissue_plane()
    edges = np.linspace(-0.04, 0.04, 81)
    repeats = 200 if quick else 2000
    figures: dict[str, Any] = {"grid": "80x80", "repeats": repeats}
    print(f"optics benchmark: footprint + cell_average on an 80 x 80 grid, {repeats} repeats")
    for d_f in (0.08, 0.30):
        for label, tilt in (("normal", 0.0), ("tilt_1e-4rad", 1e-4), ("tilt_30deg", math.radians(30.0))):
            rot = _tilted_down(tilt)
            pos = plane.origin_m - d_f * rot[:, 2]
            n = repeats if tilt < 0.1 else max(repeats // 10, 20)
            beam.footprint(pos, rot, plane).cell_average_w_per_m2(edges, edges)
            t0 = time.perf_counter()
            for _ in range(n):
                fp = beam.footprint(pos, rot, plane)
                fp.cell_average_w_per_m2(edges, edges)
            us = (time.perf_counter() - t0) / n * 1e6
            key = f"us_{label}_d{int(round(d_f * 100))}cm"
            figures[key] = us
            figures[key.replace("us_", "fast_path_")] = fp.uses_fast_path
            print(f"  d_f = {d_f * 100:4.0f} cm  {label:13s} {us:9.1f} us  (w = {fp.spot_radius_m * 1e3:.2f} mm, "
                  f"fast path: {fp.uses_fast_path})")
    return figures


def _tilted_down(tilt_rad: float) -> np.ndarray:
    """Rotation whose z column points down (-z world), tilted by ``tilt_rad`` about world y."""
    c, s = math.cos(tilt_rad), math.sin(tilt_rad)
    # columns x, y, z: z = (sin, 0, -cos); x = (cos, 0, sin); y = z cross x
    z = np.array([s, 0.0, -c])
    x = np.array([c, 0.0, s])
    return np.column_stack([x, np.cross(z, x), z])
