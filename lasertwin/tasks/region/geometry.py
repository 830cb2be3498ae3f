"""Region geometry: a disc or a star-shaped polygon on the tissue surface, specimen frame [m]."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from lasertwin.common import validate as check
from lasertwin.exceptions import ParameterError

__all__ = ["Region"]


@dataclass(frozen=True, eq=False)
class Region:
    """A region of the tissue surface, specimen coordinates [m].

    Build with :meth:`disc` or :meth:`polygon`.  A polygon must be star-shaped about its
    centroid (every boundary point visible from it; convex polygons are), so that the scan's
    rings can follow it.
    """

    kind: str
    centre_m: tuple[float, float]
    radius_m: float = 0.0
    vertices_m: tuple[tuple[float, float], ...] = ()

    @classmethod
    def disc(cls, centre_m: Any = (0.0, 0.0), radius_m: float = 5e-3) -> "Region":
        c = check.array("centre_m", centre_m, (2,), unit="m")
        r = check.in_range("radius_m", radius_m, 0.5e-3, 0.03, "m")
        return cls("disc", (float(c[0]), float(c[1])), float(r))

    @classmethod
    def polygon(cls, vertices_m: Any) -> "Region":
        v = check.array("vertices_m", vertices_m, (None, 2), unit="m")
        if v.shape[0] < 3:
            raise ParameterError("vertices_m", f"{v.shape[0]} vertices", "at least 3 vertices (x, y) [m]")
        x, y = v[:, 0], v[:, 1]
        xn, yn = np.roll(x, -1), np.roll(y, -1)
        cross = x * yn - xn * y
        area = 0.5 * cross.sum()
        if abs(area) < 1e-8:
            raise ParameterError("vertices_m", "a degenerate polygon", "a polygon of area >= 1e-8 m^2")
        cx = float(((x + xn) * cross).sum() / (6 * area))
        cy = float(((y + yn) * cross).sum() / (6 * area))
        if area < 0:  # store counter-clockwise
            v = v[::-1]
        region = cls("polygon", (cx, cy), 0.0, tuple((float(a), float(b)) for a, b in v))
        # star-shaped about the centroid: the polar angle of the vertices increases monotonically
        ang = np.unwrap(np.arctan2(v[:, 1] - cy, v[:, 0] - cx))
        d = np.diff(np.append(ang, ang[0] + 2 * np.pi))
        if np.any(d <= 0.0) or abs(d.sum() - 2 * np.pi) > 1e-6:
            raise ParameterError("vertices_m", "a polygon not star-shaped about its centroid",
                                 "a polygon whose every boundary point is visible from its centroid")
        size = float(np.max(np.hypot(v[:, 0] - cx, v[:, 1] - cy)))
        if not 0.5e-3 <= size <= 0.03:
            raise ParameterError("vertices_m", f"largest centroid distance {size:g} m", "[0.5e-3, 0.03] m")
        return region

    @property
    def centroid_m(self) -> np.ndarray:
        return np.array(self.centre_m, dtype=float)

    @property
    def area_m2(self) -> float:
        if self.kind == "disc":
            return math.pi * self.radius_m**2
        v = np.array(self.vertices_m)
        return float(0.5 * np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1]))

    @property
    def max_radius_m(self) -> float:
        """Largest distance from the centroid to the boundary [m]."""
        if self.kind == "disc":
            return self.radius_m
        v = np.array(self.vertices_m) - self.centroid_m
        return float(np.max(np.hypot(v[:, 0], v[:, 1])))

    @property
    def min_radius_m(self) -> float:
        """Smallest distance from the centroid to the boundary [m]."""
        if self.kind == "disc":
            return self.radius_m
        th = np.linspace(0, 2 * np.pi, 721)
        return float(np.min(self.boundary_radius_m(th)))

    def boundary_radius_m(self, theta_rad: Any) -> np.ndarray:
        """R(theta): distance from the centroid to the boundary along direction theta [m]."""
        th = np.asarray(theta_rad, dtype=float)
        if self.kind == "disc":
            return np.full(th.shape, self.radius_m)
        v = np.array(self.vertices_m) - self.centroid_m
        a = v
        b = np.roll(v, -1, axis=0)
        d = np.stack([np.cos(th), np.sin(th)], axis=-1)[..., None, :]  # (..., 1, 2)
        # ray t d meets segment a + u (b - a): solve [d, a - b] [t, u] = a
        e = b - a
        det = d[..., 0] * (-e[:, 1]) - d[..., 1] * (-e[:, 0])
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (a[:, 0] * (-e[:, 1]) - a[:, 1] * (-e[:, 0])) / det
            u = (d[..., 0] * a[:, 1] - d[..., 1] * a[:, 0]) / det
        ok = (np.abs(det) > 1e-18) & (u >= -1e-12) & (u <= 1 + 1e-12) & (t > 0)
        t = np.where(ok, t, np.inf)
        return np.min(t, axis=-1)

    def polar(self, x_m: Any, y_m: Any) -> tuple[np.ndarray, np.ndarray]:
        """(s, theta): s = distance from the centroid / R(theta) (s <= 1 inside)."""
        dx = np.asarray(x_m, dtype=float) - self.centre_m[0]
        dy = np.asarray(y_m, dtype=float) - self.centre_m[1]
        th = np.arctan2(dy, dx)
        return np.hypot(dx, dy) / self.boundary_radius_m(th), th

    def contains(self, x_m: Any, y_m: Any) -> np.ndarray:
        return self.polar(x_m, y_m)[0] <= 1.0

    def distance_outside_m(self, x_m: Any, y_m: Any) -> np.ndarray:
        """Distance from each point to the region [m] (0 inside)."""
        x = np.asarray(x_m, dtype=float)
        y = np.asarray(y_m, dtype=float)
        if self.kind == "disc":
            return np.maximum(np.hypot(x - self.centre_m[0], y - self.centre_m[1]) - self.radius_m, 0.0)
        v = np.array(self.vertices_m)
        a, b = v, np.roll(v, -1, axis=0)
        px, py = x[..., None], y[..., None]
        ex, ey = b[:, 0] - a[:, 0], b[:, 1] - a[:, 1]
        u = np.clip(((px - a[:, 0]) * ex + (py - a[:, 1]) * ey) / (ex * ex + ey * ey), 0.0, 1.0)
        d = np.min(np.hypot(px - a[:, 0] - u * ex, py - a[:, 1] - u * ey), axis=-1)
        return np.where(self.contains(x, y), 0.0, d)

    def outline_m(self, n: int = 96) -> np.ndarray:
        """Closed outline (n+1, 2) [m], specimen frame."""
        if self.kind == "disc":
            th = np.linspace(0, 2 * np.pi, n + 1)
            return self.centroid_m + self.radius_m * np.column_stack([np.cos(th), np.sin(th)])
        v = np.array(self.vertices_m)
        return np.vstack([v, v[:1]])

    def as_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "centre_m": list(self.centre_m), "radius_m": self.radius_m,
                "vertices_m": [list(p) for p in self.vertices_m], "area_m2": self.area_m2}
