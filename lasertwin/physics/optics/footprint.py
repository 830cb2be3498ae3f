"""The footprint of a beam pose on the tissue plane: the irradiance that one fibre-tip pose puts
on the specimen, and its cell averages on the solver's grid.

The beam axis (the z column of the tip rotation) meets the tissue plane at the spot centre.  The
irradiance at a surface point is the beam intensity at the point's radial distance from the axis
and at the point's own axial distance, times the cosine of the incidence angle (the angle between
the axis and the inward normal), times (1 - R) for the Fresnel reflectance R at that angle.  A
tilted beam therefore makes an elliptical spot, slightly larger and dimmer on its far side.  This
is the paraxial model (:mod:`lasertwin.physics.optics.beam` says what it neglects).

Cell averages (what the solver consumes, every 10 ms): at normal incidence, and for tilts whose
first-order error bound is below :data:`FAST_PATH_TOLERANCE`, the exact separable erf form of a
circular spot; otherwise tensor Gauss-Legendre panels over the cells near the spot
(:mod:`lasertwin.physics.optics.cells` gives both and their accuracy).

Pose after pose (the loop's 10 ms path): :class:`PoseFootprints` reads a beam, a plane and a
reflection model once and then checks only each pose, in Python floats;
:meth:`GaussianBeam.footprint` is one such call.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from lasertwin.common import validate as check
from lasertwin.exceptions import ParameterError, UnreachableError
from .cells import CellEdges, clip_cells, panel_nodes, separable_average, separable_factors
from lasertwin.physics.layout import TissuePlane
from .fresnel import REFLECTION_MODES, WATER_REFRACTIVE_INDEX, fresnel, index_arg, normal_reflectance
from .separable import SeparableIrradiance

__all__ = ["MAX_INCIDENCE_ANGLE_RAD", "FAST_PATH_TOLERANCE", "BeamMissError", "Footprint", "PoseFootprints"]

#: Largest accepted incidence angle [rad].  Beyond it the spot is > 5.8x elongated and the paraxial
#: single-angle model degrades; at tan(theta) >= pi w0 / lambda part of the divergence cone misses
#: the plane altogether.
MAX_INCIDENCE_ANGLE_RAD = math.radians(80.0)
#: A tilted pose uses the exact separable (circular) cell average when the bound on the pointwise
#: error of that approximation, relative to the peak irradiance, is below this.  1e-5 of a 30 K
#: rise is 0.3 mK, a hundredth of the camera's NETD; it admits tilts up to ~1e-3 rad at w0 = 168 um.
FAST_PATH_TOLERANCE = 1e-5
# The tilted path integrates only over the box around the 1/e^2 ellipse scaled by this: outside it
# the irradiance is below exp(-2 * 4^2) = 1.3e-14 of the local on-axis value.
_SUPPORT_RADII = 4.0
# Constants of the fast-path error bound (see Footprint.fast_path_error_bound).
_G_W_SLOPE = 0.416  # max_u u |4u^2 - 2| exp(-2u^2)
_G_ELLIPSE = 0.5 + 0.368  # ln cos(theta) ~ -theta^2/2, plus max_u 2u^2 exp(-2u^2) = 1/e


class BeamMissError(ParameterError, UnreachableError):
    """The fibre pose does not put the beam on the tissue (pointing away, parallel, tip inside the
    tissue, or too oblique).  Both a :class:`ParameterError` and an :class:`UnreachableError`."""


class Footprint:
    """The irradiance that one beam pose puts on the tissue plane, in specimen coordinates.

    Build it with :meth:`GaussianBeam.footprint`.  All coordinates are the specimen frame's x, y
    [m]; irradiances are transmitted (after Fresnel reflection) in W/m^2 on the surface.

    Attributes (read-only):
        beam: the :class:`GaussianBeam`.
        centre_m: (2,) where the beam axis meets the plane.
        axial_distance_m: signed waist-to-centre distance along the axis (d_f).
        tip_distance_m: emitting-end-to-centre distance along the axis.
        spot_radius_m: w(axial_distance_m), the 1/e^2 radius of the beam at the centre, measured
            normal to the axis.
        incidence_angle_rad: angle between the beam axis and the inward surface normal.
        reflectance: Fresnel reflectance used (0 for reflection="none").
        transmitted_power_w: P (1 - reflectance).
        peak_irradiance_w_per_m2: irradiance at the spot centre, I_peak(d) cos(theta) (1 - R) (for a
            tilted spot the pointwise maximum lies slightly towards the near side, higher by
            O((k tan theta)^2)).
        ellipse_centre_m, ellipse_semi_axes_m, major_axis_direction: the 1/e^2 spot, i.e. the exact
            intersection of the beam's 1/e^2 hyperboloid r = w(d) with the plane: an ellipse with
            semi-axes (a, b), a along ``major_axis_direction`` (the in-plane direction of the beam),
            a / b = 1 / sqrt(cos^2 theta - (lambda/(pi w0))^2 sin^2 theta) (1/cos theta to first
            order), its centre shifted from ``centre_m`` towards the far side.
        uses_fast_path: True when :meth:`cell_average_w_per_m2` uses the exact circular erf form,
            i.e. when :attr:`fast_path_error_bound` <= :data:`FAST_PATH_TOLERANCE`.
    """

    __slots__ = (
        "beam", "centre_m", "axial_distance_m", "tip_distance_m", "spot_radius_m",
        "incidence_angle_rad", "reflectance", "transmitted_power_w", "peak_irradiance_w_per_m2",
        "ellipse_centre_m", "ellipse_semi_axes_m", "major_axis_direction", "uses_fast_path",
        "_u", "_cos", "_sin", "_coef",
    )

    def __init__(self) -> None:
        raise TypeError("build a Footprint with GaussianBeam.footprint(...) or optics.footprint(...)")

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f"Footprint is immutable (tried to set {name!r})")

    @classmethod
    def from_specimen_pose(
        cls, beam: Any, p: Any, u: Any, reflection: str, index: complex
    ) -> Footprint:
        """The footprint of a tip at ``p`` (3,) [m] whose beam runs along the unit vector ``u``
        (3,), both in the specimen frame (arrays or sequences of floats); ``reflection`` and
        ``index`` already checked (:meth:`GaussianBeam.footprint` checks them)."""
        p_x, p_y, height = p.tolist() if isinstance(p, np.ndarray) else p
        u_x, u_y, u_z = u.tolist() if isinstance(u, np.ndarray) else u
        return cls._of_pose(beam, _beam_constants(beam), p_x, p_y, height, u_x, u_y, u_z, reflection, index)

    @classmethod
    def _of_pose(cls, beam: Any, constants: tuple, p_x: float, p_y: float, height: float, u_x: float, u_y: float,
                 uz: float, reflection: str, index: complex) -> Footprint:
        # Python floats for the scalar arithmetic below (the same IEEE operations as numpy's
        # scalars, without their per-operation dispatch); ``constants``: _beam_constants(beam)
        if height < 0.0:
            raise BeamMissError(
                "tip_position_m", [p_x, p_y, height], "a point on the outer side of the tissue plane",
                f"the tip is {-height:g} m inside the tissue (specimen frame z < 0)",
            )
        cos_t = -uz
        if cos_t <= 1e-12:
            raise BeamMissError(
                "tip_rotation", [u_x, u_y, uz], "a beam direction (z column) pointing into the tissue",
                "the beam is parallel to the tissue plane" if abs(uz) <= 1e-12
                else "the beam points away from the tissue",
            )
        sin_t = math.sqrt(max(0.0, 1.0 - cos_t * cos_t))
        theta = math.atan2(sin_t, cos_t)
        if theta > MAX_INCIDENCE_ANGLE_RAD:
            raise BeamMissError(
                "tip_rotation", [u_x, u_y, uz],
                f"an incidence angle <= {math.degrees(MAX_INCIDENCE_ANGLE_RAD):g} deg",
                f"got {math.degrees(theta):.4g} deg",
            )
        focal, w0, z_r, k, power = constants
        t = height / cos_t
        self = object.__new__(cls)
        put = object.__setattr__
        put(self, "beam", beam)
        c_x, c_y = p_x + t * u_x, p_y + t * u_y
        put(self, "tip_distance_m", t)
        d = t - focal
        put(self, "axial_distance_m", d)
        w = w0 * math.sqrt(1.0 + (d / z_r) ** 2)
        put(self, "spot_radius_m", w)
        put(self, "incidence_angle_rad", theta)
        if reflection == "none":
            refl = 0.0
        elif reflection == "normal":
            refl = normal_reflectance(index)
        else:
            refl = fresnel(cos_t, sin_t, index)
        put(self, "reflectance", refl)
        transmitted = power * (1.0 - refl)
        put(self, "transmitted_power_w", transmitted)
        coef = 2.0 * transmitted * cos_t / math.pi
        put(self, "_coef", coef)
        put(self, "peak_irradiance_w_per_m2", coef / (w * w))
        put(self, "_u", (u_x, u_y, uz))
        put(self, "_cos", cos_t)
        put(self, "_sin", sin_t)
        if sin_t > 0.0:
            norm = math.hypot(u_x, u_y)
            e_x, e_y = u_x / norm, u_y / norm
        else:
            e_x, e_y = 1.0, 0.0
        a0, semi_a, semi_b = _conic(1.0, w, d, k, cos_t, sin_t)
        points = np.array([c_x, c_y, e_x, e_y, c_x + a0 * e_x, c_y + a0 * e_y])  # one read-only array, three views
        points.flags.writeable = False
        put(self, "centre_m", points[0:2])
        put(self, "major_axis_direction", points[2:4])
        put(self, "ellipse_centre_m", points[4:6])
        put(self, "ellipse_semi_axes_m", (semi_a, semi_b))
        put(self, "uses_fast_path", _fast_path_bound(k, sin_t) <= FAST_PATH_TOLERANCE)
        return self

    @property
    def fast_path_error_bound(self) -> float:
        """Bound on |I_exact - I_circular| / I_peak over the plane, to first order in theta, where
        I_circular is the circular spot of the fast path (0 at normal incidence).

        The circular form uses w = w(d_c) everywhere.  Over the spot the axial distance changes by
        a sin(theta), so ln w changes by (w'/w) a sin(theta) with w' = dw/dd <= lambda/(pi w0); the
        resulting relative error is at most max_u u|4u^2 - 2|e^{-2u^2} w' sin(theta).  The
        ellipticity (factor cos^2 in the exponent) and the cos(theta) peak factor add at most
        (1/2 + 1/e) sin^2(theta).
        """
        return _fast_path_bound(self.beam.divergence_rad, self._sin)

    # ------------------------------------------------------------------ evaluation
    def irradiance_w_per_m2(self, x_m: Any, y_m: Any) -> np.ndarray:
        """Transmitted irradiance [W/m^2] at specimen points (x, y) (broadcast arrays) [m]."""
        x = check.array("x_m", x_m, unit="m")
        y = check.array("y_m", y_m, unit="m")
        try:
            shape = np.broadcast_shapes(x.shape, y.shape)
        except ValueError:
            raise ParameterError("y_m", f"array of shape {y.shape}", f"shape broadcastable with x_m {x.shape}") from None
        dx = np.broadcast_to(x - self.centre_m[0], shape).reshape(-1)
        dy = np.broadcast_to(y - self.centre_m[1], shape).reshape(-1)
        return self._eval(dx, dy).reshape(shape)

    def _eval(self, dx: np.ndarray, dy: np.ndarray) -> np.ndarray:
        # I = coef / w^2 exp(-2 r^2 / w^2) with w^2 = w0^2 g, g = 1 + ((d_c + du) / z_R)^2, where
        # du = axial offset from the centre and r^2 = |delta|^2 - du^2; in place, the tilted path
        # calls this on ~1e5 points.
        ux, uy = float(self._u[0]), float(self._u[1])
        beam = self.beam
        inv_zr = 1.0 / beam.rayleigh_range_m
        du = dx * ux + dy * uy
        r2 = dx * dx + dy * dy
        r2 -= du * du
        du += self.axial_distance_m
        du *= inv_zr
        du *= du
        du += 1.0
        inv_g = np.reciprocal(du, out=du)
        r2 *= inv_g
        r2 *= -2.0 / beam.waist_m**2
        out = np.exp(r2, out=r2)
        out *= inv_g
        out *= self._coef / beam.waist_m**2
        return out

    def cell_average_w_per_m2(self, x_edges_m: Any, y_edges_m: Any) -> np.ndarray:
        """Cell-averaged transmitted irradiance [W/m^2], shape (nx, ny), on the rectilinear grid
        with the given increasing edges [m] (specimen x and y).

        Near-normal poses (:attr:`uses_fast_path`) use the exact separable erf form of a circular
        spot of radius :attr:`spot_radius_m` carrying :attr:`transmitted_power_w`.  Tilted poses
        integrate :meth:`irradiance_w_per_m2` by tensor Gauss-Legendre panels sized to the
        smallest beam radius over the spot (panel averages exact to ~1e-9 of the peak), over the
        cells that meet the 4-radius support box; cells outside it get 0.
        """
        return self.cell_average_on(CellEdges(x_edges_m, y_edges_m))

    def cell_average_on(self, edges: "CellEdges", separable: bool = False) -> Any:
        """:meth:`cell_average_w_per_m2` on a grid's :class:`CellEdges` (checked once when they
        were built, so the loop checks its grid once per trial, not twice per tick).  With
        ``separable``, a pose on the fast path gives the same numbers as a
        :class:`lasertwin.physics.optics.SeparableIrradiance` (one outer product), which the
        solver transforms in a fraction of a map's cost; a tilted pose still gives a map."""
        if type(edges) is not CellEdges:
            raise ParameterError("edges", edges, "a lasertwin.physics.optics.CellEdges")
        xe, ye, hx, hy = edges.x_edges_m, edges.y_edges_m, edges.x_widths_m, edges.y_widths_m
        if self.uses_fast_path:
            if separable:
                fx, fy = separable_factors(xe, ye, hx, hy, self.centre_m, self.spot_radius_m, self.transmitted_power_w)
                return SeparableIrradiance.of_spot(fx, fy)
            return separable_average(xe, ye, hx, hy, self.centre_m, self.spot_radius_m, self.transmitted_power_w)
        return self._tilted_cell_average(xe, ye, hx, hy)

    def _tilted_cell_average(self, xe: np.ndarray, ye: np.ndarray, hx: np.ndarray, hy: np.ndarray) -> np.ndarray:
        beam = self.beam
        e1 = self.major_axis_direction
        a0, sa, sb = _conic(_SUPPORT_RADII, self.spot_radius_m, self.axial_distance_m,
                            beam.divergence_rad, self._cos, self._sin)
        out = np.zeros((xe.size - 1, ye.size - 1))
        if sa is None:  # open support contour (very oblique): integrate the whole grid
            lo = np.array([xe[0], ye[0]])
            hi = np.array([xe[-1], ye[-1]])
        else:
            c = self.centre_m + a0 * e1
            half = np.sqrt((sa * e1) ** 2 + (sb * e1[::-1]) ** 2)
            lo, hi = c - half, c + half
        xs = clip_cells(xe, lo[0], hi[0])
        ys = clip_cells(ye, lo[1], hi[1])
        if xs is None or ys is None:
            return out
        (ix0, ix1, xa, xb), (iy0, iy1, ya, yb) = xs, ys
        # Smallest beam radius over the box: at its smallest |axial distance| (w0 if the box
        # straddles the waist).
        corners_x = np.array([lo[0], hi[0], lo[0], hi[0]]) - self.centre_m[0]
        corners_y = np.array([lo[1], lo[1], hi[1], hi[1]]) - self.centre_m[1]
        dcorn = self.axial_distance_m + corners_x * self._u[0] + corners_y * self._u[1]
        dmin = 0.0 if dcorn.min() <= 0.0 <= dcorn.max() else float(np.abs(dcorn).min())
        wmin = beam.waist_m * math.sqrt(1.0 + (dmin / beam.rayleigh_range_m) ** 2)
        xn, xw = panel_nodes(xa, xb, wmin)
        yn, yw = panel_nodes(ya, yb, wmin)
        vals = self._eval(xn.reshape(-1, 1) - self.centre_m[0], yn.reshape(1, -1) - self.centre_m[1])
        nbx, qx = xn.shape
        nby, qy = yn.shape
        cell = np.einsum("iajb,ia,jb->ij", vals.reshape(nbx, qx, nby, qy), xw, yw, optimize=True)
        out[ix0:ix1, iy0:iy1] = cell / (hx[ix0:ix1, None] * hy[None, iy0:iy1])
        return out

    def __repr__(self) -> str:
        return (
            f"Footprint(centre_m=({self.centre_m[0]:.6g}, {self.centre_m[1]:.6g}), "
            f"d={self.axial_distance_m:.6g} m, w={self.spot_radius_m:.4g} m, "
            f"theta={math.degrees(self.incidence_angle_rad):.4g} deg, P_t={self.transmitted_power_w:.4g} W)"
        )


