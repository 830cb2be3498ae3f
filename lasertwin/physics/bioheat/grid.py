"""The finite-volume grid of the tissue block (:class:`Grid`, graded rectilinear) and its face
conditions (:class:`Face`, :class:`Boundary`) with the surface heat-loss constants."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lasertwin.common import validate as check
from lasertwin.exceptions import ParameterError
from lasertwin.physics.layout import SPECIMEN_SIZE_M

__all__ = [
    "EFFECTIVE_SURFACE_H_W_PER_M2_K",
    "FREE_CONVECTION_H_W_PER_M2_K",
    "STEFAN_BOLTZMANN_W_PER_M2_K4",
    "FACE_NAMES",
    "Grid",
    "Face",
    "Boundary",
]

#: Effective top-surface loss coefficient [W/(m^2 K)]: convection + evaporation + radiation.
#: Source: the lab's FEM code uses effective 80-500 W/(m^2 K) (docs/parameters.md).
EFFECTIVE_SURFACE_H_W_PER_M2_K = 200.0
#: Free convection to room air on the sides [W/(m^2 K)]; free convection is 5-25 (parameters.md).
FREE_CONVECTION_H_W_PER_M2_K = 10.0
STEFAN_BOLTZMANN_W_PER_M2_K4 = 5.670374419e-8
#: The six faces of the block; "top" is the irradiated surface z = 0, "bottom" is z = depth.
FACE_NAMES: tuple[str, ...] = ("top", "bottom", "x_min", "x_max", "y_min", "y_max")
_KINDS = ("fixed", "insulated", "convective")


# --------------------------------------------------------------------------------------- grid
def _edges(name: str, value: Any) -> np.ndarray:
    out = check.array(name, value, (None,), unit="m")
    if out.size < 2:
        raise ParameterError(name, f"array of {out.size} edges", "at least 2 edges (1 cell)")
    if not np.all(np.diff(out) > 0.0):
        raise ParameterError(name, "non-increasing edges", "strictly increasing edges [m]")
    out.setflags(write=False)
    return out


def _geometric(first_m: float, growth: float, max_m: float, length_m: float) -> np.ndarray:
    """Cell widths starting at ``first_m``, each ``growth`` times the last, capped at ``max_m``,
    summing exactly to ``length_m`` (all scaled by one factor <= 1 so the ratio stays ``growth``)."""
    widths: list[float] = []
    total = 0.0
    w = first_m
    while total < length_m * (1.0 - 1e-12):
        widths.append(min(w, max_m))
        total += widths[-1]
        w *= growth
    out = np.array(widths)
    return out * (length_m / out.sum())


@dataclass(frozen=True, eq=False)
class Grid:
    """Rectilinear finite-volume grid of the block, edges in [m].

    x, y: specimen frame, centred on the middle of the top face; z: depth below the surface,
    ``z_edges_m[0] == 0`` (the irradiated face), increasing downward.
    """

    x_edges_m: np.ndarray
    y_edges_m: np.ndarray
    z_edges_m: np.ndarray

    def __post_init__(self) -> None:
        for name in ("x_edges_m", "y_edges_m", "z_edges_m"):
            object.__setattr__(self, name, _edges(name, getattr(self, name)))
        if self.z_edges_m[0] != 0.0:
            raise ParameterError("z_edges_m[0]", float(self.z_edges_m[0]), "0 (the irradiated surface)")

    @property
    def shape(self) -> tuple[int, int, int]:
        return (self.x_edges_m.size - 1, self.y_edges_m.size - 1, self.z_edges_m.size - 1)

    @property
    def n_cells(self) -> int:
        nx, ny, nz = self.shape
        return nx * ny * nz

    @property
    def x_centres_m(self) -> np.ndarray:
        return 0.5 * (self.x_edges_m[1:] + self.x_edges_m[:-1])

    @property
    def y_centres_m(self) -> np.ndarray:
        return 0.5 * (self.y_edges_m[1:] + self.y_edges_m[:-1])

    @property
    def z_centres_m(self) -> np.ndarray:
        return 0.5 * (self.z_edges_m[1:] + self.z_edges_m[:-1])

    @property
    def dx_m(self) -> np.ndarray:
        return np.diff(self.x_edges_m)

    @property
    def dy_m(self) -> np.ndarray:
        return np.diff(self.y_edges_m)

    @property
    def dz_m(self) -> np.ndarray:
        return np.diff(self.z_edges_m)

    @classmethod
    def graded(
        cls,
        *,
        size_m: tuple[float, float, float] = SPECIMEN_SIZE_M,
        core_half_width_m: float = 3.0e-3,
        core_cell_m: float = 2.0e-4,
        lateral_growth: float = 1.12,
        max_lateral_cell_m: float = 4.0e-3,
        top_cell_m: float = 1.0e-6,
        depth_growth: float = 1.28,
        max_depth_cell_m: float = 2.5e-3,
    ) -> "Grid":
        """Graded grid: a uniform lateral core around x = y = 0 with cells growing geometrically
        outward, and a thin top layer growing geometrically with depth.

        Args:
            size_m: block (x width, y width, depth) [m], centred laterally on 0.
            core_half_width_m: half-width of the uniform lateral core [m].
            core_cell_m: lateral cell width in the core [m] (the core holds an odd number of
                cells, so one cell is centred on x = 0).
            lateral_growth: ratio of neighbouring lateral cell widths outside the core (>= 1).
            max_lateral_cell_m: cap on the lateral cell width [m].
            top_cell_m: thickness of the top cell [m] (the widths are scaled down by at most one
                growth factor so that they fill the depth exactly).
            depth_growth: ratio of neighbouring cell thicknesses (>= 1).  The default, 1.28, is
                the grid contract's against an independent solver (:mod:`lasertwin.apps.gridref`):
                the 30 % of before put 1.1-1.5 mm cells at 3-6 mm depth, too coarse for the
                section read down to 5 mm (docs/physics.md, "Grid accuracy").
            max_depth_cell_m: cap on the cell thickness [m].
        """
        if not (isinstance(size_m, (tuple, list, np.ndarray)) and len(size_m) == 3):
            raise ParameterError("size_m", size_m, "(x width, y width, depth) [m]")
        sx, sy, sz = (check.positive(f"size_m[{i}]", v, "m") for i, v in enumerate(size_m))
        core_cell = check.positive("core_cell_m", core_cell_m, "m")
        core_half = check.positive("core_half_width_m", core_half_width_m, "m")
        g_lat = check.in_range("lateral_growth", lateral_growth, 1.0, 3.0)
        max_lat = check.positive("max_lateral_cell_m", max_lateral_cell_m, "m")
        top = check.positive("top_cell_m", top_cell_m, "m")
        g_z = check.in_range("depth_growth", depth_growth, 1.0, 3.0)
        max_z = check.positive("max_depth_cell_m", max_depth_cell_m, "m")
        if max_lat < core_cell:
            raise ParameterError("max_lateral_cell_m", max_lat, f">= core_cell_m = {core_cell:g} [m]")
        if max_z < top:
            raise ParameterError("max_depth_cell_m", max_z, f">= top_cell_m = {top:g} [m]")
        if top >= sz:
            raise ParameterError("top_cell_m", top, f"< depth size_m[2] = {sz:g} [m]")

        def lateral(width: float, name: str) -> np.ndarray:
            half = 0.5 * width
            n_core = int(round(2.0 * core_half / core_cell)) | 1  # odd: a cell centred on 0
            while n_core > 1 and n_core * core_cell > width:
                n_core -= 2
            core_edges = (np.arange(n_core + 1) - 0.5 * n_core) * core_cell
            rest = half - core_edges[-1]
            if rest < -1e-15:
                raise ParameterError(name, width, f"> the core width {n_core * core_cell:g} [m]")
            if rest <= 1e-12 * half:
                return core_edges * (half / core_edges[-1])
            outer = _geometric(core_cell * g_lat, g_lat, max_lat, rest)
            right = core_edges[-1] + np.cumsum(outer)
            right[-1] = half
            return np.concatenate([-right[::-1], core_edges, right])

        z = np.concatenate([[0.0], np.cumsum(_geometric(top, g_z, max_z, sz))])
        z[-1] = sz
        return cls(lateral(sx, "size_m[0]"), lateral(sy, "size_m[1]"), z)

    @classmethod
    def default(cls) -> "Grid":
        """The grid used by the study (see the module docstring): the specimen block."""
        return cls.graded()

    @classmethod
    def uniform(cls, size_m: tuple[float, float, float], shape: tuple[int, int, int]) -> "Grid":
        """Uniform grid of ``shape`` cells over a block of ``size_m`` [m] (lateral centred on 0)."""
        sx, sy, sz = (check.positive(f"size_m[{i}]", v, "m") for i, v in enumerate(size_m))
        n = [int(check.in_range(f"shape[{i}]", v, 1, 10**6)) for i, v in enumerate(shape)]
        return cls(np.linspace(-sx / 2, sx / 2, n[0] + 1), np.linspace(-sy / 2, sy / 2, n[1] + 1),
                   np.linspace(0.0, sz, n[2] + 1))

    def refined(self) -> "Grid":
        """Every cell halved along each axis (for convergence studies)."""
        def half(e: np.ndarray) -> np.ndarray:
            mid = 0.5 * (e[1:] + e[:-1])
            out = np.empty(2 * e.size - 1)
            out[0::2], out[1::2] = e, mid
            return out
        return Grid(half(self.x_edges_m), half(self.y_edges_m), half(self.z_edges_m))


# ---------------------------------------------------------------------------------- boundary
@dataclass(frozen=True)
class Face:
    """Thermal condition of one face of the block.

    Attributes:
        kind: "fixed" (temperature held), "insulated" (no flux) or "convective" (flux
            h (T_surface - T_face)).
        h_w_per_m2_k: heat transfer coefficient for "convective" [W/(m^2 K)], >= 0 (0 = insulated).
        temperature_c: the face's fixed or ambient temperature [degC]; None = the boundary's ambient.
    """

    kind: str
    h_w_per_m2_k: float = 0.0
    temperature_c: float | None = None

    def __post_init__(self) -> None:
        check.choice("kind", self.kind, _KINDS)
        object.__setattr__(self, "h_w_per_m2_k", check.non_negative("h_w_per_m2_k", self.h_w_per_m2_k, "W/(m^2 K)"))
        if self.kind != "convective" and self.h_w_per_m2_k != 0.0:
            raise ParameterError("h_w_per_m2_k", self.h_w_per_m2_k, f"0 for a {self.kind!r} face")
        if self.temperature_c is not None:
            object.__setattr__(self, "temperature_c",
                               check.in_range("temperature_c", self.temperature_c, -50.0, 200.0, "degC"))

    @classmethod
    def fixed(cls, temperature_c: float | None = None) -> "Face":
        return cls("fixed", 0.0, temperature_c)

    @classmethod
    def insulated(cls) -> "Face":
        return cls("insulated")

    @classmethod
    def convective(cls, h_w_per_m2_k: float, temperature_c: float | None = None) -> "Face":
        return cls("convective", h_w_per_m2_k, temperature_c)


@dataclass(frozen=True)
class Boundary:
    """Conditions on the six faces.  Defaults: see the module docstring.

    Attributes:
        top: the irradiated face z = 0.
        bottom: the face on the table, z = depth.
        x_min, x_max, y_min, y_max: the sides.
        ambient_c: ambient (room) temperature [degC]; None = the tissue's initial temperature.
        top_radiation: add linearised radiation h_rad = 4 eps sigma T_amb^3 to the top face
            (eps: the tissue's emissivity).  Off by default: the effective h contains it.
    """

    top: Face = field(default_factory=lambda: Face.convective(EFFECTIVE_SURFACE_H_W_PER_M2_K))
    bottom: Face = field(default_factory=Face.fixed)
    x_min: Face = field(default_factory=lambda: Face.convective(FREE_CONVECTION_H_W_PER_M2_K))
    x_max: Face = field(default_factory=lambda: Face.convective(FREE_CONVECTION_H_W_PER_M2_K))
    y_min: Face = field(default_factory=lambda: Face.convective(FREE_CONVECTION_H_W_PER_M2_K))
    y_max: Face = field(default_factory=lambda: Face.convective(FREE_CONVECTION_H_W_PER_M2_K))
    ambient_c: float | None = None
    top_radiation: bool = False

    def __post_init__(self) -> None:
        for name in FACE_NAMES:
            if not isinstance(getattr(self, name), Face):
                raise ParameterError(name, getattr(self, name), "a Face")
        if self.ambient_c is not None:
            object.__setattr__(self, "ambient_c", check.in_range("ambient_c", self.ambient_c, -50.0, 200.0, "degC"))
        if not isinstance(self.top_radiation, bool):
            raise ParameterError("top_radiation", self.top_radiation, "True or False")

    @classmethod
    def insulated(cls, *, ambient_c: float | None = None, top_radiation: bool = False,
                  **faces: Face) -> "Boundary":
        """Every face insulated, except those given as keywords (e.g. ``top=Face.convective(200)``)."""
        for name in faces:
            check.choice("face", name, FACE_NAMES)
        kw: dict[str, Any] = {n: Face.insulated() for n in FACE_NAMES}
        kw.update(faces)
        return cls(**kw, ambient_c=ambient_c, top_radiation=top_radiation)

    def face(self, name: str) -> Face:
        check.choice("face", name, FACE_NAMES)
        return getattr(self, name)
