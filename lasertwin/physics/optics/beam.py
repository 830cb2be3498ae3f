"""Gaussian beam optics: spot size versus distance (paper Eq. 2) and the footprint of a fibre-tip
pose on the tissue plane.

What is modelled
----------------
A TEM00 Gaussian beam of power ``P``, waist (1/e^2 intensity radius at focus) ``w0`` and
wavelength ``lambda``.  With ``d`` the signed distance along the beam axis from the waist,

    z_R = pi w0^2 / lambda                       (Rayleigh range)
    w(d) = w0 sqrt(1 + (d / z_R)^2)               (1/e^2 radius)
    I(r, d) = I_peak(d) exp(-2 r^2 / w(d)^2),     I_peak(d) = 2 P / (pi w(d)^2)

and the paper's Eq. 2 is this solved for the distance: ``d_f = z_R sqrt(I_peak(0) / I_peak - 1)``.

Delivery (paper Fig. 1): for the fibre-delivered beam of the experiments the waist sits at the fibre
tip (``focal_distance_m = 0``), so d_f is the tip-to-tissue distance.  For a free beam the waist
sits ``focal_distance_m`` in front of the lens exit along the axis, and d_f is waist-to-tissue; the
tissue may then also lie between lens and waist (d < 0; w(d) is symmetric in d).  The "tip" of a
free beam is its lens exit: poses and tip distances always refer to the emitting end.

Footprint on the tissue: the beam axis (the z column of the tip rotation) meets the tissue plane
at the spot centre.  The irradiance at a surface point is the beam intensity at the point's radial
distance from the axis and at the point's own axial distance, times the cosine of the incidence
angle (the angle between the axis and the inward normal), times (1 - R) for the Fresnel reflectance
R at that angle.  A tilted beam therefore makes an elliptical spot, slightly larger and dimmer on
its far side.  This is the paraxial model: the local ray directions differ from the axis by up to
about the divergence angle k = lambda/(pi w0) = 0.02 rad, which is neglected.  As a result the
power on a tilted plane exceeds the transmitted power by (k tan theta)^2 / 4 to second order
(3.4e-5 at 30 degrees, 3e-4 at 60, 3.3e-3 at the 80 degree limit); the tests check this figure.

The footprint itself, its cell averages on the solver's grid and their fast path, is
:mod:`lasertwin.physics.optics.footprint`; the Fresnel reflectance R is :mod:`lasertwin.physics.optics.fresnel`.

Values and where they come from (docs/parameters.md)
-----------------------------------------------------------------------
* wavelength 10.6 um: CO2 laser, paper.
* waist 168 um at the fibre output and power 0.88 W: comet-lab/Laser-Stylus-MQP laser control code,
  the same lab's later CO2 setup (the paper gives neither).  Consistent with a 530 um hollow-core
  waveguide (w0 ~ 0.643 x bore radius ~ 170 um, derived).
* refractive index of the tissue surface: water at 10.6 um (:mod:`lasertwin.physics.optics.fresnel`).

Discrepancy in the paper's Eq. 2
--------------------------------
As printed, ``d_f = (pi w^2/lambda) sqrt(2P/(I_peak pi w^2) - 1)`` with ``w`` described as "the
radius at which the beam intensity fades to 1/e of its peak value, measured at the focal point".
The formula itself is the 1/e^2 convention: ``2P/(pi w^2)`` is the peak of a Gaussian whose 1/e^2
intensity radius is ``w`` (a 1/e intensity radius w_e would give ``P/(pi w_e^2)`` and a Rayleigh
range ``2 pi w_e^2 / lambda``).  We implement the self-consistent 1/e^2 form, with ``w`` read as the
waist w0 (1/e^2 intensity radius = 1/e field radius, the likely origin of the wording).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from lasertwin.common import validate as check
from lasertwin.exceptions import ParameterError
from lasertwin.physics.layout import TissuePlane, default_tissue_plane
from .footprint import FAST_PATH_TOLERANCE, MAX_INCIDENCE_ANGLE_RAD, BeamMissError, Footprint, PoseFootprints
from .fresnel import WATER_REFRACTIVE_INDEX

__all__ = [
    "WAVELENGTH_M",
    "DEFAULT_POWER_W",
    "DEFAULT_WAIST_M",
    "DEFAULT_FOCAL_DISTANCE_M",
    "MAX_INCIDENCE_ANGLE_RAD",
    "FAST_PATH_TOLERANCE",
    "BeamMissError",
    "FocusSetting",
    "GaussianBeam",
    "Footprint",
    "default_beam",
    "footprint",
]

#: CO2 laser wavelength [m] (paper).
WAVELENGTH_M = 10.6e-6
#: Laser power [W]: comet-lab/Laser-Stylus-MQP, the same lab's later CO2 setup (paper gives none).
DEFAULT_POWER_W = 0.88
#: Beam waist, 1/e^2 intensity radius at the fibre output [m]: same source as the power.
DEFAULT_WAIST_M = 168e-6
#: Waist position in front of the emitting end [m]: 0 = fibre-delivered, waist at the tip (paper).
DEFAULT_FOCAL_DISTANCE_M = 0.0
@dataclass(frozen=True)
class FocusSetting:
    """Where to put the tissue for a requested peak intensity (the answer of Eq. 2).

    Attributes:
        distance_m: d_f, waist-to-tissue along the axis [m], >= 0 (for a free beam the mirror
            position -d_f in front of the waist gives the same intensity).
        tip_distance_m: the matching tip (or lens-exit) to tissue distance [m].
        peak_intensity_w_per_m2: the peak intensity actually obtained [W/m^2].
        requested_w_per_m2: the request [W/m^2].
        saturated: True when the request exceeded the intensity at focus, 2P/(pi w0^2); the setting
            is then the focus itself (d_f = 0) and delivers that maximum.
    """

    distance_m: float
    tip_distance_m: float
    peak_intensity_w_per_m2: float
    requested_w_per_m2: float
    saturated: bool


@dataclass(frozen=True)
class GaussianBeam:
    """A Gaussian beam: power [W], waist w0 (1/e^2 radius) [m], wavelength [m], and the distance of
    the waist in front of the emitting end [m] (0: fibre-delivered, waist at the tip).

    Every distance method takes ``axial_distance_m``: the signed distance along the axis from the
    waist (positive: beyond the waist, away from the source).

    ``m_squared`` is the beam quality factor M^2 >= 1 of the delivered beam (1: TEM00).  An M^2
    beam of second-moment waist w0 is treated as its embedded Gaussian (ISO 11146): w(d) =
    w0 sqrt(1 + (M^2 lambda d / (pi w0^2))^2), i.e. a Gaussian profile whose Rayleigh range is
    z_R = pi w0^2 / (M^2 lambda) and whose far-field divergence is M^2 lambda / (pi w0); every
    method (Eq. 2 and its inverse, the footprint, the fast level's spot) reads z_R and the
    divergence from here, so M^2 reaches all of them.  The profile stays Gaussian: the higher-
    order modes that raise M^2 also flatten the profile, which this does not model.
    """

    power_w: float = DEFAULT_POWER_W
    waist_m: float = DEFAULT_WAIST_M
    wavelength_m: float = WAVELENGTH_M
    focal_distance_m: float = DEFAULT_FOCAL_DISTANCE_M
    m_squared: float = 1.0

    def __post_init__(self) -> None:
        power = check.positive("power_w", self.power_w, "W")
        waist = check.positive("waist_m", self.waist_m, "m")
        wavelength = check.positive("wavelength_m", self.wavelength_m, "m")
        focal = check.non_negative("focal_distance_m", self.focal_distance_m, "m")
        if waist < wavelength:
            raise ParameterError(
                "waist_m", self.waist_m, f">= wavelength_m = {wavelength:g} m",
                "a waist below one wavelength is outside the paraxial Gaussian model",
            )
        object.__setattr__(self, "power_w", power)
        object.__setattr__(self, "waist_m", waist)
        object.__setattr__(self, "wavelength_m", wavelength)
        object.__setattr__(self, "focal_distance_m", focal)
        object.__setattr__(self, "m_squared", check.in_range("m_squared", self.m_squared, 1.0, 10.0))

    # ------------------------------------------------------------------ closed forms
    @property
    def delivery(self) -> str:
        """"fibre" when the waist is at the emitting end, else "free"."""
        return "fibre" if self.focal_distance_m == 0.0 else "free"

    @property
    def rayleigh_range_m(self) -> float:
        """z_R = pi w0^2 / (M^2 lambda) [m] (8.4 mm at the defaults)."""
        return math.pi * self.waist_m**2 / (self.m_squared * self.wavelength_m)

    @property
    def divergence_rad(self) -> float:
        """Far-field half-angle of the 1/e^2 cone, M^2 lambda / (pi w0) [rad] (0.020 at the defaults)."""
        return self.m_squared * self.wavelength_m / (math.pi * self.waist_m)

    @property
    def focus_peak_intensity_w_per_m2(self) -> float:
        """The largest peak intensity, at the waist: 2P/(pi w0^2) [W/m^2]."""
        return 2.0 * self.power_w / (math.pi * self.waist_m**2)

    def radius_m(self, axial_distance_m: Any) -> float | np.ndarray:
        """1/e^2 radius w(d) = w0 sqrt(1 + (d/z_R)^2) [m]; scalar or array ``axial_distance_m``."""
        d = _distance_arg("axial_distance_m", axial_distance_m)
        out = self.waist_m * np.sqrt(1.0 + (d / self.rayleigh_range_m) ** 2)
        return float(out) if np.ndim(out) == 0 else out

    def peak_intensity_w_per_m2(self, axial_distance_m: Any) -> float | np.ndarray:
        """On-axis intensity I_peak(d) = 2P/(pi w(d)^2) [W/m^2]."""
        d = _distance_arg("axial_distance_m", axial_distance_m)
        out = self.focus_peak_intensity_w_per_m2 / (1.0 + (d / self.rayleigh_range_m) ** 2)
        return float(out) if np.ndim(out) == 0 else out

    def intensity_w_per_m2(self, radial_m: Any, axial_distance_m: Any) -> float | np.ndarray:
        """I(r, d) = I_peak(d) exp(-2 r^2 / w(d)^2) [W/m^2], in a plane normal to the axis."""
        r = _distance_arg("radial_m", radial_m)
        d = _distance_arg("axial_distance_m", axial_distance_m)
        if np.any(r < 0):
            raise ParameterError("radial_m", radial_m, "values >= 0 [m]")
        w2 = self.waist_m**2 * (1.0 + (d / self.rayleigh_range_m) ** 2)
        out = 2.0 * self.power_w / (math.pi * w2) * np.exp(-2.0 * r**2 / w2)
        return float(out) if np.ndim(out) == 0 else out

    def distance_for_peak_intensity(self, peak_intensity_w_per_m2: Any) -> FocusSetting:
        """Paper Eq. 2 (1/e^2 form): the distance from the waist that gives a peak intensity.

        ``d_f = z_R sqrt(2P/(pi w0^2 I_peak) - 1)``.  A request above the intensity at focus
        2P/(pi w0^2) cannot be met: the answer is then the focus (d_f = 0) with ``saturated=True``.
        A request <= 0 or non-finite raises :class:`ParameterError`, as does one so small that the
        distance would overflow.  The root returned is d_f >= 0 (beyond the waist).
        """
        request = check.positive("peak_intensity_w_per_m2", peak_intensity_w_per_m2, "W/m^2")
        i_max = self.focus_peak_intensity_w_per_m2
        if request >= i_max:
            return FocusSetting(0.0, self.tip_distance_for(0.0), i_max, request, request > i_max)
        d = self.rayleigh_range_m * math.sqrt(i_max / request - 1.0)
        if not math.isfinite(d):
            raise ParameterError(
                "peak_intensity_w_per_m2", peak_intensity_w_per_m2, "a value reachable at a finite distance"
            )
        achieved = i_max / (1.0 + (d / self.rayleigh_range_m) ** 2)
        return FocusSetting(d, self.tip_distance_for(d), achieved, request, False)

    def tip_distance_for(self, axial_distance_m: Any) -> float:
        """Tip (fibre tip or lens exit) to tissue distance along the axis [m] that puts the tissue
        at ``axial_distance_m`` from the waist: d + focal_distance_m.  Must not be negative (the
        tissue cannot lie behind the emitting end)."""
        d = check.finite("axial_distance_m", axial_distance_m, "m")
        tip = d + self.focal_distance_m
        if tip < 0.0:
            raise ParameterError(
                "axial_distance_m", axial_distance_m, f">= {-self.focal_distance_m:g} [m]",
                "the tissue would lie behind the emitting end",
            )
        return tip

    def axial_distance_from_tip(self, tip_distance_m: Any) -> float:
        """Inverse of :meth:`tip_distance_for`: waist-to-tissue distance d [m] for a tip distance."""
        tip = check.non_negative("tip_distance_m", tip_distance_m, "m")
        return tip - self.focal_distance_m

    def peak_intensity_at_tip_distance(self, tip_distance_m: Any) -> float:
        """I_peak [W/m^2] with the tissue ``tip_distance_m`` from the emitting end (normal beam)."""
        return float(self.peak_intensity_w_per_m2(self.axial_distance_from_tip(tip_distance_m)))

    # ------------------------------------------------------------------ footprint
    def footprint(
        self,
        tip_position_m: Any,
        tip_rotation: Any,
        plane: TissuePlane | None = None,
        *,
        reflection: str = "fresnel",
        refractive_index: complex = WATER_REFRACTIVE_INDEX,
    ) -> Footprint:
        """The spot that a fibre-tip pose makes on the tissue plane.

        Args:
            tip_position_m: (3,) world position of the emitting end [m].
            tip_rotation: (3, 3) world rotation of the tip; its z column is the beam direction.
            plane: the tissue surface (default :func:`lasertwin.physics.layout.default_tissue_plane`).
            reflection: one of :data:`REFLECTION_MODES`.
            refractive_index: complex index n + ik of the surface (default water at 10.6 um).

        Raises:
            ParameterError: malformed pose, plane, or reflection settings.
            BeamMissError: the beam points away from or parallel to the tissue, the tip is inside
                the tissue, or the incidence angle exceeds :data:`MAX_INCIDENCE_ANGLE_RAD`.
        """
        if plane is None:
            plane = default_tissue_plane()
        return PoseFootprints(self, plane, reflection, refractive_index)(tip_position_m, tip_rotation)


def footprint(
    beam: GaussianBeam,
    tip_position_m: Any,
    tip_rotation: Any,
    plane: TissuePlane | None = None,
    *,
    reflection: str = "fresnel",
    refractive_index: complex = WATER_REFRACTIVE_INDEX,
) -> Footprint:
    """Function form of :meth:`GaussianBeam.footprint` (same arguments, beam first)."""
    if not isinstance(beam, GaussianBeam):
        raise ParameterError("beam", beam, "a lasertwin.physics.optics.GaussianBeam")
    return beam.footprint(tip_position_m, tip_rotation, plane, reflection=reflection,
                          refractive_index=refractive_index)


def default_beam() -> GaussianBeam:
    """The beam of the twin's defaults: 0.88 W, w0 = 168 um, 10.6 um, waist at the fibre tip."""
    return GaussianBeam()


def _distance_arg(name: str, value: Any) -> float | np.ndarray:
    if np.ndim(value) == 0:
        return check.finite(name, value, "m")
    return check.array(name, value, unit="m")
