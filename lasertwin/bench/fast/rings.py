"""The rings of the fast level's axisymmetric solver and what reads or feeds them: the graded
(r, z) grid (:class:`AxisymGrid`), the spot of a normal beam and the exact ring average of
its Gaussian (:func:`normal_spot`, :func:`gaussian_ring_average`, :func:`ring_mean`) and the interpolation of a ring map at given
radii (:class:`RadialSampler`).  The solver itself is :mod:`lasertwin.bench.fast.axisym`."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit

from lasertwin.common import validate as check
from lasertwin.common.jit import law
from lasertwin.exceptions import ParameterError
from lasertwin.physics.bioheat import Grid
from lasertwin.physics.layout import SPECIMEN_SIZE_M

__all__ = ["AxisymGrid", "RadialSampler", "gaussian_ring_average", "ring_mean", "normal_spot", "gaussian_peak_w_per_m2"]


@law
def normal_spot(tip_distance_m: float, focal_distance_m: float, waist_m: float, rayleigh_range_m: float) -> tuple[float, float]:
    """(axial distance from the waist [m], 1/e^2 spot radius w(d) = w0 sqrt(1 + (d/z_R)^2) [m])
    of a beam normal to the tissue with its tip ``tip_distance_m`` [m] away."""
    d = tip_distance_m - focal_distance_m
    ratio = d / rayleigh_range_m
    return d, waist_m * math.sqrt(1.0 + ratio * ratio)  # x * x: CPython's x ** 2 (libm pow) can differ by an ulp


@law
def gaussian_peak_w_per_m2(power_w: float, radius_m: float) -> float:
    """The peak irradiance 2P/(pi w^2) [W/m^2] of a Gaussian spot of power ``power_w`` [W] and
    1/e^2 radius ``radius_m`` [m]."""
    return 2.0 * power_w / (math.pi * radius_m * radius_m)


def _edges(name: str, value: Any) -> np.ndarray:
    out = check.array(name, value, (None,), unit="m")
    if out.size < 2 or not np.all(np.diff(out) > 0.0) or out[0] != 0.0:
        raise ParameterError(name, f"array of {out.size} edges", "strictly increasing edges from 0 [m]")
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class AxisymGrid:
    """Rings and layers: ``r_edges_m`` from 0 (the axis) to R, ``z_edges_m`` from 0 (the
    irradiated surface) to the depth, both in [m]."""

    r_edges_m: np.ndarray
    z_edges_m: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "r_edges_m", _edges("r_edges_m", self.r_edges_m))
        object.__setattr__(self, "z_edges_m", _edges("z_edges_m", self.z_edges_m))

    @property
    def shape(self) -> tuple[int, int]:
        return (self.r_edges_m.size - 1, self.z_edges_m.size - 1)

    @property
    def ring_areas_m2(self) -> np.ndarray:
        """pi (r_{i+1}^2 - r_i^2) [m^2]."""
        return math.pi * np.diff(self.r_edges_m**2)

    @property
    def r_centres_m(self) -> np.ndarray:
        """Representative radius of each ring, sqrt((r_i^2 + r_{i+1}^2)/2) [m]: a field a + b r^2
        takes its ring average there (0 would be the axis; the disc's is r_1/sqrt(2))."""
        e2 = self.r_edges_m**2
        return np.sqrt(0.5 * (e2[1:] + e2[:-1]))

    @property
    def dz_m(self) -> np.ndarray:
        return np.diff(self.z_edges_m)

    @property
    def z_centres_m(self) -> np.ndarray:
        return 0.5 * (self.z_edges_m[1:] + self.z_edges_m[:-1])

    @classmethod
    def graded(cls, *, radius_m: float = 0.5 * min(SPECIMEN_SIZE_M[:2]), z_edges_m: Any = None,
               core_radius_m: float = 1.3e-3, core_cell_m: float = 1e-4, radial_growth: float = 1.05,
               max_radial_cell_m: float = 1e-3) -> "AxisymGrid":
        """Rings of ``core_cell_m`` (the first a disc of half that radius) out to
        ``core_radius_m``, then growing by ``radial_growth`` up to ``max_radial_cell_m``, to
        ``radius_m`` [m]; layers ``z_edges_m`` (default: those of :meth:`Grid.default`)."""
        radius = check.positive("radius_m", radius_m, "m")
        z = Grid.default().z_edges_m if z_edges_m is None else z_edges_m
        g = Grid.graded(size_m=(2.0 * radius, 2.0 * radius, 1.0), core_half_width_m=core_radius_m,
                        core_cell_m=core_cell_m, lateral_growth=radial_growth, max_lateral_cell_m=max_radial_cell_m,
                        top_cell_m=0.5, depth_growth=1.0, max_depth_cell_m=0.5)
        e = g.x_edges_m
        return cls(np.concatenate([[0.0], e[(e > 1e-15) & (e < radius * (1.0 - 1e-12))], [radius]]), z)

    @classmethod
    def from_grid(cls, grid: Grid, **radial: float) -> "AxisymGrid":
        """The rings of :meth:`graded` (keywords: its radial ones) over the nearest side of a 3-D
        block, with its layers.  The depth grading dominates the 3-D grid's error, so sharing it
        keeps the two levels together; the radial grid is finer than the 3-D lateral one
        (0.1 mm rings growing by 5 %: cheap in 2-D), so that what separates the levels is the
        3-D grid's own lateral error."""
        if not isinstance(grid, Grid):
            raise ParameterError("grid", grid, "a lasertwin.physics.bioheat.Grid")
        half = min(-grid.x_edges_m[0], grid.x_edges_m[-1], -grid.y_edges_m[0], grid.y_edges_m[-1])
        if not half > 0.0:
            raise ParameterError("grid", "a block not containing the axis", "lateral edges spanning x = y = 0")
        return cls.graded(radius_m=float(half), z_edges_m=grid.z_edges_m, **radial)

    @classmethod
    def default(cls) -> "AxisymGrid":
        """:meth:`from_grid` of :meth:`lasertwin.physics.bioheat.Grid.default` (radius 40 mm, depth 20 mm)."""
        return cls.from_grid(Grid.default())

    def refined(self) -> "AxisymGrid":
        """Every ring and layer halved (for convergence studies)."""
        def half(e: np.ndarray) -> np.ndarray:
            out = np.empty(2 * e.size - 1)
            out[0::2], out[1::2] = e, 0.5 * (e[1:] + e[:-1])
            return out
        return AxisymGrid(half(self.r_edges_m), half(self.z_edges_m))


def gaussian_ring_average(r_edges_m: np.ndarray, radius_m: float, power_w: float) -> np.ndarray:
    """Ring-averaged irradiance [W/m^2] of I(r) = 2P/(pi w^2) exp(-2 r^2/w^2) on rings with edges
    ``r_edges_m`` (from 0) [m]: exact, the ring's power P (e^{-2 r_i^2/w^2} - e^{-2 r_{i+1}^2/w^2})
    over its area."""
    e = np.exp(r_edges_m * r_edges_m * (-2.0 / (radius_m * radius_m)))
    return (e[:-1] - e[1:]) * (power_w / math.pi) / np.diff(r_edges_m * r_edges_m)


class RadialSampler:
    """Values of a ring map at given radii: 4-point Lagrange interpolation in s = r^2 through the
    rings' representative points (a field that is smooth and even in r is smooth in r^2; a + b r^2
    is read exactly, also on the axis), held flat beyond the outer ring.

    Args:
        grid: the rings.
        radii_m: (n,) radii >= 0 to read [m].
    """

    def __init__(self, grid: AxisymGrid, radii_m: Any) -> None:
        r = check.array("radii_m", radii_m, (None,), min_value=0.0, unit="m")
        s_nodes = grid.r_centres_m**2
        n = s_nodes.size
        order = min(4, n)
        s = np.minimum(r * r, s_nodes[-1])
        i = np.searchsorted(s_nodes, s, side="right") - 1
        start = np.clip(i - (order // 2 - 1), 0, n - order)
        idx = start[:, None] + np.arange(order)[None, :]
        nodes = s_nodes[idx]
        w = np.ones_like(nodes)
        for j in range(order):
            for k in range(order):
                if k != j:
                    w[:, j] *= (s - nodes[:, k]) / (nodes[:, j] - nodes[:, k])
        mat = np.zeros((r.size, n))
        np.add.at(mat, (np.repeat(np.arange(r.size), order), idx.ravel()), w.ravel())
        self.matrix = mat
        self.columns = int(idx.max()) + 1  # rings beyond this one are never read

    def __call__(self, ring_values: np.ndarray) -> np.ndarray:
        return self.matrix @ ring_values


@njit(cache=True, nogil=True)
def ring_mean(r2_edges, radius_m, power_w, q_prev, q_mean):  # pragma: no cover - compiled
    """The trapezoidal mean of a tick's ring powers [W]: q_mean <- (q_prev + q)/2 and q_prev <- q
    for the ring powers of a Gaussian spot of 1/e^2 radius ``radius_m`` [m] and power ``power_w``
    [W], q_i = P (exp(-2 r_i^2/w^2) - exp(-2 r_{i+1}^2/w^2)) on the rings of squared edges
    ``r2_edges`` [m^2]; returns sum(q_mean)."""
    c = -2.0 / (radius_m * radius_m)
    e0 = np.exp(r2_edges[0] * c)
    total = 0.0
    for i in range(q_prev.size):
        e1 = np.exp(r2_edges[i + 1] * c)
        q = (e0 - e1) * power_w
        m = 0.5 * (q_prev[i] + q)
        q_mean[i] = m
        total += m
        q_prev[i] = q
        e0 = e1
    return total