class PoseFootprints:
    """The footprints of one beam on one tissue plane, pose after pose (the loop's 10 ms path):
    the beam's constants, the plane's frame and the reflection model are read once, here; each
    call checks only its pose (float64 arrays of shapes (3,) and (3, 3), finite, a proper
    rotation) and works in Python floats (the numpy form's products of 3-vectors, term by term in
    the same order).

    Args:
        beam: the :class:`lasertwin.physics.optics.GaussianBeam`.
        plane: the tissue surface (a :class:`lasertwin.physics.layout.TissuePlane`).
        reflection: one of :data:`lasertwin.physics.optics.fresnel.REFLECTION_MODES`.
        refractive_index: complex index n + ik of the surface.
    """

    __slots__ = ("beam", "plane", "reflection", "refractive_index", "_constants", "_origin", "_frame")

    def __init__(self, beam: Any, plane: TissuePlane, reflection: str = "fresnel",
                 refractive_index: complex = WATER_REFRACTIVE_INDEX) -> None:
        if not isinstance(plane, TissuePlane):
            raise ParameterError("plane", plane, "a lasertwin.physics.layout.TissuePlane")
        if reflection == "fresnel" and refractive_index is WATER_REFRACTIVE_INDEX:
            index = WATER_REFRACTIVE_INDEX
        else:
            check.choice("reflection", reflection, REFLECTION_MODES)
            index = index_arg(refractive_index)
        self.beam, self.plane, self.reflection, self.refractive_index = beam, plane, reflection, index
        self._constants = _beam_constants(beam)
        self._origin = tuple(plane.origin_m.tolist())
        self._frame = tuple(plane.rotation.tolist())  # rows of the plane's rotation

    def __call__(self, tip_position_m: Any, tip_rotation: Any) -> Footprint:
        """The footprint of the tip pose (world frame: position (3,) [m], rotation (3, 3) whose z
        column is the beam direction).

        Raises:
            ParameterError: malformed pose.
            BeamMissError: the beam misses the tissue (:meth:`GaussianBeam.footprint`).
        """
        if (  # the loop's case, a pose the twin produced: float64 arrays
            type(tip_position_m) is np.ndarray and type(tip_rotation) is np.ndarray
            and tip_position_m.dtype == np.float64 and tip_rotation.dtype == np.float64
            and tip_position_m.shape == (3,) and tip_rotation.shape == (3, 3)
        ):
            (x, y, z), rows = tip_position_m.tolist(), tip_rotation.tolist()
        else:
            (x, y, z), rows = _pose_lists(tip_position_m, tip_rotation)
        (a, b, c), (d, e, f), (g, h, i) = rows
        if not math.isfinite(x + y + z + a + b + c + d + e + f + g + h + i):  # NaN, inf propagate
            (x, y, z), ((a, b, c), (d, e, f), (g, h, i)) = _pose_lists(tip_position_m, tip_rotation)
        # R^T R = I to 1e-6 and det R > 0 (columns (a, d, g), (b, e, h), (c, f, i))
        off = max(abs(a * a + d * d + g * g - 1.0), abs(b * b + e * e + h * h - 1.0), abs(c * c + f * f + i * i - 1.0),
                  abs(a * b + d * e + g * h), abs(a * c + d * f + g * i), abs(b * c + e * f + h * i))
        if off > 1e-6 or a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g) < 0.0:
            raise ParameterError("tip_rotation", [list(r) for r in rows], "a proper rotation matrix (R^T R = I, det +1)")
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = self._frame
        o_x, o_y, o_z = self._origin
        x, y, z = x - o_x, y - o_y, z - o_z
        # p = R_plane^T (pos - origin), u = R_plane^T (beam axis), u normalised
        p_x, p_y, p_z = r00 * x + r10 * y + r20 * z, r01 * x + r11 * y + r21 * z, r02 * x + r12 * y + r22 * z
        u_x, u_y, u_z = r00 * c + r10 * f + r20 * i, r01 * c + r11 * f + r21 * i, r02 * c + r12 * f + r22 * i
        norm = math.sqrt(u_x * u_x + u_y * u_y + u_z * u_z)
        return Footprint._of_pose(self.beam, self._constants, p_x, p_y, p_z, u_x / norm, u_y / norm, u_z / norm,
                                  self.reflection, self.refractive_index)


def _pose_lists(tip_position_m: Any, tip_rotation: Any) -> tuple[list, list]:
    """The pose checked (shapes, finite) as nested lists of floats."""
    pos = check.array("tip_position_m", tip_position_m, (3,), unit="m")
    rot = check.array("tip_rotation", tip_rotation, (3, 3))
    return pos.tolist(), rot.tolist()


def _beam_constants(beam: Any) -> tuple[float, float, float, float, float]:
    """What a footprint reads of its beam: (focal distance [m], waist [m], Rayleigh range [m],
    divergence [rad], power [W])."""
    return beam.focal_distance_m, beam.waist_m, beam.rayleigh_range_m, beam.divergence_rad, beam.power_w


def _fast_path_bound(divergence_rad: float, sin_t: float) -> float:
    """:attr:`Footprint.fast_path_error_bound` of a beam of ``divergence_rad`` at sin(theta) = ``sin_t``."""
    return _G_W_SLOPE * divergence_rad * sin_t + _G_ELLIPSE * sin_t**2


def _conic(
    c: float, w: float, d: float, k: float, cos_t: float, sin_t: float
) -> tuple[float, float | None, float | None]:
    """Intersection of the hyperboloid r = c w(d') with the plane, in plane coordinates (a along
    the in-plane beam direction, b across it) centred on the axis crossing.

    With kappa = c k: a^2 cos^2 + b^2 = c^2 w0^2 + kappa^2 (d + a sin)^2, i.e.
    A (a - a0)^2 + b^2 = Q with A = cos^2 - kappa^2 sin^2, a0 = kappa^2 sin d / A, Q = c^2 w^2 + A a0^2.
    Returns (a0, sqrt(Q/A), sqrt(Q)), or (0, None, None) when A <= 0 (open contour).
    """
    kappa2 = (c * k) ** 2
    big_a = cos_t * cos_t - kappa2 * sin_t * sin_t
    if big_a <= 0.0:
        return 0.0, None, None
    a0 = kappa2 * sin_t * d / big_a
    q = (c * w) ** 2 + big_a * a0 * a0
    return a0, math.sqrt(q / big_a), math.sqrt(q)
